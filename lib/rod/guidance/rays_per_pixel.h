#pragma once
/// The rays-per-pixel map of selective rendering: how many primary rays each pixel gets.
#include <cstdint>
#include <vector>

#include "rod/image/scalar_map.h"

namespace rod {

inline constexpr int kMaxRaysPerPixel = 65535;  ///< the renderer's per-pixel counts are 16-bit

struct RaysPerPixel {
  int width = 0;
  int height = 0;
  std::vector<std::uint16_t> counts;  ///< width * height, row-major, row 0 at the top

  std::int64_t total() const;
  ScalarMap as_map() const;
};

/// Rounds `ideal` (non-negative counts) to integers in [lo, hi] by error diffusion along
/// a serpentine scan: each pixel's rounding error is carried to the next, so the total
/// stays within one ray of the ideal total and no region is biased up or down.
RaysPerPixel round_rays(const ScalarMap& ideal, int lo, int hi);

/// min_rays + (max_rays - min_rays) * importance (importance in [0, 1]), rounded by
/// round_rays. Needs 0 <= min_rays <= max_rays <= kMaxRaysPerPixel (ROD_CHECK).
RaysPerPixel rays_per_pixel(const ScalarMap& importance, int min_rays, int max_rays);

}  // namespace rod
