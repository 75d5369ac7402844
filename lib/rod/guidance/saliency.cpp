// Itti, Koch & Niebur 1998 (IEEE PAMI 20(11)); equation numbers are the paper's.
#include "rod/guidance/saliency.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <exception>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "rod/core/log.h"
#include "rod/math/vec.h"

namespace rod {
namespace {

constexpr int kLevels = 9;        // sigma = 0..8, dyadic
constexpr int kFeatureLevel = 4;  // across-scale addition happens at sigma = 4
constexpr std::array<int, 3> kCentres = {2, 3, 4};
constexpr std::array<int, 2> kDeltas = {3, 4};  // surround s = c + delta
// A map whose values span less than this is flat (no contrast). Features are in display
// units (about [0, 1]); 1e-5 is far below an 8-bit step yet above the float rounding of
// pyrDown and of a zero-mean Gabor kernel on a uniform image (~1e-7).
constexpr double kFlatRange = 1e-5;
// N(.): M = 1; local maxima below M/10 are ignored, as in Itti's own implementation,
// so that the flat floor of a map (every pixel a "maximum" of its 3x3 neighbourhood)
// does not pull the mean of the maxima towards 0.
constexpr float kMaxValue = 1.0f;
constexpr float kLocalMaxFloor = 0.1f * kMaxValue;
// Gabor filters as in Walther & Koch's SaliencyToolbox (period 7 px, sigma = period/3,
// circular envelope, 9x9), applied at every intensity pyramid level.
constexpr int kGaborSize = 9;
constexpr double kGaborPeriod = 7.0;
constexpr double kGaborSigma = kGaborPeriod / 3.0;

using Pyramid = std::array<cv::Mat, kLevels>;

/// Levels 0..8 of a Gaussian pyramid. pyrDown makes a level ceil(n / 2) pixels wide, so
/// a side that reaches 1 pixel stays 1 pixel. Levels 0 and 1 are freed: centres start
/// at sigma = 2.
Pyramid gaussian_pyramid(cv::Mat base) {
  Pyramid pyramid;
  pyramid[0] = std::move(base);
  for (int level = 1; level < kLevels; ++level) cv::pyrDown(pyramid[level - 1], pyramid[level]);
  pyramid[0].release();
  pyramid[1].release();
  return pyramid;
}

/// A coarser level brought up to a finer level's `size`, `factor` = 2^(levels apart),
/// bilinear. pyrDown centres pixel i of the coarser level on pixel 2i of the finer one
/// (pixel 0 on pixel 0), whereas cv::resize assumes pixel centres at i + 1/2 and would
/// shift a level-4 map by 7.5 input pixels; warpAffine with the exact x / factor keeps
/// the levels aligned. Positions past the last coarse pixel repeat it. `out` is written
/// in place when it already has `size` (a header over a ScalarMap's buffer).
void expand(const cv::Mat& map, cv::Size size, double factor, cv::Mat& out) {
  if (map.size() == size) {
    map.copyTo(out);
    return;
  }
  const cv::Matx23d fine_to_coarse(1 / factor, 0, 0, 0, 1 / factor, 0);
  cv::warpAffine(map, out, fine_to_coarse, size, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_REPLICATE);
}

/// Centre-surround difference c (-) s (section 2.1): the surround, `delta` levels
/// coarser, expanded to the centre's level, then the absolute difference.
cv::Mat centre_surround(const cv::Mat& centre, const cv::Mat& surround, int delta) {
  cv::Mat out;
  expand(surround, centre.size(), double(1 << delta), out);
  cv::absdiff(centre, out, out);
  return out;
}

/// The normalisation operator N(.) (section 2.1): scale to [0, M], let m be the mean of
/// the local maxima other than the global one, multiply by (M - m)^2. A local maximum is
/// a pixel equal to the maximum of its 3x3 neighbourhood and at least M/10. A flat map
/// becomes 0.
void normalise(cv::Mat& map) {
  double lo = 0, hi = 0;
  cv::minMaxLoc(map, &lo, &hi);
  if (!(hi - lo > kFlatRange)) {
    map.setTo(0);
    return;
  }
  map.convertTo(map, CV_32F, kMaxValue / (hi - lo), -lo * kMaxValue / (hi - lo));
  cv::Mat neighbourhood_max, is_max, above_floor;
  cv::dilate(map, neighbourhood_max, cv::Mat());  // 3x3; the border never wins
  cv::compare(map, neighbourhood_max, is_max, cv::CMP_GE);
  cv::compare(map, kLocalMaxFloor, above_floor, cv::CMP_GE);
  is_max &= above_floor;
  const int count = cv::countNonZero(is_max);
  if (count <= 1) return;  // only the global maximum: m = 0, factor M^2 = 1
  const double sum = cv::mean(map, is_max)[0] * count;
  // The global maximum is exactly M after the scaling; take one instance out.
  const double mean_others = (sum - kMaxValue) / (count - 1);
  const double factor = (kMaxValue - mean_others) * (kMaxValue - mean_others);
  map *= factor;
}

/// Across-scale addition (+): every centre-surround map of `pyramid`, each through N(.),
/// reduced to level 4 by further pyrDowns (aligned with the pyramid, and low-passed
/// so a narrow peak is not skipped) and summed (eqs. 5-7, inner part).
cv::Mat across_scale_sum(const Pyramid& pyramid) {
  cv::Mat sum = cv::Mat::zeros(pyramid[kFeatureLevel].size(), CV_32F);
  for (int c : kCentres) {
    for (int delta : kDeltas) {
      cv::Mat feature = centre_surround(pyramid[c], pyramid[c + delta], delta);
      normalise(feature);
      for (int level = c; level < kFeatureLevel; ++level) cv::pyrDown(feature, feature);
      sum += feature;
    }
  }
  return sum;
}

/// Orientation pyramid O(sigma, theta) for sigma = 2..8: local Gabor energy (even and odd
/// phase, so a bar and an edge both respond) of each intensity level. The kernels are
/// made zero-mean so a uniform region gives no response (Itti builds O from Laplacian
/// levels for the same reason; OpenCV's kernel has a DC term), and scaled so that the
/// response stays within the input's range.
Pyramid orientation_pyramid(const Pyramid& intensity, double theta) {
  std::array<cv::Mat, 2> kernels;
  for (int phase = 0; phase < 2; ++phase) {
    cv::Mat k = cv::getGaborKernel(cv::Size(kGaborSize, kGaborSize), kGaborSigma, theta,
                                   kGaborPeriod, 1.0, phase * CV_PI / 2, CV_32F);
    k -= cv::mean(k)[0];
    k *= 2.0 / cv::norm(k, cv::NORM_L1);
    kernels[static_cast<std::size_t>(phase)] = k;
  }
  Pyramid out;
  for (int level = kCentres.front(); level < kLevels; ++level) {
    cv::Mat even, odd;
    cv::filter2D(intensity[level], even, CV_32F, kernels[0]);
    cv::filter2D(intensity[level], odd, CV_32F, kernels[1]);
    cv::magnitude(even, odd, out[level]);
  }
  return out;
}

/// Pixel value as the model sees it: NaN, infinite and negative values are 0.
float sanitised(float v) { return std::isfinite(v) && v > 0 ? v : 0.0f; }

/// A level-4 map expanded to the image's w x h (bilinear, aligned as in expanded()).
ScalarMap upsampled(const cv::Mat& map, int width, int height) {
  ScalarMap out(width, height);
  cv::Mat header(height, width, CV_32F, out.values.data());
  expand(map, header.size(), double(1 << kFeatureLevel), header);
  return out;
}

/// A conspicuity map for SaliencyDetail: upsampled, then min-max scaled to [0, 1].
ScalarMap detail_map(const cv::Mat& map, int width, int height) {
  ScalarMap out = upsampled(map, width, height);
  const auto [lo, hi] = std::minmax_element(out.values.begin(), out.values.end());
  const float low = *lo, range = *hi - *lo;
  for (float& v : out.values) v = range > kFlatRange ? (v - low) / range : 0.0f;
  return out;
}

float usable_weight(float w) { return std::isfinite(w) && w > 0 ? w : 0.0f; }

ScalarMap compute(const Image& image, const SaliencySettings& settings,
                  SaliencyDetail* detail) {
  const int width = image.width, height = image.height;
  const std::size_t pixels = image.pixel_count();
  const float* rgb = image.rgb.data();

  // Saliency models work on display values; renders are radiance up to ~1000. Scale to
  // a mean luminance of 0.18 (middle grey), then compress each channel with x / (1 + x).
  float scale = 1.0f;
  if (settings.tone_map) {
    double luminance_sum = 0;
    for (std::size_t p = 0; p < pixels; ++p) {
      luminance_sum += brightness(Rgb{sanitised(rgb[3 * p]), sanitised(rgb[3 * p + 1]),
                                      sanitised(rgb[3 * p + 2])});
    }
    const double mean = luminance_sum / static_cast<double>(pixels);
    if (mean > 0) scale = static_cast<float>(0.18 / mean);
  }
  // Written out rather than with cv::patchNaNs/threshold/divide: one pass per plane,
  // no intermediate full-size copies of the image.
  const auto display = [&](float v) {
    const float x = sanitised(v) * scale;
    return settings.tone_map ? x / (1.0f + x) : x;
  };

  cv::Mat intensity(height, width, CV_32F);
  float max_intensity = 0;
  for (std::size_t p = 0; p < pixels; ++p) {
    const float i = (display(rgb[3 * p]) + display(rgb[3 * p + 1]) + display(rgb[3 * p + 2])) / 3;
    intensity.ptr<float>()[p] = i;
    max_intensity = std::max(max_intensity, i);
  }

  // Colour (section 2.1): r, g, b divided by I where I > max(I) / 10 (hue is not seen in
  // the dark), broadly tuned R, G, B, Y clipped at 0. Only R - G and B - Y are kept:
  // pyrDown is linear, so the pyramid of R - G is the difference of the pyramids of R and
  // G, and the double-opponent term (R(c) - G(c)) (-) (G(s) - R(s)) is the centre's
  // R - G minus the surround's R - G, i.e. |RG(c) - RG(s)|. Two pyramids instead of four.
  cv::Mat red_green(height, width, CV_32F), blue_yellow(height, width, CV_32F);
  const float dark = max_intensity / 10;
  for (std::size_t p = 0; p < pixels; ++p) {
    const float i = intensity.ptr<float>()[p];
    float r = 0, g = 0, b = 0;
    if (i > dark) {
      r = display(rgb[3 * p]) / i;
      g = display(rgb[3 * p + 1]) / i;
      b = display(rgb[3 * p + 2]) / i;
    }
    const float R = std::max(0.0f, r - (g + b) / 2);
    const float G = std::max(0.0f, g - (r + b) / 2);
    const float B = std::max(0.0f, b - (r + g) / 2);
    const float Y = std::max(0.0f, (r + g) / 2 - std::abs(r - g) / 2 - b);
    red_green.ptr<float>()[p] = R - G;
    blue_yellow.ptr<float>()[p] = B - Y;
  }

  const Pyramid intensity_pyramid = gaussian_pyramid(std::move(intensity));
  const cv::Size level4 = intensity_pyramid[kFeatureLevel].size();
  const bool all = detail != nullptr;  // details need every conspicuity map
  const float weights[3] = {usable_weight(settings.intensity_weight),
                            usable_weight(settings.color_weight),
                            usable_weight(settings.orientation_weight)};

  // Conspicuity maps (eqs. 5-7).
  std::array<cv::Mat, 3> conspicuity;
  if (all || weights[0] > 0) conspicuity[0] = across_scale_sum(intensity_pyramid);
  if (all || weights[1] > 0) {
    conspicuity[1] = across_scale_sum(gaussian_pyramid(std::move(red_green))) +
                     across_scale_sum(gaussian_pyramid(std::move(blue_yellow)));
  }
  if (all || weights[2] > 0) {
    conspicuity[2] = cv::Mat::zeros(level4, CV_32F);
    for (int k = 0; k < 4; ++k) {
      cv::Mat per_angle = across_scale_sum(orientation_pyramid(intensity_pyramid, k * CV_PI / 4));
      normalise(per_angle);
      conspicuity[2] += per_angle;
    }
  }
  if (detail) {
    detail->intensity = detail_map(conspicuity[0], width, height);
    detail->color = detail_map(conspicuity[1], width, height);
    detail->orientation = detail_map(conspicuity[2], width, height);
  }

  // S = weighted mean of N(I), N(C), N(O) (eq. 8 with weights).
  cv::Mat saliency = cv::Mat::zeros(level4, CV_32F);
  const float weight_sum = weights[0] + weights[1] + weights[2];
  for (std::size_t k = 0; k < 3; ++k) {
    if (weights[k] == 0) continue;
    normalise(conspicuity[k]);
    saliency += conspicuity[k] * (weights[k] / weight_sum);
  }
  ScalarMap out = upsampled(saliency, width, height);
  const float peak = *std::max_element(out.values.begin(), out.values.end());
  for (float& v : out.values) v = peak > 0 ? std::clamp(v / peak, 0.0f, 1.0f) : 0.0f;
  return out;
}

}  // namespace

ScalarMap saliency_map(const Image& image, const SaliencySettings& settings,
                       SaliencyDetail* detail) {
  ROD_CHECK(image.consistent());
  if (detail) *detail = {};
  if (image.empty()) return ScalarMap(std::max(image.width, 0), std::max(image.height, 0));
  try {
    return compute(image, settings, detail);
  } catch (const std::exception& e) {  // cv::Exception derives from std::exception
    logger()->error("saliency_map {}x{}: {}", image.width, image.height, e.what());
    if (detail) *detail = {};
    return ScalarMap(image.width, image.height);
  }
}

}  // namespace rod
