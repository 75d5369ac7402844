// Radiance's spotlight: a light whose output is cut to a cone about its aim, and whose
// direct light falls off as if it came from its focus, the aim vector's length behind it
// (reference manual; srcsupp.c's makespot() and spotout(), source.c's srcvalue()). Both
// integrators against a quadrature of that definition, and `ic` against rtrace.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "rod/render/ic_integrator.h"
#include "rod/render/path_integrator.h"
#include "rod/scene/scene.h"
#include "rod/scene/scene_loader.h"
#include "radiance_binary_writer.h"
#include "light_probes.h"
#include "scene_builder.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

constexpr double kLe = 100, kRho = 0.5, kHeight = 2, kHalfSide = 0.05, kAngle = 60;

/// A square spotlight of side 0.1 at height 2 facing down, aimed at `aim` (its length the
/// focus), with a full cone angle of 60 degrees, over a grey floor.
SceneDescription spot_over_floor(const Vec3d& aim, double angle = kAngle) {
  test::SceneWriter w;
  const int spot = w.add(-1, "spotlight", "spot", {kLe, kLe, kLe, angle, aim.x, aim.y, aim.z});
  const double h = kHalfSide, z = kHeight;
  w.add(spot, "polygon", "lamp", {-h, -h, z, -h, h, z, h, h, z, h, -h, z});  // counter-clockwise from below
  const int grey = w.add(-1, "plastic", "grey", {kRho, kRho, kRho, 0, 0});
  w.add(grey, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
  return w.description;
}

/// The definition integrated over the lamp (400 x 400 midpoints): the irradiance at floor
/// point p from the points of the lamp whose direction to p lies within the cone, each
/// weighted by (d / (d + focus))^2.
double spot_irradiance(const Vec3d& p, const Vec3d& aim, double angle = kAngle) {
  const int n = 400;
  const double cos_half = std::cos(angle * kPiD / 360), focus = length(aim), side = 2 * kHalfSide;
  const Vec3d a = aim / focus;
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const Vec3d x{-kHalfSide + side * (i + 0.5) / n, -kHalfSide + side * (j + 0.5) / n, kHeight};
      const Vec3d out = p - x;  // from the lamp towards p
      const double d = length(out);
      if (dot(a, out / d) < cos_half) continue;
      const double cos_p = kHeight / d, cos_l = kHeight / d;
      const double fall = d / (d + focus);
      sum += kLe * cos_p * cos_l / (d * d) * fall * fall;
    }
  }
  return sum * side * side / (double(n) * n);
}

using test::ic_direct;

std::pair<double, double> path_estimate(const Scene& scene, const Ray& ray, int n) {
  return test::path_estimate(scene, ray, n, 3);
}

/// A camera ray down onto the floor at (x, 0, 0), from beside it.
Ray onto_floor(double x) { return Ray{Vec3f{float(x), -0.3f, 0.3f}, normalize(Vec3f{0, 0.3f, -0.3f})}; }

// The cone's half angle is 30 degrees: from 2 m up it reaches 1.155 m out. Points at 0 and
// 0.8 m get the lamp's light less the focus's fall-off (a focus of 0.5 m at 2 m: 0.64),
// a point at 1.4 m none, by next-event estimation and by bounces alike.
TEST(Spotlight, PathLightsItsConeAndFallsOffWithItsFocus) {
  const Vec3d aim{0, 0, -0.5};
  auto scene = Scene::build(spot_over_floor(aim));
  ASSERT_TRUE(scene) << scene.error().message;
  ASSERT_EQ((*scene)->lights().size(), 1u);
  for (const double x : {0.0, 0.8}) {
    SCOPED_TRACE(testing::Message() << "x " << x);
    const double expected = kRho / kPiD * spot_irradiance({x, 0, 0}, aim);
    const auto [mean, err] = path_estimate(**scene, onto_floor(x), 20000);
    EXPECT_NEAR(mean, expected, 4.5 * err + 1e-5 * expected) << "stderr " << err;
    // Without the fall-off it would be 1 / 0.64 as bright: far outside the noise.
    EXPECT_GT(std::fabs(mean - expected / 0.64), 20 * err);
  }
  EXPECT_EQ(path_estimate(**scene, onto_floor(1.4), 2000).first, 0.0);
}

// `ic`'s direct light, Radiance's pieces tested one by one, against the same quadrature.
TEST(Spotlight, IcDirectLightIsTheConesWithTheFocusFallOff) {
  for (const Vec3d aim : {Vec3d{0, 0, -0.5}, Vec3d{0, 0, -2}, Vec3d{0.3, 0, -1}}) {
    auto scene = Scene::build(spot_over_floor(aim));
    ASSERT_TRUE(scene) << scene.error().message;
    for (const double x : {0.0, 0.8, 1.4}) {
      SCOPED_TRACE(testing::Message() << "aim " << aim.x << " " << aim.z << " x " << x);
      const double expected = kRho / kPiD * spot_irradiance({x, 0, 0}, aim);
      EXPECT_NEAR(ic_direct(**scene, onto_floor(x)).g, expected, 2e-3 * expected + 1e-9);
    }
  }
}

// A spherical spotlight aimed sideways and down: its fall-off counts from the sphere's
// centre for both of path's strategies, so path's floor matches ic's (which matches
// rtrace, below) within the noise and ic's centre rule.
TEST(Spotlight, PathMatchesIcUnderASphericalSpotlight) {
  test::SceneWriter w;
  const int bulb = w.add(-1, "spotlight", "bulb", {20, 20, 20, 90, -1, 0, -1});
  w.add(bulb, "sphere", "ball", {3, 0, 1.5, 0.05});
  const int grey = w.add(-1, "plastic", "grey", {kRho, kRho, kRho, 0, 0});
  w.add(grey, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  for (const double x : {1.2, 2.2, 2.9}) {
    SCOPED_TRACE(testing::Message() << "x " << x);
    const double expected = ic_direct(**scene, onto_floor(x)).g;
    ASSERT_GT(expected, 0);
    const auto [mean, err] = path_estimate(**scene, onto_floor(x), 20000);
    EXPECT_NEAR(mean, expected, 4.5 * err + 2e-3 * expected) << "stderr " << err;
  }
  EXPECT_EQ(path_estimate(**scene, onto_floor(4.0), 2000).first, 0.0);  // behind its cone
}

// A ray that meets the lamp from inside the cone sees its radiance whole (no fall-off:
// m_light() applies none), from outside it sees black; the same for both integrators.
TEST(Spotlight, TheLampIsSeenOnlyFromInsideItsCone) {
  auto scene = Scene::build(spot_over_floor({0, 0, -3}));
  ASSERT_TRUE(scene) << scene.error().message;
  const Ray inside{{0.2f, 0, 1}, normalize(Vec3f{-0.2f, 0, 1})};     // 11 degrees off the aim
  const Ray outside{{1.5f, 0, 1}, normalize(Vec3f{-1.5f, 0, 1})};    // 56 degrees off
  PathSettings settings;
  RayCounters counters;
  Sampler s(1, 0, 0, 0);
  EXPECT_FLOAT_EQ(trace_path(**scene, inside, s, settings, counters).g, float(kLe));
  EXPECT_FLOAT_EQ(trace_path(**scene, outside, s, settings, counters).g, 0.0f);
  EXPECT_FLOAT_EQ(ic_direct(**scene, inside).g, float(kLe));
  EXPECT_FLOAT_EQ(ic_direct(**scene, outside).g, 0.0f);
}

// A cone wholly behind the lamp's front lights nothing: not sampled as a light, with a
// warning; one that straddles the front is. (Radiance's checkspot() warns "invalid
// spotlight direction" by a test of its own that differs at the horizon: RoD decides by
// the geometry, which gives no light behind the surface either way.)
TEST(Spotlight, AConeBehindTheSourcesFrontIsNotALight) {
  auto behind = Scene::build(spot_over_floor({0, 0, 1}));
  ASSERT_TRUE(behind) << behind.error().message;
  EXPECT_TRUE((*behind)->lights().empty());
  EXPECT_EQ(ic_direct(**behind, onto_floor(0)).g, 0.0f);
  auto sideways = Scene::build(spot_over_floor({1, 0, 0}, 120));
  ASSERT_TRUE(sideways) << sideways.error().message;
  EXPECT_EQ((*sideways)->lights().size(), 1u);
  EXPECT_GT(ic_direct(**sideways, onto_floor(1.4)).g, 0.0f);
}

// Bad arguments name the object: an angle of 0, an aim of 0, a wrong count.
TEST(Spotlight, BadArgumentsAreRefusedWithTheObjectsPlace) {
  for (const auto& [reals, message] : std::vector<std::pair<std::vector<double>, std::string>>{
           {{1, 1, 1, 0, 0, 0, -1}, "spotlight angle must be > 0 degrees"},
           {{1, 1, 1, 30, 0, 0, 0}, "spotlight direction must be non-zero"},
           {{1, 1, 1, 30, 0, 0, NAN}, "spotlight direction must be non-zero"},
           {{1, 1, 1}, "3 real arguments, expected 7"}}) {
    test::SceneWriter w;
    const int spot = w.add(-1, "spotlight", "spot", reals);
    w.add(spot, "polygon", "lamp", {0, 0, 1, 0, 1, 1, 1, 1, 1});
    auto scene = Scene::build(w.description);
    ASSERT_FALSE(scene) << message;
    EXPECT_NE(scene.error().message.find("test.rad:1"), std::string::npos) << scene.error().message;
    EXPECT_NE(scene.error().message.find(message), std::string::npos) << scene.error().message;
  }
}

// In an instanced octree the cone turns with the placement: a lamp aimed along the file's
// -z, its octree turned by -ry 90, is aimed along the world's -x.
TEST(Spotlight, InAnInstanceTheConeTurnsWithThePlacement) {
  const fs::path dir = test::temp_dir("SpotlightInstance");
  std::vector<RadObject> v(2);
  v[0].modifier = -1;
  v[0].modifier_name = "void";
  v[0].type = "spotlight";
  v[0].name = "spot";
  v[0].reals = {5, 5, 5, 40, 0, 0, -1};
  v[1].modifier = 0;
  v[1].modifier_name = "spot";
  v[1].type = "polygon";
  v[1].name = "lamp";
  v[1].reals = {-0.1, -0.1, 0, -0.1, 0.1, 0, 0.1, 0.1, 0, 0.1, -0.1, 0};  // facing -z
  std::ofstream(dir / "lamp.oct", std::ios::binary) << test::RadianceBinaryWriter::octree_file(v);
  test::write_text(dir / "scene.rad", "void instance it\n3 lamp.oct -ry 90\n0\n0\n");
  const std::unique_ptr<Scene> loaded = test::scene_in(dir);
  ASSERT_NE(loaded, nullptr);
  const auto* scene = &loaded;  // used as the Expected<unique_ptr> the other tests hold
  PathSettings settings;
  RayCounters counters;
  Sampler s(1, 0, 0, 0);
  // -ry 90 takes the file's -z to the world's -x: the lamp faces -x.
  EXPECT_FLOAT_EQ(trace_path(**scene, Ray{{-2, 0, 0}, {1, 0, 0}}, s, settings, counters).g, 5.0f);
  EXPECT_FLOAT_EQ(trace_path(**scene, Ray{{-2, 0, 1.9f}, normalize(Vec3f{2, 0, -1.9f})}, s, settings, counters).g,
                  0.0f);  // 44 degrees off the aim
}

// rtrace -I -ab 0 against `ic` at floor points, for a polygon spotlight aimed off the
// vertical and a spherical one aimed sideways (its focus sqrt 2 m).
TEST(SpotlightPeer, IrradianceMatchesRtrace) {
  const std::string bin = test::radiance_bin_dir("rtrace").string();
  if (bin.empty()) GTEST_SKIP() << "Radiance's rtrace not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const fs::path dir = test::temp_dir("SpotlightPeer");
  const std::string text =
      "void spotlight spot\n0\n0\n7 100 100 100 60 0.3 0 -1\n"
      "spot polygon lamp\n0\n0\n12 -.05 -.05 2 -.05 .05 2 .05 .05 2 .05 -.05 2\n"
      "void spotlight bulb\n0\n0\n7 20 20 20 90 -1 0 -1\n"
      "bulb sphere ball\n0\n0\n4 3 0 1.5 .05\n"
      "void plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
      "grey polygon floor\n0\n0\n12 -50 -50 0 50 -50 0 50 50 0 -50 50 0\n";
  test::write_text(dir / "scene.rad", text);
  const std::vector<double> xs{-0.5, 0.0, 0.6, 1.2, 1.7, 2.2, 2.9, 3.5};
  std::string points;
  for (double x : xs) points += fmt::format("{} 0 0 0 0 1\n", x);
  const std::string out = test::rtrace_direct_irradiance(bin, dir, "scene.rad", points);
  std::istringstream in(out);
  const std::unique_ptr<Scene> loaded = test::scene_in(dir);
  ASSERT_NE(loaded, nullptr);
  const auto* scene = &loaded;  // used as the Expected<unique_ptr> the other tests hold
  int lit = 0;
  for (double x : xs) {
    double r = 0, g = 0, b = 0;
    ASSERT_TRUE(in >> r >> g >> b) << "rtrace gave: " << out;
    const double ours = ic_direct(**scene, onto_floor(x)).g * kPiD / kRho;
    SCOPED_TRACE(testing::Message() << "x " << x);
    EXPECT_NEAR(ours, g, 0.01 * g + 1e-6);
    lit += g > 0;
  }
  EXPECT_GE(lit, 4);                  // both cones reach the floor
  EXPECT_LT(lit, int(xs.size()));     // and some points lie outside both
}

}  // namespace
}  // namespace rod
