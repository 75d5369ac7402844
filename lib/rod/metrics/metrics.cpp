#include "rod/metrics/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "rod/image/tonemap.h"

namespace rod {
namespace {

/// Mean SSIM over the selected pixels of two [0,1] luminance images (Wang et al. 2004,
/// eq. 13 with Gaussian windows).
double mean_ssim(const cv::Mat& x, const cv::Mat& y, const std::vector<std::uint8_t>& selected) {
  constexpr double kC1 = 0.01 * 0.01, kC2 = 0.03 * 0.03;
  const cv::Size window(11, 11);
  constexpr double kSigma = 1.5;
  const auto blur = [&](const cv::Mat& m) {
    cv::Mat out;
    cv::GaussianBlur(m, out, window, kSigma, kSigma, cv::BORDER_REFLECT);
    return out;
  };
  const cv::Mat mu_x = blur(x), mu_y = blur(y);
  const cv::Mat xx = blur(x.mul(x)), yy = blur(y.mul(y)), xy = blur(x.mul(y));
  double sum = 0;
  std::int64_t count = 0;
  for (int r = 0; r < x.rows; ++r) {
    const double* mx = mu_x.ptr<double>(r);
    const double* my = mu_y.ptr<double>(r);
    const double* sxx = xx.ptr<double>(r);
    const double* syy = yy.ptr<double>(r);
    const double* sxy = xy.ptr<double>(r);
    for (int c = 0; c < x.cols; ++c) {
      if (!selected[static_cast<std::size_t>(r) * static_cast<std::size_t>(x.cols) +
                    static_cast<std::size_t>(c)])
        continue;
      const double var_x = sxx[c] - mx[c] * mx[c];
      const double var_y = syy[c] - my[c] * my[c];
      const double cov = sxy[c] - mx[c] * my[c];
      sum += ((2 * mx[c] * my[c] + kC1) * (2 * cov + kC2)) /
             ((mx[c] * mx[c] + my[c] * my[c] + kC1) * (var_x + var_y + kC2));
      ++count;
    }
  }
  return count > 0 ? sum / static_cast<double>(count) : 1.0;
}

}  // namespace

Expected<ImageDiff> compare_images(const Image& test, const Image& reference, const Image* mask) {
  if (!test.consistent() || !reference.consistent() || (mask && !mask->consistent()))
    return fail(ErrorCode::internal, "compare: image with inconsistent pixel storage");
  if (test.empty() || reference.empty())
    return fail(ErrorCode::invalid_input, "compare: empty image");
  if (test.width != reference.width || test.height != reference.height) {
    return fail(ErrorCode::invalid_input,
                fmt::format("compare: sizes differ: test {}x{}, reference {}x{}", test.width,
                            test.height, reference.width, reference.height));
  }
  if (mask && (mask->width != reference.width || mask->height != reference.height)) {
    return fail(ErrorCode::invalid_input,
                fmt::format("compare: mask is {}x{}, images are {}x{}", mask->width,
                            mask->height, reference.width, reference.height));
  }
  const std::size_t n = reference.pixel_count();
  std::vector<std::uint8_t> selected(n, 1);
  if (mask) {
    for (std::size_t p = 0; p < n; ++p) {
      const float* m = &mask->rgb[3 * p];
      selected[p] = (m[0] > 0.5f || m[1] > 0.5f || m[2] > 0.5f) ? 1 : 0;
    }
  }

  ImageDiff diff;
  double sq = 0, rel = 0, lum_test = 0, lum_ref = 0, log_lum_ref = 0, max_abs = 0;
  std::int64_t count = 0;
  for (std::size_t p = 0; p < n; ++p) {
    if (!selected[p]) continue;
    ++count;
    const float* a = &test.rgb[3 * p];
    const float* b = &reference.rgb[3 * p];
    for (int k = 0; k < 3; ++k) {
      const double d = static_cast<double>(a[k]) - b[k];
      sq += d * d;
      rel += d * d / (static_cast<double>(b[k]) * b[k] + kRelMseEpsilon);
      max_abs = std::max(max_abs, std::abs(d));
      if (std::isnan(d)) max_abs = d;
    }
    const double lb = brightness(Rgb{b[0], b[1], b[2]});
    lum_test += brightness(Rgb{a[0], a[1], a[2]});
    lum_ref += lb;
    log_lum_ref += std::log(1e-6 + std::max(lb, 0.0));
  }
  if (count == 0) return fail(ErrorCode::invalid_input, "compare: the mask selects no pixel");
  const double values = 3.0 * static_cast<double>(count);
  diff.pixels = count;
  diff.rmse = std::sqrt(sq / values);
  diff.relmse = rel / values;
  diff.max_abs_error = max_abs;
  if (lum_ref != 0) {
    diff.mean_bias_luminance = (lum_test - lum_ref) / lum_ref;
  } else {
    diff.mean_bias_luminance =
        lum_test == 0 ? 0.0 : std::copysign(std::numeric_limits<double>::infinity(), lum_test);
  }

  // SSIM on display luminance, one mapping for both images (keyed to the reference).
  const double log_average = std::exp(log_lum_ref / static_cast<double>(count));
  const double scale = log_average > 1e-5 ? 0.18 / log_average : 1.0;
  const auto display = [&](const Image& image) {
    cv::Mat m(image.height, image.width, CV_64F);
    for (int r = 0; r < image.height; ++r) {
      double* row = m.ptr<double>(r);
      for (int c = 0; c < image.width; ++c) {
        const std::size_t p = static_cast<std::size_t>(r) * static_cast<std::size_t>(image.width) +
                              static_cast<std::size_t>(c);
        const float* px = &image.rgb[3 * p];
        double l = scale * brightness(Rgb{px[0], px[1], px[2]});
        if (!(l > 0)) l = 0;  // negative and NaN
        if (std::isinf(l)) l = 1e30;
        row[c] = srgb_encode(static_cast<float>(l / (1 + l)));
      }
    }
    return m;
  };
  try {
    diff.ssim = mean_ssim(display(test), display(reference), selected);
  } catch (const cv::Exception& e) {
    return fail(ErrorCode::internal, fmt::format("compare: OpenCV failed: {}", e.what()));
  } catch (const std::exception& e) {
    return fail(ErrorCode::internal, fmt::format("compare: {}", e.what()));
  }
  return diff;
}

std::string to_json(const ImageDiff& diff) {
  const auto number = [](double v) -> nlohmann::json {
    if (std::isfinite(v)) return v;
    return nullptr;
  };
  nlohmann::json j;
  j["rmse"] = number(diff.rmse);
  j["relmse"] = number(diff.relmse);
  j["mean_bias_luminance"] = number(diff.mean_bias_luminance);
  j["ssim"] = number(diff.ssim);
  j["max_abs_error"] = number(diff.max_abs_error);
  j["pixels"] = diff.pixels;
  return j.dump();
}

}  // namespace rod
