#include "rod/guidance/adaptive_sampling.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "rod/math/vec.h"

namespace rod {

RaysPerPixel adaptive_extra_rays(const Image& first, const ScalarMap& variance, const ScalarMap& cost,
                                 const RaysPerPixel& first_rays, const ScalarMap& importance,
                                 const AdaptiveSettings& settings) {
  const int w = first.width, h = first.height;
  ROD_CHECK(variance.width == w && variance.height == h);
  ROD_CHECK(cost.empty() || (cost.width == w && cost.height == h));
  ROD_CHECK(first_rays.width == w && first_rays.height == h);
  ROD_CHECK(importance.width == w && importance.height == h);
  const std::size_t n = first.pixel_count();

  // A variance from two or three rays is itself very noisy; its 5 x 5 mean is steadier
  // and still local (a pixel's noise is like its neighbours'). A pixel of one ray has no
  // variance of its own: its neighbourhood's spread stands for it, the 5 x 5 variance of
  // the pixels' values. In a flat region that is the per-ray noise; across an edge, the
  // spread a pixel's own rays would have where they straddle it. Its mean is likewise
  // the neighbourhood's, since one ray's value may be 0 (a blocked shadow ray).
  // The values in double: a square of a float brightness past 1.8e19 would overflow.
  //
  // A ray's cost, like its noise, is its neighbourhood's: one sample's shadow and
  // specular rays vary from ray to ray. At least one ray (the camera's). A cost that is
  // not finite, or below 0 (a worker's garbage), counts as 0, and one above kMaxCost as
  // kMaxCost; both are cleaned before the box filter, whose running sums would carry one
  // bad value along its row.
  constexpr float kMaxCost = 1e6f;
  cv::Mat sigma2(h, w, CV_32F), value(h, w, CV_64F), ray_cost;
  if (!cost.empty()) ray_cost.create(h, w, CV_32F);
  double mean_luminance = 0;
  bool single = false;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const std::size_t p = std::size_t(j) * std::size_t(w) + std::size_t(i);
      const float v = variance.values[p] * float(first_rays.counts[p]);  // per-ray variance
      sigma2.at<float>(j, i) = std::isfinite(v) ? std::max(0.0f, v) : 0.0f;
      const float b = std::max(0.0f, brightness(first.at(i, j)));
      value.at<double>(j, i) = std::isfinite(b) ? b : 0.0;
      mean_luminance += value.at<double>(j, i);
      single = single || first_rays.counts[p] == 1;
      if (!ray_cost.empty()) {
        const float c = cost.values[p];
        ray_cost.at<float>(j, i) = std::isfinite(c) ? std::clamp(c, 0.0f, kMaxCost) : 0.0f;
      }
    }
  cv::blur(sigma2, sigma2, cv::Size(5, 5), cv::Point(-1, -1), cv::BORDER_REPLICATE);
  if (!ray_cost.empty()) cv::blur(ray_cost, ray_cost, cv::Size(5, 5), cv::Point(-1, -1), cv::BORDER_REFLECT_101);
  cv::Mat local_mean, local_spread;
  if (single) {
    // Reflected at the border, not replicated: a corner's window would hold its own value
    // 9 times of 25 and so understate its spread.
    cv::Mat square;
    cv::multiply(value, value, square);
    cv::blur(value, local_mean, cv::Size(5, 5), cv::Point(-1, -1), cv::BORDER_REFLECT_101);
    cv::blur(square, local_spread, cv::Size(5, 5), cv::Point(-1, -1), cv::BORDER_REFLECT_101);
    local_spread -= local_mean.mul(local_mean);
  }
  mean_luminance /= double(std::max<std::size_t>(1, n));
  // eps keeps black pixels from taking the whole budget: noise is judged relative to the
  // pixel's brightness, but never to less than 5 % of the image's mean.
  const double eps = 0.05 * mean_luminance + 1e-12;

  // Water-filling: total(lambda) = sum clamp(lambda * score, first, cap) grows with lambda,
  // piecewise linearly; find the lambda whose total is the budget, to within a quarter of
  // a ray (the rounding below keeps the total only to within one ray anyway). A pixel of
  // score 0, or capped at its first rays, keeps them whatever lambda is, so only the
  // others are summed; and false position on the bracket (the Illinois rule, so that one
  // end cannot stall) needs a handful of passes over them where bisection needed forty.
  const int hi = std::clamp(settings.max_rays, 0, kMaxRaysPerPixel);
  struct Live {
    double score, first, cap;
    std::size_t pixel;
  };
  std::vector<Live> live;
  double fixed = 0, all_capped = 0;
  // An importance of 0 everywhere (no task seen, a saliency too small or flat to find
  // anything) says nothing is more important than anything else: every pixel counts alike,
  // rather than none.
  const bool no_importance =
      std::none_of(importance.values.begin(), importance.values.end(), [](float v) { return v > 0; });
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const std::size_t p = std::size_t(j) * std::size_t(w) + std::size_t(i);
      const double weight =
          no_importance ? 1.0
                        : settings.importance_floor +
                              (1.0 - settings.importance_floor) * std::clamp(double(importance.values[p]), 0.0, 1.0);
      const bool one = first_rays.counts[p] == 1;
      const double mu = one ? local_mean.at<double>(j, i) : value.at<double>(j, i);
      // The box filter's running sums can leave a value a rounding error below 0.
      const double s2 = one ? local_spread.at<double>(j, i) : double(sigma2.at<float>(j, i));
      const double sigma = std::sqrt(std::max(0.0, s2));
      const double c = ray_cost.empty() ? 1.0 : std::max(1.0, double(ray_cost.at<float>(j, i)));
      const double score = std::sqrt(weight / c) * sigma / (mu + eps);
      const double f = first_rays.counts[p], cap = std::max<double>(hi, f);
      // A score that is not finite counts as 0, as a variance that is not finite does (above).
      if (std::isfinite(score) && score > 0 && cap > f) {
        live.push_back({score, f, cap, p});
        all_capped += cap;
      } else {
        fixed += f;
      }
    }
  all_capped += fixed;
  auto total_for = [&](double lambda) {
    double t = fixed;
    for (const Live& q : live) t += std::clamp(lambda * q.score, q.first, q.cap);
    return t;
  };
  ScalarMap extra(w, h, 0.0f);
  const double budget = double(settings.budget), first_total = double(first_rays.total());
  if (budget > first_total && all_capped > first_total) {
    double lambda = 1e300;  // every pixel at its cap
    if (all_capped > budget) {
      double score_sum = 0;
      for (const Live& q : live) score_sum += q.score;
      double lo = 0, t_lo = first_total, up = budget / score_sum, t_up = total_for(up);
      while (t_up < budget) lo = up, t_lo = t_up, t_up = total_for(up *= 2);
      double f_lo = t_lo - budget, f_up = t_up - budget;  // the Illinois rule halves these
      int kept = 0;                                        // which end stayed last: -1 lo, +1 up
      for (int it = 0; it < 100 && lo < up && t_up - budget > 0.25; ++it) {
        double m = lo - f_lo * (up - lo) / (f_up - f_lo);
        if (!(m > lo && m < up)) m = 0.5 * (lo + up);
        const double t = total_for(m);
        if (t < budget) {
          lo = m, t_lo = t, f_lo = t - budget;
          if (kept == -1) f_up *= 0.5;
          kept = -1;
        } else {
          up = m, t_up = t, f_up = t - budget;
          if (kept == 1) f_lo *= 0.5;
          kept = 1;
        }
      }
      lambda = up;
    }
    for (const Live& q : live) extra.values[q.pixel] = float(std::clamp(lambda * q.score, q.first, q.cap) - q.first);
  }
  return round_rays(extra, 0, kMaxRaysPerPixel);
}

}  // namespace rod
