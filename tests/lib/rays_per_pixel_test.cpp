// Rays per pixel: the rounding keeps the ideal total; importance combines as documented;
// adaptive sampling meets its budget and follows noise and importance.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <numeric>
#include <random>

#include "rod/guidance/adaptive_sampling.h"
#include "rod/guidance/importance.h"
#include "rod/guidance/rays_per_pixel.h"

namespace rod {
namespace {

TEST(RaysPerPixel, RoundingKeepsTheTotalAndTheBounds) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0, 1);
  for (auto [w, h] : {std::pair{37, 23}, std::pair{256, 256}, std::pair{1, 1}}) {
    ScalarMap importance(w, h);
    for (float& v : importance.values) v = u(rng);
    const RaysPerPixel rays = rays_per_pixel(importance, 1, 5);
    double ideal = 0;
    for (float v : importance.values) ideal += 1.0 + 4.0 * v;
    EXPECT_LE(std::abs(double(rays.total()) - ideal), 1.0) << w << "x" << h;
    for (auto c : rays.counts) {
      ASSERT_GE(c, 1);
      ASSERT_LE(c, 5);
    }
  }
  // Local means follow the importance: a 0.25 region gets 2 rays on average.
  ScalarMap quarter(64, 64, 0.25f);
  const RaysPerPixel r = rays_per_pixel(quarter, 1, 5);
  EXPECT_EQ(r.total(), 64 * 64 * 2);
}

TEST(Importance, ModesCombineAndNormalise) {
  ScalarMap s(4, 1), t(4, 1);
  s.values = {0.0f, 0.5f, 1.0f, 0.2f};
  t.values = {1.0f, 0.0f, 0.0f, 0.2f};
  const ScalarMap none = importance_map(4, 1, s, t, {ImportanceMode::none});
  for (float v : none.values) EXPECT_EQ(v, 1.0f);
  EXPECT_EQ(importance_map(4, 1, s, t, {ImportanceMode::saliency}).values, s.values);
  EXPECT_EQ(importance_map(4, 1, s, t, {ImportanceMode::task}).values, t.values);
  // 0.75 t + 0.25 s = {0.75, 0.125, 0.25, 0.2}, max 0.75 -> divided by it.
  const ScalarMap c = importance_map(4, 1, s, t, {ImportanceMode::combined, 0.75f, 0.25f});
  const float expected[] = {1.0f, 0.125f / 0.75f, 0.25f / 0.75f, 0.2f / 0.75f};
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(c.values[std::size_t(i)], expected[i], 1e-6);
  EXPECT_TRUE(parse_importance_mode("combined"));
  EXPECT_FALSE(parse_importance_mode("salient"));
}

/// A first pass of 2 rays per pixel over a w x h image of brightness 1, whose left half
/// has per-ray standard deviation `noisy` and right half `quiet`.
struct FirstPass {
  Image image;
  ScalarMap variance;
  RaysPerPixel rays;
};
FirstPass first_pass(int w, int h, float noisy, float quiet) {
  FirstPass f{Image(w, h, Rgb(1.0f)), ScalarMap(w, h), RaysPerPixel{w, h, std::vector<std::uint16_t>(std::size_t(w) * h, 2)}};
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const float sigma = i < w / 2 ? noisy : quiet;
      f.variance.at(i, j) = sigma * sigma / 2;  // variance of the mean of 2 rays
    }
  return f;
}

/// The second pass's rays for a budget of `rpp` rays per pixel of both passes, with no
/// cap worth the name; the totals must meet the budget to within one ray.
RaysPerPixel spend(const FirstPass& f, const ScalarMap& importance, int rpp) {
  AdaptiveSettings a;
  a.budget = std::int64_t(f.image.width) * f.image.height * rpp;
  a.max_rays = 1000;
  RaysPerPixel extra = adaptive_extra_rays(f.image, f.variance, ScalarMap{}, f.rays, importance, a);
  EXPECT_LE(std::abs(double(f.rays.total() + extra.total()) - double(a.budget)), 1.0);
  return extra;
}

/// Rays of both passes in columns 0..23 over those in 40..63 (away from the middle, which
/// the 5 x 5 windows mix), for a first pass of `first` rays everywhere.
double left_over_right(const RaysPerPixel& extra, int first) {
  double left = 0, right = 0;
  for (int j = 0; j < extra.height; ++j) {
    for (int i = 0; i < 24; ++i) left += first + extra.counts[std::size_t(j) * std::size_t(extra.width) + std::size_t(i)];
    for (int i = 40; i < 64; ++i) right += first + extra.counts[std::size_t(j) * std::size_t(extra.width) + std::size_t(i)];
  }
  return left / right;
}

TEST(AdaptiveSampling, SpendsTheBudgetInProportionToNoise) {
  const int w = 64, h = 32;
  FirstPass f = first_pass(w, h, 0.4f, 0.1f);
  const RaysPerPixel extra = spend(f, ScalarMap(w, h, 1.0f), 5);
  // Totals n proportional to sigma: the noisy half's n is 4x the quiet half's.
  EXPECT_NEAR(left_over_right(extra, 2), 4.0, 0.1);
}

TEST(AdaptiveSampling, ImportanceTiltsRaysTowardsWhereTheViewerLooks) {
  const int w = 64, h = 32;
  FirstPass f = first_pass(w, h, 0.3f, 0.3f);  // equal noise everywhere
  ScalarMap importance(w, h, 0.0f);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w / 2; ++i) importance.at(i, j) = 1.0f;
  AdaptiveSettings a;
  a.budget = std::int64_t(w) * h * 4;
  a.max_rays = 1000;
  a.importance_floor = 0.25f;
  const RaysPerPixel extra = adaptive_extra_rays(f.image, f.variance, ScalarMap{}, f.rays, importance, a);
  // n proportional to sqrt(weight): sqrt(1) / sqrt(0.25) = 2 (the floor's pixels), where
  // every total stays above the first pass's 2 rays (budget 4 per pixel: 16/3 and 8/3).
  EXPECT_NEAR(left_over_right(extra, 2), 2.0, 0.05);
  // The default floor, 0: the unimportant half keeps its first pass's rays, and the
  // important half takes the whole budget (2 + 4 rays a pixel there).
  a.importance_floor = AdaptiveSettings{}.importance_floor;
  ASSERT_EQ(a.importance_floor, 0.0f);
  const RaysPerPixel only = adaptive_extra_rays(f.image, f.variance, ScalarMap{}, f.rays, importance, a);
  for (int j = 0; j < h; ++j)
    for (int i = w / 2; i < w; ++i) ASSERT_EQ(only.counts[std::size_t(j) * w + i], 0) << i << "," << j;
  EXPECT_NEAR(left_over_right(only, 2), 3.0, 0.05);
  // An importance of 0 everywhere is no importance: the budget is spent as if every
  // pixel were important, not left unspent.
  EXPECT_EQ(adaptive_extra_rays(f.image, f.variance, ScalarMap{}, f.rays, ScalarMap(w, h, 0.0f), a).counts,
            adaptive_extra_rays(f.image, f.variance, ScalarMap{}, f.rays, ScalarMap(w, h, 1.0f), a).counts);
  // No budget beyond the first pass: no extra rays.
  a.budget = f.rays.total();
  EXPECT_EQ(adaptive_extra_rays(f.image, f.variance, ScalarMap{}, f.rays, importance, a).total(), 0);
}

TEST(AdaptiveSampling, RaysFollowNoiseOverTheSquareRootOfWhatARayCosts) {
  const int w = 64, h = 32;
  FirstPass f = first_pass(w, h, 0.3f, 0.3f);  // equal noise everywhere
  ScalarMap cost(w, h, 1.0f);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w / 2; ++i) cost.at(i, j) = 4.0f;  // the left half's rays trace 4 rays each
  AdaptiveSettings a;
  a.budget = std::int64_t(w) * h * 4;
  a.max_rays = 1000;
  const ScalarMap importance(w, h, 1.0f);
  // n proportional to 1 / sqrt(c): the right half gets twice the left's (8/3 and 16/3 a
  // pixel, both above the first pass's 2), and the budget is still met in rays.
  const RaysPerPixel extra = adaptive_extra_rays(f.image, f.variance, cost, f.rays, importance, a);
  EXPECT_NEAR(left_over_right(extra, 2), 0.5, 0.02);
  EXPECT_LE(std::abs(double(f.rays.total() + extra.total()) - double(a.budget)), 1.0);
  // A cost under one ray (a pixel outside a fisheye's circle traces none) counts as one:
  // 0 on the left and 1 on the right are equal costs.
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w / 2; ++i) cost.at(i, j) = 0.0f;
  EXPECT_NEAR(left_over_right(adaptive_extra_rays(f.image, f.variance, cost, f.rays, importance, a), 2), 1.0, 0.02);
  // Garbage as a worker might send it (a NaN, infinities, a negative cost, a huge one) in
  // four pixels of the 4 : 1 map touches only their 5 x 5 windows: every other pixel gets
  // the rays it gets without them, to within the one ray that the rounding moves.
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) cost.at(i, j) = i < w / 2 ? 4.0f : 1.0f;
  const RaysPerPixel clean = adaptive_extra_rays(f.image, f.variance, cost, f.rays, importance, a);
  const int bad[][2] = {{10, 5}, {20, 25}, {45, 10}, {55, 20}};
  cost.at(10, 5) = std::numeric_limits<float>::quiet_NaN();
  cost.at(20, 25) = -std::numeric_limits<float>::infinity();
  cost.at(45, 10) = -5.0f;
  cost.at(55, 20) = 1e30f;
  const RaysPerPixel dirty = adaptive_extra_rays(f.image, f.variance, cost, f.rays, importance, a);
  int compared = 0;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      bool near = false;
      for (const auto& b : bad) near = near || (std::abs(i - b[0]) <= 2 && std::abs(j - b[1]) <= 2);
      if (near) continue;
      const std::size_t p = std::size_t(j) * w + i;
      ASSERT_LE(std::abs(int(dirty.counts[p]) - int(clean.counts[p])), 1) << i << "," << j;
      ++compared;
    }
  EXPECT_EQ(compared, w * h - 4 * 25);  // the four windows lie apart, inside the image
  EXPECT_NEAR(left_over_right(dirty, 2), 0.5, 0.02);
}

TEST(AdaptiveSampling, NoiseOverTwentyDecadesNextToSilenceStillGetsTheBudget) {
  // A box filter's running sums leave values a rounding error below 0 beside large ones;
  // the square root of one was NaN, and a NaN score made the whole second pass empty
  // (found on the colonnade at 500 x 500).
  const int w = 64, h = 64;
  FirstPass f = first_pass(w, h, 0.0f, 0.0f);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  for (float& v : f.variance.values) v = u(rng) < 0.3f ? std::pow(10.0f, 10.0f + 20.0f * u(rng)) : 0.0f;
  const RaysPerPixel extra = spend(f, ScalarMap(w, h, 1.0f), 3);
}

/// A first pass of one ray per pixel: the renderer's variance is 0 there (no spread of one
/// ray), and the image holds the rays' values themselves.
FirstPass one_ray_pass(int w, int h) {
  return FirstPass{Image(w, h, Rgb(1.0f)), ScalarMap(w, h, 0.0f),
                   RaysPerPixel{w, h, std::vector<std::uint16_t>(std::size_t(w) * h, 1)}};
}

TEST(AdaptiveSampling, OneRayPixelsTakeTheirNoiseFromTheirNeighbours) {
  // Left half: rays of mean 1 and standard deviation 0.4; right half 0.1. The 5 x 5
  // spread of the values estimates each half's sigma, so n follows it 4 : 1 as with
  // two-ray pixels' own variances.
  const int w = 64, h = 64;
  FirstPass f = one_ray_pass(w, h);
  std::mt19937 rng(11);
  std::normal_distribution<float> g(0, 1);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) f.image.set(i, j, Rgb(1.0f + (i < w / 2 ? 0.4f : 0.1f) * g(rng)));
  const RaysPerPixel extra = spend(f, ScalarMap(w, h, 1.0f), 5);
  // sqrt of a 25-sample variance is biased low by about 1 %, alike in both halves.
  EXPECT_NEAR(left_over_right(extra, 1), 4.0, 0.2);
}

TEST(AdaptiveSampling, OneRayPixelsOfANoiselessEdgeGetTheRaysNearTheEdge) {
  // No noise: 0.2 left of column 30, 1 from it. Only pixels whose 5 x 5 window holds both
  // sides (columns 28..31) have a spread; everything else keeps its one ray.
  const int w = 64, h = 16;
  FirstPass f = one_ray_pass(w, h);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) f.image.set(i, j, Rgb(i < 30 ? 0.2f : 1.0f));
  const RaysPerPixel extra = spend(f, ScalarMap(w, h, 1.0f), 2);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const auto c = extra.counts[std::size_t(j) * w + i];
      if (i < 28 || i > 31) EXPECT_EQ(c, 0) << "pixel " << i << "," << j;
      else EXPECT_GT(c, 0) << "pixel " << i << "," << j;
    }
}

TEST(AdaptiveSampling, CapsPixelsAtMaxRays) {
  const int w = 16, h = 16;
  FirstPass f = first_pass(w, h, 1.0f, 0.0f);  // only the left half is noisy
  ScalarMap importance(w, h, 1.0f);
  AdaptiveSettings a;
  a.budget = std::int64_t(w) * h * 10;
  a.max_rays = 6;
  const RaysPerPixel extra = adaptive_extra_rays(f.image, f.variance, ScalarMap{}, f.rays, importance, a);
  for (auto c : extra.counts) ASSERT_LE(2 + c, 6);
}

}  // namespace
}  // namespace rod
