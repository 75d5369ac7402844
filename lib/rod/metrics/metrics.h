#pragma once
/// Full-reference image error metrics: RMSE, relMSE, luminance bias, SSIM, max error.
#include <cstdint>
#include <string>

#include "rod/core/expected.h"
#include "rod/image/image.h"

namespace rod {

/// How far a test image is from a reference; over the pixels the mask selects.
struct ImageDiff {
  /// sqrt(mean over pixels and channels of (a - b)^2), in the images' units.
  double rmse = 0;
  /// Relative MSE as in Rousselle et al. 2011 and Mitsuba's tests: mean over pixels and
  /// channels of (a - b)^2 / (b^2 + eps) with eps = kRelMseEpsilon; dimensionless.
  double relmse = 0;
  /// (mean luminance of the test - mean luminance of the reference) / mean luminance of
  /// the reference, luminance = brightness() (Radiance's primaries). Positive: too bright.
  /// 0 when both are black, +/-infinity when only the reference is black.
  double mean_bias_luminance = 0;
  /// Mean SSIM (Wang et al. 2004) of the luminances after a shared display mapping (see
  /// compare_images); 1 for identical images.
  double ssim = 1;
  /// Largest |a - b| over pixels and channels.
  double max_abs_error = 0;
  /// Pixels compared.
  std::int64_t pixels = 0;
};

/// relMSE's epsilon: keeps dark reference pixels from dominating (Rousselle et al. use
/// 1e-2 on radiance values of order 1).
inline constexpr double kRelMseEpsilon = 1e-2;

/// Compares `test` with `reference`. With a mask (same size), only pixels where any
/// channel of the mask is > 0.5 count. SSIM is computed on display values, not on linear
/// radiance, because its constants C1 = (0.01)^2 and C2 = (0.03)^2 assume a signal range
/// of 1: both images' luminances are scaled by the same factor, 0.18 over the log-average
/// luminance of the reference (Reinhard et al. 2002's key), mapped by L / (1 + L) and
/// sRGB-encoded, all in [0, 1). Windows are Gaussian, 11x11, sigma 1.5 (OpenCV, borders
/// reflected); the SSIM map is averaged over the selected pixels. Errors: sizes differ,
/// an empty image, a mask that selects no pixel, an OpenCV failure.
[[nodiscard]] Expected<ImageDiff> compare_images(const Image& test, const Image& reference,
                                                 const Image* mask = nullptr);

/// {"rmse":..., "relmse":..., "mean_bias_luminance":..., "ssim":..., "max_abs_error":...,
/// "pixels":...}; non-finite numbers are written as null.
[[nodiscard]] std::string to_json(const ImageDiff& diff);

}  // namespace rod
