#include "rod/tiling/tiler.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <new>

#include <fmt/format.h>

namespace rod {
namespace {

/// Checks what split_tiles needs of the map: non-empty, consistent, every cost finite and
/// >= 0 (the first bad pixel in row-major order is named).
Expected<void> check_cost_map(const ScalarMap& cost) {
  if (cost.empty()) {
    return fail(ErrorCode::invalid_input,
                fmt::format("tiling: cost map is empty ({}x{})", cost.width, cost.height));
  }
  if (cost.values.size() != cost.pixel_count()) {
    return fail(ErrorCode::invalid_input,
                fmt::format("tiling: cost map is {}x{} but holds {} values, expected {}",
                            cost.width, cost.height, cost.values.size(), cost.pixel_count()));
  }
  const std::size_t w = std::size_t(cost.width);
  for (std::size_t i = 0; i < cost.values.size(); ++i) {
    const float v = cost.values[i];
    if (!std::isfinite(v) || v < 0) {
      return fail(ErrorCode::invalid_input,
                  fmt::format("tiling: cost of pixel ({}, {}) is {}, expected a finite "
                              "number >= 0",
                              i % w, i / w, v));
    }
  }
  return {};
}

/// The first c in [lo, hi] with prefix(c) >= t (or > t when `strict`), else hi + 1.
/// `prefix` is nondecreasing (costs are >= 0).
template <class Prefix>
int first_reaching(const Prefix& prefix, int lo, int hi, double t, bool strict) {
  int l = lo, h = hi + 1;  // answer in [l, h]
  while (l < h) {
    const int mid = l + (h - l) / 2;
    const double v = prefix(mid);
    if (strict ? v > t : v >= t) {
      h = mid;
    } else {
      l = mid + 1;
    }
  }
  return l;
}

/// The cut c in [lo, hi] (lo <= hi) whose prefix(c) is nearest `target`. Among equally near
/// cuts (a plateau of zero-cost lines, or two values equally far) the one nearest
/// `area_cut` (the equal-area position), then the lower one. Values within `noise` of each
/// other count as equal (the rounding of summed-area differences, see kSumNoise).
/// O(log(hi - lo)) calls of `prefix`.
template <class Prefix>
int nearest_cut(const Prefix& prefix, int lo, int hi, double target, double area_cut,
                double noise) {
  int best = lo;
  double best_distance = std::numeric_limits<double>::infinity();
  double best_area = std::numeric_limits<double>::infinity();
  // The cut in [p0, p1] nearest area_cut, scored against the best so far.
  const auto consider = [&](int p0, int p1, double distance) {
    const double f = std::floor(area_cut);
    int c = int(std::clamp(f, double(p0), double(p1)));
    if (f + 1 >= p0 && f + 1 <= p1 && std::abs(f + 1 - area_cut) < std::abs(c - area_cut)) {
      c = int(f + 1);
    }
    const double area = std::abs(c - area_cut);
    const bool nearer = distance < best_distance - noise;
    const bool as_near = !nearer && distance <= best_distance + noise;
    if (nearer || (as_near && (area < best_area || (area == best_area && c < best)))) {
      best = c;
      best_distance = distance;
      best_area = area;
    }
  };
  const int above = first_reaching(prefix, lo, hi, target, false);
  if (above > lo) {  // the last cut below target, and the plateau of cuts with its value
    const int below = above - 1;
    const double v = prefix(below);
    consider(first_reaching(prefix, lo, below, v - noise, false), below, target - v);
  }
  if (above <= hi) {  // the first cut at or above target, and its plateau
    const double v = prefix(above);
    consider(above, first_reaching(prefix, above, hi, v + noise, true) - 1, v - target);
  }
  return best;
}

/// Relative rounding of a summed-area difference: each table entry adds up to w + h
/// rounded doubles, so its error is below (w + h) * 2^-52 of the total, ~1.5e-11 for a
/// 32768^2 map. Costs closer than kSumNoise * total are treated as equal when breaking ties
/// and deciding that a rectangle costs nothing; a 1e-10 share of the work does not matter
/// to balance. Integer costs (rays per pixel) below 2^53 in total are summed exactly.
constexpr double kSumNoise = 1e-10;

std::vector<PixelRect> split_strips(const ScalarMap& cost, int count, bool unit_cost) {
  const int w = cost.width, h = cost.height;
  // rows[r] = cost of rows [0, r).
  std::vector<double> rows(std::size_t(h) + 1, 0.0);
  for (int y = 0; y < h; ++y) {
    double row = 0;
    if (unit_cost) {
      row = w;
    } else {
      const float* v = &cost.values[std::size_t(y) * std::size_t(w)];
      for (int x = 0; x < w; ++x) row += v[x];
    }
    rows[std::size_t(y) + 1] = rows[std::size_t(y)] + row;
  }
  const double total = rows[std::size_t(h)];
  const auto prefix = [&](int r) { return rows[std::size_t(r)]; };
  std::vector<PixelRect> tiles;
  tiles.reserve(std::size_t(count));
  int previous = 0;
  for (int i = 1; i <= count; ++i) {
    int cut = h;
    if (i < count) {
      // Strip i - 1 keeps >= 1 row, and so does each of the count - i strips after it.
      const double fraction = double(i) / count;
      // A running sum of doubles >= 0 is exactly monotone: no noise to allow for.
      cut = nearest_cut(prefix, previous + 1, h - (count - i), fraction * total,
                        fraction * h, 0.0);
    }
    tiles.push_back(PixelRect{0, previous, w, cut});
    previous = cut;
  }
  return tiles;
}

/// Sums over axis-aligned rectangles in O(1): s(x, y) = cost of [0, x) x [0, y).
/// Hand-written rather than cv::integral: it is a few lines, keeps OpenCV (and its
/// exceptions) out of the scheduler's path, and is double from the start (a float table
/// loses integers above 2^24 rays; doubles hold 32768^2 pixels x 65536 rays = 2^46 exactly,
/// and even float's max over 2^31 pixels, ~7e47, is far below double's range). Indices
/// are std::size_t: (w + 1) * (h + 1) exceeds int for maps over 46340^2.
class SummedArea {
 public:
  /// With `unit_cost` every pixel costs 1 and no table is kept.
  SummedArea(const ScalarMap& cost, bool unit_cost)
      : m_width(std::size_t(cost.width) + 1), m_unit(unit_cost) {
    if (m_unit) return;
    const std::size_t w = std::size_t(cost.width), h = std::size_t(cost.height);
    m_sum.assign(m_width * (h + 1), 0.0);
    for (std::size_t y = 0; y < h; ++y) {
      const float* v = &cost.values[y * w];
      const double* up = &m_sum[y * m_width];
      double* out = &m_sum[(y + 1) * m_width];
      double row = 0;
      for (std::size_t x = 0; x < w; ++x) {
        row += v[x];
        out[x + 1] = up[x + 1] + row;
      }
    }
  }

  /// Cost of [x0, x1) x [y0, y1).
  double sum(int x0, int y0, int x1, int y1) const {
    if (m_unit) return double(x1 - x0) * double(y1 - y0);
    return (at(x1, y1) - at(x0, y1)) - (at(x1, y0) - at(x0, y0));
  }
  double sum(const PixelRect& r) const { return sum(r.x0, r.y0, r.x1, r.y1); }

 private:
  double at(int x, int y) const { return m_sum[std::size_t(y) * m_width + std::size_t(x)]; }

  std::size_t m_width;  ///< map width + 1
  bool m_unit;
  std::vector<double> m_sum;
};

/// One kd cut of a rectangle: `first` (top/left) holds `first_count` tiles.
struct KdCut {
  PixelRect first, second;
  int first_count = 0;
};

long long ceil_div(long long a, long long b) { return (a + b - 1) / b; }

/// Cuts `r` (n >= 2 tiles, n <= its area) as the header describes.
KdCut choose_kd_cut(const SummedArea& table, const PixelRect& r, int n, double noise) {
  // A rectangle of zero cost is split by area (header).
  const bool by_area = !(table.sum(r) > noise);
  const bool vertical_first = r.width() >= r.height();  // cut x: left | right
  // a = n / 2 first; where it does not fit, the nearest split that does (n / 2 - 1,
  // n / 2 + 1, ...). One always fits: cut one line off the longer side (S pixels, S =
  // the shorter side) and give it min(S, n - 1) tiles; the rest has (L - 1) S >= n - S.
  for (int delta = 0; delta < n; ++delta) {
    for (const int sign : {-1, +1}) {
      if (delta == 0 && sign > 0) continue;
      const int a = n / 2 + sign * delta;
      if (a < 1 || a > n - 1) continue;
      const int b = n - a;
      for (const bool vertical : {vertical_first, !vertical_first}) {
        const int start = vertical ? r.x0 : r.y0;
        const int end = vertical ? r.x1 : r.y1;
        const long long line = vertical ? r.height() : r.width();  // pixels per line
        // Each side holds at least as many pixels as tiles (so also >= 1 line).
        const long long lo = start + ceil_div(a, line);
        const long long hi = end - ceil_div(b, line);
        if (lo > hi) continue;
        const auto prefix = [&](int c) {
          if (by_area) return double(c - start) * double(line);
          return vertical ? table.sum(r.x0, r.y0, c, r.y1) : table.sum(r.x0, r.y0, r.x1, c);
        };
        const double fraction = double(a) / n;
        const double total = prefix(end);
        const int c = nearest_cut(prefix, int(lo), int(hi), fraction * total,
                                  start + fraction * (end - start), by_area ? 0.0 : noise);
        KdCut cut;
        cut.first_count = a;
        cut.first = r;
        cut.second = r;
        if (vertical) {
          cut.first.x1 = c;
          cut.second.x0 = c;
        } else {
          cut.first.y1 = c;
          cut.second.y0 = c;
        }
        return cut;
      }
    }
  }
  ROD_CHECK(false);  // no cut fits: impossible for 2 <= n <= area (see above)
  return {};
}

/// Depth-first, first child first; the depth is about log2(n) (n / 2 halves n).
void split_kd(const SummedArea& table, const PixelRect& r, int n, double noise,
              std::vector<PixelRect>& tiles) {
  if (n == 1) {
    tiles.push_back(r);
    return;
  }
  const KdCut cut = choose_kd_cut(table, r, n, noise);
  split_kd(table, cut.first, cut.first_count, noise, tiles);
  split_kd(table, cut.second, n - cut.first_count, noise, tiles);
}

/// Hue h in [0, 1), full value, saturation s.
Rgb hsv(double h, double s) {
  const double h6 = 6 * (h - std::floor(h));
  const int sector = std::min(5, int(h6));
  const double f = h6 - sector;
  const float p = float(1 - s), q = float(1 - s * f), t = float(1 - s * (1 - f));
  switch (sector) {
    case 0: return {1, t, p};
    case 1: return {q, 1, p};
    case 2: return {p, 1, t};
    case 3: return {p, q, 1};
    case 4: return {t, p, 1};
    default: return {1, p, q};
  }
}

/// `r` clipped to [0, w) x [0, h).
PixelRect clip(const PixelRect& r, int w, int h) {
  return {std::max(r.x0, 0), std::max(r.y0, 0), std::min(r.x1, w), std::min(r.y1, h)};
}

}  // namespace

Expected<std::vector<PixelRect>> split_tiles(const ScalarMap& cost, int count,
                                             TileScheme scheme) {
  if (auto ok = check_cost_map(cost); !ok) return unexpected(ok.error());
  if (count < 1) {
    return fail(ErrorCode::invalid_input,
                fmt::format("tiling: tile count {} < 1", count));
  }
  if (scheme == TileScheme::strips && count > cost.height) {
    return fail(ErrorCode::invalid_input,
                fmt::format("tiling: {} strips for a map of {} rows, expected at most one "
                            "strip per row",
                            count, cost.height));
  }
  if (scheme == TileScheme::kd && (long long)count > (long long)cost.pixel_count()) {
    return fail(ErrorCode::invalid_input,
                fmt::format("tiling: {} kd tiles for a map of {}x{} = {} pixels, expected at "
                            "most one tile per pixel",
                            count, cost.width, cost.height, cost.pixel_count()));
  }
  // All zero: equal areas (header). Any positive pixel makes the total positive.
  const bool unit_cost =
      std::none_of(cost.values.begin(), cost.values.end(), [](float v) { return v > 0; });
  switch (scheme) {
    case TileScheme::strips:
      return split_strips(cost, count, unit_cost);
    case TileScheme::kd: {
      std::vector<PixelRect> tiles;
      try {
        const SummedArea table(cost, unit_cost);
        tiles.reserve(std::size_t(count));
        const PixelRect all{0, 0, cost.width, cost.height};
        split_kd(table, all, count, kSumNoise * table.sum(all), tiles);
      } catch (const std::bad_alloc&) {
        return fail(ErrorCode::limit_exceeded,
                    fmt::format("tiling: out of memory for the summed-area table of a {}x{} "
                                "map ({} bytes)",
                                cost.width, cost.height,
                                (cost.pixel_count() + std::size_t(cost.width) +
                                 std::size_t(cost.height) + 1) *
                                    sizeof(double)));
      }
      return tiles;
    }
  }
  return fail(ErrorCode::invalid_input,
              fmt::format("tiling: unknown scheme {}", int(scheme)));
}

Expected<TileScheme> parse_tile_scheme(std::string_view text) {
  if (text == "strips") return TileScheme::strips;
  if (text == "kd") return TileScheme::kd;
  return fail(ErrorCode::invalid_input,
              fmt::format("tiling: \"{}\": unknown scheme, expected \"strips\" or \"kd\"",
                          text));
}

std::string_view to_string(TileScheme scheme) {
  switch (scheme) {
    case TileScheme::strips: return "strips";
    case TileScheme::kd: return "kd";
  }
  return "unknown";
}

std::vector<double> tile_costs(const ScalarMap& cost, const std::vector<PixelRect>& tiles) {
  std::vector<double> costs;
  costs.reserve(tiles.size());
  const bool consistent = cost.values.size() == cost.pixel_count();
  for (const PixelRect& tile : tiles) {
    const PixelRect r = clip(tile, cost.width, cost.height);
    double sum = 0;
    if (consistent) {
      for (int y = r.y0; y < r.y1; ++y) {
        const float* v = &cost.values[std::size_t(y) * std::size_t(cost.width)];
        for (int x = r.x0; x < r.x1; ++x) sum += v[x];
      }
    }
    costs.push_back(sum);
  }
  return costs;
}

TileBalance tile_balance(const std::vector<double>& costs) {
  TileBalance balance;
  if (costs.empty()) return balance;
  const auto [lo, hi] = std::minmax_element(costs.begin(), costs.end());
  double sum = 0;
  for (const double c : costs) sum += c;
  balance.min_cost = *lo;
  balance.max_cost = *hi;
  balance.mean_cost = sum / double(costs.size());
  return balance;
}

Image draw_tiles(const ScalarMap& cost, const std::vector<PixelRect>& tiles) {
  const int w = std::max(cost.width, 0), h = std::max(cost.height, 0);
  Image image(w, h);
  if (cost.values.size() != cost.pixel_count()) return image;
  const auto grey_of = [&](float v) { return std::isfinite(v) && v > 0 ? double(v) : 0.0; };
  double max_cost = 0;
  for (const float v : cost.values) max_cost = std::max(max_cost, grey_of(v));
  const double scale = max_cost > 0 ? 1 / max_cost : 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      image.set(x, y, Rgb(float(grey_of(cost.values[std::size_t(y) * std::size_t(w) + x]) *
                                scale)));
    }
  }
  // Faint tints (15%): cool for even tiles, warm for odd; borders fully saturated.
  constexpr float kTint = 0.15f;
  const Rgb tints[2] = {{0.30f, 0.50f, 1.0f}, {1.0f, 0.60f, 0.25f}};
  constexpr double kGoldenAngle = 0.381966011250105;  // (3 - sqrt 5) / 2 of a turn
  for (std::size_t k = 0; k < tiles.size(); ++k) {
    const PixelRect r = clip(tiles[k], w, h);
    if (r.empty()) continue;
    const Rgb tint = tints[k % 2];
    const Rgb border = hsv(double(k) * kGoldenAngle, 0.85);
    for (int y = r.y0; y < r.y1; ++y) {
      for (int x = r.x0; x < r.x1; ++x) {
        const bool edge = x == r.x0 || x == r.x1 - 1 || y == r.y0 || y == r.y1 - 1;
        image.set(x, y, edge ? border : image.at(x, y) * (1 - kTint) + tint * kTint);
      }
    }
  }
  return image;
}

}  // namespace rod
