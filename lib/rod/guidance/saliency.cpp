// Itti, Koch & Niebur 1998 (IEEE PAMI 20(11)); equation numbers are the paper's.
#include "rod/guidance/saliency.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <exception>
#include <vector>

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

/// The input's pixels within level `level` of a padded pyramid (see padded_side()).
cv::Rect image_at_level(cv::Size image, int level) {
  return {0, 0, ((image.width - 1) >> level) + 1, ((image.height - 1) >> level) + 1};
}

/// Centre-surround difference c (-) s (section 2.1) over the `part` of the centre's level
/// that holds the image: the surround, `delta` levels coarser, expanded to the centre's
/// level, then the absolute difference.
cv::Mat centre_surround(const cv::Mat& centre, const cv::Mat& surround, int delta,
                        cv::Rect part) {
  cv::Mat out;
  expand(surround, part.size(), double(1 << delta), out);
  cv::absdiff(centre(part), out, out);
  return out;
}

/// The normalisation operator N(.) (section 2.1): scale to [0, M], let m be the mean of
/// the local maxima other than the global one, multiply by (M - m)^2. A local maximum is
/// a pixel not below its 8 neighbours (3x3 cv::dilate; Itti's iNVT compares 4) and at
/// least M/10. A flat map becomes 0.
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

/// Across-scale addition (+): every centre-surround map of `pyramid` over the image's
/// part of its level (N(.) must not see the padding), through N(.), reduced to level 4
/// by further pyrDowns (aligned with the pyramid, and low-passed so a narrow peak is not
/// skipped) and summed (eqs. 5-7, inner part).
cv::Mat across_scale_sum(const Pyramid& pyramid, cv::Size image) {
  cv::Mat sum = cv::Mat::zeros(image_at_level(image, kFeatureLevel).size(), CV_32F);
  for (int c : kCentres) {
    for (int delta : kDeltas) {
      cv::Mat feature =
          centre_surround(pyramid[c], pyramid[c + delta], delta, image_at_level(image, c));
      normalise(feature);
      for (int level = c; level < kFeatureLevel; ++level) cv::pyrDown(feature, feature);
      sum += feature;
    }
  }
  return sum;
}

/// Orientation pyramid O(sigma, theta) for sigma = 2..8: local Gabor energy (even and odd
/// phase, so a bar and an edge both respond; SaliencyToolbox adds the two phases'
/// magnitudes instead) of each intensity level. The kernels are made zero-mean so that a
/// uniform region gives no response (Itti builds O from Laplacian levels for the same
/// reason; OpenCV's kernel has a DC term), and scaled to an L1 norm of 2 so that the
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

/// Side of the padded input: the least n' >= n with n' - 1 a multiple of 2^L, where 2^L
/// is the least power of 2 >= n - 1, at most 2^8. Pixel i of level l lies on input pixel
/// 2^l i, so every level's last pixel then lies on input pixel n' - 1 and the pyramids'
/// mirror border (BORDER_REFLECT_101) reflects about the same line at every level, as
/// it does at pixel 0. Unpadded, the right and bottom borders reflect about lines that
/// move inwards level by level (by 2^l - 1 pixels for a side of 256), which makes
/// structure there that is not in the image: a 256 x 256 field of bars lost its odd bar
/// to the bottom-right corner. Costs up to 256 pixels a side (320 x 240: 513 x 257).
int padded_side(int n) {
  int levels = 0;
  while (levels < kLevels - 1 && (1 << levels) < n - 1) ++levels;
  const int step = 1 << levels;
  return (n - 2 + step) / step * step + 1;
}

/// A level-4 map expanded to the image's w x h (bilinear, aligned as in expand()),
/// written straight into the ScalarMap's buffer.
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
  // Untone-mapped values are clamped at 1e15 so that the squares in the Gabor energy
  // stay finite in float.
  const auto display = [&](float v) {
    const float x = sanitised(v) * scale;
    return settings.tone_map ? x / (1.0f + x) : std::min(x, 1e15f);
  };

  // The level-0 planes are written at the padded size straight from the image, each
  // padded pixel read from its mirror image (cv::borderInterpolate): a hand-written
  // loop, not cv::patchNaNs + cv::copyMakeBorder + arithmetic, so that no full-size copy
  // of the image is made besides the planes themselves.
  const int padded_width = padded_side(width), padded_height = padded_side(height);
  std::vector<int> source_x(static_cast<std::size_t>(padded_width));
  for (int x = 0; x < padded_width; ++x) {
    source_x[static_cast<std::size_t>(x)] = cv::borderInterpolate(x, width, cv::BORDER_REFLECT_101);
  }

  // Colour (section 2.1): r, g, b divided by I where I > max(I) / 10 (hue is not seen in
  // the dark), broadly tuned R, G, B, Y clipped at 0. The channels are positively
  // homogeneous, so they are formed from the undivided r, g, b here and divided by I
  // below, once max(I) is known. Only R - G and B - Y are kept: pyrDown is linear, so the
  // pyramid of R - G is the difference of the pyramids of R and G, and the
  // double-opponent term (R(c) - G(c)) (-) (G(s) - R(s)) is the centre's R - G minus the
  // surround's R - G, i.e. |RG(c) - RG(s)|. Two pyramids instead of four.
  cv::Mat intensity(padded_height, padded_width, CV_32F);
  cv::Mat red_green(padded_height, padded_width, CV_32F);
  cv::Mat blue_yellow(padded_height, padded_width, CV_32F);
  for (int y = 0; y < padded_height; ++y) {
    const float* source_row =
        rgb + 3 * std::size_t(cv::borderInterpolate(y, height, cv::BORDER_REFLECT_101)) *
                  std::size_t(width);
    float* intensity_row = intensity.ptr<float>(y);
    float* red_green_row = red_green.ptr<float>(y);
    float* blue_yellow_row = blue_yellow.ptr<float>(y);
    for (int x = 0; x < padded_width; ++x) {
      const float* px = source_row + 3 * std::size_t(source_x[static_cast<std::size_t>(x)]);
      const float r = display(px[0]), g = display(px[1]), b = display(px[2]);
      const float red = std::max(0.0f, r - (g + b) / 2);
      const float green = std::max(0.0f, g - (r + b) / 2);
      const float blue = std::max(0.0f, b - (r + g) / 2);
      const float yellow = std::max(0.0f, (r + g) / 2 - std::abs(r - g) / 2 - b);
      intensity_row[x] = (r + g + b) / 3;
      red_green_row[x] = red - green;
      blue_yellow_row[x] = blue - yellow;
    }
  }
  double max_intensity = 0;
  cv::minMaxLoc(intensity(cv::Rect(0, 0, width, height)), nullptr, &max_intensity);
  {
    const cv::Mat dark = intensity <= max_intensity / 10;  // includes I = 0
    cv::divide(red_green, intensity, red_green);
    cv::divide(blue_yellow, intensity, blue_yellow);
    red_green.setTo(0, dark);
    blue_yellow.setTo(0, dark);
  }

  const Pyramid intensity_pyramid = gaussian_pyramid(std::move(intensity));
  const cv::Size image_size(width, height);
  const cv::Size level4 = image_at_level(image_size, kFeatureLevel).size();
  const bool all = detail != nullptr;  // details need every conspicuity map
  const std::array<float, 3> weights = {usable_weight(settings.intensity_weight),
                                        usable_weight(settings.color_weight),
                                        usable_weight(settings.orientation_weight)};

  // Conspicuity maps (eqs. 5-7).
  std::array<cv::Mat, 3> conspicuity;
  if (all || weights[0] > 0) conspicuity[0] = across_scale_sum(intensity_pyramid, image_size);
  if (all || weights[1] > 0) {
    conspicuity[1] = across_scale_sum(gaussian_pyramid(std::move(red_green)), image_size) +
                     across_scale_sum(gaussian_pyramid(std::move(blue_yellow)), image_size);
  }
  if (all || weights[2] > 0) {
    conspicuity[2] = cv::Mat::zeros(level4, CV_32F);
    for (int k = 0; k < 4; ++k) {
      cv::Mat per_angle =
          across_scale_sum(orientation_pyramid(intensity_pyramid, k * CV_PI / 4), image_size);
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
  // Min-max: a floor common to every pixel says nothing about where to look, and as
  // rays per pixel it would be spent everywhere (the corridor's map had a floor of 0.2).
  const auto [low, high] = std::minmax_element(out.values.begin(), out.values.end());
  const float lo = *low, range = *high - *low;
  const bool flat = !(range > 1e-6f * std::max(1.0f, *high));
  for (float& v : out.values) v = flat ? 0.0f : std::clamp((v - lo) / range, 0.0f, 1.0f);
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
