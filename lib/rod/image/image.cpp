#include "rod/image/image.h"

namespace rod {

Image::Image(int w, int h, Rgb fill) : width(w), height(h) {
  ROD_CHECK(w >= 0 && h >= 0);
  rgb.resize(3 * pixel_count());
  for (std::size_t i = 0; i < rgb.size(); i += 3) {
    rgb[i] = fill.r;
    rgb[i + 1] = fill.g;
    rgb[i + 2] = fill.b;
  }
}

}  // namespace rod
