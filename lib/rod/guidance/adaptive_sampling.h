#pragma once
/// Beyond the paper: after a first pass, the rest of a ray budget goes where the
/// per-pixel noise is highest, weighted by where the viewer looks. Adaptive samplers
/// such as Cycles' spend rays by variance alone.
#include <cstdint>

#include "rod/guidance/rays_per_pixel.h"
#include "rod/image/image.h"
#include "rod/image/scalar_map.h"

namespace rod {

struct AdaptiveSettings {
  std::int64_t budget = 0;       ///< rays for the whole image, both passes together
  int max_rays = 64;             ///< per pixel, both passes together
  /// The weight of a pixel the importance map calls unimportant (importance 0), as a
  /// fraction of an important pixel's: 0, its noise gets no rays beyond the first pass's
  /// (as SM gives such a pixel --min-rpp); 1, every pixel's noise counts alike.
  float importance_floor = 0;
};

/// The extra rays per pixel of the second pass. `first` is the first pass's image,
/// `variance` its per-pixel variance of the mean luminance (RenderSettings::variance),
/// `cost` its rays traced per sample (RenderSettings::cost; empty: every ray costs the
/// same) and `first_rays` its rays. sigma^2 is the pixel's per-ray variance averaged over
/// 5 x 5 pixels; a pixel of one ray has none, so its sigma^2 and mu are its 5 x 5
/// neighbourhood's variance and mean of the one-ray values. A pixel's error after n rays
/// is about w * sigma^2 / (n * (mu + eps)^2) (sigma the per-ray standard deviation, mu
/// the mean, w = floor + (1 - floor) * importance, or 1 everywhere when the importance is
/// 0 everywhere), and a ray in it costs c (its 5 x 5 mean of `cost`). The n that minimise
/// the sum of that for what they cost, sum c * n, are proportional to
/// sqrt(w / c) * sigma / (mu + eps) (a Lagrange multiplier: Neyman's allocation), scaled
/// so that sum n = budget and clamped to [first_rays, max_rays] (water-filling).
RaysPerPixel adaptive_extra_rays(const Image& first, const ScalarMap& variance, const ScalarMap& cost,
                                 const RaysPerPixel& first_rays, const ScalarMap& importance,
                                 const AdaptiveSettings& settings);

}  // namespace rod
