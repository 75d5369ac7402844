#include "rod/view/view.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <vector>

#include <fmt/format.h>

#include "rod/core/check.h"

namespace rod {
namespace {


/// A view file is a header; a picture's header is far smaller than this.
constexpr std::size_t kMaxViewFileBytes = std::size_t{1} << 20;

bool is_space(char c) { return std::isspace(static_cast<unsigned char>(c)) != 0; }

/// A whole word as a finite number (Radiance's isflt plus a finiteness check).
std::optional<double> parse_number(std::string_view word) {
  if (!word.empty() && word.front() == '+') word.remove_prefix(1);
  if (word.empty()) return std::nullopt;
  double value = 0;
  const auto [end, ec] = std::from_chars(word.data(), word.data() + word.size(), value);
  if (ec != std::errc{} || end != word.data() + word.size() || !std::isfinite(value))
    return std::nullopt;
  return value;
}

bool valid_type(char t) {
  return t == 'v' || t == 'l' || t == 'c' || t == 'h' || t == 'a' || t == 's';
}

/// Reads `count` numbers after the option at words[i].
Expected<std::array<double, 3>> numbers_after(std::span<const std::string_view> words,
                                              std::size_t i, int count) {
  const std::string_view option = words[i];
  const std::string expected =
      count == 1 ? std::string("a number") : fmt::format("{} numbers", count);
  std::array<double, 3> out{0, 0, 0};
  for (int k = 0; k < count; ++k) {
    const std::size_t at = i + 1 + static_cast<std::size_t>(k);
    if (at >= words.size()) {
      return fail(ErrorCode::invalid_input,
                  k == 0 ? fmt::format("{}: expected {}, found nothing", option, expected)
                         : fmt::format("{}: expected {}, found {}", option, expected, k));
    }
    const auto value = parse_number(words[at]);
    if (!value) {
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: expected {}, found \"{}\"", option, expected, words[at]));
    }
    out[static_cast<std::size_t>(k)] = *value;
  }
  return out;
}

/// The view option at words[i] other than -vf (Radiance's getviewopt): words used, or 0.
Expected<int> apply_option(std::span<const std::string_view> words, std::size_t i, View& view) {
  const std::string_view w = words[i];
  if (w.size() < 3 || w[0] != '-' || w[1] != 'v') return 0;
  const char key = w[2];
  if (key == 't') {
    if (w.size() != 4) {
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: expected -vt and one letter of v l c h a s", w));
    }
    if (!valid_type(w[3])) {
      return fail(ErrorCode::invalid_input,
                  fmt::format("{}: unknown view type '{}', expected one of v l c h a s", w,
                              w[3]));
    }
    view.type = w[3];
    return 1;
  }
  if (w.size() != 3) return 0;
  switch (key) {
    case 'p':
    case 'd':
    case 'u': {
      auto n = numbers_after(words, i, 3);
      if (!n) return unexpected(n.error());
      const Vec3d v{(*n)[0], (*n)[1], (*n)[2]};
      (key == 'p' ? view.vp : key == 'd' ? view.vd : view.vu) = v;
      view.ready = false;
      return 4;
    }
    case 'h':
    case 'v':
    case 'o':
    case 'a':
    case 's':
    case 'l': {
      auto n = numbers_after(words, i, 1);
      if (!n) return unexpected(n.error());
      double& field = key == 'h'   ? view.vh
                      : key == 'v' ? view.vv
                      : key == 'o' ? view.vo
                      : key == 'a' ? view.va
                      : key == 's' ? view.vs
                                   : view.vl;
      field = (*n)[0];
      view.ready = false;
      return 2;
    }
    default:
      return 0;
  }
}

std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t p = 0;
  while (p < line.size()) {
    while (p < line.size() && is_space(line[p])) ++p;
    const std::size_t begin = p;
    while (p < line.size() && !is_space(line[p])) ++p;
    if (p > begin) words.push_back(line.substr(begin, p - begin));
  }
  return words;
}

/// Radiance's normalize(): returns the length, leaves a zero vector alone.
double normalize_in_place(Vec3d& v) {
  const double len2 = dot(v, v);
  if (len2 <= 0.0) return 0.0;
  const double len = std::sqrt(len2);
  v = v / len;
  return len;
}

}  // namespace

Expected<View> setup_view(View v) {
  v.ready = false;
  const auto bad = [](const char* message) { return fail(ErrorCode::invalid_input, message); };
  const double nums[] = {v.vp.x, v.vp.y, v.vp.z, v.vd.x, v.vd.y, v.vd.z, v.vu.x,
                         v.vu.y, v.vu.z, v.vh,   v.vv,   v.vo,   v.va,   v.vs,  v.vl};
  for (double d : nums)
    if (!std::isfinite(d)) return bad("non-finite view parameter");

  if (v.vo < -kViewTiny || v.va < -kViewTiny || (v.va > kViewTiny && v.va <= v.vo))
    return bad("illegal fore/aft clipping plane");
  v.dir = v.vd;
  v.vdist = normalize_in_place(v.dir);
  if (v.vdist == 0.0) return bad("zero view direction");
  if (normalize_in_place(v.vu) == 0.0) return bad("zero view up vector");
  v.hvec = cross(v.dir, v.vu);
  if (normalize_in_place(v.hvec) == 0.0) return bad("view up parallel to view direction");
  v.vvec = cross(v.hvec, v.dir);

  static constexpr char kIllHoriz[] = "illegal horizontal view size";
  static constexpr char kIllVert[] = "illegal vertical view size";
  if (v.vh <= kViewTiny) return bad(kIllHoriz);
  if (v.vv <= kViewTiny) return bad(kIllVert);

  const double half = kPiD / 360.0;  // degrees to radians of the half angle
  switch (v.type) {
    case 'l':
      v.hn2 = v.vh;
      v.vn2 = v.vv;
      break;
    case 'v':
      if (v.vh >= 180.0 - kViewTiny) return bad(kIllHoriz);
      if (v.vv >= 180.0 - kViewTiny) return bad(kIllVert);
      v.hn2 = 2.0 * std::tan(v.vh * half);
      v.vn2 = 2.0 * std::tan(v.vv * half);
      break;
    case 'c':
      if (v.vh > 360.0 + kViewTiny) return bad(kIllHoriz);
      if (v.vv >= 180.0 - kViewTiny) return bad(kIllVert);
      v.hn2 = v.vh * (kPiD / 180.0);
      v.vn2 = 2.0 * std::tan(v.vv * half);
      break;
    case 'a':
      if (v.vh > 360.0 + kViewTiny) return bad(kIllHoriz);
      if (v.vv > 360.0 + kViewTiny) return bad(kIllVert);
      v.hn2 = v.vh * (kPiD / 180.0);
      v.vn2 = v.vv * (kPiD / 180.0);
      break;
    case 'h':
      if (v.vh > 180.0 + kViewTiny) return bad(kIllHoriz);
      if (v.vv > 180.0 + kViewTiny) return bad(kIllVert);
      v.hn2 = 2.0 * std::sin(v.vh * half);
      v.vn2 = 2.0 * std::sin(v.vv * half);
      break;
    case 's':
      if (v.vh >= 360.0 - kViewTiny) return bad(kIllHoriz);
      if (v.vv >= 360.0 - kViewTiny) return bad(kIllVert);
      v.hn2 = 2.0 * std::sin(v.vh * half) / (1.0 + std::cos(v.vh * half));
      v.vn2 = 2.0 * std::sin(v.vv * half) / (1.0 + std::cos(v.vv * half));
      break;
    default:
      return bad("unknown view type");
  }
  // The image vectors carry the image-plane size except where viewray scales by angle
  // itself (angular, planisphere: both; cylinder: horizontal).
  if (v.type != 'a' && v.type != 's') {
    if (v.type != 'c') v.hvec *= v.hn2;
    v.vvec *= v.vn2;
  }
  v.hn2 *= v.hn2;
  v.vn2 *= v.vn2;
  v.ready = true;
  return v;
}

Expected<int> parse_view_option(std::span<const std::string> args, std::size_t i, View& view) {
  if (i >= args.size()) return 0;
  const std::string& w = args[i];
  if (w == "-vf") {
    if (i + 1 >= args.size())
      return fail(ErrorCode::invalid_input, "-vf: expected a view file name, found nothing");
    auto applied = apply_view_file(args[i + 1], view);
    if (!applied) return unexpected(applied.error());
    return 2;
  }
  // Only the option and at most three numbers are looked at.
  std::vector<std::string_view> words;
  for (std::size_t k = i; k < args.size() && k < i + 4; ++k) words.emplace_back(args[k]);
  return apply_option(words, 0, view);
}

bool is_view_line(std::string_view line) {
  static constexpr std::string_view kNames[] = {"VIEW=",   "rpict",   "rvu",  "rpiece",
                                                "rxpiece", "pinterp", "rview"};
  std::size_t end = 0;
  while (end < line.size() && !is_space(line[end])) ++end;
  std::string_view first = line.substr(0, end);
  if (const auto slash = first.find_last_of('/'); slash != std::string_view::npos)
    first.remove_prefix(slash + 1);
  for (std::string_view name : kNames)
    if (first.substr(0, name.size()) == name) return true;
  return false;
}

Expected<int> apply_view_line(std::string_view line, View& view) {
  const auto words = split_words(line);
  int applied = 0;
  std::size_t i = 0;
  while (i < words.size()) {
    auto used = apply_option(words, i, view);
    if (!used) return unexpected(used.error());
    if (*used > 0) {
      ++applied;
      i += static_cast<std::size_t>(*used);
    } else {
      ++i;
    }
  }
  return applied;
}

Expected<void> apply_view_file(const std::filesystem::path& file, View& view) {
  const std::string name = file.string();
  std::error_code ec;
  if (!std::filesystem::exists(file, ec))
    return fail(ErrorCode::not_found, fmt::format("{}: cannot open view file", name));
  std::ifstream in(file, std::ios::binary);
  if (!in) return fail(ErrorCode::io, fmt::format("{}: cannot open view file", name));

  View working = view;
  int view_lines = 0;
  int line_number = 0;
  std::size_t bytes = 0;
  std::string line;
  while (std::getline(in, line)) {
    ++line_number;
    bytes += line.size() + 1;
    if (bytes > kMaxViewFileBytes) {
      return fail(ErrorCode::limit_exceeded,
                  fmt::format("{}: header longer than {} bytes without an end", name,
                              kMaxViewFileBytes));
    }
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) break;  // the empty line ends a Radiance header
    if (!is_view_line(line)) continue;
    auto applied = apply_view_line(line, working);
    if (!applied) {
      return fail(applied.error().code,
                  fmt::format("{}:{}: {}", name, line_number, applied.error().message));
    }
    if (*applied > 0) ++view_lines;
  }
  if (in.bad()) return fail(ErrorCode::io, fmt::format("{}: read error", name));
  if (view_lines == 0) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: no view (no line beginning with rview, rpict or VIEW= "
                            "before the first empty line)",
                            name));
  }
  view = working;
  return {};
}

Expected<View> read_view_file(const std::filesystem::path& file) {
  View view;
  auto applied = apply_view_file(file, view);
  if (!applied) return unexpected(applied.error());
  return view;
}

std::optional<Ray3d> view_ray(const View& v, double x, double y) {
  ROD_CHECK(v.ready);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  // Same order of operations as Radiance, so that points on a fisheye's edge fall on the
  // same side.
  x += v.vs - 0.5;
  y += v.vl - 0.5;
  const bool aft = v.va > kViewTiny;
  Vec3d org, dir;
  double tmax = kInf;
  switch (v.type) {
    case 'l':
      org = v.vp + v.dir * v.vo + v.hvec * x + v.vvec * y;
      dir = v.dir;
      if (aft) tmax = v.va - v.vo;
      break;
    case 'v': {
      dir = v.dir + v.hvec * x + v.vvec * y;
      org = v.vp + dir * v.vo;
      const double d = normalize_in_place(dir);
      if (aft) tmax = (v.va - v.vo) * d;
      break;
    }
    case 'h': {
      double z = 1.0 - x * x * v.hn2 - y * y * v.vn2;
      if (z < 0.0) return std::nullopt;
      z = std::sqrt(z);
      dir = v.dir * z + v.hvec * x + v.vvec * y;
      org = v.vp + dir * v.vo;
      if (aft) tmax = v.va - v.vo;
      break;
    }
    case 'c': {
      const double a = x * v.vh * (kPiD / 180.0);
      dir = v.dir * std::cos(a) + v.hvec * std::sin(a) + v.vvec * y;
      org = v.vp + dir * v.vo;
      const double d = normalize_in_place(dir);
      if (aft) tmax = (v.va - v.vo) * d;
      break;
    }
    case 'a': {
      x *= (1.0 / 180.0) * v.vh;
      y *= (1.0 / 180.0) * v.vv;
      double d = x * x + y * y;
      if (d > 1.0) return std::nullopt;
      d = std::sqrt(d);
      const double z = std::cos(kPiD * d);
      d = d <= kViewTiny ? kPiD : std::sqrt(1.0 - z * z) / d;
      x *= d;
      y *= d;
      dir = v.dir * z + v.hvec * x + v.vvec * y;
      org = v.vp + dir * v.vo;
      if (aft) tmax = v.va - v.vo;
      break;
    }
    case 's': {
      x *= std::sqrt(v.hn2);
      y *= std::sqrt(v.vn2);
      const double d = x * x + y * y;
      const double z = (1.0 - d) / (1.0 + d);
      x *= 1.0 + z;
      y *= 1.0 + z;
      dir = v.dir * z + v.hvec * x + v.vvec * y;
      org = v.vp + dir * v.vo;
      if (aft) tmax = v.va - v.vo;
      break;
    }
    default:
      return std::nullopt;
  }
  // Every type but 'l' already yields a unit vector up to rounding; make it exact.
  normalize_in_place(dir);
  return Ray3d{org, dir, tmax};
}

std::string view_string(const View& v) {
  // Radiance 6.0a's precision (image.c 2.58): 7 digits for positions and directions, 5 for
  // the rest. The direction printed is dir * vdist, which is vd as given.
  const Vec3d vd = v.ready ? v.dir * v.vdist : v.vd;
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "-vt%c -vp %.7g %.7g %.7g -vd %.7g %.7g %.7g -vu %.5g %.5g %.5g -vh %.5g "
                "-vv %.5g -vo %.5g -va %.5g -vs %.5g -vl %.5g",
                v.type, v.vp.x, v.vp.y, v.vp.z, vd.x, vd.y, vd.z, v.vu.x, v.vu.y, v.vu.z, v.vh,
                v.vv, v.vo, v.va, v.vs, v.vl);
  return buf;
}

double view_aspect(const View& v) {
  ROD_CHECK(v.ready);
  return std::sqrt(v.vn2 / v.hn2);
}

ImageSize image_size(const View& view, int xmax, int ymax, double pixel_aspect) {
  ROD_CHECK(xmax >= 1 && ymax >= 1);
  const double va = view_aspect(view);
  ImageSize size{xmax, ymax};
  // normaspect: C's conversion truncates; the +0.5 makes it round.
  if (pixel_aspect <= kViewTiny) {
    // exact sizes; the pixel aspect follows from them
  } else if (va * xmax > pixel_aspect * ymax) {
    size.x = static_cast<int>(ymax / va * pixel_aspect + 0.5);
  } else {
    size.y = static_cast<int>(xmax * va / pixel_aspect + 0.5);
  }
  size.x = std::max(size.x, 1);
  size.y = std::max(size.y, 1);
  return size;
}

std::optional<Ray3d> pixel_ray(const View& view, ImageSize size, int i, int j, double dx,
                               double dy) {
  const double x = (i + dx) / size.x;
  const double y = (static_cast<double>(size.y - j) - dy) / size.y;
  return view_ray(view, x, y);
}

PixelFootprint pixel_footprint(const View& view, ImageSize size, int i, int j) {
  PixelFootprint f;
  // (dx, dy) of the edge midpoints: left and right, then top and bottom.
  constexpr double kEdges[2][4] = {{0.0, 0.5, 1.0, 0.5}, {0.5, 0.0, 0.5, 1.0}};
  for (const auto& e : kEdges) {
    const auto a = pixel_ray(view, size, i, j, e[0], e[1]);
    const auto b = pixel_ray(view, size, i, j, e[2], e[3]);
    if (!a || !b) continue;
    f.width = std::max(f.width, length(b->org - a->org));
    f.angle = std::max(f.angle, length(b->dir - a->dir));
  }
  return f;
}

}  // namespace rod
