// plastic2, metal2 and trans2 (Ward's anisotropic Gaussian, aniso.c) and ashik2
// (Ashikhmin-Shirley, ashikhmin.c) in a scene: the
// orientation their functions give, made perpendicular to the normal; malformed ones
// refused with file:line; and their direct light against rtrace at floor points.
#include <gtest/gtest.h>


#include <filesystem>
#include <sstream>

#include "rod/scene/radiance_parser.h"
#include "rod/scene/scene.h"
#include "light_probes.h"
#include "scene_builder.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

/// The material shown at the top of a unit sphere of `type` with `reals` and `strings`.
Material shown_at_top(const std::string& type, const std::vector<double>& reals,
                      const std::vector<std::string>& strings) {
  test::SceneWriter w;
  const int m = w.add(-1, type, "brushed", reals, strings);
  w.add(m, "sphere", "ball", {0, 0, 0, 1});
  auto scene = Scene::build(w.description);
  EXPECT_TRUE(scene) << scene.error().message;
  if (!scene) return {};
  SurfaceHit hit;
  const Ray ray{{0, 0, 5}, {0, 0, -1}};
  EXPECT_TRUE((*scene)->intersect(ray, hit));
  Material scratch;
  return (*scene)->shade((*scene)->materials()[hit.material], hit, ray.dir, hit.t, scratch);
}

// u from the functions, then v = n x u and u = v x n: at the top (n = +z) the vector
// (1, 0, 1) becomes u = +x. Along the normal there is no orientation: aniso.c's
// fallback, any perpendicular u and both roughnesses their root mean square.
TEST(Anisotropic, TheOrientationIsMadePerpendicularToTheNormal) {
  const Material m = shown_at_top("plastic2", {0.5, 0.5, 0.5, 0.1, 0.05, 0.2}, {"1", "0", "1", "."});
  EXPECT_EQ(m.kind, MaterialKind::plastic);
  EXPECT_NEAR(m.aniso_u.x, 1, 1e-6);
  EXPECT_NEAR(m.aniso_v.y, 1, 1e-6);
  EXPECT_FLOAT_EQ(m.roughness, 0.05f);
  EXPECT_FLOAT_EQ(m.roughness_v, 0.2f);
  // With -rz 90 the functions' vector turns with their frame: +x becomes +y.
  const Material turned = shown_at_top("metal2", {0.5, 0.5, 0.5, 0.9, 0.05, 0.2}, {"1", "0", "0", ".", "-rz", "90"});
  EXPECT_EQ(turned.kind, MaterialKind::metal);
  EXPECT_NEAR(std::fabs(turned.aniso_u.y), 1, 1e-6);
  const Material along = shown_at_top("plastic2", {0.5, 0.5, 0.5, 0.1, 0.05, 0.2}, {"0", "0", "1", "."});
  EXPECT_NEAR(dot(along.aniso_u, Vec3f{0, 0, 1}), 0, 1e-6);
  EXPECT_NEAR(dot(along.aniso_v, Vec3f{0, 0, 1}), 0, 1e-6);
  EXPECT_NEAR(along.roughness, std::sqrt(0.5 * (0.05 * 0.05 + 0.2 * 0.2)), 1e-6);
  EXPECT_FLOAT_EQ(along.roughness_v, along.roughness);
  // ashik2: its powers' harmonic mean where the orientation fails (ashikhmin.c).
  const Material as = shown_at_top("ashik2", {0.3, 0.3, 0.3, 0.1, 0.1, 0.1, 100, 10}, {"0", "0", "1", "."});
  EXPECT_TRUE(as.ashikhmin);
  EXPECT_NEAR(as.roughness, 2 / (1 / (100 + 1e-5) + 1 / (10 + 1e-5)), 1e-3);
  EXPECT_FLOAT_EQ(as.specular_color.g, 0.1f);
  const Material t = shown_at_top("trans2", {0.5, 0.5, 0.5, 0.05, 0.1, 0.2, 0.5, 0.3}, {"1", "0", "0", "."});
  EXPECT_EQ(t.kind, MaterialKind::trans);
  EXPECT_FLOAT_EQ(t.transmissivity, 0.5f);
  EXPECT_FLOAT_EQ(t.transmitted_specular, 0.3f);
}

// The function file is found on the search path like a pattern's: u along y from it.
TEST(Anisotropic, TheOrientationComesFromItsFunctionFile) {
  const fs::path dir = test::temp_dir("AnisoFile");
  test::write_text(dir / "brush.cal", "ux = 0; uy = 1; uz = 0;\n");
  test::write_text(dir / "scene.rad", "void plastic2 brushed\n4 ux uy uz brush.cal\n0\n6 .5 .5 .5 .1 .05 .2\n"
                                      "brushed sphere ball\n0\n0\n4 0 0 0 1\n");
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  SurfaceHit hit;
  const Ray ray{{0, 0, 5}, {0, 0, -1}};
  ASSERT_TRUE(scene->intersect(ray, hit));
  Material scratch;
  const Material& m = scene->shade(scene->materials()[hit.material], hit, ray.dir, hit.t, scratch);
  EXPECT_NEAR(std::fabs(m.aniso_u.y), 1, 1e-6);
}

TEST(Anisotropic, MalformedOnesAreRefusedWithFileAndLine) {
  const struct {
    const char* text;
    const char* message;
  } cases[] = {
      {"void plastic2 b\n4 1 0 0 .\n0\n6 .5 .5 .5 .1 0 .2\n", "test.rad:1: plastic2 \"b\": roughness 0 0.2 too small"},
      {"void metal2 b\n4 1 0 0 .\n0\n5 .5 .5 .5 .1 .2\n", "test.rad:1: metal2 \"b\": 5 real arguments, expected 6"},
      {"void trans2 b\n4 1 0 0 .\n0\n6 .5 .5 .5 .1 .1 .2\n", "test.rad:1: trans2 \"b\": 6 real arguments, expected 8"},
      {"void plastic2 b\n3 1 0 0\n0\n6 .5 .5 .5 .1 .1 .2\n", "test.rad:1: plastic2 \"b\": 3 string arguments"},
      {"void plastic2 b\n4 1 0 0 none.cal\n0\n6 .5 .5 .5 .1 .1 .2\n", "test.rad:1: plastic2 \"b\": function file \"none.cal\" not found"},
      {"void ashik2 b\n4 1 0 0 .\n0\n8 .3 .3 .3 .1 .1 .1 -1 10\n", "test.rad:1: ashik2 \"b\": powers -1 10 out of range"},
      {"void ashik2 b\n4 1 0 0 .\n0\n6 .3 .3 .3 .1 .1 .1\n", "test.rad:1: ashik2 \"b\": 6 real arguments, expected 8"},
  };
  for (const auto& c : cases) test::expect_build_refused(c.text, c.message);
}

// Direct light on an anisotropic floor, seen from a camera at (0, -3, 2) or, through
// trans2, from below at (0, -3, -2): rtrace -ab 0 -st 1 (no specular rays: the lobes by
// the direct computation alone) against ic's direct light at 49 floor points around the
// highlight, u along x, along (1, 1, 0) and along y; ashik2 along x and (1, 1, 0): all
// 294 within 0.3 % when written.
// The lamp is a small sphere (radius 0.015, 1.5 above): with one of 0.05 the peak through
// trans2 differed by 3.4 %, as RoD splits such a sphere into pieces and Radiance takes its
// centre with the lobe widened by its solid angle.
TEST(AnisotropicPeer, DirectLightMatchesRtrace) {
  const std::string bin = test::radiance_bin_dir("rtrace").string();
  if (bin.empty()) GTEST_SKIP() << "Radiance's rtrace not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const struct {
    const char* name;
    const char* material;
    double eye_z;
  } cases[] = {
      {"plastic2, u along x", "void plastic2 floor_mat\n4 1 0 0 .\n0\n6 .5 .4 .3 .2 .05 .25\n", 2},
      {"metal2, u along (1, 1, 0)", "void metal2 floor_mat\n4 1 1 0 .\n0\n6 .8 .6 .4 .9 .25 .06\n", 2},
      {"plastic2, u along y", "void plastic2 floor_mat\n4 0 1 0 .\n0\n6 .5 .5 .5 .1 .04 .12\n", 2},
      {"trans2 from below", "void trans2 floor_mat\n4 1 0 0 .\n0\n8 .6 .6 .6 .04 .06 .2 .6 .8\n", -2},
      {"ashik2, u along x", "void ashik2 floor_mat\n4 1 0 0 .\n0\n8 .3 .25 .2 .2 .15 .1 800 40\n", 2},
      {"ashik2, u along (1, 1, 0)", "void ashik2 floor_mat\n4 1 1 0 .\n0\n8 .2 .2 .2 .05 .05 .05 30 300\n", 2},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const fs::path dir = test::temp_dir("AnisoPeer");
    const test::LampFloorProbe probe =
        test::lamp_floor_probe(bin, dir, c.material, c.eye_z, "-ab 0 -st 1 -dj 0 -ds .02 -dt 0 -dc 1");
    ASSERT_NE(probe.scene, nullptr);
    std::istringstream in(probe.rtrace);
    double peak = 0;
    std::vector<std::pair<double, double>> pairs;
    for (const Ray& ray : probe.rays) {
      double r = 0, g = 0, b = 0;
      ASSERT_TRUE(in >> r >> g >> b) << "rtrace gave: " << probe.rtrace;
      IcSettings s = test::ic_direct_settings();
      s.specular_threshold = 1;  // no specular rays: the lobes by the direct computation alone
      const double ours = test::ic_trace(*probe.scene, ray, s).g;
      pairs.emplace_back(ours, g);
      peak = std::max(peak, g);
    }
    for (const auto& [ours, theirs] : pairs) EXPECT_NEAR(ours, theirs, 0.01 * theirs + 0.001 * peak);
    const auto [lo, hi] = std::minmax_element(pairs.begin(), pairs.end(),
                                              [](const auto& a, const auto& b) { return a.second < b.second; });
    EXPECT_GT(hi->second, 3 * lo->second);  // the points span the highlight and its tails
  }
}

}  // namespace
}  // namespace rod
