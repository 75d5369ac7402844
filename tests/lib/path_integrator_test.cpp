// The path tracer against closed forms: furnace, uniform sky, Lambert's polygon formula.
#include <gtest/gtest.h>

#include <cmath>

#include "rod/render/path_integrator.h"
#include "rod/scene/scene.h"
#include "closed_forms.h"
#include "scene_builder.h"

namespace rod {
namespace {

struct Estimate {
  double mean = 0;
  double stderr_mean = 0;
};

/// Mean and standard error of the luminance-weighted channel average of n paths.
Estimate estimate(const Scene& scene, const Ray& ray, int n, PathSettings settings = {}) {
  double sum = 0, sum2 = 0;
  RayCounters counters;
  for (int k = 0; k < n; ++k) {
    Sampler s(7, 0, 12345, std::uint32_t(k));
    const double v = trace_path(scene, ray, s, settings, counters).average();
    sum += v;
    sum2 += v * v;
  }
  const double mean = sum / n;
  const double var = std::max(0.0, sum2 / n - mean * mean);
  return {mean, std::sqrt(var / n)};
}

/// |estimate - expected| within 4.5 standard errors (a false alarm in ~1 of 150,000 runs;
/// the seeds are fixed, so a pass is repeatable) plus float round-off.
void expect_within_noise(const Estimate& e, double expected) {
  EXPECT_NEAR(e.mean, expected, 4.5 * e.stderr_mean + 1e-5 * std::fabs(expected))
      << "stderr " << e.stderr_mean;
}

PathSettings unbounded() {
  PathSettings s;
  s.max_reflections = 0;
  s.min_weight = 0.05f;
  return s;
}

// A sphere of `trans` (diffuse reflectance c(1-t), diffuse transmittance c t) under a
// uniform environment Le: each wall point transmits c t Le inward, and the interior
// interreflects it: L = c t Le / (1 - c (1 - t)) everywhere inside (an integrating sphere).
TEST(PathIntegrator, FurnaceSphereMatchesClosedForm) {
  test::SceneWriter w;
  const double le = 2.0, c = 0.8, t = 0.5;
  const int sky = w.add(-1, "glow", "sky", {le, le, le, 0});
  w.add(sky, "source", "everywhere", {0, 0, 1, 360});
  const int wall = w.add(-1, "trans", "wall", {c, c, c, 0, 0, t, 0});
  w.add(wall, "sphere", "shell", {0, 0, 0, 1});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  const double expected = c * t * le / (1 - c * (1 - t));
  for (const Vec3f dir : {Vec3f{0, 0, 1}, Vec3f{1, 0, 0}, normalize(Vec3f{1, -2, 0.5f})}) {
    const Ray ray{Vec3f{0.1f, 0.2f, -0.3f}, dir};
    expect_within_noise(estimate(**scene, ray, 40000, unbounded()), expected);
  }
}

// The same with an emitter of zero transmission except through a small part: a plain
// diffuse sphere that is lit by nothing stays black (no energy created).
TEST(PathIntegrator, ClosedDiffuseSphereWithoutLightIsBlack) {
  test::SceneWriter w;
  const int sky = w.add(-1, "glow", "sky", {1, 1, 1, 0});
  w.add(sky, "source", "everywhere", {0, 0, 1, 360});
  const int wall = w.add(-1, "plastic", "wall", {0.9, 0.9, 0.9, 0, 0});
  w.add(wall, "sphere", "shell", {0, 0, 0, 1});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene);
  const auto e = estimate(**scene, Ray{{0, 0, 0}, {0, 1, 0}}, 2000, unbounded());
  EXPECT_EQ(e.mean, 0.0);
}

// A diffuse plane under a uniform sky of radiance L receives E = pi L and so reflects
// rho L, whichever way it is viewed; for a full (360 degree) and an upper (180) sky.
TEST(PathIntegrator, DiffusePlaneUnderUniformSkyReflectsRhoL) {
  for (const double angle : {360.0, 180.0}) {
    test::SceneWriter w;
    const double sky_l = 1.5, rho = 0.6;
    const int sky = w.add(-1, "glow", "sky", {sky_l, sky_l, sky_l, 0});
    w.add(sky, "source", "sky_dome", {0, 0, 1, angle});
    const int grey = w.add(-1, "plastic", "grey", {rho, rho, rho, 0, 0});
    w.add(grey, "polygon", "ground", {-10, -10, 0, 10, -10, 0, 10, 10, 0, -10, 10, 0});
    auto scene = Scene::build(w.description);
    ASSERT_TRUE(scene) << scene.error().message;
    const Ray ray{{0, -1, 1}, normalize(Vec3f{0, 1, -1})};
    SCOPED_TRACE(angle);
    expect_within_noise(estimate(**scene, ray, 20000), rho * sky_l);
  }
}

/// A light polygon of radiance `le` with corners `corners` over a 100 m diffuse floor of
/// reflectance `rho` at z = 0.
test::SceneWriter light_over_floor(const std::vector<Vec3d>& corners, double le, double rho) {
  test::SceneWriter w;
  const int lamp = w.add(-1, "light", "lamp", {le, le, le});
  std::vector<double> reals;
  for (const auto& v : corners) reals.insert(reals.end(), {v.x, v.y, v.z});
  w.add(lamp, "polygon", "panel", reals);
  const int floor_m = w.add(-1, "plastic", "floor_paint", {rho, rho, rho, 0, 0});
  w.add(floor_m, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
  return w;
}

// A small square light above an infinite-like diffuse floor: the floor's radiance is
// rho E / pi with E from Lambert's formula, at several heights (inverse square) and offsets.
TEST(PathIntegrator, SmallAreaLightFollowsLambertsFormula) {
  const double le = 50, rho = 0.5, half = 0.05;
  for (const double h : {0.5, 1.0, 2.0}) {
    // Facing down: counter-clockwise seen from below.
    const std::vector<Vec3d> square = {{-half, -half, h}, {-half, half, h}, {half, half, h}, {half, -half, h}};
    auto scene = Scene::build(light_over_floor(square, le, rho).description);
    ASSERT_TRUE(scene) << scene.error().message;
    for (const double x : {0.0, 0.7}) {
      const Vec3d p{x, 0, 0};
      const double e = test::lambert_polygon_irradiance(square, p, {0, 0, 1}, le);
      const Ray ray{Vec3f{float(x), -0.3f, 0.3f}, normalize(Vec3f{0, 0.3f, -0.3f})};
      SCOPED_TRACE(testing::Message() << "h " << h << " x " << x);
      expect_within_noise(estimate(**scene, ray, 20000), rho * e / kPiD);
    }
  }
  // The closed form itself falls off as the inverse square for a small light.
  const double e1 = test::lambert_polygon_irradiance({{-0.01, -0.01, 1}, {-0.01, 0.01, 1}, {0.01, 0.01, 1}, {0.01, -0.01, 1}},
                                               {0, 0, 0}, {0, 0, 1}, 1);
  const double e2 = test::lambert_polygon_irradiance({{-0.01, -0.01, 2}, {-0.01, 0.01, 2}, {0.01, 0.01, 2}, {0.01, -0.01, 2}},
                                               {0, 0, 0}, {0, 0, 1}, 1);
  EXPECT_NEAR(e1 / e2, 4.0, 1e-3);
}

// A large slanted parallelogram source close to the floor, one light sampled uniformly
// over its area (both its triangles stand for it when a bounce meets it): the floor's
// radiance is Lambert's, at points under it and beside it.
TEST(PathIntegrator, ParallelogramLightFollowsLambertsFormula) {
  const double le = 5, rho = 0.5;
  // Corners a, b, c, d with d = a + c - b; facing down (counter-clockwise from below).
  const std::vector<Vec3d> quad = {{-0.6, -0.3, 0.6}, {-0.2, 0.5, 0.5}, {0.8, 0.4, 0.7}, {0.4, -0.4, 0.8}};
  auto scene = Scene::build(light_over_floor(quad, le, rho).description);
  ASSERT_TRUE(scene) << scene.error().message;
  ASSERT_EQ((*scene)->lights().size(), 1u);
  ASSERT_EQ((*scene)->lights()[0].shape, LightShape::parallelogram);
  for (const double x : {0.0, 1.2}) {
    const Vec3d p{x, 0, 0};
    const double e = test::lambert_polygon_irradiance(quad, p, {0, 0, 1}, le);
    const Ray ray{Vec3f{float(x), -0.2f, 0.2f}, normalize(Vec3f{0, 0.2f, -0.2f})};
    SCOPED_TRACE(testing::Message() << "x " << x);
    expect_within_noise(estimate(**scene, ray, 20000), rho * e / kPiD);
  }
}

// A sphere light seen through next-event estimation and through BSDF sampling alike:
// the floor under a spherical source of radius r at height h gets E = pi L r^2 / h^2.
TEST(PathIntegrator, SphereLightIrradianceOnFloor) {
  test::SceneWriter w;
  const double le = 20, r = 0.1, h = 1.0, rho = 0.5;
  const int lamp = w.add(-1, "light", "bulb_light", {le, le, le});
  w.add(lamp, "sphere", "bulb", {0, 0, h, r});
  const int floor_m = w.add(-1, "plastic", "floor_paint", {rho, rho, rho, 0, 0});
  w.add(floor_m, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  const Ray ray{Vec3f{0, -0.3f, 0.3f}, normalize(Vec3f{0, 0.3f, -0.3f})};
  const double e = kPiD * le * r * r / (h * h);
  expect_within_noise(estimate(**scene, ray, 20000), rho * e / kPiD);
}

// A mirror in front of the camera shows the emitter behind the camera, times its
// reflectance; glass passes a light straight through with the thin-pane transmittance.
TEST(PathIntegrator, MirrorReflectsEmitter) {
  test::SceneWriter w;
  const int lamp = w.add(-1, "light", "wall_light", {3, 3, 3});
  w.add(lamp, "polygon", "glowing_wall", {-5, -1, -5, -5, -1, 5, 5, -1, 5, 5, -1, -5});
  const int silver = w.add(-1, "mirror", "silver", {0.8, 0.7, 0.6});
  // Its front (counter-clockwise) faces the camera, -y; the same plane turned over is
  // black from here, as m_mirror() makes a mirror's back.
  w.add(silver, "polygon", "mirror_plane", {-5, 1, -5, 5, 1, -5, 5, 1, 5, -5, 1, 5});
  w.add(silver, "polygon", "mirror_back", {-5, 2, -5, -5, 2, 5, 5, 2, 5, 5, 2, -5});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  RayCounters counters;
  Sampler s(1, 0, 0, 0);
  const Rgb c = trace_path(**scene, Ray{{0, 0, 0}, {0, 1, 0}}, s, {}, counters);
  EXPECT_NEAR(c.r, 3 * 0.8, 1e-5);
  EXPECT_NEAR(c.g, 3 * 0.7, 1e-5);
  EXPECT_NEAR(c.b, 3 * 0.6, 1e-5);
  const Rgb back = trace_path(**scene, Ray{{0, 1.5f, 0}, {0, 1, 0}}, s, {}, counters);
  EXPECT_EQ(back.max_component(), 0.0f);
}

// A small distant source (a sun of 2 degrees) straight above a diffuse floor, seen through
// a horizontal pane of thin glass: E = T L Omega with the pane's normal-incidence
// transmittance T = (1 - r) / (1 + r), r = ((n - 1)/(n + 1))^2, and Omega the sun's solid
// angle. Only next-event estimation through the glass can find such a small source.
TEST(PathIntegrator, SunThroughThinGlassReachesFloor) {
  test::SceneWriter w;
  const double sun_l = 1000, rho = 0.5, angle_deg = 2, n = 1.52;
  const int sun = w.add(-1, "light", "solar", {sun_l, sun_l, sun_l});
  w.add(sun, "source", "sun", {0, 0, 1, angle_deg});
  const int pane = w.add(-1, "glass", "clear", {1, 1, 1, n});
  // Small (0.2 m at 1 m height) so that the floor's own light reflected back by the pane
  // stays far below the noise (it subtends 0.04 sr: < 0.05% of E); a large pane adds
  // rho R_diffuse / (1 - ...) = 8% here, which the first version of this test measured.
  w.add(pane, "polygon", "window", {-0.1, -0.1, 1, 0.1, -0.1, 1, 0.1, 0.1, 1, -0.1, 0.1, 1});
  const int floor_m = w.add(-1, "plastic", "floor_paint", {rho, rho, rho, 0, 0});
  w.add(floor_m, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  const double r = std::pow((n - 1) / (n + 1), 2);
  const double omega = 2 * kPiD * (1 - std::cos(0.5 * angle_deg * kPiD / 180));
  // The cone's directions are not all at normal incidence: at most 1 degree off, which
  // changes T by less than 1e-6 and cos by 1.5e-4 (both inside the noise bound).
  const double e = (1 - r) / (1 + r) * sun_l * omega;
  const Ray ray{Vec3f{0, -0.3f, 0.3f}, normalize(Vec3f{0, 0.3f, -0.3f})};
  expect_within_noise(estimate(**scene, ray, 20000), rho * e / kPiD);
}

}  // namespace
}  // namespace rod
