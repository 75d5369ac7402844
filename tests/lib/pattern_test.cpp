// Patterns (brightfunc, colorfunc, brightdata and its data files, colorpict and its
// Radiance pictures) and textures (texfunc)
// on emitters and materials: what a ray sees against the pattern's formula evaluated by hand, a patterned sky against its closed-form
// irradiance, function files found on the search path, and gensky's sky function
// (skybright.cal, Radiance's own file) against its published formula.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "rod/image/radiance_picture.h"
#include "rod/render/ic_integrator.h"
#include "rod/scene/data_grid.h"
#include "rod/render/path_integrator.h"
#include "rod/scene/radiance_parser.h"
#include "rod/scene/scene_loader.h"
#include "rod/scene/scene.h"
#include "closed_forms.h"
#include "scene_builder.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

/// The radiance along `ray` by the ic integrator with `bounces` ambient bounces.
Rgb trace_with(const Scene& scene, const Ray& ray, int bounces) {
  IcSettings s;
  s.ambient_bounces = bounces;
  IrradianceCache cache(scene.bounds_min(), scene.bounds_max(), cache_settings_for(scene, s));
  RayCounters rays;
  IcCounters counters;
  Sampler sampler(1, 0, 0, 0);
  return trace_ic(IcContext{scene, s, cache, nullptr}, ray, sampler, rays, counters);
}

/// What a camera ray sees first (no bounces: emitters as they are, mirrors followed).
Rgb seen(const Scene& scene, const Ray& ray) { return trace_with(scene, ray, 0); }

Ray down_at(float x, float y) { return Ray{{x, y, 5}, {0, 0, -1}}; }

/// A glow floor at z = 0 (10 x 10 around the origin) modified by `pattern`.
std::unique_ptr<Scene> glow_floor(test::SceneWriter& w, int pattern, double radiance = 2) {
  const int glow = w.add(pattern, "glow", "floor_glow", {radiance, radiance, radiance, 0});
  w.add(glow, "polygon", "floor", {-5, -5, 0, 5, -5, 0, 5, 5, 0, -5, 5, 0});
  auto scene = Scene::build(w.description);
  EXPECT_TRUE(scene) << scene.error().message;
  return scene ? std::move(*scene) : nullptr;
}

TEST(Pattern, BrightfuncMultipliesAnEmittersRadianceByItsValue) {
  test::SceneWriter w;
  const int p = w.add(-1, "brightfunc", "halves", {}, {"if(Px, 3, 0.5)", "."});
  auto scene = glow_floor(w, p);
  ASSERT_NE(scene, nullptr);
  EXPECT_FLOAT_EQ(seen(*scene, down_at(1.5f, 0.5f)).g, 2 * 3.0f);
  EXPECT_FLOAT_EQ(seen(*scene, down_at(-1.5f, 0.5f)).g, 2 * 0.5f);
}

TEST(Pattern, ColorfuncTakesItsTransformAndRealArguments) {
  test::SceneWriter w;
  // In the pattern's frame (-s 2, then -t 1 0 0) the point is ((x - 1) / 2, y / 2, z / 2).
  const int p = w.add(-1, "colorfunc", "ramp", {0.25, 4},
                      {"Px", "A1 + Py", "A2 * S", ".", "-s", "2", "-t", "1", "0", "0"});
  auto scene = glow_floor(w, p, 1);
  ASSERT_NE(scene, nullptr);
  const Rgb c = seen(*scene, down_at(3, 1));
  EXPECT_FLOAT_EQ(c.r, (3 - 1) / 2.0f);
  EXPECT_FLOAT_EQ(c.g, 0.25f + 1 / 2.0f);
  EXPECT_FLOAT_EQ(c.b, 4 * 0.5f);  // S: the inverse transform's scale
}

TEST(Pattern, PatternsInAChainMultiplyAndAComputeErrorSkipsOne) {
  test::SceneWriter w;
  const int outer = w.add(-1, "brightfunc", "outer", {}, {"1 / Pz", "."});  // Pz = 0: division by zero
  const int inner = w.add(outer, "brightfunc", "inner", {}, {"3", "."});
  const int innermost = w.add(inner, "colorfunc", "tint", {}, {"1", "0.5", "0.25", "."});
  auto scene = glow_floor(w, innermost);
  ASSERT_NE(scene, nullptr);
  const Rgb c = seen(*scene, down_at(0.2f, 0.3f));
  EXPECT_FLOAT_EQ(c.r, 2 * 3 * 1.0f);
  EXPECT_FLOAT_EQ(c.g, 2 * 3 * 0.5f);
  EXPECT_FLOAT_EQ(c.b, 2 * 3 * 0.25f);
}

// Radiance applies a pattern between a surface and its material too (rayshade walks the
// surface's modifiers to the material): `glow` modified by nothing, a brightfunc whose
// modifier is the glow, and a surface whose modifier is the brightfunc. The glow used
// directly by another surface stays as it is.
TEST(Pattern, APatternBetweenASurfaceAndItsMaterialApplies) {
  test::SceneWriter w;
  const int glow = w.add(-1, "glow", "floor_glow", {2, 2, 2, 0});
  const int tripled = w.add(glow, "brightfunc", "tripled", {}, {"3", "."});
  const int halved = w.add(tripled, "colorfunc", "halved", {}, {"1", "0.5", "1", "."});
  w.add(halved, "polygon", "left", {-5, -5, 0, 0, -5, 0, 0, 5, 0, -5, 5, 0});
  w.add(glow, "polygon", "right", {0, -5, 0, 5, -5, 0, 5, 5, 0, 0, 5, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  const Rgb left = seen(**scene, down_at(-2, 0.3f));
  EXPECT_FLOAT_EQ(left.r, 2 * 3.0f);
  EXPECT_FLOAT_EQ(left.g, 2 * 3 * 0.5f);
  const Rgb right = seen(**scene, down_at(2, 0.3f));
  EXPECT_FLOAT_EQ(right.r, 2.0f);
  EXPECT_FLOAT_EQ(right.g, 2.0f);
}

// One function file named two ways (through the search path and from its folder) is two
// contexts in Radiance, so it is loaded for each.
TEST(Pattern, OneFunctionFileNamedTwoWaysServesBothPatterns) {
  const fs::path dir = test::temp_dir("PatternTwoNames");
  test::write_text(dir / "v.cal", "v = 3;\n");
  test::SceneWriter w;
  const int a = w.add(-1, "brightfunc", "a", {}, {"v", "v.cal"});
  const int b = w.add(-1, "brightfunc", "b", {}, {"v", "./v.cal"});
  w.description.pattern_files["v.cal"] = (dir / "v.cal").string();
  w.description.pattern_files["./v.cal"] = (dir / "v.cal").string();
  const int ga = w.add(a, "glow", "ga", {2, 2, 2, 0});
  const int gb = w.add(b, "glow", "gb", {1, 1, 1, 0});
  w.add(ga, "polygon", "left", {-5, -5, 0, 0, -5, 0, 0, 5, 0, -5, 5, 0});
  w.add(gb, "polygon", "right", {0, -5, 0, 5, -5, 0, 5, 5, 0, 0, 5, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  EXPECT_FLOAT_EQ(seen(**scene, down_at(-2, 0.3f)).g, 2 * 3.0f);
  EXPECT_FLOAT_EQ(seen(**scene, down_at(2, 0.3f)).g, 1 * 3.0f);
}

// A pattern whose evaluation runs out of depth is skipped from then on, even when it is
// one channel of three and the others evaluate: here red recurses without end where
// x > 0.5, so after a ray there the floor is seen untinted where red would be cheap.
TEST(Pattern, APatternThatRunsOutOfBudgetInOneChannelIsSkippedFromThenOn) {
  const fs::path dir = test::temp_dir("PatternBudget");
  test::write_text(dir / "deep.cal", "deep(x) = if(x - 1e9, 0, deep(x + 1));\nred = if(Px - 0.5, deep(0), 1);\n");
  test::SceneWriter w;
  const int tint = w.add(-1, "colorfunc", "tint", {}, {"red", "0.5", "0.25", "deep.cal"});
  w.description.pattern_files["deep.cal"] = (dir / "deep.cal").string();
  auto scene = glow_floor(w, tint);
  ASSERT_NE(scene, nullptr);
  const Rgb before = seen(*scene, down_at(0.2f, 0.3f));
  EXPECT_FLOAT_EQ(before.g, 2 * 0.5f);  // red cheap here: tinted
  EXPECT_FLOAT_EQ(seen(*scene, down_at(1.0f, 0.3f)).g, 2.0f);  // red too deep: skipped
  const Rgb after = seen(*scene, down_at(0.2f, 0.3f));
  EXPECT_FLOAT_EQ(after.r, 2.0f);
  EXPECT_FLOAT_EQ(after.g, 2.0f);
  EXPECT_FLOAT_EQ(after.b, 2.0f);
}

// A diffuse plane of reflectance rho under a sky (a `light` on a 180-degree source) whose
// radiance is L (1 + Dz) for a ray travelling up with direction D: the plane sends
// rho/pi * integral of L (1 + cos t) cos t over the hemisphere = rho L (1 + 2/3). The path
// tracer meets the pattern both where it samples the sky (next-event estimation) and where
// its BSDF rays escape to it.
TEST(Pattern, PatternedSkyLightsAPlaneAsItsIntegralSays) {
  test::SceneWriter w;
  const double sky_l = 1.5, rho = 0.6;
  const int p = w.add(-1, "brightfunc", "sky_ramp", {}, {"1 + Dz", "."});
  const int sky = w.add(p, "light", "sky", {sky_l, sky_l, sky_l});
  w.add(sky, "source", "dome", {0, 0, 1, 180});
  const int grey = w.add(-1, "plastic", "grey", {rho, rho, rho, 0, 0});
  w.add(grey, "polygon", "ground", {-10, -10, 0, 10, -10, 0, 10, 10, 0, -10, 10, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  const Ray ray{{0, -1, 1}, normalize(Vec3f{0, 1, -1})};
  PathSettings settings;
  settings.max_reflections = 1;
  double sum = 0, sum2 = 0;
  const int n = 40000;
  RayCounters counters;
  for (int k = 0; k < n; ++k) {
    Sampler s(3, 0, 777, std::uint32_t(k));
    const double v = trace_path(**scene, ray, s, settings, counters).g;
    sum += v;
    sum2 += v * v;
  }
  const double mean = sum / n, stderr_mean = std::sqrt(std::max(0.0, sum2 / n - mean * mean) / n);
  const double expected = rho * sky_l * (1 + 2.0 / 3.0);
  EXPECT_NEAR(mean, expected, 4.5 * stderr_mean + 1e-5 * expected) << "stderr " << stderr_mean;
  // Without the pattern the same plane reflects rho L: the pattern made the difference.
  EXPECT_GT(mean, rho * sky_l * 1.5);
}

// A patterned triangle light and a patterned sphere light over a diffuse plane, direct
// light only (ic -ab 0, with its source subdivision): each pattern doubles what the plane
// receives from that light, against the same scene without it.
TEST(Pattern, PatternedLightsLightASurfaceByTheirPattern) {
  const auto render = [](bool patterned, bool sphere) {
    test::SceneWriter w;
    const int p = w.add(-1, "brightfunc", "twice", {}, {"2", "."});
    const int lamp = w.add(patterned ? p : -1, "light", "lamp", {5, 5, 5});
    if (sphere) w.add(lamp, "sphere", "bulb", {0, 0, 2, 0.3});
    else w.add(lamp, "polygon", "panel", {-0.5, -0.5, 2, -0.5, 0.5, 2, 0.5, 0.5, 2, 0.5, -0.5, 2});
    const int grey = w.add(-1, "plastic", "grey", {0.5, 0.5, 0.5, 0, 0});
    w.add(grey, "polygon", "floor", {-5, -5, 0, 5, -5, 0, 5, 5, 0, -5, 5, 0});
    auto scene = Scene::build(w.description);
    EXPECT_TRUE(scene) << scene.error().message;
    return scene ? seen(**scene, Ray{{0.3f, 0.2f, 1.0f}, {0, 0, -1}}).g : 0.0f;
  };
  for (const bool sphere : {false, true}) {
    const float plain = render(false, sphere);
    ASSERT_GT(plain, 0.0f) << (sphere ? "sphere" : "triangle");
    EXPECT_NEAR(render(true, sphere), 2 * plain, 1e-5 * plain) << (sphere ? "sphere" : "triangle");
  }
}

// Direct light from a sphere split into several directions (-ds) reads the pattern where
// each direction meets the sphere: a pattern that is 2 on the sphere's surface and 0 off it
// doubles the light as a plain factor of 2 does.
TEST(Pattern, APatternedSphereLightIsReadOnTheSphereInEveryDirection) {
  const auto render = [](const std::string& factor) {
    test::SceneWriter w;
    const int p = w.add(-1, "brightfunc", "on_sphere", {}, {factor, "."});
    const int lamp = w.add(p, "light", "lamp", {5, 5, 5});
    w.add(lamp, "sphere", "bulb", {0, 0, 2, 0.3});
    const int grey = w.add(-1, "plastic", "grey", {0.5, 0.5, 0.5, 0, 0});
    w.add(grey, "polygon", "floor", {-5, -5, 0, 5, -5, 0, 5, 5, 0, -5, 5, 0});
    auto scene = Scene::build(w.description);
    EXPECT_TRUE(scene) << scene.error().message;
    return scene ? seen(**scene, Ray{{0.3f, 0.2f, 1.0f}, {0, 0, -1}}).g : 0.0f;
  };
  const float plain = render("2");
  ASSERT_GT(plain, 0.0f);
  EXPECT_NEAR(render("if(.001-abs(sqrt(Px*Px+Py*Py+(Pz-2)*(Pz-2))-.3),2,0)"), plain, 1e-5 * plain);
}

TEST(Pattern, PatternOnPlasticScalesItsColour) {
  // A white diffuse plane lit by a uniform sky of radiance 1 (a glow: ambient only):
  // ic's hemisphere average is exact here; the pattern scales rho.
  test::SceneWriter w;
  const int sky = w.add(-1, "glow", "sky", {1, 1, 1, 0});
  w.add(sky, "source", "dome", {0, 0, 1, 180});
  const int p = w.add(-1, "brightfunc", "dim", {0.25}, {"A1", "."});
  const int grey = w.add(p, "plastic", "grey", {0.8, 0.8, 0.8, 0, 0});
  w.add(grey, "polygon", "ground", {-10, -10, 0, 10, -10, 0, 10, 10, 0, -10, 10, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  const Ray ray{{0, -1, 1}, normalize(Vec3f{0, 1, -1})};
  EXPECT_NEAR(trace_with(**scene, ray, 1).g, 0.8 * 0.25, 1e-4);
}

// A mirror floor whose texfunc adds (a, 0, 0) to its normal, under a sky whose radiance is
// 1 + Dx (Dy) for a ray travelling with direction D: a ray straight down leaves along the
// reflection about n = (a, 0, 1) / |.|, d - 2 (d . n) n = (2a, 0, 1 - a^2) / (1 + a^2). With
// -rz 90 on the texture the perturbation turns to (0, a, 0), and the ray with it.
TEST(Pattern, TexfuncTiltsTheNormalThatReflectsTheRay) {
  const double a = 0.2;
  const double dx = 2 * a / (1 + a * a);
  for (const bool rotated : {false, true}) {
    test::SceneWriter w;
    const int sky_p = w.add(-1, "brightfunc", "sky_ramp", {}, {rotated ? "1 + Dy" : "1 + Dx", "."});
    const int sky = w.add(sky_p, "glow", "sky", {1, 1, 1, 0});
    w.add(sky, "source", "dome", {0, 0, 1, 180});
    std::vector<std::string> tilt{"A1", "0", "0", "."};
    if (rotated) tilt.insert(tilt.end(), {"-rz", "90"});
    const int tex = w.add(-1, "texfunc", "tilt", {a}, tilt);
    const int mirror = w.add(tex, "mirror", "floor_mirror", {1, 1, 1});
    w.add(mirror, "polygon", "floor", {-10, -10, 0, 10, -10, 0, 10, 10, 0, -10, 10, 0});
    auto scene = Scene::build(w.description);
    ASSERT_TRUE(scene) << scene.error().message;
    EXPECT_NEAR(seen(**scene, down_at(0.5f, 0.5f)).g, 1 + dx, 1e-5) << (rotated ? "-rz 90" : "no transform");
  }
}

Expected<SceneDescription> load_in(const fs::path& dir, const std::string& scene_text);

double grid_value(const std::string& text, std::vector<double> at) {
  auto grid = DataGrid::parse(text, "t.dat");
  EXPECT_TRUE(grid) << grid.error().message;
  return grid ? grid->value(at) : std::nan("");
}

std::string grid_error(const std::string& text) {
  auto grid = DataGrid::parse(text, "t.dat");
  return grid ? std::string() : grid.error().message;
}

// Data files against interpolation by hand: linear between points, linear for one
// division past an end, then falling off as Radiance's data.c has it: below the first
// point the line's value over |t|, above the last (2 y1 - y0) / (t + 1), a jump at t = 2.
TEST(DataGrid, InterpolatesAndExtrapolatesAsRpictDoes) {
  const std::string line = "1\n0 10 3\n1 3 4\n";  // points at 0, 5, 10
  EXPECT_DOUBLE_EQ(grid_value(line, {5}), 3);
  EXPECT_DOUBLE_EQ(grid_value(line, {2.5}), 2);
  EXPECT_DOUBLE_EQ(grid_value(line, {10}), 4);
  EXPECT_DOUBLE_EQ(grid_value(line, {15}), 5);             // one division past: 4 + (4 - 3)
  EXPECT_DOUBLE_EQ(grid_value(line, {20}), 5.0 / 4);       // two past: 5 / (t + 1), t = 3
  EXPECT_DOUBLE_EQ(grid_value(line, {-5}), -1);            // one below: 1 - (3 - 1)
  EXPECT_DOUBLE_EQ(grid_value(line, {-10}), -1.0 / 2);     // two below: -1 / |t|
  EXPECT_DOUBLE_EQ(grid_value("1 10 0 3 1 3 4", {0}), 4);  // descending
  EXPECT_DOUBLE_EQ(grid_value("1 0 0 3  0 1 4  10 20 50", {2.5}), 35);  // listed points
  // Two dimensions, the last varying fastest: (0,0) 1, (0,1) 2, (1,0) 3, (1,1) 4.
  const std::string square = "# a table\n2 # dimensions\n0 1 2\n0 1 2\n1 2 3 4\n";
  EXPECT_DOUBLE_EQ(grid_value(square, {1, 0}), 3);
  EXPECT_DOUBLE_EQ(grid_value(square, {0, 1}), 2);
  EXPECT_DOUBLE_EQ(grid_value(square, {0.5, 0.25}), 1 + 0.5 * 2 + 0.25 * 1);
}

TEST(DataGrid, MalformedFilesAreRefusedWithFileAndLine) {
  EXPECT_EQ(grid_error("0\n"), "t.dat:1: 0 dimensions, expected 1 to 6");
  EXPECT_EQ(grid_error("1\n0 1 3\n1 2\n"), "t.dat:4: 2 values, expected 3");
  EXPECT_EQ(grid_error("1\n0 1 2\n1 x\n"), "t.dat:3: a value: \"x\" is not a number");
  EXPECT_EQ(grid_error("1\n0 0 3 0 2 1\n1 2 3\n"), "t.dat:2: dimension 1: its points are not monotonic");
  EXPECT_EQ(grid_error("1\n0 1 1\n1\n"), "t.dat:2: dimension 1: 1 points, expected at least 2");
  EXPECT_EQ(grid_error("7\n"), "t.dat:1: 7 dimensions, expected 1 to 6");
}

// A luminaire as ies2rad writes one: a light whose brightdata reads a table over the
// emission angle theta (source_theta, from -z) through corr(). Seen from 45 degrees off
// its axis the table gives 1 + (0.5 - 1) / 2 = 0.75; A1 multiplies.
TEST(Pattern, BrightdataGivesALuminaireItsMeasuredDistribution) {
  const fs::path dir = test::temp_dir("PatternBrightdata");
  fs::create_directories(dir / "lib");
  test::write_text(dir / "lib" / "lum.cal", "corr(v) = source_corr(v, 0);\n");
  test::write_text(dir / "dist.dat", "1\n0 180 3\n1 0.5 0\n");
  auto desc = load_in(dir,
                      "void brightdata dist\n4 corr dist.dat lum.cal source_theta(180)\n0\n1 2\n"
                      "dist light lamp\n0\n0\n3 10 10 10\n"
                      "lamp polygon panel\n0\n0\n12 -1 -1 2  -1 1 2  1 1 2  1 -1 2\n");
  ASSERT_TRUE(desc) << desc.error().message;
  EXPECT_EQ(desc->pattern_files.count("dist.dat"), 1u);
  auto scene = Scene::build(*desc);
  ASSERT_TRUE(scene) << scene.error().message;
  EXPECT_NEAR(seen(**scene, Ray{{0, 0, 0}, {0, 0, 1}}).g, 2 * 10 * 1.0, 1e-4);
  EXPECT_NEAR(seen(**scene, Ray{{-1.5f, 0, 0}, normalize(Vec3f{1, 0, 1})}).g, 2 * 10 * 0.75, 1e-4);
  // A table the file does not hold: named with the pattern's file and line.
  fs::remove(dir / "dist.dat");
  desc = load_in(dir, "void brightdata dist\n4 corr dist.dat lum.cal source_theta(180)\n0\n0\n"
                      "dist light lamp\n0\n0\n3 10 10 10\nlamp polygon panel\n0\n0\n12 -1 -1 2 -1 1 2 1 1 2 1 -1 2\n");
  ASSERT_TRUE(desc) << desc.error().message;
  scene = Scene::build(*desc);
  ASSERT_FALSE(scene);
  EXPECT_EQ(scene.error().message,
            "scene.rad:1: brightdata \"dist\": data file \"dist.dat\" not found on the search path (RAYPATH)");
}

// colordata: three tables over Px (0 at x = 0 to 2 at x = 1, and two others), each
// channel its own, through one-parameter functions (its own channel) and through a
// three-parameter one (all three channels' values).
TEST(Pattern, ColordataGivesEachChannelItsTable) {
  const fs::path dir = test::temp_dir("PatternColordata");
  test::write_text(dir / "r.dat", "1\n0 1 2\n0 2\n");
  test::write_text(dir / "g.dat", "1\n0 1 2\n1 1\n");
  test::write_text(dir / "b.dat", "1\n0 1 2\n4 0\n");
  test::write_text(dir / "f.cal", "one(v) = v;\nsum(r, g, b) = r + g + b;\n");
  const std::string floor = "c glow g\n0\n0\n4 1 1 1 0\ng polygon floor\n0\n0\n12 0 0 0 1 0 0 1 1 0 0 1 0\n";
  auto desc = load_in(dir, "void colordata c\n8 one one one r.dat g.dat b.dat f.cal Px\n0\n0\n" + floor);
  ASSERT_TRUE(desc) << desc.error().message;
  EXPECT_EQ(desc->pattern_files.count("g.dat"), 1u);
  auto scene = Scene::build(*desc);
  ASSERT_TRUE(scene) << scene.error().message;
  const Rgb at = seen(**scene, down_at(0.25f, 0.5f));
  EXPECT_NEAR(at.r, 0.5, 1e-5);
  EXPECT_NEAR(at.g, 1.0, 1e-5);
  EXPECT_NEAR(at.b, 3.0, 1e-5);
  desc = load_in(dir, "void colordata c\n8 sum one one r.dat g.dat b.dat f.cal Px\n0\n0\n" + floor);
  ASSERT_TRUE(desc) << desc.error().message;
  scene = Scene::build(*desc);
  ASSERT_TRUE(scene) << scene.error().message;
  EXPECT_NEAR(seen(**scene, down_at(0.25f, 0.5f)).r, 0.5 + 1 + 3, 1e-5);
  // Tables of different dimensions: refused with the pattern's place.
  test::write_text(dir / "b.dat", "2\n0 1 2\n0 1 2\n1 1 1 1\n");
  desc = load_in(dir, "void colordata c\n8 one one one r.dat g.dat b.dat f.cal Px\n0\n0\n" + floor);
  ASSERT_TRUE(desc) << desc.error().message;
  scene = Scene::build(*desc);
  ASSERT_FALSE(scene);
  EXPECT_NE(scene.error().message.find("scene.rad:1: colordata \"c\": data files"), std::string::npos)
      << scene.error().message;
}

// texdata: the tilt of texfunc's test, the perturbation's x read from a table (0.2 over
// Px) and passed through a three-parameter function of the tables' values.
TEST(Pattern, TexdataTiltsTheNormalByItsTables) {
  const fs::path dir = test::temp_dir("PatternTexdata");
  const double a = 0.2, dx = 2 * a / (1 + a * a);
  test::write_text(dir / "x.dat", "1\n-10 10 2\n0.2 0.2\n");
  test::write_text(dir / "z.dat", "1\n-10 10 2\n0 0\n");
  test::write_text(dir / "t.cal", "fx(x, y, z) = x;\nfz(x, y, z) = z;\n");
  auto desc = load_in(dir,
                      "void brightfunc sky_ramp\n2 1+Dx .\n0\n0\n"
                      "sky_ramp glow sky\n0\n0\n4 1 1 1 0\nsky source dome\n0\n0\n4 0 0 1 180\n"
                      "void texdata tilt\n8 fx fz fz x.dat z.dat z.dat t.cal Px\n0\n0\n"
                      "tilt mirror floor_mirror\n0\n0\n3 1 1 1\n"
                      "floor_mirror polygon floor\n0\n0\n12 -10 -10 0 10 -10 0 10 10 0 -10 10 0\n");
  ASSERT_TRUE(desc) << desc.error().message;
  auto scene = Scene::build(*desc);
  ASSERT_TRUE(scene) << scene.error().message;
  EXPECT_NEAR(seen(**scene, down_at(0.5f, 0.5f)).g, 1 + dx, 1e-5);
}

/// An RGBE pixel as Radiance decodes it.
double rgbe(int m, int e) { return (m + 0.5) * std::ldexp(1.0, e - 136); }

// Radiance pictures: an old one (no "#?" line, no FORMAT, the old run-length repeat) and a
// new one (a run-length encoded scanline), decoded by hand.
TEST(RadiancePicture, DecodesOldAndNewScanlines) {
  std::string old_style = "rpict -vp 0 0 0\nEXPOSURE=1\n\n-Y 2 +X 3\n";
  const unsigned char rows[] = {10, 20, 30, 129,  40, 50, 60, 130,  1, 1, 1, 1,   // row 0: A, B, B
                                70, 80, 90, 128,  1, 1, 1, 2,                    // row 1: C, C, C
                                };
  old_style.append(reinterpret_cast<const char*>(rows), sizeof rows);
  auto image = decode_radiance_picture(old_style, "old.pic");
  ASSERT_TRUE(image) << image.error().message;
  ASSERT_EQ(image->width, 3);
  ASSERT_EQ(image->height, 2);
  EXPECT_FLOAT_EQ(image->rgb[0], float(rgbe(10, 129)));         // (0, 0): the top row comes first
  EXPECT_FLOAT_EQ(image->rgb[3 * 2 + 1], float(rgbe(50, 130)));  // (2, 0): the repeated B
  EXPECT_FLOAT_EQ(image->rgb[3 * 5 + 2], float(rgbe(90, 128)));  // (2, 1): C twice more

  // Width 8, one scanline: each component as a run (count > 128) or literal values.
  std::string new_style = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n+Y 1 +X 8\n";
  const unsigned char line[] = {2, 2, 0, 8,  136, 100,              // red: 8 x 100
                                8, 1, 2, 3, 4, 5, 6, 7, 8,         // green: 1..8
                                136, 50,  136, 130};                // blue: 8 x 50; exponent 130
  new_style.append(reinterpret_cast<const char*>(line), sizeof line);
  image = decode_radiance_picture(new_style, "new.hdr");
  ASSERT_TRUE(image) << image.error().message;
  EXPECT_EQ(image->width, 8);
  EXPECT_FLOAT_EQ(image->rgb[3 * 5 + 1], float(rgbe(6, 130)));
  EXPECT_FLOAT_EQ(image->rgb[3 * 7 + 0], float(rgbe(100, 130)));

  // Cut short, or not a picture: one line naming the file, never a crash.
  auto cut = decode_radiance_picture(old_style.substr(0, old_style.size() - 3), "old.pic");
  ASSERT_FALSE(cut);
  EXPECT_EQ(cut.error().message, "old.pic: not a Radiance picture: scanline 2 of 2 is cut short or corrupt");
  auto text = decode_radiance_picture("hello\n\nworld\n", "x.pic");
  ASSERT_FALSE(text);
  EXPECT_EQ(text.error().message, "x.pic: not a Radiance picture: resolution line \"world\"");
}

// colorpict on a glow: the picture's 2 x 2 pixels sit at the corners of the unit square
// (u right, v up from the bottom row), bilinear between them.
TEST(Pattern, ColorpictMapsAPictureOntoTheUnitSquare) {
  const fs::path dir = test::temp_dir("PatternColorpict");
  std::string pic = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 2\n";
  const unsigned char pixels[] = {128, 10, 10, 129,  10, 128, 10, 129,   // top: red, green
                                  10, 10, 128, 129,  128, 128, 128, 129};  // bottom: blue, white
  pic.append(reinterpret_cast<const char*>(pixels), sizeof pixels);
  test::write_text(dir / "pic.hdr", pic);
  auto desc = load_in(dir,
                      "void colorpict p\n7 red green blue pic.hdr . Px Py\n0\n0\n"
                      "p glow g\n0\n0\n4 1 1 1 0\n"
                      "g polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
  ASSERT_TRUE(desc) << desc.error().message;
  auto scene = Scene::build(*desc);
  ASSERT_TRUE(scene) << scene.error().message;
  const double hi = rgbe(128, 129), lo = rgbe(10, 129);
  // (u, v) = (0.25, 0.75): weights top-left 0.75 * 0.75, top-right 0.25 * 0.75,
  // bottom-left 0.75 * 0.25, bottom-right 0.25 * 0.25.
  const double w_tl = 0.5625, w_tr = 0.1875, w_bl = 0.1875, w_br = 0.0625;
  const Rgb c = seen(**scene, down_at(0.25f, 0.75f));
  EXPECT_NEAR(c.r, w_tl * hi + w_tr * lo + w_bl * lo + w_br * hi, 1e-5);
  EXPECT_NEAR(c.g, w_tl * lo + w_tr * hi + w_bl * lo + w_br * hi, 1e-5);
  EXPECT_NEAR(c.b, w_tl * lo + w_tr * lo + w_bl * hi + w_br * hi, 1e-5);
  // Functions of one parameter get their own channel (noop(v) : v).
  desc = load_in(dir,
                 "void colorpict p\n7 noop noop noop pic.hdr . Px Py\n0\n0\n"
                 "p glow g\n0\n0\n4 1 1 1 0\n"
                 "g polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
  ASSERT_TRUE(desc) << desc.error().message;
  scene = Scene::build(*desc);
  ASSERT_TRUE(scene) << scene.error().message;
  const Rgb one = seen(**scene, down_at(0.25f, 0.75f));
  EXPECT_NEAR(one.r, c.r, 1e-5);
  EXPECT_NEAR(one.g, c.g, 1e-5);
  EXPECT_NEAR(one.b, c.b, 1e-5);
}


/// Loads `scene_text` as the file scene.rad of `dir`, with RAYPATH = . and lib.
Expected<SceneDescription> load_in(const fs::path& dir, const std::string& scene_text) {
  test::write_text(dir / "scene.rad", scene_text);
  LoadOptions options;
  options.working_dir = dir;
  options.xform_search_path = {".", "lib"};
  const std::vector<fs::path> files{"scene.rad"};
  return load_radiance(files, options);
}

const char* const kPatternedGlow =
    "void brightfunc p\n2 v my.cal\n0\n1 3\n"
    "p glow g\n0\n0\n4 2 2 2 0\n"
    "g polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n";

TEST(Pattern, FunctionFilesAreFoundOnTheSearchPathAndRayinitComesFirst) {
  const fs::path dir = test::temp_dir("PatternSearchPath");
  fs::create_directories(dir / "lib");
  // rayinit.cal on the search path replaces RoD's stand-in: `special` is only in it.
  test::write_text(dir / "lib" / "rayinit.cal", "special = 5;\nA1 = arg(1);\n");
  test::write_text(dir / "lib" / "my.cal", "twice(x) : 2 * x;\nv = twice(A1) + special;\n");
  auto desc = load_in(dir, kPatternedGlow);
  ASSERT_TRUE(desc) << desc.error().message;
  ASSERT_EQ(desc->pattern_files.count("my.cal"), 1u);
  EXPECT_EQ(fs::path(desc->pattern_files.at("my.cal")), (dir / "lib" / "my.cal").lexically_normal());
  // The files a farm bundle and an -af hash must include.
  EXPECT_NE(std::find(desc->files_read.begin(), desc->files_read.end(), desc->pattern_files.at("my.cal")),
            desc->files_read.end());
  auto scene = Scene::build(*desc);
  ASSERT_TRUE(scene) << scene.error().message;
  EXPECT_FLOAT_EQ(seen(**scene, down_at(0.5f, 0.5f)).g, 2 * (2 * 3 + 5));

  // Without that rayinit.cal, `special` is undefined: named with its file and line.
  fs::remove(dir / "lib" / "rayinit.cal");
  desc = load_in(dir, kPatternedGlow);
  ASSERT_TRUE(desc) << desc.error().message;
  scene = Scene::build(*desc);
  ASSERT_FALSE(scene);
  EXPECT_EQ(scene.error().message, "my.cal:2: \"special\" is not defined");
}

TEST(Pattern, AMissingFunctionFileIsNamedWithThePatternsFileAndLine) {
  const fs::path dir = test::temp_dir("PatternMissingFile");
  auto desc = load_in(dir, kPatternedGlow);
  ASSERT_TRUE(desc) << desc.error().message;
  auto scene = Scene::build(*desc);
  ASSERT_FALSE(scene);
  EXPECT_EQ(scene.error().code, ErrorCode::not_found);
  EXPECT_EQ(scene.error().message,
            "scene.rad:1: brightfunc \"p\": function file \"my.cal\" not found on the search path (RAYPATH)");
}

// gensky 3 21 12's sky (Radiance's skybright.cal from the shared office scene, with the
// real arguments gensky prints) against the CIE clear-sky formula that skybright.cal
// documents, written out here: RoD's sky is Radiance's.
TEST(Pattern, GenskysClearSkyFollowsTheCieFormula) {
  const fs::path lib = fs::path(test::shared_scenes_dir()) / "office" / "lib";
  if (!fs::exists(lib / "skybright.cal")) GTEST_SKIP() << "no " << (lib / "skybright.cal").string();
  const double a[7] = {1, 11.58, 23.74, 0.6922, 0.067850, -0.617254, 0.783832};
  test::SceneWriter w;
  const int p = w.add(-1, "brightfunc", "skyfunc", std::vector<double>(a, a + 7), {"skybr", "skybright.cal"});
  const int glow = w.add(p, "glow", "sky_glow", {1, 1, 1, 0});
  w.add(glow, "source", "sky", {0, 0, 1, 180});
  w.description.pattern_files["skybright.cal"] = (lib / "skybright.cal").string();
  w.description.pattern_files["rayinit.cal"] = (lib / "rayinit.cal").string();
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  for (const Vec3f d : {Vec3f{0, 0, 1}, normalize(Vec3f{0, -0.6f, 0.8f}), normalize(Vec3f{0.5f, 0.5f, 0.3f})}) {
    const double sun[3] = {a[4], a[5], a[6]};
    const double cos_gamma = d.x * sun[0] + d.y * sun[1] + d.z * sun[2];
    const double gamma = std::acos(std::clamp(cos_gamma, -1.0, 1.0));
    const double sunny = a[1] * (0.91 + 10 * std::exp(-3 * gamma) + 0.45 * cos_gamma * cos_gamma) *
                         (d.z > 0.01 ? 1 - std::exp(-0.32 / d.z) : 1.0) / a[3];
    const double up = std::pow(d.z + 1.01, 10), down = std::pow(d.z + 1.01, -10);
    const double expected = (up * sunny + down * a[2]) / (up + down);
    EXPECT_NEAR(seen(**scene, Ray{{0, 0, 0}, d}).g, expected, 2e-6 * expected) << d.x << " " << d.z;
  }
}

TEST(Pattern, PatternFilesSurviveAnObjGivenFirstAndStayInsideABundle) {
  const fs::path dir = test::temp_dir("PatternObjFirst");
  fs::create_directories(dir / "lib");
  test::write_text(dir / "lib" / "my.cal", "v = A1 * 2;\n");
  test::write_text(dir / "scene.rad", kPatternedGlow);
  test::write_text(dir / "tri.obj", "v 0 0 9\nv 1 0 9\nv 0 1 9\nf 1 2 3\n");
  LoadOptions options;
  options.working_dir = dir;
  options.xform_search_path = {".", "lib"};
  const std::vector<fs::path> files{"tri.obj", "scene.rad"};
  auto desc = load_scene_files(files, options);
  ASSERT_TRUE(desc) << desc.error().message;
  auto scene = Scene::build(*desc);
  ASSERT_TRUE(scene) << scene.error().message;
  EXPECT_FLOAT_EQ(seen(**scene, down_at(3, 3)).g, 2 * 6.0f);
  // A farm bundle's scene may not reach files outside it.
  test::write_text(dir / "escape.rad", "void brightfunc p\n2 v ../outside.cal\n0\n0\n");
  test::write_text(dir.parent_path() / "outside.cal", "v = 1;\n");
  options.confine_to_working_dir = true;
  const std::vector<fs::path> escape{"escape.rad"};
  auto refused = load_scene_files(escape, options);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().message, "escape.rad:1: brightfunc \"p\": file \"../outside.cal\" lies outside the job's files");
  fs::remove(dir.parent_path() / "outside.cal");
}

}  // namespace
}  // namespace rod
