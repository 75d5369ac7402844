#pragma once
/// Bottom-up saliency after Itti, Koch & Niebur 1998, "A model of saliency-based visual
/// attention for rapid scene analysis", IEEE PAMI 20(11): intensity, colour-opponency and
/// orientation features over dyadic Gaussian pyramids, centre-surround differences, the
/// map normalisation operator N(.) and across-scale addition into one saliency map.
#include "rod/image/image.h"
#include "rod/image/scalar_map.h"

namespace rod {

struct SaliencySettings {
  /// Weights of the three conspicuity maps in S (Itti: equal). Negative and non-finite
  /// weights count as 0; all 0 gives a map of zeros.
  float intensity_weight = 1, color_weight = 1, orientation_weight = 1;
  /// Scale the image to a mean luminance of 0.18, then map each channel through
  /// x / (1 + x). Saliency models work on display values, renders are HDR radiance.
  /// Off, values are taken as display values (clamped at 1e15).
  bool tone_map = true;
};

/// Optional outputs, for figures and tests.
struct SaliencyDetail {
  /// The conspicuity maps I, C and O (Itti's eqs. 5-7) at the image's size, each scaled
  /// to [0, 1] by min-max (0 everywhere when the map is flat).
  ScalarMap intensity, color, orientation;
};

/// The saliency map of `image` at the image's size, normalised to [0, 1] by min-max
/// (0 everywhere when the image has no contrast at all). NaN, infinite and negative
/// values count as 0. The map is formed at pyramid level 4 and upsampled bilinearly, so
/// its detail is 16 input pixels. The pyramids have 9 levels (sigma = 0..8); in an image
/// smaller than 2^8 pixels a side the levels stop shrinking at 1 pixel, so small images
/// (down to 1 x 1) work, centre and surround then seeing the same few pixels. `image`
/// must be consistent(); an empty image gives an empty map. About 15 ms for 320 x 240
/// on one core.
[[nodiscard]] ScalarMap saliency_map(const Image& image, const SaliencySettings& settings = {},
                                     SaliencyDetail* detail = nullptr);

}  // namespace rod
