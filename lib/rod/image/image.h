#pragma once
/// A linear float RGB image in memory: row-major, row 0 at the TOP, 3 floats per pixel.
#include <cstddef>
#include <vector>

#include "rod/core/check.h"
#include "rod/math/vec.h"

namespace rod {

struct Image {
  int width = 0;
  int height = 0;
  /// width * height * 3 floats: pixel (x, y) at index 3 * (y * width + x); linear RGB
  /// (radiance in W/sr/m^2 for renders).
  std::vector<float> rgb;

  Image() = default;
  /// A width x height image filled with `fill`.
  Image(int w, int h, Rgb fill = Rgb{});

  /// Number of pixels.
  std::size_t pixel_count() const {
    return static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  }
  bool empty() const { return width <= 0 || height <= 0; }
  /// True when rgb holds exactly width * height * 3 floats.
  bool consistent() const { return width >= 0 && height >= 0 && rgb.size() == 3 * pixel_count(); }

  /// Pixel (x, y), x to the right, y DOWN from the top row. Bounds are checked (ROD_CHECK).
  Rgb at(int x, int y) const {
    const std::size_t i = index(x, y);
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
  void set(int x, int y, Rgb c) {
    const std::size_t i = index(x, y);
    rgb[i] = c.r;
    rgb[i + 1] = c.g;
    rgb[i + 2] = c.b;
  }

 private:
  std::size_t index(int x, int y) const {
    ROD_CHECK(x >= 0 && x < width && y >= 0 && y < height);
    return 3 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                static_cast<std::size_t>(x));
  }
};

}  // namespace rod
