// Rings (discs and annuli) and cylinders as light sources, sampled by next-event
// estimation in `path` and split into pieces by `ic`, as Radiance samples them
// (srcsupp.c's rsetsrc(), cylsetsrc()): against closed forms, a quadrature of the emitting
// surface, and rtrace.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "rod/render/ic_integrator.h"
#include "rod/render/path_integrator.h"
#include "rod/scene/scene.h"
#include "rod/scene/scene_loader.h"
#include "light_probes.h"
#include "scene_builder.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

constexpr double kLe = 20, kRho = 0.5;

/// `lamp` (a ring or a cylinder of `light`) over a grey floor.
SceneDescription lamp_over_floor(const std::string& type, const std::vector<double>& reals) {
  test::SceneWriter w;
  const int lamp = w.add(-1, "light", "lamp_light", {kLe, kLe, kLe});
  w.add(lamp, type, "lamp", reals);
  const int grey = w.add(-1, "plastic", "grey", {kRho, kRho, kRho, 0, 0});
  w.add(grey, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
  return w.description;
}

/// Irradiance at floor point p (normal +z) from a Lambertian emitter of radiance kLe: the
/// sum over `points` (each standing for `area` of the surface, with its unit normal) of
/// L cos cos / d^2, the points that face away counting nothing.
double irradiance(const Vec3d& p, const std::vector<std::pair<Vec3d, Vec3d>>& points, double area) {
  double sum = 0;
  for (const auto& [x, n] : points) {
    const Vec3d to = x - p;
    const double d = length(to);
    const double cos_p = to.z / d, cos_l = -dot(to, n) / d;
    if (cos_p > 0 && cos_l > 0) sum += kLe * cos_p * cos_l / (d * d);
  }
  return sum * area;
}

/// A horizontal ring at height h facing down, radii ri..ro, as 800 x 800 points of equal area.
double ring_irradiance(const Vec3d& p, double h, double ri, double ro) {
  std::vector<std::pair<Vec3d, Vec3d>> points;
  const int n = 800;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double r = std::sqrt(ri * ri + (i + 0.5) / n * (ro * ro - ri * ri)), phi = 2 * kPiD * (j + 0.5) / n;
      points.push_back({{r * std::cos(phi), r * std::sin(phi), h}, {0, 0, -1}});
    }
  return irradiance(p, points, kPiD * (ro * ro - ri * ri) / (double(n) * n));
}

/// A cylinder along x from x0 to x1 at height h, radius r, as 1000 x 400 points.
double cylinder_irradiance(const Vec3d& p, double x0, double x1, double h, double r) {
  std::vector<std::pair<Vec3d, Vec3d>> points;
  const int nx = 1000, na = 400;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < na; ++j) {
      const double a = 2 * kPiD * (j + 0.5) / na;
      const Vec3d n{0, std::cos(a), std::sin(a)};
      points.push_back({Vec3d{x0 + (x1 - x0) * (i + 0.5) / nx, 0, h} + n * r, n});
    }
  return irradiance(p, points, 2 * kPiD * r * (x1 - x0) / (double(nx) * na));
}

using test::ic_direct;

std::pair<double, double> path_estimate(const Scene& scene, const Ray& ray, int n) {
  return test::path_estimate(scene, ray, n, 5);
}

Ray onto_floor(double x, double y = 0) {
  return Ray{Vec3f{float(x), float(y) - 0.3f, 0.3f}, normalize(Vec3f{0, 0.3f, -0.3f})};
}

// The quadrature itself, on the axis of a disc and an annulus: pi L (ro^2 / (h^2 + ro^2) -
// ri^2 / (h^2 + ri^2)).
TEST(QuadricLight, TheRingQuadratureMatchesTheClosedFormOnTheAxis) {
  const auto on_axis = [](double h, double ri, double ro) {
    return kPiD * kLe * (ro * ro / (h * h + ro * ro) - ri * ri / (h * h + ri * ri));
  };
  EXPECT_NEAR(ring_irradiance({0, 0, 0}, 1.5, 0, 0.3), on_axis(1.5, 0, 0.3), 1e-5 * on_axis(1.5, 0, 0.3));
  EXPECT_NEAR(ring_irradiance({0, 0, 0}, 0.5, 0.2, 0.6), on_axis(0.5, 0.2, 0.6), 1e-5 * on_axis(0.5, 0.2, 0.6));
}

// A disc and an annulus facing down: path's floor is the quadrature's under them and
// beside them; a ring is one light, found by next-event estimation and by bounces alike.
TEST(QuadricLight, PathLightsTheFloorUnderARingAsItsAreaSays) {
  for (const auto& [ri, ro, h] : std::vector<std::tuple<double, double, double>>{{0, 0.3, 1.5}, {0.2, 0.6, 0.5}}) {
    auto scene = Scene::build(lamp_over_floor("ring", {0, 0, h, 0, 0, -1, ri, ro}));
    ASSERT_TRUE(scene) << scene.error().message;
    ASSERT_EQ((*scene)->lights().size(), 1u);
    EXPECT_EQ((*scene)->lights()[0].shape, LightShape::disc);
    for (const double x : {0.0, 0.4, 1.5}) {
      SCOPED_TRACE(testing::Message() << "ring " << ri << ".." << ro << " at " << h << ", x " << x);
      const double expected = kRho / kPiD * ring_irradiance({x, 0, 0}, h, ri, ro);
      const auto [mean, err] = path_estimate(**scene, onto_floor(x), 20000);
      EXPECT_NEAR(mean, expected, 4.5 * err + 1e-4 * expected) << "stderr " << err;
    }
  }
}

// A fluorescent tube (a cylinder of light 1.2 m long, 2 cm across, 1 m up): path's floor
// is the quadrature's under it, beside it and past its end.
TEST(QuadricLight, PathLightsTheFloorUnderACylinderAsItsAreaSays) {
  auto scene = Scene::build(lamp_over_floor("cylinder", {-0.6, 0, 1, 0.6, 0, 1, 0.02}));
  ASSERT_TRUE(scene) << scene.error().message;
  ASSERT_EQ((*scene)->lights().size(), 1u);
  EXPECT_EQ((*scene)->lights()[0].shape, LightShape::cylinder);
  for (const auto& [x, y] : std::vector<std::pair<double, double>>{{0, 0}, {0.3, 0.8}, {1.2, 0.2}}) {
    SCOPED_TRACE(testing::Message() << "x " << x << " y " << y);
    const double expected = kRho / kPiD * cylinder_irradiance({x, y, 0}, -0.6, 0.6, 1, 0.02);
    const auto [mean, err] = path_estimate(**scene, onto_floor(x, y), 20000);
    EXPECT_NEAR(mean, expected, 4.5 * err + 1e-4 * expected) << "stderr " << err;
  }
}

// `ic`'s pieces against the quadrature, at -ds .02. A disc's or annulus's equal-area
// parts: the midpoint rule's error, within 0.5 %, but 1 % right under an annulus 0.5 m
// away, where 64 parts (Radiance's most too) are 0.13 m wide. A cylinder's segments (their
// solid angle from the angular width and length, the ends' ellipses added): within 2 %
// where the tube is seen more than about 20 degrees off its axis, 10 % nearer end-on.
TEST(QuadricLight, IcDirectLightFromRingsAndCylindersIsTheQuadratures) {
  for (const auto& [ri, ro, h] : std::vector<std::tuple<double, double, double>>{{0, 0.3, 1.5}, {0.2, 0.6, 0.5}}) {
    auto scene = Scene::build(lamp_over_floor("ring", {0, 0, h, 0, 0, -1, ri, ro}));
    ASSERT_TRUE(scene) << scene.error().message;
    for (const double x : {0.0, 0.4, 1.5}) {
      SCOPED_TRACE(testing::Message() << "ring " << ri << ".." << ro << " at " << h << ", x " << x);
      const double expected = kRho / kPiD * ring_irradiance({x, 0, 0}, h, ri, ro);
      const double tolerance = ri > 0 && x == 0.4 ? 0.01 : 5e-3;
      EXPECT_NEAR(ic_direct(**scene, onto_floor(x)).g, expected, tolerance * expected);
    }
  }
  for (const double h : {0.1, 1.0}) {
    auto scene = Scene::build(lamp_over_floor("cylinder", {-0.6, 0, h, 0.6, 0, h, 0.02}));
    ASSERT_TRUE(scene) << scene.error().message;
    for (const auto& [x, y, tolerance] : std::vector<std::tuple<double, double, double>>{
             {0, 0, 0.02}, {0.3, 0.8, 0.02}, {1.2, 0.2, 0.02}, {0.8, 0, 0.1}, {2, 0.05, 0.1}}) {
      SCOPED_TRACE(testing::Message() << "cylinder at " << h << ", x " << x << " y " << y);
      const double expected = kRho / kPiD * cylinder_irradiance({x, y, 0}, -0.6, 0.6, h, 0.02);
      EXPECT_NEAR(ic_direct(**scene, onto_floor(x, y)).g, expected, tolerance * expected);
    }
  }
}

// Before, a ring reached `ic` only through ambient rays: a floor with -ab 0 under a ring
// was black. Now the camera sees the ring's light, once: with -ab 1 an ambient ray that
// meets the ring adds nothing (the floor is the only other surface, and black).
TEST(QuadricLight, IcCountsARingsLightOnceAsADirectSource) {
  test::SceneWriter w;
  const int lamp = w.add(-1, "light", "lamp_light", {kLe, kLe, kLe});
  w.add(lamp, "ring", "lamp", {0, 0, 1, 0, 0, -1, 0, 0.3});
  const int grey = w.add(-1, "plastic", "grey", {kRho, kRho, kRho, 0, 0});
  w.add(grey, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  const double expected = kRho / kPiD * ring_irradiance({0.5, 0, 0}, 1, 0, 0.3);
  IcSettings s;
  s.direct.sampling = 0.02f;
  s.direct.threshold = 0;
  s.ambient_bounces = 1;
  IrradianceCache cache((*scene)->bounds_min(), (*scene)->bounds_max(), cache_settings_for(**scene, s));
  RayCounters rays;
  IcCounters counters;
  Sampler sampler(1, 0, 0, 0);
  const double with_bounce = trace_ic(IcContext{**scene, s, cache, nullptr}, onto_floor(0.5), sampler, rays, counters).g;
  EXPECT_NEAR(with_bounce, expected, 5e-3 * expected);
}

// A glow of negative radius "will never contribute to scene illumination" (reference
// manual): the camera sees it, the floor under it stays black for both integrators, with
// ambient bounces too; one of radius 0 lights the floor through bounces only in `ic`
// (never shadow-tested), as much as the closed form says.
TEST(Glow, ANegativeRadiusGlowIsSeenAndLightsNothing) {
  for (const double radius : {-1.0, 0.0}) {
    SCOPED_TRACE(testing::Message() << "radius " << radius);
    test::SceneWriter w;
    const int glow = w.add(-1, "glow", "bulb_glow", {kLe, kLe, kLe, radius});
    w.add(glow, "sphere", "bulb", {0, 0, 1, 0.2});
    const int grey = w.add(-1, "plastic", "grey", {kRho, kRho, kRho, 0, 0});
    w.add(grey, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
    auto scene = Scene::build(w.description);
    ASSERT_TRUE(scene) << scene.error().message;
    EXPECT_EQ((*scene)->lights().size(), radius < 0 ? 0u : 1u);
    PathSettings settings;
    RayCounters counters;
    Sampler s(1, 0, 0, 0);
    EXPECT_FLOAT_EQ(trace_path(**scene, Ray{{0, 0, 3}, {0, 0, -1}}, s, settings, counters).g, float(kLe));
    const auto [path_floor, err] = path_estimate(**scene, onto_floor(0.5), 4000);
    IcSettings ic;
    ic.ambient_bounces = 1;
    ic.accuracy = 0;  // no cache: one fresh hemisphere of -ad rays
    ic.divisions = 2048;
    IrradianceCache cache((*scene)->bounds_min(), (*scene)->bounds_max(), cache_settings_for(**scene, ic));
    IcCounters ic_counters;
    const double ic_floor = trace_ic(IcContext{**scene, ic, cache, nullptr}, onto_floor(0.5), s, counters, ic_counters).g;
    if (radius < 0) {
      EXPECT_EQ(path_floor, 0.0);
      EXPECT_EQ(ic_floor, 0.0);
    } else {
      // A sphere wholly above the floor: E = pi L (r / d)^2 cos(theta), d and theta of its
      // centre, 0.5 m beside and 1 m above the point. path finds it by next-event
      // estimation, ic by its ambient rays alone (a glow of radius 0 is no direct source).
      const double d2 = 1.25, cos_theta = 1 / std::sqrt(d2);
      const double expected = kRho / kPiD * kPiD * kLe * 0.04 / d2 * cos_theta;
      EXPECT_NEAR(path_floor, expected, 4.5 * err + 1e-4 * expected) << "stderr " << err;
      EXPECT_NEAR(ic_floor, expected, 0.1 * expected);  // 2048 ambient rays, about 3 % of them on the bulb
    }
  }
}

// rtrace -I -ab 0 against `ic` at floor points under a ring, an annulus's neighbour disc
// and a cylinder: Radiance samples all three as sources.
TEST(QuadricLightPeer, IrradianceMatchesRtrace) {
  const std::string bin = test::radiance_bin_dir("rtrace").string();
  if (bin.empty()) GTEST_SKIP() << "Radiance's rtrace not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const fs::path dir = test::temp_dir("QuadricLightPeer");
  const std::string text =
      "void light bright\n0\n0\n3 20 20 20\n"
      "bright ring disc\n0\n0\n8 0 0 1.5 0 0 -1 0 .3\n"
      "bright cylinder tube\n0\n0\n7 2 -.6 1 2 .6 1 .02\n"
      "void plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
      "grey polygon floor\n0\n0\n12 -50 -50 0 50 -50 0 50 50 0 -50 50 0\n";
  test::write_text(dir / "scene.rad", text);
  const std::vector<std::pair<double, double>> at{{0, 0}, {0.5, 0.2}, {1.2, 0}, {2, 0}, {2.5, 0.5}, {3.5, 1}};
  std::string points;
  for (const auto& [x, y] : at) points += fmt::format("{} {} 0 0 0 1\n", x, y);
  const std::string out = test::rtrace_direct_irradiance(bin, dir, "scene.rad", points);
  std::istringstream in(out);
  const std::unique_ptr<Scene> loaded = test::scene_in(dir);
  ASSERT_NE(loaded, nullptr);
  const auto* scene = &loaded;  // used as the Expected<unique_ptr> the other tests hold
  for (const auto& [x, y] : at) {
    double r = 0, g = 0, b = 0;
    ASSERT_TRUE(in >> r >> g >> b) << "rtrace gave: " << out;
    const double ours = ic_direct(**scene, onto_floor(x, y)).g * kPiD / kRho;
    SCOPED_TRACE(testing::Message() << "x " << x << " y " << y);
    EXPECT_NEAR(ours, g, 0.02 * g);
  }
}

}  // namespace
}  // namespace rod
