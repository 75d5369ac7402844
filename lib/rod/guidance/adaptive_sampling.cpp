#include "rod/guidance/adaptive_sampling.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "rod/math/vec.h"

namespace rod {

RaysPerPixel adaptive_extra_rays(const Image& first, const ScalarMap& variance,
                                 const RaysPerPixel& first_rays, const ScalarMap& importance,
                                 const AdaptiveSettings& settings) {
  const int w = first.width, h = first.height;
  ROD_CHECK(variance.width == w && variance.height == h);
  ROD_CHECK(first_rays.width == w && first_rays.height == h);
  ROD_CHECK(importance.width == w && importance.height == h);
  const std::size_t n = first.pixel_count();

  // A variance from two or three rays is itself very noisy; its 5 x 5 mean is steadier
  // and still local (a pixel's noise is like its neighbours').
  cv::Mat sigma2(h, w, CV_32F);
  double mean_luminance = 0;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const std::size_t p = std::size_t(j) * std::size_t(w) + std::size_t(i);
      const float v = variance.values[p] * float(first_rays.counts[p]);  // per-ray variance
      sigma2.at<float>(j, i) = std::isfinite(v) ? std::max(0.0f, v) : 0.0f;
      mean_luminance += std::max(0.0f, brightness(first.at(i, j)));
    }
  cv::blur(sigma2, sigma2, cv::Size(5, 5), cv::Point(-1, -1), cv::BORDER_REPLICATE);
  mean_luminance /= double(std::max<std::size_t>(1, n));
  // eps keeps black pixels from taking the whole budget: noise is judged relative to the
  // pixel's brightness, but never to less than 5 % of the image's mean.
  const double eps = 0.05 * mean_luminance + 1e-12;

  std::vector<double> score(n);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const std::size_t p = std::size_t(j) * std::size_t(w) + std::size_t(i);
      const double weight = settings.importance_floor +
                            (1.0 - settings.importance_floor) * std::clamp(double(importance.values[p]), 0.0, 1.0);
      const double mu = std::max(0.0, double(brightness(first.at(i, j))));
      // The box filter's running sums can leave a value a rounding error below 0.
      const double sigma = std::sqrt(std::max(0.0, double(sigma2.at<float>(j, i))));
      score[p] = std::sqrt(weight) * sigma / (mu + eps);
    }

  // Water-filling: total(lambda) = sum clamp(lambda * score, first, max) grows with
  // lambda; bisect for the lambda whose total is the budget.
  const int hi = std::clamp(settings.max_rays, 0, kMaxRaysPerPixel);
  auto total_for = [&](double lambda) {
    double t = 0;
    for (std::size_t p = 0; p < n; ++p)
      t += std::clamp(lambda * score[p], double(first_rays.counts[p]), double(std::max<int>(hi, first_rays.counts[p])));
    return t;
  };
  ScalarMap extra(w, h, 0.0f);
  const double budget = double(settings.budget);
  if (budget > double(first_rays.total()) && total_for(1e300) > double(first_rays.total())) {
    double lo_l = 0, hi_l = 1;
    if (total_for(1e300) <= budget) lo_l = hi_l = 1e300;  // every pixel at its cap
    while (total_for(hi_l) < budget) hi_l *= 2;
    for (int it = 0; it < 100 && lo_l < hi_l; ++it) {
      const double mid = 0.5 * (lo_l + hi_l);
      (total_for(mid) < budget ? lo_l : hi_l) = mid;
    }
    for (std::size_t p = 0; p < n; ++p) {
      const double f = first_rays.counts[p];
      extra.values[p] = float(std::clamp(hi_l * score[p], f, double(std::max<double>(hi, f))) - f);
    }
  }
  return round_rays(extra, 0, kMaxRaysPerPixel);
}

}  // namespace rod
