// Itti-Koch-Niebur saliency on synthetic pop-out stimuli: the target a viewer finds at
// once (odd colour, odd orientation, odd brightness) must hold the map's maximum, wherever
// it is placed; images without contrast give flat maps; bad pixels and tiny images work.
#include "rod/guidance/saliency.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <utility>

#include <gtest/gtest.h>

namespace rod {
namespace {

struct Pixel {
  int x = 0, y = 0;
};

void paint_disc(Image& image, int cx, int cy, int radius, Rgb colour) {
  for (int y = std::max(0, cy - radius); y <= std::min(image.height - 1, cy + radius); ++y) {
    for (int x = std::max(0, cx - radius); x <= std::min(image.width - 1, cx + radius); ++x) {
      if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= radius * radius) image.set(x, y, colour);
    }
  }
}

/// A w x h rectangle centred on (cx, cy).
void paint_rect(Image& image, int cx, int cy, int w, int h, Rgb colour) {
  for (int y = cy - h / 2; y < cy - h / 2 + h; ++y) {
    for (int x = cx - w / 2; x < cx - w / 2 + w; ++x) image.set(x, y, colour);
  }
}

Pixel argmax(const ScalarMap& map) {
  const auto it = std::max_element(map.values.begin(), map.values.end());
  const int i = static_cast<int>(it - map.values.begin());
  return {i % map.width, i / map.width};
}

float distance(Pixel p, int x, int y) { return std::hypot(float(p.x - x), float(p.y - y)); }

double mean_on_disc(const ScalarMap& map, int cx, int cy, int radius) {
  double sum = 0;
  int n = 0;
  for (int y = cy - radius; y <= cy + radius; ++y) {
    for (int x = cx - radius; x <= cx + radius; ++x) {
      if ((x - cx) * (x - cx) + (y - cy) * (y - cy) > radius * radius) continue;
      sum += map.at(x, y);
      ++n;
    }
  }
  return sum / n;
}

double mean_on_rect(const ScalarMap& map, int cx, int cy, int w, int h) {
  double sum = 0;
  for (int y = cy - h / 2; y < cy - h / 2 + h; ++y) {
    for (int x = cx - w / 2; x < cx - w / 2 + w; ++x) sum += map.at(x, y);
  }
  return sum / (w * h);
}

bool in_unit_range(const ScalarMap& map) {
  return std::all_of(map.values.begin(), map.values.end(),
                     [](float v) { return std::isfinite(v) && v >= 0 && v <= 1; });
}

float range(const ScalarMap& map) {
  if (map.values.empty()) return 0;
  const auto [lo, hi] = std::minmax_element(map.values.begin(), map.values.end());
  return *hi - *lo;
}

// An 8 x 8 grid of discs (radius 10, 32 px apart) on grey, all green but one red. Red,
// green and grey have the same model intensity I = (r + g + b) / 3 = 0.3, so only colour
// tells anything apart. The grid fills the 256 x 256 image, and the pyramids mirror at
// the border, so the distractor field goes on past the border: the edge of a finite
// array of distractors is itself something Itti's model finds, and not what these tests
// are about.
constexpr int kGrid = 8, kSpacing = 32, kFirst = 16, kRadius = 10;
constexpr Rgb kRed{0.6f, 0.15f, 0.15f}, kGreen{0.15f, 0.6f, 0.15f}, kGrey{0.3f, 0.3f, 0.3f};

int disc_position(int cell) { return kFirst + kSpacing * cell; }

Image red_among_green(int red_column, int red_row) {
  Image image(256, 256, kGrey);
  for (int row = 0; row < kGrid; ++row) {
    for (int column = 0; column < kGrid; ++column) {
      const bool red = row == red_row && column == red_column;
      paint_disc(image, disc_position(column), disc_position(row), kRadius, red ? kRed : kGreen);
    }
  }
  return image;
}

/// Mean saliency on the red disc over the mean on the green discs.
double red_over_green(const ScalarMap& map, int red_column, int red_row) {
  double on_green = 0;
  for (int row = 0; row < kGrid; ++row) {
    for (int column = 0; column < kGrid; ++column) {
      if (row == red_row && column == red_column) continue;
      on_green += mean_on_disc(map, disc_position(column), disc_position(row), kRadius);
    }
  }
  on_green /= kGrid * kGrid - 1;
  const double on_red =
      mean_on_disc(map, disc_position(red_column), disc_position(red_row), kRadius);
  return on_red / std::max(on_green, 1e-12);
}

// The stimulus is display-referred already, as in a psychophysics experiment: the tone
// map's x / (1 + x) per channel would give the discs an intensity contrast to the grey.
SaliencySettings display_referred() {
  SaliencySettings settings;
  settings.tone_map = false;
  return settings;
}

TEST(Saliency, RedDiscAmongGreenDiscsPopsOut) {
  const int red_column = 2, red_row = 3;
  const ScalarMap map = saliency_map(red_among_green(red_column, red_row), display_referred());
  ASSERT_EQ(map.width, 256);
  ASSERT_EQ(map.height, 256);
  EXPECT_TRUE(in_unit_range(map));
  EXPECT_LE(distance(argmax(map), disc_position(red_column), disc_position(red_row)),
            kRadius + 3);
  // Measured: 6.5 (red 0.70, green 0.11 on average).
  const double factor = red_over_green(map, red_column, red_row);
  std::printf("red disc among green: mean saliency ratio %.2f\n", factor);
  EXPECT_GT(factor, 3.0);
}

TEST(Saliency, MaximumFollowsTheRedDisc) {
  // A corner, an edge and two inner cells. Measured ratios 6.5 to 7.3.
  const Pixel cells[] = {{0, 0}, {4, 1}, {7, 5}, {1, 4}};
  for (const Pixel cell : cells) {
    const ScalarMap map = saliency_map(red_among_green(cell.x, cell.y), display_referred());
    const Pixel peak = argmax(map);
    EXPECT_LE(distance(peak, disc_position(cell.x), disc_position(cell.y)), kRadius + 3)
        << "red disc in cell " << cell.x << "," << cell.y << "; maximum at " << peak.x << ","
        << peak.y;
    const double factor = red_over_green(map, cell.x, cell.y);
    std::printf("red disc in cell %d,%d: ratio %.2f\n", cell.x, cell.y, factor);
    EXPECT_GT(factor, 3.0) << "red disc in cell " << cell.x << "," << cell.y;
  }
}

TEST(Saliency, ColourTargetShowsOnlyInColourConspicuity) {
  SaliencyDetail detail;
  const ScalarMap map = saliency_map(red_among_green(2, 3), display_referred(), &detail);
  ASSERT_EQ(detail.color.width, 256);
  ASSERT_EQ(detail.color.height, 256);
  EXPECT_TRUE(in_unit_range(detail.intensity));
  EXPECT_TRUE(in_unit_range(detail.color));
  EXPECT_TRUE(in_unit_range(detail.orientation));
  // Equal intensity everywhere: no intensity or orientation contrast to find.
  EXPECT_EQ(range(detail.intensity), 0.0f);
  EXPECT_EQ(range(detail.orientation), 0.0f);
  EXPECT_EQ(range(detail.color), 1.0f);
  EXPECT_LE(distance(argmax(detail.color), disc_position(2), disc_position(3)), kRadius + 3);
  // Without the colour channel nothing is left.
  SaliencySettings no_colour = display_referred();
  no_colour.color_weight = 0;
  EXPECT_EQ(range(saliency_map(red_among_green(2, 3), no_colour)), 0.0f);
}

TEST(Saliency, HueIsIgnoredInTheDark) {
  // Itti's colour channels are zero where I <= max(I) / 10: a deep red disc (I = 0.02)
  // beside a white one (I = 1) has no colour, a brighter red disc (I = 0.2) has.
  Image image(128, 128, Rgb(0.01f));
  paint_disc(image, 32, 32, 10, Rgb(1.0f));
  paint_disc(image, 96, 96, 10, Rgb(0.04f, 0.01f, 0.01f));
  SaliencyDetail detail;
  (void)saliency_map(image, display_referred(), &detail);
  EXPECT_EQ(range(detail.color), 0.0f);
  paint_disc(image, 96, 96, 10, Rgb(0.4f, 0.1f, 0.1f));
  (void)saliency_map(image, display_referred(), &detail);
  EXPECT_EQ(range(detail.color), 1.0f);
  EXPECT_LE(distance(argmax(detail.color), 96, 96), 10 + 3);
}

// A 4 x 4 grid of 48 x 12 light bars, 64 px apart, on dark grey, all horizontal but one.
// The bars are large against the map's resolution (a level-4 pixel is 16 px) so that the
// Gabor filters (period 7 level pixels: 28 px at level 2) see bars, not blobs, at the
// centre levels 2-4. Like the disc grid, the field fills the image.
constexpr int kBarCells = 4, kBarSpacing = 64, kBarFirst = 32, kBarLength = 48, kBarWidth = 12;

int bar_position(int cell) { return kBarFirst + kBarSpacing * cell; }

Image vertical_among_horizontal(int odd_column, int odd_row) {
  Image image(256, 256, Rgb(0.1f));
  for (int row = 0; row < kBarCells; ++row) {
    for (int column = 0; column < kBarCells; ++column) {
      const bool vertical = row == odd_row && column == odd_column;
      paint_rect(image, bar_position(column), bar_position(row),
                 vertical ? kBarWidth : kBarLength, vertical ? kBarLength : kBarWidth,
                 Rgb(0.8f));
    }
  }
  return image;
}

TEST(Saliency, VerticalBarAmongHorizontalBarsPopsOut) {
  // The odd bar in every one of the 16 cells. Measured: the maximum lies on the bar for
  // 12 cells and at most 12.8 px off it for the rest (cells at the top and right edges,
  // where the mirror border doubles the bar); the mean saliency on the vertical bar is
  // 1.65 to 2.3 times the mean on the horizontal bars.
  double worst_factor = 1e30;
  for (int row = 0; row < kBarCells; ++row) {
    for (int column = 0; column < kBarCells; ++column) {
      const ScalarMap map = saliency_map(vertical_among_horizontal(column, row));
      const Pixel peak = argmax(map);
      const int cx = bar_position(column), cy = bar_position(row);
      // On the bar, or within one level-4 pixel (16 px, the map's resolution before
      // upsampling) of it: the diagonal Gabor channels peak beside a lone vertical bar.
      const int dx = std::max(0, std::abs(peak.x - cx) - kBarWidth / 2);
      const int dy = std::max(0, std::abs(peak.y - cy) - kBarLength / 2);
      EXPECT_LE(std::hypot(dx, dy), 16.0)
          << "bar at " << cx << "," << cy << ", maximum at " << peak.x << "," << peak.y;
      double on_horizontal = 0;
      for (int r = 0; r < kBarCells; ++r) {
        for (int c = 0; c < kBarCells; ++c) {
          if (r == row && c == column) continue;
          on_horizontal +=
              mean_on_rect(map, bar_position(c), bar_position(r), kBarLength, kBarWidth);
        }
      }
      on_horizontal /= kBarCells * kBarCells - 1;
      const double factor =
          mean_on_rect(map, cx, cy, kBarWidth, kBarLength) / std::max(on_horizontal, 1e-12);
      EXPECT_GT(factor, 1.4) << "bar at " << cx << "," << cy;
      worst_factor = std::min(worst_factor, factor);
    }
  }
  std::printf("vertical bar among horizontal: mean saliency ratio >= %.2f\n", worst_factor);
}

TEST(Saliency, BrightBlobOnUniformBackgroundPopsOut) {
  // HDR radiance, a blob of 50 on a background of 2, through the default tone map.
  const Pixel centres[] = {{200, 60}, {70, 180}};
  for (const Pixel c : centres) {
    Image image(320, 240, Rgb(2.0f));
    paint_disc(image, c.x, c.y, 8, Rgb(50.0f));
    SaliencyDetail detail;
    const ScalarMap map = saliency_map(image, {}, &detail);
    ASSERT_EQ(map.width, 320);
    ASSERT_EQ(map.height, 240);
    EXPECT_TRUE(in_unit_range(map));
    EXPECT_LE(distance(argmax(map), c.x, c.y), 8 + 3) << "blob at " << c.x << "," << c.y;
    EXPECT_LE(distance(argmax(detail.intensity), c.x, c.y), 8 + 3);
    EXPECT_EQ(range(detail.color), 0.0f);  // grey: no colour
  }
}

TEST(Saliency, UniformImagesGiveFlatMaps) {
  for (const float value : {0.0f, 0.5f, 1.0f, 500.0f}) {
    for (const bool tone_map : {true, false}) {
      SaliencySettings settings;
      settings.tone_map = tone_map;
      const ScalarMap map = saliency_map(Image(64, 48, Rgb(value)), settings);
      ASSERT_EQ(map.width, 64);
      ASSERT_EQ(map.height, 48);
      EXPECT_LT(range(map), 1e-6f) << "value " << value << " tone_map " << tone_map;
      EXPECT_TRUE(in_unit_range(map));
    }
  }
  // A uniform colour other than grey, at HDR scale: still no contrast.
  EXPECT_LT(range(saliency_map(Image(64, 48, Rgb(300.0f, 50.0f, 10.0f)))), 1e-6f);
}

TEST(Saliency, ToneMapMakesTheMapInvariantToExposure) {
  Image image = red_among_green(1, 2);
  paint_disc(image, 180, 200, 12, Rgb(40.0f));  // an HDR highlight as well
  const ScalarMap base = saliency_map(image);
  EXPECT_GT(range(base), 0.5f);  // not trivially flat
  for (float& v : image.rgb) v *= 10.0f;
  const ScalarMap brighter = saliency_map(image);
  float max_difference = 0;
  for (std::size_t i = 0; i < base.values.size(); ++i) {
    max_difference = std::max(max_difference, std::abs(base.values[i] - brighter.values[i]));
  }
  // Measured: 0 (the scaling to mean luminance 0.18 cancels the factor 10 exactly here).
  EXPECT_LT(max_difference, 1e-4f);
}

TEST(Saliency, ToneMapKeepsADimTargetBesideALightSource) {
  // A lamp of 1000 and a patch of 4 on a background of 1. On linear values the lamp's
  // contrast dwarfs the patch's; on display values (x / (1 + x) after scaling to mean
  // luminance 0.18) the lamp saturates and the patch keeps a visible share.
  Image image(256, 256, Rgb(1.0f));
  paint_disc(image, 64, 64, 8, Rgb(1000.0f));
  paint_disc(image, 192, 192, 8, Rgb(4.0f));
  const double with = mean_on_disc(saliency_map(image), 192, 192, 8);
  const double without = mean_on_disc(saliency_map(image, display_referred()), 192, 192, 8);
  std::printf("patch beside a lamp: mean saliency %.3f tone-mapped, %.3f linear\n", with,
              without);
  // Measured: 0.087 tone-mapped, 0.001 linear.
  EXPECT_GT(with, 0.04);
  EXPECT_GT(with, 10 * without);
}

TEST(Saliency, SmallAndThinImagesWork) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 3.0f);
  for (const auto& [w, h] : {std::pair{37, 23}, std::pair{1, 1}, std::pair{2, 1},
                             std::pair{1, 9}, std::pair{300, 3}, std::pair{258, 17}}) {
    Image image(w, h);
    for (float& v : image.rgb) v = u(rng);
    SaliencyDetail detail;
    const ScalarMap map = saliency_map(image, {}, &detail);
    ASSERT_EQ(map.width, w);
    ASSERT_EQ(map.height, h);
    EXPECT_TRUE(in_unit_range(map)) << w << "x" << h;
    EXPECT_EQ(detail.orientation.width, w);
    EXPECT_EQ(detail.orientation.height, h);
  }
  // A bright pixel in a small dark image is still found, to within the map's resolution
  // (level 4: samples 16 px apart, here at x = 0, 16, 32 and y = 0, 16).
  Image small(37, 23, Rgb(0.1f));
  small.set(30, 5, Rgb(20.0f));
  EXPECT_LE(distance(argmax(saliency_map(small)), 30, 5), 12);
  EXPECT_TRUE(saliency_map(Image()).empty());
}

TEST(Saliency, NonFiniteAndNegativePixelsCountAsBlack) {
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  constexpr float kInf = std::numeric_limits<float>::infinity();
  Image image(64, 48, Rgb(0.5f));
  paint_disc(image, 40, 20, 6, Rgb(5.0f));
  image.set(3, 4, Rgb(kNaN));
  image.set(10, 30, Rgb(kInf));
  image.set(50, 40, Rgb(-kInf, -3.0f, std::numeric_limits<float>::max()));
  for (const bool tone_map : {true, false}) {
    SaliencySettings settings;
    settings.tone_map = tone_map;
    SaliencyDetail detail;
    const ScalarMap map = saliency_map(image, settings, &detail);
    EXPECT_TRUE(in_unit_range(map)) << "tone_map " << tone_map;
    EXPECT_TRUE(in_unit_range(detail.intensity));
    EXPECT_TRUE(in_unit_range(detail.color));
    EXPECT_TRUE(in_unit_range(detail.orientation));
  }
  // Black, however it is spelt.
  for (const float black : {kNaN, kInf, -kInf, -1.0f}) {
    EXPECT_EQ(range(saliency_map(Image(16, 16, Rgb(black)))), 0.0f);
  }
}

}  // namespace
}  // namespace rod
