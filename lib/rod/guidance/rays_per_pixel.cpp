#include "rod/guidance/rays_per_pixel.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace rod {

std::int64_t RaysPerPixel::total() const {
  return std::accumulate(counts.begin(), counts.end(), std::int64_t{0});
}

ScalarMap RaysPerPixel::as_map() const {
  ScalarMap map(width, height);
  std::copy(counts.begin(), counts.end(), map.values.begin());
  return map;
}

RaysPerPixel round_rays(const ScalarMap& ideal, int lo, int hi) {
  ROD_CHECK(0 <= lo && lo <= hi && hi <= kMaxRaysPerPixel);
  RaysPerPixel rays{ideal.width, ideal.height, std::vector<std::uint16_t>(ideal.pixel_count(), 0)};
  // Hand-written: OpenCV has no error-diffusion rounding; a serpentine 1-D carry keeps
  // the running total exact without Floyd-Steinberg's 2-D patterns (it is 10 lines).
  double carry = 0;
  for (int j = 0; j < ideal.height; ++j) {
    for (int k = 0; k < ideal.width; ++k) {
      const int i = (j % 2 == 0) ? k : ideal.width - 1 - k;
      const double want = std::clamp(double(ideal.at(i, j)), double(lo), double(hi)) + carry;
      const int n = std::clamp(int(std::lround(want)), lo, hi);
      carry = want - n;
      rays.counts[std::size_t(j) * std::size_t(ideal.width) + std::size_t(i)] = std::uint16_t(n);
    }
  }
  return rays;
}

RaysPerPixel rays_per_pixel(const ScalarMap& importance, int min_rays, int max_rays) {
  ROD_CHECK(0 <= min_rays && min_rays <= max_rays && max_rays <= kMaxRaysPerPixel);
  ScalarMap ideal(importance.width, importance.height);
  for (std::size_t i = 0; i < ideal.values.size(); ++i) {
    const float v = std::clamp(std::isfinite(importance.values[i]) ? importance.values[i] : 0.0f, 0.0f, 1.0f);
    ideal.values[i] = float(min_rays) + float(max_rays - min_rays) * v;
  }
  return round_rays(ideal, min_rays, max_rays);
}

}  // namespace rod
