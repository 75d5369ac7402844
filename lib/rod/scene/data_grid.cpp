#include "rod/scene/data_grid.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <string>

#include <fmt/format.h>

#include "rod/scene/xform_command.h"

namespace rod {
namespace {

constexpr std::size_t kMaxDimensions = 6;         // Radiance's MAXDDIM
constexpr std::size_t kMaxValues = 50'000'000;   // what one file may make us allocate
constexpr double kTinyWeight = 1e-6;             // Radiance's FTINY: corners that count for nothing

/// Whitespace-separated words with `#` comments to the end of the line.
class Words {
 public:
  Words(std::string_view text, std::string_view file) : m_text(text), m_file(file) {}

  /// The next word, or "" at the end.
  std::string_view next() {
    for (;;) {
      while (m_at < m_text.size() && std::isspace(static_cast<unsigned char>(m_text[m_at]))) {
        if (m_text[m_at] == '\n') ++m_line;
        ++m_at;
      }
      if (m_at < m_text.size() && m_text[m_at] == '#') {
        while (m_at < m_text.size() && m_text[m_at] != '\n') ++m_at;
        continue;
      }
      break;
    }
    const std::size_t start = m_at;
    while (m_at < m_text.size() && !std::isspace(static_cast<unsigned char>(m_text[m_at])) && m_text[m_at] != '#') ++m_at;
    return m_text.substr(start, m_at - start);
  }

  tl::unexpected<Error> error(const std::string& what) const {
    return fail(ErrorCode::invalid_input, fmt::format("{}:{}: {}", m_file, m_line, what));
  }

  Expected<double> real(const char* what) {
    const std::string_view w = next();
    if (w.empty()) return error(fmt::format("the file ends where {} should be", what));
    // Radiance's fgetval: isflt() and atof().
    const double v = is_real_word(w) ? real_word_value(w) : std::nan("");
    if (!std::isfinite(v)) return error(fmt::format("{}: \"{}\" is not a number", what, w));
    return v;
  }

  Expected<long> integer(const char* what) {
    const std::string_view w = next();
    if (w.empty()) return error(fmt::format("the file ends where {} should be", what));
    if (!is_integer_word(w)) return error(fmt::format("{}: \"{}\" is not an integer", what, w));  // isint()
    return long(leading_integer(w));
  }

 private:
  std::string_view m_text, m_file;
  std::size_t m_at = 0;
  int m_line = 1;
};

}  // namespace

Expected<DataGrid> DataGrid::parse(std::string_view text, std::string_view file_name) {
  Words words(text, file_name);
  DataGrid grid;
  auto n = words.integer("the number of dimensions");
  if (!n) return unexpected(n.error());
  if (*n < 1 || std::size_t(*n) > kMaxDimensions)
    return words.error(fmt::format("{} dimensions, expected 1 to {}", *n, kMaxDimensions));
  std::size_t total = 1;
  for (long k = 0; k < *n; ++k) {
    Axis a;
    auto begin = words.real("a dimension's begin");
    if (!begin) return unexpected(begin.error());
    auto end = words.real("a dimension's end");
    if (!end) return unexpected(end.error());
    auto count = words.integer("a dimension's number of points");
    if (!count) return unexpected(count.error());
    if (*count < 2 || std::size_t(*count) > kMaxValues)
      return words.error(fmt::format("dimension {}: {} points, expected at least 2", k + 1, *count));
    a.count = int(*count);
    if (*end - *begin == 0) {  // the points listed
      for (int j = 0; j < a.count; ++j) {
        auto x = words.real("a listed point");
        if (!x) return unexpected(x.error());
        a.points.push_back(*x);
      }
      for (int j = 1; j + 1 < a.count; ++j)
        if ((a.points[std::size_t(j - 1)] < a.points[std::size_t(j)]) != (a.points[std::size_t(j)] < a.points[std::size_t(j + 1)]))
          return words.error(fmt::format("dimension {}: its points are not monotonic", k + 1));
      a.origin = a.points.front();
      a.size = a.points.back() - a.points.front();
    } else {
      a.origin = *begin;
      a.size = *end - *begin;
    }
    if (total > kMaxValues / std::size_t(a.count)) return words.error(fmt::format("over {} values", kMaxValues));
    total *= std::size_t(a.count);
    grid.m_axes.push_back(std::move(a));
  }
  std::size_t stride = 1;
  for (std::size_t k = grid.m_axes.size(); k-- > 0;) {
    grid.m_axes[k].stride = stride;
    stride *= std::size_t(grid.m_axes[k].count);
  }
  grid.m_values.reserve(std::min(total, text.size() / 2));  // each value takes two characters at least
  for (std::size_t v = 0; v < total; ++v) {
    auto x = words.real("a value");
    if (!x) {
      if (x.error().message.find("ends where") != std::string::npos)
        return words.error(fmt::format("{} values, expected {}", v, total));
      return unexpected(x.error());
    }
    grid.m_values.push_back(*x);
  }
  return grid;
}

DataGrid DataGrid::regular(std::span<const double> extents, std::span<const int> counts, std::vector<double> values) {
  DataGrid grid;
  for (std::size_t k = 0; k < extents.size(); ++k) {
    Axis a;
    a.origin = 0;
    a.size = extents[k];
    a.count = counts[k];
    grid.m_axes.push_back(a);
  }
  std::size_t stride = 1;
  for (std::size_t k = grid.m_axes.size(); k-- > 0;) {
    grid.m_axes[k].stride = stride;
    stride *= std::size_t(grid.m_axes[k].count);
  }
  grid.m_values = std::move(values);
  return grid;
}

double DataGrid::value(std::span<const double> point) const {
  if (point.size() != m_axes.size()) return 0;
  return interpolate(0, 0, point, 1.0);
}

double DataGrid::interpolate(std::size_t axis, std::size_t offset, std::span<const double> point, double weight) const {
  if (std::fabs(weight) <= kTinyWeight) return 0;
  const Axis& a = m_axes[axis];
  const double p = point[axis];
  int i = 0;
  double t = 0;
  if (a.points.empty()) {
    const double x = a.size != 0 ? (p - a.origin) / a.size * double(a.count - 1) : 0;
    i = int(std::clamp(std::trunc(std::isfinite(x) ? x : 0.0), 0.0, double(a.count - 2)));
    t = x - i;
  } else {
    // The cell whose points bracket p (the end cells beyond the ends), rising or falling.
    const bool rising = a.size >= 0;
    const auto before = [&](double u, double v) { return rising ? u < v : u > v; };
    const auto it = std::upper_bound(a.points.begin() + 1, a.points.end() - 1, p, before);
    i = int(it - a.points.begin()) - 1;
    const double x0 = a.points[std::size_t(i)], x1 = a.points[std::size_t(i + 1)];
    t = x1 != x0 ? (p - x0) / (x1 - x0) : 0;
  }
  double c0 = 1 - t, c1 = t;
  if (t < -1) {  // farther than a division below the first point: the line's value there, / |t|
    c0 = -2 / t;
    c1 = 1 / t;
  } else if (t > 2) {
    // Above the last point Radiance's data.c divides by t + 1, not t - 1: a jump to a
    // third at t = 2. Kept, so that RoD's luminaires match rpict's where data end.
    c0 = -1 / (t + 1);
    c1 = 2 / (t + 1);
  }
  c0 *= weight;
  c1 *= weight;
  const std::size_t at0 = offset + std::size_t(i) * a.stride, at1 = at0 + a.stride;
  if (axis + 1 == m_axes.size()) return c0 * m_values[at0] + c1 * m_values[at1];
  return interpolate(axis + 1, at0, point, c0) + interpolate(axis + 1, at1, point, c1);
}

}  // namespace rod
