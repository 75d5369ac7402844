#pragma once
/// A single-channel float map over an image's pixels (saliency, task, importance, rays per
/// pixel, cost): row-major, row 0 at the TOP, like rod::Image.
#include <cstddef>
#include <vector>

#include "rod/core/check.h"

namespace rod {

struct ScalarMap {
  int width = 0;
  int height = 0;
  std::vector<float> values;  ///< width * height; pixel (x, y) at y * width + x

  ScalarMap() = default;
  ScalarMap(int w, int h, float fill = 0.0f)
      : width(w), height(h), values(std::size_t(w) * std::size_t(h), fill) {
    ROD_CHECK(w >= 0 && h >= 0);
  }

  std::size_t pixel_count() const { return std::size_t(width) * std::size_t(height); }
  bool empty() const { return width <= 0 || height <= 0; }

  float at(int x, int y) const { return values[index(x, y)]; }
  float& at(int x, int y) { return values[index(x, y)]; }

 private:
  std::size_t index(int x, int y) const {
    ROD_CHECK(x >= 0 && x < width && y >= 0 && y < height);
    return std::size_t(y) * std::size_t(width) + std::size_t(x);
  }
};

}  // namespace rod
