// The materials whose scattering towards the light sources function files give, as
// m_brdf.c computes them: plasfunc, metfunc, transfunc, their data forms and BRTDfunc.
// Their direct light against closed forms and against rtrace, BRTDfunc's mirror and
// straight rays, the variables the functions see (NxP, RdotP, CrP, Idx ...), path's
// sampling of the function, and malformed ones refused with file:line.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <sstream>

#include "rod/render/path_integrator.h"
#include "rod/scene/radiance_parser.h"
#include "rod/scene/scene.h"
#include "light_probes.h"
#include "radiance_binary_writer.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;

// A sun of radiance L and solid angle w straight above (0, 0, 1), a floor of `material`,
// and the direct light a camera ray sees at the floor's origin from `eye`.
constexpr double kSun = 1000, kSunDegrees = 0.5;
const double kSunOmega = 2 * kPi * (1 - std::cos(kSunDegrees / 2 * kPi / 180));

std::unique_ptr<Scene> sunlit_floor(const fs::path& dir, const std::string& material, double sun_x = 0) {
  test::write_text(dir / "scene.rad",
                   fmt::format("void light sun_mat\n0\n0\n3 {0} {0} {0}\nsun_mat source sun\n0\n0\n4 {1} 0 1 {2}\n",
                               kSun, sun_x, kSunDegrees) +
                       material + "floor_mat polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
  return test::scene_in(dir);
}

Rgb seen_at_origin(const Scene& scene, const Vec3f& eye) {
  return test::ic_direct(scene, Ray{eye, normalize(Vec3f{0, 0, 0} - eye)});
}

// plasfunc: the diffuse part (1 - spec) colour / pi and spec times the function, which
// gets the light's direction: here f = 0.3 + 0.2 lz, lz = 1 for the sun overhead.
// metfunc colours the function's part, transfunc lights from behind with tspec.
TEST(BrdfFunction, DirectLightIsTheDiffusePartAndTheFunctionTimesItsCoefficient) {
  const fs::path dir = test::temp_dir("BrdfClosedForm");
  test::write_text(dir / "f.cal", "f(lx, ly, lz) = 0.3 + 0.2*lz;\n");
  const double e = kSun * kSunOmega;  // irradiance from the sun overhead
  {
    const auto scene = sunlit_floor(dir, "void plasfunc floor_mat\n2 f f.cal\n0\n4 .6 .5 .4 .25\n");
    ASSERT_NE(scene, nullptr);
    const Rgb v = seen_at_origin(*scene, {0, -1, 1});
    EXPECT_NEAR(v.g, e * (0.5 * 0.75 / kPi + 0.25 * 0.5), 2e-3 * v.g);
    EXPECT_NEAR(v.r, e * (0.6 * 0.75 / kPi + 0.25 * 0.5), 2e-3 * v.r);
  }
  {
    const auto scene = sunlit_floor(dir, "void metfunc floor_mat\n2 f f.cal\n0\n4 .6 .5 .4 .25\n");
    ASSERT_NE(scene, nullptr);
    const Rgb v = seen_at_origin(*scene, {0, -1, 1});
    EXPECT_NEAR(v.b, e * (0.4 * 0.75 / kPi + 0.4 * 0.25 * 0.5), 2e-3 * v.b);
  }
  {
    // transfunc: trans = .6 (1 - .2) = .48, tspec = .48 * .5; seen from below, the sun
    // is behind: f (lz = 1 in the frame of the normal, which the function does not
    // turn) times tspec times the colour, and the diffuse transmission.
    const auto scene = sunlit_floor(dir, "void transfunc floor_mat\n2 f f.cal\n0\n6 .6 .5 .4 .2 .6 .5\n");
    ASSERT_NE(scene, nullptr);
    const Rgb v = seen_at_origin(*scene, {0, -1, -1});
    const double trans = 0.6 * 0.8, tspec = trans * 0.5;
    EXPECT_NEAR(v.g, e * (0.5 * (trans - tspec) / kPi + 0.5 * tspec * 0.5), 2e-3 * v.g);
  }
}

// The irradiance cache's value (here -av 1 with -ab 0) is multiplied as m_brdf2()'s
// multambient() calls do: colour (1 - trans) on the ray's side, colour trans from the
// other, the specular parts counted as diffuse; BRTDfunc's by its diffuse parts.
TEST(BrdfFunction, TheAmbientValueIsMultipliedAsRadianceMultipliesIt) {
  const fs::path dir = test::temp_dir("BrdfAmbient");
  test::write_text(dir / "f.cal", "f(lx, ly, lz) = 1;\n");
  IcSettings s = test::ic_direct_settings();
  s.ambient_value = Rgb(1.0f);
  const struct {
    const char* material;
    double expected;
  } cases[] = {
      {"void plasfunc floor_mat\n2 f f.cal\n0\n4 .6 .5 .4 .25\n", 0.5},
      {"void metfunc floor_mat\n2 f f.cal\n0\n4 .6 .5 .4 .7\n", 0.5},
      {"void transfunc floor_mat\n2 f f.cal\n0\n6 .6 .5 .4 .2 .6 .5\n", 0.5},  // (1 - trans) + trans
      {"void BRTDfunc floor_mat\n10 .3 .3 .3 0 0 0 0 0 0 .\n0\n9 .1 .2 .3 .4 .5 .6 .05 .07 .09\n", 0.2 + 0.07},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.material);
    test::write_text(dir / "scene.rad", std::string(c.material) + "floor_mat polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
    const auto scene = test::scene_in(dir);
    ASSERT_NE(scene, nullptr);
    EXPECT_NEAR(test::ic_trace(*scene, Ray{{0, -1, 1}, normalize(Vec3f{0, 1, -1})}, s).g, c.expected, 1e-5);
  }
}

// The function sees the light's direction in its own frame: with -rz 90 a sun towards
// +x is towards -y there (the function is 1 for ly < -0.1, past the sun's half width).
// And a "0" channel of BRTDfunc is 0.
TEST(BrdfFunction, TheFunctionSeesTheLightInItsFrame) {
  const fs::path dir = test::temp_dir("BrdfFrame");
  test::write_text(dir / "g.cal", "g(lx, ly, lz) = if(-ly - .1, 1, 0);\n");
  const double sun_x = 1;  // 45 degrees towards +x
  const double e = kSun * kSunOmega * std::sqrt(0.5);
  const auto turned = sunlit_floor(dir, "void plasfunc floor_mat\n4 g g.cal -rz 90\n0\n4 0 0 0 .5\n", sun_x);
  ASSERT_NE(turned, nullptr);
  EXPECT_NEAR(seen_at_origin(*turned, {0, -1, 1}).g, e * 0.5, 2e-3 * e);
  const auto straight = sunlit_floor(dir, "void plasfunc floor_mat\n2 g g.cal\n0\n4 0 0 0 .5\n", sun_x);
  ASSERT_NE(straight, nullptr);
  EXPECT_EQ(seen_at_origin(*straight, {0, -1, 1}).g, 0.0f);
  const auto grey = sunlit_floor(dir, "void BRTDfunc floor_mat\n12 0 0 0 0 0 0 g 0 g g.cal -rz 90\n0\n9 0 0 0 0 0 0 0 0 0\n",
                                 sun_x);
  ASSERT_NE(grey, nullptr);
  const Rgb v = seen_at_origin(*grey, {0, -1, 1});
  EXPECT_NEAR(v.r, e, 2e-3 * e);
  EXPECT_EQ(v.g, 0.0f);
  EXPECT_NEAR(v.b, e, 2e-3 * e);
  // m_brdf() computes no direct light without a diffuse part or a red function: the blue
  // one then sees none; with a diffuse part it does.
  const auto no_red = sunlit_floor(dir, "void BRTDfunc floor_mat\n12 0 0 0 0 0 0 0 0 g g.cal -rz 90\n0\n9 0 0 0 0 0 0 0 0 0\n",
                                   sun_x);
  ASSERT_NE(no_red, nullptr);
  EXPECT_EQ(seen_at_origin(*no_red, {0, -1, 1}).b, 0.0f);
  const auto diffuse = sunlit_floor(dir, "void BRTDfunc floor_mat\n12 0 0 0 0 0 0 0 0 g g.cal -rz 90\n0\n9 .1 .1 .1 0 0 0 0 0 0\n",
                                    sun_x);
  ASSERT_NE(diffuse, nullptr);
  EXPECT_NEAR(seen_at_origin(*diffuse, {0, -1, 1}).b, e * (1 + 0.1 / kPi), 2e-3 * e);
}

// In an instanced octree the functions see the light in the prototype's frame, times the
// function file's: the floor of a BRTDfunc whose function is 1 for ly < -0.1, turned by
// the instance's -rz 90, sees a sun towards +x at ly = -sqrt(.5); unturned, at ly = 0.
TEST(BrdfFunction, InAnInstanceTheFunctionsSeeThePrototypesFrame) {
  const fs::path dir = test::temp_dir("BrdfInstance");
  test::write_text(dir / "g.cal", "g(lx, ly, lz) = if(-ly - .1, 1, 0);\n");
  std::vector<RadObject> v(2);
  v[0].type = "BRTDfunc", v[0].name = "floor_mat", v[0].modifier_name = "void";
  v[0].strings = {"0", "0", "0", "0", "0", "0", "g", "g", "g", "g.cal"};
  v[0].reals = std::vector<double>(9, 0.0);
  v[1].type = "polygon", v[1].name = "floor", v[1].modifier = 0, v[1].modifier_name = "floor_mat";
  v[1].reals = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  test::write_text(dir / "floor.oct", test::RadianceBinaryWriter::octree_file(v));
  const std::string sun = fmt::format("void light sun_mat\n0\n0\n3 {0} {0} {0}\nsun_mat source sun\n0\n0\n4 1 0 1 {1}\n",
                                      kSun, kSunDegrees);
  const double e = kSun * kSunOmega * std::sqrt(0.5);
  test::write_text(dir / "scene.rad", sun + "void instance turned\n3 floor.oct -rz 90\n0\n0\n");
  auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  EXPECT_NEAR(test::ic_direct(*scene, Ray{{-0.5f, 0.5f, 3}, {0, 0, -1}}).g, e, 2e-3 * e);
  test::write_text(dir / "scene.rad", sun + "void instance straight\n1 floor.oct\n0\n0\n");
  scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  EXPECT_EQ(test::ic_direct(*scene, Ray{{0.5f, 0.5f, 3}, {0, 0, -1}}).g, 0.0f);
}

// The loader finds each function material's function and data files on the search path,
// as a pattern's: a farm bundle carries them with the scene.
TEST(BrdfFunction, ItsFilesAreFoundWithThePatternFiles) {
  const fs::path dir = test::temp_dir("BrdfFiles");
  test::write_text(dir / "f.cal", "f(x, y, z) = 1;\n");
  test::write_text(dir / "t.dat", "1\n0 90 2\n1 1\n");
  test::write_text(dir / "scene.rad", "void plasdata a\n4 f t.dat f.cal f\n0\n4 .5 .5 .5 .1\n"
                                      "void BRTDfunc b\n10 0 0 0 0 0 0 f f f f.cal\n0\n9 0 0 0 0 0 0 0 0 0\n"
                                      "a sphere s\n0\n0\n4 0 0 0 1\nb sphere t\n0\n0\n4 3 0 0 1\n");
  auto desc = test::description_in(dir);
  ASSERT_TRUE(desc) << desc.error().message;
  EXPECT_EQ(desc->pattern_files.count("f.cal"), 1u);
  EXPECT_EQ(desc->pattern_files.count("t.dat"), 1u);
  EXPECT_TRUE(Scene::build(*desc));
}

// BRTDfunc's coefficients are expressions of the point: its mirror ray sees a lamp
// reflected in the floor, its straight ray passes on, and shadow rays pass it with the
// transmission coefficient (a function material stops them).
TEST(BrdfFunction, BrtdfuncTracesAMirrorAndAStraightRayAndPassesShadowRays) {
  const fs::path dir = test::temp_dir("BrdfBrtd");
  // A glowing wall at y = 3 seen in the floor from (0, -1, 1): the reflected ray meets it.
  const std::string wall = "void glow wall_mat\n0\n0\n4 2 2 2 0\nwall_mat polygon wall\n0\n0\n12 -5 3 -5 5 3 -5 5 3 5 -5 3 5\n";
  test::write_text(dir / "scene.rad", wall +
                                          "void BRTDfunc floor_mat\n10 .2 .2*(1+Rdot) .3 0 0 0 0 0 0 .\n0\n"
                                          "9 0 0 0 0 0 0 0 0 0\nfloor_mat polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
  auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  const Vec3f eye{0, -1, 1};
  const Rgb v = test::ic_trace(*scene, Ray{eye, normalize(-eye)}, test::ic_direct_settings());
  const double rdot = std::sqrt(0.5);
  EXPECT_NEAR(v.r, 2 * 0.2, 1e-4);
  EXPECT_NEAR(v.g, 2 * 0.2 * (1 + rdot), 1e-4);
  EXPECT_NEAR(v.b, 2 * 0.3, 1e-4);

  // Its straight ray: the floor seen through a pane of transmission .4 from above.
  test::write_text(dir / "scene.rad", wall +
                                          "void BRTDfunc pane_mat\n10 0 0 0 .4 .4 .4 0 0 0 .\n0\n9 0 0 0 0 0 0 0 0 0\n"
                                          "pane_mat polygon pane\n0\n0\n12 -5 -5 1 5 -5 1 5 5 1 -5 5 1\n"
                                          "void glow floor_mat\n0\n0\n4 3 3 3 0\n"
                                          "floor_mat polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
  scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  EXPECT_NEAR(test::ic_trace(*scene, Ray{{0, 0, 2}, {0, 0, -1}}, test::ic_direct_settings()).g, 0.4 * 3, 1e-4);

  // Its back reflectance where the ray meets the back: a sun below the floor.
  test::write_text(dir / "scene.rad",
                   fmt::format("void light sun_mat\n0\n0\n3 {0} {0} {0}\nsun_mat source sun\n0\n0\n4 0 0 -1 {1}\n", kSun,
                               kSunDegrees) +
                       "void BRTDfunc floor_mat\n10 0 0 0 0 0 0 0 0 0 .\n0\n9 .1 .1 .1 .4 .4 .4 0 0 0\n"
                       "floor_mat polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
  scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  EXPECT_NEAR(seen_at_origin(*scene, {0, -1, -1}).g, 0.4 * kSun * kSunOmega / kPi, 2e-3 * 0.4 * kSun * kSunOmega / kPi);

  // A pane of transmission .4 (its expression) over a sunlit white floor: the floor under
  // it gets .4 of the sun; a plasfunc pane none.
  for (const auto& [pane, through] : {std::pair<std::string, double>{"void BRTDfunc pane_mat\n10 0 0 0 .4 .4 .4 0 0 0 .\n0\n"
                                                                     "9 0 0 0 0 0 0 0 0 0\n", 0.4},
                                      {"void plasfunc pane_mat\n2 noop .\n0\n4 .5 .5 .5 0\n", 0.0}}) {
    SCOPED_TRACE(pane);
    test::write_text(dir / "scene.rad",
                     fmt::format("void light sun_mat\n0\n0\n3 {0} {0} {0}\nsun_mat source sun\n0\n0\n4 0 0 1 {1}\n", kSun,
                                 kSunDegrees) +
                         pane + "pane_mat polygon pane\n0\n0\n12 -1 -1 1 1 -1 1 1 1 1 -1 1 1\n"
                                "void plastic white\n0\n0\n5 1 1 1 0 0\nwhite polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
    scene = test::scene_in(dir);
    ASSERT_NE(scene, nullptr);
    const Rgb under = test::ic_direct(*scene, Ray{{0.2f, -0.3f, 0.5f}, {0, 0, -1}});
    EXPECT_NEAR(under.g, through * kSun * kSunOmega / kPi, 2e-3 * kSun * kSunOmega / kPi);
  }
}

// The variables m_brdf.c adds: NxP (the normal turned to the ray), RdotP, CrP (the
// colour times the patterns'), and rayinit.cal's local frame (Idx, Ldx()): each
// function is 1 exactly when its variable has the value the geometry gives.
TEST(BrdfFunction, TheFunctionsSeeThePerturbedNormalTheColourAndTheLocalFrame) {
  const fs::path dir = test::temp_dir("BrdfVariables");
  test::write_text(dir / "v.cal",
                   "near(a, b) = if(.001 - abs(a - b), 1, 0);\n"
                   "nz(lx, ly, lz) = near(NzP, -1);\n"             // seen from below: the normal turned down
                   "ng(lx, ly, lz) = near(Nz, -1) * near(Rdot, sqrt(.5));\n"  // and flipped, as flipsurface()
                   "rd(lx, ly, lz) = near(RdotP, sqrt(.5));\n"
                   "cr(lx, ly, lz) = near(CrP, .25);\n"             // .5 times the pattern's .5
                   "ix(lx, ly, lz) = near(Idx, -sqrt(.5)) * near(Ldz(lx, ly, lz), -1);\n");
  for (const char* f : {"nz", "ng", "rd", "cr", "ix"}) {
    SCOPED_TRACE(f);
    test::write_text(dir / "scene.rad",
                     fmt::format("void light sun_mat\n0\n0\n3 {0} {0} {0}\nsun_mat source sun\n0\n0\n4 0 0 1 {1}\n"
                                 "void brightfunc half\n2 .5 .\n0\n0\n"
                                 "half transfunc floor_mat\n2 {2} v.cal\n0\n9 .5 .5 .5 0 1 1 1 0 0\n"
                                 "floor_mat polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n",
                                 kSun, kSunDegrees, f));
    const auto scene = test::scene_in(dir);
    ASSERT_NE(scene, nullptr);
    // From below at 45 degrees: the up vector (1, 0, 0) is the local x, so the eye at
    // (-1, 0, -1) has Idx -sqrt(.5); the sun overhead is at Ldz -1.
    const Vec3f eye{-1, 0, -1};
    const Rgb v = seen_at_origin(*scene, eye);
    // tspec = trans = 1: f times the colour (.25) times the sun's irradiance.
    EXPECT_NEAR(v.g, 0.25 * kSun * kSunOmega, 2e-3 * kSun * kSunOmega) << f;
  }
  // BRTDfunc's back face is not flipped (m_brdf() has no flipsurface()): from below, Nz
  // is still 1 and Rdot negative; NzP is turned to the ray.
  test::write_text(dir / "b.cal", "near(a, b) = if(.001 - abs(a - b), 1, 0);\n"
                                  "bn(lx, ly, lz) = near(Nz, 1) * near(Rdot, -sqrt(.5)) * near(NzP, -1);\n");
  test::write_text(dir / "scene.rad",
                   fmt::format("void light sun_mat\n0\n0\n3 {0} {0} {0}\nsun_mat source sun\n0\n0\n4 0 0 1 {1}\n"
                               "void BRTDfunc floor_mat\n10 0 0 0 0 0 0 bn bn bn b.cal\n0\n9 0 0 0 0 0 0 0 0 0\n"
                               "floor_mat polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n",
                               kSun, kSunDegrees));
  const auto brtd = test::scene_in(dir);
  ASSERT_NE(brtd, nullptr);
  EXPECT_NEAR(seen_at_origin(*brtd, {-1, 0, -1}).g, kSun * kSunOmega, 2e-3 * kSun * kSunOmega);
}

// The data form: a table of the light's polar angle read where a function of the light's
// direction says, then a function of its value (and the direction).
TEST(BrdfFunction, TheDataFormReadsItsTableWhereItsCoordinateFunctionSays) {
  const fs::path dir = test::temp_dir("BrdfData");
  test::write_text(dir / "t.dat", "1\n0 90 3\n0.6 0.4 0.2\n");  // at 0, 45 and 90 degrees
  test::write_text(dir / "t.cal", "ang(lx, ly, lz) = acos(lz)/DEGREE;\nscaled(v, lx, ly, lz) = 2*v;\n");
  const double e = kSun * kSunOmega;
  const auto overhead = sunlit_floor(dir, "void plasdata floor_mat\n4 scaled t.dat t.cal ang\n0\n4 0 0 0 .5\n");
  ASSERT_NE(overhead, nullptr);
  EXPECT_NEAR(seen_at_origin(*overhead, {0, -1, 1}).g, e * 0.5 * 2 * 0.6, 2e-3 * e);
  const auto slanted = sunlit_floor(dir, "void plasdata floor_mat\n4 scaled t.dat t.cal ang\n0\n4 0 0 0 .5\n", 1);
  ASSERT_NE(slanted, nullptr);
  EXPECT_NEAR(seen_at_origin(*slanted, {0, -1, 1}).g, e * std::sqrt(0.5) * 0.5 * 2 * 0.4, 2e-3 * e);
}

// path samples the function by the diffuse lobe's cosine as well as by the light: a floor
// under a lamp that sees nothing else has only direct light, which both strategies,
// weighted, must give as ic's direct light does.
TEST(BrdfFunction, PathAgreesWithIcsDirectLight) {
  const fs::path dir = test::temp_dir("BrdfPath");
  test::write_text(dir / "f.cal", "f(lx, ly, lz) = 0.2 + 0.6*lz*lz;\n");
  test::write_text(dir / "scene.rad",
                   "void light lamp\n0\n0\n3 50 50 50\nlamp sphere bulb\n0\n0\n4 0.3 0 1 .2\n"
                   "void metfunc floor_mat\n2 f f.cal\n0\n4 .6 .5 .4 .5\n"
                   "floor_mat polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  const Ray ray{{0, -1, 1}, normalize(Vec3f{0, 1, -1})};
  const double ic = test::ic_direct(*scene, ray).g;
  const auto [mean, error] = test::path_estimate(*scene, ray, 20000, 7);
  EXPECT_NEAR(mean, ic, 4 * error + 2e-3 * ic);
  EXPECT_LT(error, 0.01 * ic);
}

TEST(BrdfFunction, MalformedOnesAreRefusedWithFileAndLine) {
  const struct {
    const char* text;
    const char* message;
  } cases[] = {
      {"void plasfunc b\n1 f\n0\n4 .5 .5 .5 .1\n", "test.rad:1: plasfunc \"b\": 1 string arguments, expected at least 2"},
      {"void metfunc b\n2 f .\n0\n3 .5 .5 .5\n", "test.rad:1: metfunc \"b\": 3 real arguments, expected at least 4"},
      {"void transfunc b\n2 f .\n0\n5 .5 .5 .5 .1 .2\n", "test.rad:1: transfunc \"b\": 5 real arguments, expected at least 6"},
      {"void BRTDfunc b\n9 0 0 0 0 0 0 0 0 0\n0\n9 0 0 0 0 0 0 0 0 0\n", "test.rad:1: BRTDfunc \"b\": 9 string arguments"},
      {"void BRTDfunc b\n10 0 0 (1 0 0 0 0 0 0 .\n0\n9 0 0 0 0 0 0 0 0 0\n", "test.rad:1: BRTDfunc \"b\": \"(1\""},
      {"void plasfunc b\n2 f none.cal\n0\n4 .5 .5 .5 .1\n", "test.rad:1: plasfunc \"b\": function file \"none.cal\" not found"},
      {"void plasdata b\n4 f none.dat . x\n0\n4 .5 .5 .5 .1\n", "test.rad:1: plasdata \"b\""},
      {"void plasfunc b\n2 undefined_f .\n0\n4 .5 .5 .5 .1\n", "undefined_f"},
      {"void plasfunc b\n3 noop . -qq\n0\n4 .5 .5 .5 .1\n", "test.rad:1: plasfunc \"b\""},
  };
  for (const auto& c : cases) test::expect_build_refused(c.text, c.message);
}

// Direct light on a floor of each type, a lobe written as a function file (a Ward-like
// Gaussian about the mirror direction in the local frame, its width an argument), against
// rtrace -ab 0 at 49 floor points about the highlight; BRTDfunc's with its coefficients
// given as expressions, from above (coloured by a pattern, which its diffuse parts and,
// through CrP, its function see) and (its transmission) from below.
TEST(BrdfFunctionPeer, DirectLightMatchesRtrace) {
  const std::string bin = test::radiance_bin_dir("rtrace").string();
  if (bin.empty()) GTEST_SKIP() << "Radiance's rtrace not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const fs::path dir = test::temp_dir("BrdfPeer");
  test::write_text(dir / "lobe.cal",
                   "w = arg(AC-3);\n"
                   "hx(x, y, z) = Idx + Ldx(x, y, z); hy(x, y, z) = Idy + Ldy(x, y, z); hz(x, y, z) = Idz + Ldz(x, y, z);\n"
                   "g(x, y, z) = exp(-(hx(x,y,z)^2 + hy(x,y,z)^2)/(hz(x,y,z)^2*w*w)) / (4*PI*w*w*Idz);\n"
                   "t(x, y, z) = exp(-(hx(x,y,z)^2 + hy(x,y,z)^2)/(w*w)) / (PI*w*w);\n"
                   "lobe(x, y, z) = if(Ldz(x, y, z), g(x, y, z), t(x, y, z));\n"
                   "brtd(x, y, z) = CrP * lobe(x, y, z);\n");
  const struct {
    const char* name;
    const char* material;
    double eye_z;
  } cases[] = {
      {"plasfunc", "void plasfunc floor_mat\n2 lobe lobe.cal\n0\n8 .5 .4 .3 .1 .2 1 0 0\n", 2},
      {"metfunc", "void metfunc floor_mat\n2 lobe lobe.cal\n0\n8 .8 .6 .4 .7 .15 0 1 0\n", 2},
      {"transfunc from below", "void transfunc floor_mat\n2 lobe lobe.cal\n0\n10 .6 .6 .6 .05 .8 .7 .25 1 0 0\n", -2},
      {"BRTDfunc, coloured by a pattern (CrP)", "void colorfunc tint\n4 .5 .8 1 .\n0\n0\ntint BRTDfunc floor_mat\n10 0 0 0 0 0 0 brtd brtd brtd lobe.cal\n0\n13 .1 .1 .1 .05 .05 .05 .1 .1 .1 .2 1 0 0\n", 2},
      {"BRTDfunc from below", "void BRTDfunc floor_mat\n10 0 0 0 0 0 0 brtd 0 brtd lobe.cal\n0\n13 .1 .1 .1 .05 .05 .05 .1 .1 .1 .3 1 0 0\n", -2},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    const test::LampFloorProbe probe = test::lamp_floor_probe(bin, dir, c.material, c.eye_z, "-ab 0 -dj 0 -ds .02 -dt 0 -dc 1");
    ASSERT_NE(probe.scene, nullptr);
    // Each channel (BRTDfunc's green from below is its "0"), within 0.5 % + 0.1 % of its peak.
    std::istringstream in(probe.rtrace);
    double peak[3] = {0, 0, 0};
    std::vector<std::pair<Rgb, Rgb>> pairs;
    for (const Ray& ray : probe.rays) {
      float r = 0, g = 0, b = 0;
      ASSERT_TRUE(in >> r >> g >> b) << "rtrace gave: " << probe.rtrace;
      pairs.emplace_back(test::ic_direct(*probe.scene, ray), Rgb(r, g, b));
      for (int k = 0; k < 3; ++k) peak[k] = std::max(peak[k], double(pairs.back().second[k]));
    }
    for (const auto& [ours, theirs] : pairs)
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(ours[k], theirs[k], 0.005 * theirs[k] + 0.001 * peak[k]) << "channel " << k;
    const auto [lo, hi] = std::minmax_element(pairs.begin(), pairs.end(),
                                              [](const auto& a, const auto& b) { return a.second.r < b.second.r; });
    EXPECT_GT(hi->second.r, 3 * lo->second.r);  // the points span the highlight and its tails
  }
}

}  // namespace
}  // namespace rod
