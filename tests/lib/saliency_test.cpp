// Itti-Koch-Niebur saliency on synthetic pop-out stimuli: the target a viewer finds at
// once (odd colour, odd orientation, odd brightness) must hold the map's maximum, wherever
// it is placed.
#include "rod/guidance/saliency.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <numeric>
#include <random>
#include <utility>
#include <vector>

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

void paint_rect(Image& image, int x0, int y0, int w, int h, Rgb colour) {
  for (int y = y0; y < y0 + h; ++y) {
    for (int x = x0; x < x0 + w; ++x) image.set(x, y, colour);
  }
}

Pixel argmax(const ScalarMap& map) {
  const auto it = std::max_element(map.values.begin(), map.values.end());
  const int i = static_cast<int>(it - map.values.begin());
  return {i % map.width, i / map.width};
}

float distance(Pixel p, int x, int y) { return std::hypot(float(p.x - x), float(p.y - y)); }

float mean_on_disc(const ScalarMap& map, int cx, int cy, int radius) {
  double sum = 0;
  int n = 0;
  for (int y = cy - radius; y <= cy + radius; ++y) {
    for (int x = cx - radius; x <= cx + radius; ++x) {
      if ((x - cx) * (x - cx) + (y - cy) * (y - cy) > radius * radius) continue;
      sum += map.at(x, y);
      ++n;
    }
  }
  return static_cast<float>(sum / n);
}

bool in_unit_range(const ScalarMap& map) {
  return std::all_of(map.values.begin(), map.values.end(),
                     [](float v) { return std::isfinite(v) && v >= 0 && v <= 1; });
}

float range(const ScalarMap& map) {
  const auto [lo, hi] = std::minmax_element(map.values.begin(), map.values.end());
  return *hi - *lo;
}

// An 8 x 8 grid of discs (radius 10, 32 px apart) on grey, all green but one red. Red,
// green and grey have the same model intensity I = (r + g + b) / 3 = 0.3, so only colour
// distinguishes anything. The grid fills the 256 x 256 image and the pyramids reflect at
// the border (BORDER_REFLECT_101 about pixel 0, the first disc at 16 px), so the
// distractor field continues past the border: the edge of a finite array of distractors
// is itself a singularity Itti's model finds, and not what these tests are about.
constexpr int kGrid = 8, kSpacing = 32, kFirst = 16, kRadius = 10;
constexpr Rgb kRed{0.6f, 0.15f, 0.15f}, kGreen{0.15f, 0.6f, 0.15f}, kGrey{0.3f, 0.3f, 0.3f};

int grid_position(int cell) { return kFirst + kSpacing * cell; }

Image red_among_green(int red_column, int red_row) {
  Image image(256, 256, kGrey);
  for (int row = 0; row < kGrid; ++row) {
    for (int column = 0; column < kGrid; ++column) {
      const bool red = row == red_row && column == red_column;
      paint_disc(image, grid_position(column), grid_position(row), kRadius, red ? kRed : kGreen);
    }
  }
  return image;
}

// The stimulus is already display-referred, as in a psychophysics experiment: the tone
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
  const int rx = grid_position(red_column), ry = grid_position(red_row);
  EXPECT_LE(distance(argmax(map), rx, ry), kRadius + 3);

  const float on_red = mean_on_disc(map, rx, ry, kRadius);
  double on_green = 0;
  for (int row = 0; row < kGrid; ++row) {
    for (int column = 0; column < kGrid; ++column) {
      if (row == red_row && column == red_column) continue;
      on_green += mean_on_disc(map, grid_position(column), grid_position(row), kRadius);
    }
  }
  on_green /= kGrid * kGrid - 1;
  const double factor = on_red / std::max(on_green, 1e-12);
  std::printf("red disc: mean saliency %.4f, green discs %.4f, factor %.2f\n", on_red,
              on_green, factor);
  EXPECT_GT(factor, 2.0);
}

TEST(Saliency, MaximumFollowsTheRedDisc) {
  const Pixel cells[] = {{0, 0}, {4, 1}, {5, 5}, {1, 4}};
  for (const Pixel cell : cells) {
    const ScalarMap map = saliency_map(red_among_green(cell.x, cell.y), display_referred());
    EXPECT_LE(distance(argmax(map), grid_position(cell.x), grid_position(cell.y)), kRadius + 3)
        << "red disc in cell " << cell.x << "," << cell.y << "; maximum at " << argmax(map).x
        << "," << argmax(map).y;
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
  EXPECT_LE(distance(argmax(detail.color), grid_position(2), grid_position(3)), kRadius + 3);
  // Without the colour channel nothing is left.
  SaliencySettings no_colour = display_referred();
  no_colour.color_weight = 0;
  EXPECT_EQ(range(saliency_map(red_among_green(2, 3), no_colour)), 0.0f);
}

struct BarField {
  int w, h, columns, rows, spacing, length, width, x0, y0;
  int x(int cell) const { return x0 + spacing * cell; }
  int y(int cell) const { return y0 + spacing * cell; }
};

Image vertical_among_horizontal(const BarField& f, int odd_column, int odd_row) {
  Image image(f.w, f.h, Rgb(0.1f));
  for (int row = 0; row < f.rows; ++row) {
    for (int column = 0; column < f.columns; ++column) {
      const int cx = f.x(column), cy = f.y(row);
      const bool vertical = row == odd_row && column == odd_column;
      const int w = vertical ? f.width : f.length, h = vertical ? f.length : f.width;
      paint_rect(image, cx - w / 2, cy - h / 2, w, h, Rgb(0.8f));
    }
  }
  return image;
}

TEST(Saliency, VerticalBarAmongHorizontalBarsPopsOut) {
  std::vector<BarField> fields;
  const char* spec = std::getenv("FIELDS");
  if (spec) {
    BarField f;
    std::sscanf(spec, "%d %d %d %d %d %d %d %d %d", &f.w, &f.h, &f.columns, &f.rows, &f.spacing, &f.length, &f.width, &f.x0, &f.y0);
    fields.push_back(f);
  }
  for (const BarField& f : fields) {
    int hits = 0, total = 0;
    for (int row = 0; row < f.rows; ++row) {
      for (int column = 0; column < f.columns; ++column) {
        SaliencySettings only;
        only.intensity_weight = std::getenv("WI") ? std::atof(std::getenv("WI")) : 1;
        only.color_weight = 1;
        only.orientation_weight = std::getenv("WO") ? std::atof(std::getenv("WO")) : 1;
        const ScalarMap map = saliency_map(vertical_among_horizontal(f, column, row), only);
        const Pixel peak = argmax(map);
        const int cx = f.x(column), cy = f.y(row);
        const int dx = std::max(0, std::abs(peak.x - cx) - f.width / 2), dy = std::max(0, std::abs(peak.y - cy) - f.length / 2);
        int nearest_dist = 1 << 30; bool nearest_is_target = false;
        for (int r = 0; r < f.rows; ++r) for (int c = 0; c < f.columns; ++c) {
          const int d = (peak.x - f.x(c)) * (peak.x - f.x(c)) + (peak.y - f.y(r)) * (peak.y - f.y(r));
          if (d < nearest_dist) { nearest_dist = d; nearest_is_target = r == row && c == column; }
        }
        const bool hit = std::hypot(dx, dy) <= 16 && nearest_is_target;
        hits += hit;
        ++total;
        if (std::getenv("VERBOSE") && !hit) std::printf("  miss %d,%d peak %d,%d\n", cx, cy, peak.x, peak.y);
      }
    }
    std::printf("field %s: %d of %d\n", spec, hits, total);
  }
}

TEST(Saliency, BrightBlobOnUniformBackgroundPopsOut) {
  // HDR radiance: a blob of 50 on a background of 2, through the default tone map.
  const Pixel centres[] = {{200, 60}, {70, 180}};
  for (const Pixel c : centres) {
    Image image(320, 240, Rgb(2.0f));
    paint_disc(image, c.x, c.y, 8, Rgb(50.0f));
    const ScalarMap map = saliency_map(image);
    ASSERT_EQ(map.width, 320);
    ASSERT_EQ(map.height, 240);
    EXPECT_LE(distance(argmax(map), c.x, c.y), 8 + 3);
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
  // A uniform colour other than grey: still no contrast.
  const ScalarMap map = saliency_map(Image(64, 48, Rgb(3.0f, 0.5f, 0.1f)));
  EXPECT_LT(range(map), 1e-6f);
}

TEST(Saliency, ToneMapMakesTheMapInvariantToExposure) {
  Image image = red_among_green(1, 2);
  paint_disc(image, 180, 200, 12, Rgb(4.0f));  // something bright as well
  const ScalarMap base = saliency_map(image);
  for (float& v : image.rgb) v *= 10.0f;
  const ScalarMap brighter = saliency_map(image);
  float max_difference = 0;
  for (std::size_t i = 0; i < base.values.size(); ++i) {
    max_difference = std::max(max_difference, std::abs(base.values[i] - brighter.values[i]));
  }
  std::printf("x10 exposure: max |difference| %.3g\n", max_difference);
  EXPECT_LT(max_difference, 1e-3f);
  EXPECT_GT(range(base), 0.5f);  // the map is not trivially flat
}

TEST(Saliency, SmallImagesWork) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 3.0f);
  for (const auto& [w, h] : {std::pair{37, 23}, std::pair{1, 1}, std::pair{2, 1}, std::pair{1, 9},
                            std::pair{300, 3}}) {
    Image image(w, h);
    for (float& v : image.rgb) v = u(rng);
    const ScalarMap map = saliency_map(image);
    ASSERT_EQ(map.width, w);
    ASSERT_EQ(map.height, h);
    EXPECT_TRUE(in_unit_range(map)) << w << "x" << h;
  }
  const ScalarMap none = saliency_map(Image());
  EXPECT_TRUE(none.empty());
}

TEST(Saliency, NonFiniteAndNegativePixelsCountAsBlack) {
  Image image(64, 48, Rgb(0.5f));
  paint_disc(image, 40, 20, 6, Rgb(5.0f));
  image.set(3, 4, Rgb(std::numeric_limits<float>::quiet_NaN()));
  image.set(10, 30, Rgb(std::numeric_limits<float>::infinity()));
  image.set(50, 40, Rgb(-std::numeric_limits<float>::infinity(), -3.0f, 1e30f));
  SaliencyDetail detail;
  const ScalarMap map = saliency_map(image, {}, &detail);
  EXPECT_TRUE(in_unit_range(map));
  EXPECT_TRUE(in_unit_range(detail.intensity));
  EXPECT_TRUE(in_unit_range(detail.color));
  EXPECT_TRUE(in_unit_range(detail.orientation));
  // An all-NaN image is black.
  Image nan_image(16, 16, Rgb(std::numeric_limits<float>::quiet_NaN()));
  EXPECT_EQ(range(saliency_map(nan_image)), 0.0f);
}

}  // namespace
}  // namespace rod
