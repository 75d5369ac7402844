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
  // and still local (a pixel's noise is like its neighbours'). A pixel of one ray has no
  // variance of its own: its neighbourhood's spread stands for it, the 5 x 5 variance of
  // the pixels' values. In a flat region that is the per-ray noise; across an edge, the
  // spread a pixel's own rays would have where they straddle it. Its mean is likewise
  // the neighbourhood's, since one ray's value may be 0 (a blocked shadow ray).
  cv::Mat sigma2(h, w, CV_32F), value(h, w, CV_32F);
  double mean_luminance = 0;
  bool single = false;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const std::size_t p = std::size_t(j) * std::size_t(w) + std::size_t(i);
      const float v = variance.values[p] * float(first_rays.counts[p]);  // per-ray variance
      sigma2.at<float>(j, i) = std::isfinite(v) ? std::max(0.0f, v) : 0.0f;
      const float b = std::max(0.0f, brightness(first.at(i, j)));
      value.at<float>(j, i) = std::isfinite(b) ? b : 0.0f;
      mean_luminance += value.at<float>(j, i);
      single = single || first_rays.counts[p] == 1;
    }
  cv::blur(sigma2, sigma2, cv::Size(5, 5), cv::Point(-1, -1), cv::BORDER_REPLICATE);
  cv::Mat local_mean, local_spread;
  if (single) {
    cv::Mat square;
    cv::multiply(value, value, square);
    cv::blur(value, local_mean, cv::Size(5, 5), cv::Point(-1, -1), cv::BORDER_REPLICATE);
    cv::blur(square, local_spread, cv::Size(5, 5), cv::Point(-1, -1), cv::BORDER_REPLICATE);
    local_spread -= local_mean.mul(local_mean);
  }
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
      const bool one = first_rays.counts[p] == 1;
      const double mu = one ? double(local_mean.at<float>(j, i)) : double(value.at<float>(j, i));
      // The box filter's running sums can leave a value a rounding error below 0.
      const double s2 = one ? local_spread.at<float>(j, i) : sigma2.at<float>(j, i);
      const double sigma = std::sqrt(std::max(0.0, s2));
      score[p] = std::sqrt(weight) * sigma / (mu + eps);
    }

  // Water-filling: total(lambda) = sum clamp(lambda * score, first, max) grows with
  // lambda; bisect for the lambda whose total is the budget, to within a quarter of a
  // ray (the rounding below keeps the total only to within one ray anyway: more
  // digits of lambda cost a pass over the image each and change no pixel's count).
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
    double t_hi = total_for(hi_l);
    while (t_hi < budget) t_hi = total_for(hi_l *= 2);
    for (int it = 0; it < 100 && lo_l < hi_l && t_hi - budget > 0.25; ++it) {
      const double mid = 0.5 * (lo_l + hi_l);
      const double t = total_for(mid);
      if (t < budget) lo_l = mid;
      else hi_l = mid, t_hi = t;
    }
    for (std::size_t p = 0; p < n; ++p) {
      const double f = first_rays.counts[p];
      extra.values[p] = float(std::clamp(hi_l * score[p], f, double(std::max<double>(hi, f))) - f);
    }
  }
  return round_rays(extra, 0, kMaxRaysPerPixel);
}

}  // namespace rod
