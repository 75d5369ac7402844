// Tiles of equal predicted cost: partitions checked pixel by pixel, balance checked against
// bounds proven below and against tilings computed another way (a regular grid, full rows).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "rod/tiling/tiler.h"

namespace rod {
namespace {

/// Cost of `r` by a plain double loop (independent of the summed-area table).
double sum_rect(const ScalarMap& m, const PixelRect& r) {
  double s = 0;
  for (int y = r.y0; y < r.y1; ++y)
    for (int x = r.x0; x < r.x1; ++x) s += m.at(x, y);
  return s;
}

double total_cost(const ScalarMap& m) { return sum_rect(m, {0, 0, m.width, m.height}); }

/// Largest cost of one full row (rows_only) or of one full row or column.
double max_line_cost(const ScalarMap& m, bool rows_only) {
  double best = 0;
  for (int y = 0; y < m.height; ++y) best = std::max(best, sum_rect(m, {0, y, m.width, y + 1}));
  if (!rows_only) {
    for (int x = 0; x < m.width; ++x)
      best = std::max(best, sum_rect(m, {x, 0, x + 1, m.height}));
  }
  return best;
}

/// Every pixel in exactly one tile, every tile non-empty and inside the map.
void expect_partition(const std::vector<PixelRect>& tiles, int w, int h) {
  std::vector<int> hits(std::size_t(w) * std::size_t(h), 0);
  for (const PixelRect& t : tiles) {
    ASSERT_FALSE(t.empty());
    ASSERT_TRUE(t.x0 >= 0 && t.y0 >= 0 && t.x1 <= w && t.y1 <= h)
        << t.x0 << "," << t.y0 << " " << t.x1 << "," << t.y1;
    for (int y = t.y0; y < t.y1; ++y)
      for (int x = t.x0; x < t.x1; ++x) ++hits[std::size_t(y) * std::size_t(w) + x];
  }
  for (std::size_t i = 0; i < hits.size(); ++i) {
    ASSERT_EQ(hits[i], 1) << "pixel (" << i % std::size_t(w) << ", " << i / std::size_t(w)
                          << ")";
  }
}

double max_deviation(const ScalarMap& m, const std::vector<PixelRect>& tiles) {
  const double ideal = total_cost(m) / double(tiles.size());
  double worst = 0;
  for (const PixelRect& t : tiles) worst = std::max(worst, std::abs(sum_rect(m, t) - ideal));
  return worst;
}

double imbalance_of(const ScalarMap& m, const std::vector<PixelRect>& tiles) {
  double worst = 0;
  for (const PixelRect& t : tiles) worst = std::max(worst, sum_rect(m, t));
  return worst / (total_cost(m) / double(tiles.size()));
}

/// A g x g grid of equal-area tiles (the tiling that ignores cost).
std::vector<PixelRect> equal_area_grid(int w, int h, int g) {
  std::vector<PixelRect> tiles;
  for (int j = 0; j < g; ++j)
    for (int i = 0; i < g; ++i)
      tiles.push_back({i * w / g, j * h / g, (i + 1) * w / g, (j + 1) * h / g});
  return tiles;
}

int ceil_log2(int n) {
  int d = 0;
  while ((1 << d) < n) ++d;
  return d;
}

std::vector<PixelRect> split_or_die(const ScalarMap& m, int n, TileScheme s) {
  auto tiles = split_tiles(m, n, s);
  EXPECT_TRUE(tiles.has_value()) << (tiles ? "" : tiles.error().message);
  return tiles ? *tiles : std::vector<PixelRect>{};
}

TEST(Tiler, UniformCostKdGivesEqualAreasStripsEqualRows) {
  const ScalarMap m(256, 256, 1.0f);
  for (const int n : {4, 16, 64}) {
    const auto kd = split_or_die(m, n, TileScheme::kd);
    ASSERT_EQ(kd.size(), std::size_t(n));
    expect_partition(kd, 256, 256);
    for (const PixelRect& t : kd) EXPECT_EQ(t.area(), 256 * 256 / n);
    // Square tiles: n = 4^k on a square map alternates x and y cuts.
    for (const PixelRect& t : kd) EXPECT_EQ(t.width(), t.height());

    const auto strips = split_or_die(m, n, TileScheme::strips);
    ASSERT_EQ(strips.size(), std::size_t(n));
    expect_partition(strips, 256, 256);
    for (std::size_t i = 0; i < strips.size(); ++i) {
      EXPECT_EQ(strips[i], (PixelRect{0, int(i) * 256 / n, 256, int(i + 1) * 256 / n}));
    }
  }
}

TEST(Tiler, KdOrderIsDepthFirstTopLeftFirst) {
  // Square: the first cut is x = 128 (left | right); each 128x256 half is then cut at
  // y = 128 (top first).
  const auto kd = split_or_die(ScalarMap(256, 256, 1.0f), 4, TileScheme::kd);
  const std::vector<PixelRect> expected = {
      {0, 0, 128, 128}, {0, 128, 128, 256}, {128, 0, 256, 128}, {128, 128, 256, 256}};
  EXPECT_EQ(kd, expected);
}

/// A column (strips) and a row (kd) map with the given line costs.
ScalarMap column_map(const std::vector<float>& rows) {
  ScalarMap m(1, int(rows.size()));
  m.values = rows;
  return m;
}
ScalarMap row_map(const std::vector<float>& columns) {
  ScalarMap m(int(columns.size()), 1);
  m.values = columns;
  return m;
}

TEST(Tiler, CutsAtTheNearestPrefixAndBreaksTiesByArea) {
  // Lines 2, 2, 5, 1 into 2 tiles: target 5, prefixes 0 2 4 9 10; 4 is nearest (the first
  // prefix above it, 9, would give 9 | 1).
  EXPECT_EQ(split_or_die(column_map({2, 2, 5, 1}), 2, TileScheme::strips),
            (std::vector<PixelRect>{{0, 0, 1, 2}, {0, 2, 1, 4}}));
  EXPECT_EQ(split_or_die(row_map({2, 2, 5, 1}), 2, TileScheme::kd),
            (std::vector<PixelRect>{{0, 0, 2, 1}, {2, 0, 4, 1}}));
  // Lines 4, 0, 0, 0, 0, 4: every cut 1..5 meets the target 4 exactly; the tie goes to the
  // equal-area cut, 3.
  EXPECT_EQ(split_or_die(column_map({4, 0, 0, 0, 0, 4}), 2, TileScheme::strips),
            (std::vector<PixelRect>{{0, 0, 1, 3}, {0, 3, 1, 6}}));
  EXPECT_EQ(split_or_die(row_map({4, 0, 0, 0, 0, 4}), 2, TileScheme::kd),
            (std::vector<PixelRect>{{0, 0, 3, 1}, {3, 0, 6, 1}}));
  // Two prefixes equally near (3 and 5 around 4 for lines 3, 2, 3), both 0.5 from the
  // equal-area cut 1.5: the lower, 1.
  EXPECT_EQ(split_or_die(column_map({3, 2, 3}), 2, TileScheme::strips),
            (std::vector<PixelRect>{{0, 0, 1, 1}, {0, 1, 1, 3}}));
}

TEST(Tiler, ZeroMapFallsBackToEqualAreas) {
  const ScalarMap zero(96, 64, 0.0f), one(96, 64, 1.0f);
  for (const TileScheme s : {TileScheme::kd, TileScheme::strips}) {
    for (const int n : {1, 3, 7, 16}) {
      EXPECT_EQ(split_or_die(zero, n, s), split_or_die(one, n, s)) << to_string(s) << n;
    }
  }
}

/// The balance bounds asserted below, proven.
///
/// kd. Let T be the total, N the tiles, M the largest pixel cost, L the largest cost of a
/// full row or column, d = ceil(log2 N) the tree depth (children hold floor(n/2) and
/// ceil(n/2)). For a rectangle R holding n tiles let D(R) = cost(R) - n T / N.
/// Cutting R at the line c* whose prefix is nearest the target (a/n) cost(R), over ALL
/// lines of R, misses it by |e| <= half the cost of one line of R <= L / 2 (the target lies
/// between two consecutive prefixes; lines of R are parts of full lines, costs >= 0). The
/// first part then has D(A) = (a/n) D(R) + e, so |D(A)| <= |D(R)| + L/2, and likewise for
/// B: by induction |D| <= k L / 2 at depth k. c* is the cut the tiler takes if it fits
/// (area(A) >= a, area(B) >= b), since the tiler takes the nearest cut that fits. It fits
/// when T/N >= M + d L / 2: cost(A) >= a T/N - (a/n)|D(R)| - L/2 >= a (T/N - d L/2) >= a M,
/// and a part of cost >= a M has >= a pixels. So under that condition every tile has
/// |cost - T/N| <= d L / 2.
///
/// strips. With R the largest row cost: cut i is the row prefix nearest i T / N, within
/// R / 2 of it if unconstrained, so a strip (between two cuts) is within R of T / N. If
/// T/N >= 2 R, consecutive unconstrained cuts are >= T/N - R > 0 apart in prefix, hence
/// distinct rows, the first is > row 0 and the last < H: the ">= 1 row per strip"
/// constraints do not bind, and every strip has |cost - T/N| <= R.
///
/// Both allow 1e-9 T for rounding (the tiler's summed-area differences and its tie
/// tolerance are ~1e-10 T per level).
TEST(Tiler, RandomMapsArePartitionedAndKdMeetsItsBound) {
  std::mt19937 rng(20050905);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  std::uniform_int_distribution<int> octave(0, 6);
  const int sizes[][2] = {{37, 23}, {23, 37}, {64, 64}, {256, 128}, {1, 50}, {50, 1}, {200, 3}};
  int kd_bound_checks = 0, strip_bound_checks = 0;
  for (const auto& size : sizes) {
    for (const bool rays : {false, true}) {
      ScalarMap m(size[0], size[1]);
      // Real costs in [0, 1), or rays per pixel 1, 2, 4, ..., 64 (heavy-tailed).
      for (float& v : m.values) v = rays ? float(1 << octave(rng)) : unit(rng);
      const double total = total_cost(m);
      const double pixel_max = *std::max_element(m.values.begin(), m.values.end());
      const double line_max = max_line_cost(m, false);
      const double row_max = max_line_cost(m, true);
      for (const int n : {1, 2, 3, 5, 7, 16, 64, 256}) {
        SCOPED_TRACE(testing::Message() << m.width << "x" << m.height << " rays=" << rays
                                        << " n=" << n);
        const double ideal = total / n;
        auto kd = split_tiles(m, n, TileScheme::kd);
        if (n > m.width * m.height) {
          EXPECT_FALSE(kd.has_value());
        } else {
          ASSERT_TRUE(kd.has_value()) << kd.error().message;
          ASSERT_EQ(kd->size(), std::size_t(n));
          expect_partition(*kd, m.width, m.height);
          const int d = ceil_log2(n);
          if (ideal >= pixel_max + d * line_max / 2) {
            ++kd_bound_checks;
            EXPECT_LE(max_deviation(m, *kd), d * line_max / 2 + 1e-9 * total);
          }
          EXPECT_EQ(*kd, *split_tiles(m, n, TileScheme::kd));  // deterministic
        }
        auto strips = split_tiles(m, n, TileScheme::strips);
        if (n > m.height) {
          EXPECT_FALSE(strips.has_value());
        } else {
          ASSERT_TRUE(strips.has_value()) << strips.error().message;
          ASSERT_EQ(strips->size(), std::size_t(n));
          expect_partition(*strips, m.width, m.height);
          for (std::size_t i = 1; i < strips->size(); ++i)
            EXPECT_EQ((*strips)[i].y0, (*strips)[i - 1].y1);  // top to bottom
          if (ideal >= 2 * row_max) {
            ++strip_bound_checks;
            EXPECT_LE(max_deviation(m, *strips), row_max + 1e-9 * total);
          }
        }
      }
    }
  }
  // The bounds must actually have been exercised.
  EXPECT_GE(kd_bound_checks, 10);
  EXPECT_GE(strip_bound_checks, 10);
  std::printf("bound checks: kd %d, strips %d\n", kd_bound_checks, strip_bound_checks);
}

TEST(Tiler, KdHandlesOneTilePerPixel) {
  // n = pixels: no n/2 | n - n/2 cut fits a 3x3 (parts of 3 and 6 pixels for 4 and 5
  // tiles), so the tiler must fall back to another split of n.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> unit(0.0f, 2.0f);
  for (const auto& size : {std::pair{3, 3}, std::pair{5, 7}, std::pair{1, 17}, std::pair{6, 1},
                           std::pair{2, 3}}) {
    ScalarMap m(size.first, size.second);
    for (float& v : m.values) v = unit(rng);
    const int n = size.first * size.second;
    const auto kd = split_or_die(m, n, TileScheme::kd);
    ASSERT_EQ(kd.size(), std::size_t(n));
    expect_partition(kd, m.width, m.height);
    for (const PixelRect& t : kd) EXPECT_EQ(t.area(), 1);
    // n - 1 tiles: exactly one tile holds two pixels.
    const auto fewer = split_or_die(m, n - 1, TileScheme::kd);
    expect_partition(fewer, m.width, m.height);
    EXPECT_EQ(std::count_if(fewer.begin(), fewer.end(),
                            [](const PixelRect& t) { return t.area() == 2; }),
              1);
  }
}

TEST(Tiler, CornerHotSpotKdBeatsEqualAreasAndStrips) {
  // 5 rays per pixel in the top-left 64x64 corner of 256x256, 1 elsewhere:
  // T = 256^2 + 4 * 64^2 = 81920.
  ScalarMap m(256, 256, 1.0f);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) m.at(x, y) = 5.0f;
  const double total = total_cost(m);
  ASSERT_EQ(total, 81920.0);
  for (const int g : {4, 8, 16}) {
    const int n = g * g;
    SCOPED_TRACE(testing::Message() << "n=" << n);
    const double ideal = total / n;
    // Another way: a g x g grid of equal areas. The corner tiles lie inside the hot corner
    // and cost 5 (256/g)^2 = 5 * 65536 / n, against an ideal 81920 / n: imbalance 4.
    const double grid = imbalance_of(m, equal_area_grid(256, 256, g));
    EXPECT_DOUBLE_EQ(grid, 4.0);

    const auto kd = split_or_die(m, n, TileScheme::kd);
    expect_partition(kd, 256, 256);
    const double kd_imbalance = imbalance_of(m, kd);
    EXPECT_NEAR(tile_balance(tile_costs(m, kd)).imbalance(), kd_imbalance, 1e-12);

    const auto strips = split_or_die(m, n, TileScheme::strips);
    expect_partition(strips, 256, 256);
    const double strip_imbalance = imbalance_of(m, strips);
    std::printf("corner n=%d: equal-area grid %.4f, kd %.4f, strips %.4f\n", n, grid,
                kd_imbalance, strip_imbalance);

    // The kd bound proven above, where its condition holds (n = 16: T/N = 5120 >=
    // M + d L / 2 = 5 + 4 * 512 / 2; L = a column or row through the corner, 64*5 + 192).
    const double line = 64 * 5 + 192;
    const int d = ceil_log2(n);
    if (ideal >= 5 + d * line / 2) {
      EXPECT_LE(kd_imbalance, 1 + (d * line / 2) / ideal + 1e-9);  // 1.2 for n = 16
    }
    EXPECT_LT(kd_imbalance, grid / 2);
    if (n >= 64) {
      // Full rows: a strip holds >= 1 row, and a top row costs 64*5 + 192 = 512. For
      // n = 256 (ideal 320) any strip tiling is >= 512 / 320 = 1.6. For n = 64 (ideal
      // 1280) a top strip of k rows costs 512 k: 1024 or 1536, never 1280; the 64 top rows
      // If every strip cost < 1536, a strip would hold <= 2 top rows and <= 5 of the
      // other rows (256 each), so the 64 top rows need >= 32 strips and the 192 others
      // >= 39, one strip at most shared: >= 70 > 64 strips. So some strip costs >= 1536
      // (costs are multiples of 256): >= 1.2. kd cuts columns as well, so it does better.
      const double strip_bound = n == 256 ? 512.0 / 320.0 : 1536.0 / 1280.0;
      EXPECT_GE(strip_imbalance, strip_bound - 1e-12);
      EXPECT_LT(kd_imbalance, strip_bound);
    } else {
      // n = 16: the ideal 5120 is exactly 10 top rows (512 each) or 20 other rows, and the
      // prefix of row costs meets every multiple of 5120 on a row boundary: strips are
      // exact here.
      EXPECT_DOUBLE_EQ(strip_imbalance, 1.0);
    }
  }
}

TEST(Tiler, RejectsBadInput) {
  const ScalarMap m(10, 5, 1.0f);
  for (const TileScheme s : {TileScheme::kd, TileScheme::strips}) {
    auto zero = split_tiles(m, 0, s);
    ASSERT_FALSE(zero.has_value());
    EXPECT_EQ(zero.error().code, ErrorCode::invalid_input);
    EXPECT_NE(zero.error().message.find("0"), std::string::npos);
    EXPECT_FALSE(split_tiles(m, -3, s).has_value());
    auto empty = split_tiles(ScalarMap{}, 1, s);
    ASSERT_FALSE(empty.has_value());
    EXPECT_NE(empty.error().message.find("empty"), std::string::npos);
    EXPECT_FALSE(split_tiles(ScalarMap(0, 7), 1, s).has_value());
    ScalarMap short_map(4, 4, 1.0f);
    short_map.values.pop_back();
    EXPECT_FALSE(split_tiles(short_map, 1, s).has_value());
  }
  // strips: at most one per row; kd: at most one per pixel.
  EXPECT_TRUE(split_tiles(m, 5, TileScheme::strips).has_value());
  auto rows = split_tiles(m, 6, TileScheme::strips);
  ASSERT_FALSE(rows.has_value());
  EXPECT_EQ(rows.error().code, ErrorCode::invalid_input);
  EXPECT_NE(rows.error().message.find("5 rows"), std::string::npos) << rows.error().message;
  EXPECT_TRUE(split_tiles(m, 50, TileScheme::kd).has_value());
  auto pixels = split_tiles(m, 51, TileScheme::kd);
  ASSERT_FALSE(pixels.has_value());
  EXPECT_NE(pixels.error().message.find("50 pixels"), std::string::npos)
      << pixels.error().message;

  const float bad_values[] = {std::numeric_limits<float>::quiet_NaN(), -1.0f,
                              std::numeric_limits<float>::infinity()};
  for (const float bad : bad_values) {
    ScalarMap b(10, 5, 1.0f);
    b.at(3, 2) = bad;
    for (const TileScheme s : {TileScheme::kd, TileScheme::strips}) {
      auto r = split_tiles(b, 2, s);
      ASSERT_FALSE(r.has_value());
      EXPECT_EQ(r.error().code, ErrorCode::invalid_input);
      EXPECT_NE(r.error().message.find("(3, 2)"), std::string::npos) << r.error().message;
    }
  }
}

TEST(Tiler, TileCostsSumToTheMapTotal) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> unit(0.0f, 8.0f);
  ScalarMap m(97, 61);
  for (float& v : m.values) v = unit(rng);
  const double total = total_cost(m);
  for (const TileScheme s : {TileScheme::kd, TileScheme::strips}) {
    const auto tiles = split_or_die(m, 13, s);
    const auto costs = tile_costs(m, tiles);
    ASSERT_EQ(costs.size(), tiles.size());
    double sum = 0;
    for (std::size_t i = 0; i < costs.size(); ++i) {
      EXPECT_NEAR(costs[i], sum_rect(m, tiles[i]), 1e-9 * total);
      sum += costs[i];
    }
    EXPECT_NEAR(sum, total, 1e-9 * total);
    const TileBalance b = tile_balance(costs);
    EXPECT_NEAR(b.mean_cost, total / 13, 1e-9 * total);
    EXPECT_EQ(b.max_cost, *std::max_element(costs.begin(), costs.end()));
    EXPECT_EQ(b.min_cost, *std::min_element(costs.begin(), costs.end()));
    EXPECT_GE(b.imbalance(), 1.0);
  }
  EXPECT_EQ(tile_balance({}).imbalance(), 1.0);
  EXPECT_EQ(tile_balance({0.0, 0.0}).imbalance(), 1.0);
  EXPECT_DOUBLE_EQ(tile_balance({1.0, 3.0}).imbalance(), 1.5);
  // Parts outside the map count 0.
  EXPECT_EQ(tile_costs(ScalarMap(4, 4, 1.0f), {{-2, -2, 2, 2}, {3, 3, 9, 9}}),
            (std::vector<double>{4.0, 1.0}));
}

TEST(Tiler, DrawTilesMarksBordersAndShowsCost) {
  ScalarMap m(32, 24, 1.0f);
  m.at(20, 5) = 4.0f;  // brightest pixel
  const auto tiles = split_or_die(ScalarMap(32, 24, 1.0f), 4, TileScheme::kd);
  const Image image = draw_tiles(m, tiles);
  ASSERT_EQ(image.width, 32);
  ASSERT_EQ(image.height, 24);
  ASSERT_TRUE(image.consistent());
  for (std::size_t k = 0; k < tiles.size(); ++k) {
    const PixelRect& t = tiles[k];
    const Rgb interior = image.at(t.x0 + 2, t.y0 + 2);
    for (int x = t.x0; x < t.x1; ++x) {
      EXPECT_NE(image.at(x, t.y0), interior);
      EXPECT_NE(image.at(x, t.y1 - 1), interior);
    }
    for (int y = t.y0; y < t.y1; ++y) {
      EXPECT_NE(image.at(t.x0, y), interior);
      EXPECT_NE(image.at(t.x1 - 1, y), interior);
    }
    if (k > 0) {  // neighbours' fills differ (alternating tint)
      EXPECT_NE(image.at(tiles[k - 1].x0 + 2, tiles[k - 1].y0 + 2), interior);
    }
  }
  // Grey scaled to the max: the 4-ray pixel is brighter than its 1-ray neighbours.
  EXPECT_GT(image.at(20, 5).average(), 2 * image.at(21, 5).average());
  for (const float v : image.rgb) {
    EXPECT_GE(v, 0.0f);
    EXPECT_LE(v, 1.0f);
  }
}

TEST(Tiler, ParsesSchemeNames) {
  EXPECT_EQ(*parse_tile_scheme("strips"), TileScheme::strips);
  EXPECT_EQ(*parse_tile_scheme("kd"), TileScheme::kd);
  auto bad = parse_tile_scheme("bogus");
  ASSERT_FALSE(bad.has_value());
  EXPECT_EQ(bad.error().code, ErrorCode::invalid_input);
  EXPECT_NE(bad.error().message.find("bogus"), std::string::npos);
  EXPECT_FALSE(parse_tile_scheme("").has_value());
  EXPECT_FALSE(parse_tile_scheme("KD").has_value());
  for (const TileScheme s : {TileScheme::strips, TileScheme::kd}) {
    EXPECT_EQ(*parse_tile_scheme(to_string(s)), s);
  }
}

TEST(Tiler, LargeMapIsTiledInOnePass) {
  // 4096^2 with N = 256 (not timed: the algorithm is O(pixels + N log side)).
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> rays(1, 16);
  ScalarMap m(4096, 4096);
  for (float& v : m.values) v = float(rays(rng));
  for (const TileScheme s : {TileScheme::kd, TileScheme::strips}) {
    const auto tiles = split_or_die(m, 256, s);
    ASSERT_EQ(tiles.size(), 256u);
    long long area = 0;
    for (const PixelRect& t : tiles) area += t.area();
    EXPECT_EQ(area, 4096LL * 4096LL);
    const double imbalance = tile_balance(tile_costs(m, tiles)).imbalance();
    std::printf("4096^2 n=256 %s: imbalance %.6f\n", std::string(to_string(s)).c_str(),
                imbalance);
    // The bounds proven above, whose conditions hold here (asserted): T/N ~ 8.5 * 65536
    // ~ 5.6e5, a line costs L ~ 8.5 * 4096 ~ 3.5e4, so M + d L / 2 ~ 1.4e5 and 2 R ~ 7e4.
    const double total = total_cost(m);
    if (s == TileScheme::kd) {
      const double line = max_line_cost(m, false);
      ASSERT_GE(total / 256, 16 + 8 * line / 2);
      EXPECT_LE(max_deviation(m, tiles), 8 * line / 2 + 1e-9 * total);
    } else {
      const double row = max_line_cost(m, true);
      ASSERT_GE(total / 256, 2 * row);
      EXPECT_LE(max_deviation(m, tiles), row + 1e-9 * total);
    }
  }
}

}  // namespace
}  // namespace rod
