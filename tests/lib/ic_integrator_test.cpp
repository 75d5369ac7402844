// The `ic` integrator against closed forms and against `path` where both must agree.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>

#include "rod/render/bsdf.h"
#include "rod/render/direct_lighting.h"
#include "rod/render/ic_integrator.h"
#include "rod/render/path_integrator.h"
#include "rod/render/renderer.h"
#include "rod/scene/scene.h"
#include "rod/scene/scene_loader.h"
#include "rod/view/view.h"
#include "closed_forms.h"
#include "scene_builder.h"
#include "test_paths.h"

namespace rod {
namespace {

Rgb trace_once(const Scene& scene, const IcSettings& settings, const Ray& ray, IrradianceCache& cache) {
  RayCounters rays;
  IcCounters counters;
  Sampler s(1, 0, 0, 0);
  const IcContext context{scene, settings, cache, nullptr};
  return trace_ic(context, ray, s, rays, counters);
}

std::unique_ptr<IrradianceCache> cache_for(const Scene& scene, const IcSettings& s) {
  return std::make_unique<IrradianceCache>(scene.bounds_min(), scene.bounds_max(), cache_settings_for(scene, s));
}

// Radiance's rule for sources met through mirror-like surfaces (source.c, badcomponent): a
// ray that descends from an ambient sample sees no direct source, however many pure
// specular bounces lie between; a camera ray does. A diffuse patch whose only view of a
// bulb is its reflection in a roughness-0 metal wall (the straight view is blocked by a
// black square) gets nothing from it, while the camera sees the bulb in that wall.
TEST(IcIntegrator, AnAmbientRayDoesNotSeeASourceInAMirrorLikeWall) {
  test::SceneWriter w;
  const int lamp = w.add(-1, "light", "lamp", {100, 100, 100});
  w.add(lamp, "sphere", "bulb", {0, 0, 1, 0.1});
  const int black = w.add(-1, "plastic", "black", {0, 0, 0, 0, 0});
  w.add(black, "polygon", "blocker", {-0.3, -0.3, 0.5, 0.3, -0.3, 0.5, 0.3, 0.3, 0.5, -0.3, 0.3, 0.5});
  const int shiny = w.add(-1, "metal", "shiny", {1, 1, 1, 1, 0});
  w.add(shiny, "polygon", "wall", {1, -3, -1, 1, 3, -1, 1, 3, 3, 1, -3, 3});
  const int grey = w.add(-1, "plastic", "grey", {0.5, 0.5, 0.5, 0, 0});
  w.add(grey, "polygon", "patch", {-0.05, -0.05, 0, 0.05, -0.05, 0, 0.05, 0.05, 0, -0.05, 0.05, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  IcSettings s;
  s.ambient_bounces = 1;
  s.divisions = 1024;
  auto cache = cache_for(**scene, s);
  // Down onto the patch: its light could only come from the bulb's image in the wall.
  EXPECT_NEAR(trace_once(**scene, s, Ray{{0, 0, 0.2f}, {0, 0, -1}}, *cache).g, 0, 1e-6);
  // The camera sees the bulb in the wall: the bulb's image is at (2, 0, 1).
  const Vec3f eye{0, 0, 0.3f};
  const Ray at_image{eye, normalize(Vec3f{2, 0, 1} - eye)};
  EXPECT_GT(trace_once(**scene, s, at_image, *cache).g, 50.0f);
}

// rpict's -lr counts reflections (ray.h's RAYREFL), not passes through a surface: a
// ground under a uniform sky, seen through three small panes of glass with -lr 2, is
// T^3 rho L as with -lr 7 (the panes' reflections of the sky add a little to both), where
// counting each pass cut the view off at the third pane (black). The ground's records
// are made behind the panes, from rays that passed them three times: their own ambient
// rays must not be cut either.
TEST(IcIntegrator, MinusLrCountsReflectionsNotPassesThroughGlass) {
  test::SceneWriter w;
  const double sky_l = 1.5, rho = 0.6, ior = 1.52;
  const int sky = w.add(-1, "glow", "sky", {sky_l, sky_l, sky_l, 0});
  w.add(sky, "source", "dome", {0, 0, 1, 180});
  const int grey = w.add(-1, "plastic", "grey", {rho, rho, rho, 0, 0});
  w.add(grey, "polygon", "ground", {-10, -10, 0, 10, -10, 0, 10, 10, 0, -10, 10, 0});
  const int clear = w.add(-1, "glass", "clear", {1, 1, 1, ior});
  for (const double z : {2.0, 2.1, 2.2})
    w.add(clear, "polygon", "pane", {-0.1, -0.1, z, 0.1, -0.1, z, 0.1, 0.1, z, -0.1, 0.1, z});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  Rgb refl, trans;
  thin_glass(Rgb(1.0f), float(ior), 1.0f, refl, trans);
  const double through = std::pow(double(trans.g), 3) * rho * sky_l;
  const Ray down{{0, 0, 3}, {0, 0, -1}};
  double seen[2] = {0, 0};
  for (const int lr : {2, 7}) {
    IcSettings s;
    s.ambient_bounces = 1;
    s.limits.max_reflections = lr;
    auto cache = cache_for(**scene, s);
    seen[lr == 7] = trace_once(**scene, s, down, *cache).g;
  }
  EXPECT_NEAR(seen[0], seen[1], 0.005 * seen[1]);
  // At least the light through the panes, and no more than that and their reflections
  // of the sky (R L each, a bound).
  EXPECT_GT(seen[0], 0.99 * through);
  EXPECT_LT(seen[0], through + 3 * refl.g * sky_l);
}

// An ambient sample's distance is what it sees (Radiance's raydistance()): through a
// pane whose straight transmission outweighs its diffuse parts, the surface beyond; in a
// flat mirror, what the mirror shows, as far as its image. With Ward's harmonic-mean
// records a floor under a ceiling at height H gets the radius H / mean(cos) = 1.5 H (its
// planes 30 times wider than high, so that next to no sample escapes past them), and
// a pane at 0.4 in between must not change it; a pane that is mostly diffuse must (1.5 x
// 0.4). A mirror ceiling at 0.5 over the floor shows the floor as far as 1.0: the radius
// under a plain ceiling at 1.0. No lights; -av lights every surface the samples meet.
double floor_record_radius(const std::function<void(test::SceneWriter&)>& cover) {
  test::SceneWriter w;
  const int grey = w.add(-1, "plastic", "grey", {0.5, 0.5, 0.5, 0, 0});
  w.add(grey, "polygon", "floor", {-30, -30, 0, 30, -30, 0, 30, 30, 0, -30, 30, 0});
  cover(w);
  auto scene = Scene::build(w.description);
  EXPECT_TRUE(scene) << scene.error().message;
  if (!scene) return 0;
  IcSettings s;
  s.ambient_bounces = 1;
  s.ambient_value = Rgb(1.0f);
  s.super_samples = 0;  // the strata alone: the same directions under every cover
  s.resolution = 128;   // -ar: the least radius 60 / 128, under the mostly diffuse pane's 0.6
  s.records = RecordModel::ward;
  s.guards = CacheGuards{false, false, false, false, false, false};
  auto cache = cache_for(**scene, s);
  trace_once(**scene, s, Ray{{0.1f, 0.2f, 0.3f}, {0, 0, -1}}, *cache);
  const auto records = cache->records_since(0);
  EXPECT_EQ(records.size(), 1u);
  if (records.size() != 1) return 0;
  EXPECT_GT(records[0].radius, cache->settings().min_radius * 1.01f);  // not clamped
  EXPECT_LT(records[0].radius, cache->settings().max_radius * 0.99f);
  return records[0].radius;
}

void add_plane(test::SceneWriter& w, int material, const char* name, double z) {
  w.add(material, "polygon", name, {-30, -30, z, -30, 30, z, 30, 30, z, 30, -30, z});  // facing down
}

TEST(IcIntegrator, AnAmbientSampleSeesThroughClearPanesAndIntoFlatMirrors) {
  const auto ceiling_at = [](double h) {
    return [h](test::SceneWriter& w) { add_plane(w, w.add(-1, "plastic", "white", {0.8, 0.8, 0.8, 0, 0}), "ceiling", h); };
  };
  const double open = floor_record_radius(ceiling_at(1.0));
  EXPECT_NEAR(open, 1.5, 0.03);
  const auto under = [&](const char* type, std::vector<double> reals, std::vector<std::string> strings = {}) {
    return floor_record_radius([&](test::SceneWriter& w) {
      ceiling_at(1.0)(w);
      add_plane(w, w.add(-1, type, "pane_material", reals, strings), "pane", 0.4);
    });
  };
  // Glass's samples near the horizon, where its reflection outweighs its transmission, see
  // the floor's image in the pane instead, at 0.8 of the ceiling's distance: 0.05 %.
  EXPECT_NEAR(under("glass", {1, 1, 1}), open, 2e-3 * open) << "glass";
  EXPECT_NEAR(under("trans", {0.9, 0.9, 0.9, 0, 0, 0.9, 1}), open, 1e-3 * open) << "trans, all specular";
  EXPECT_NEAR(under("BRTDfunc", {0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.05, 0.05, 0.05},
                    {"0", "0", "0", "0.8", "0.8", "0.8", "0", "0", "0", "."}),
              open, 1e-3 * open)
      << "BRTDfunc's straight ray";
  // trans 0.5 of which a fifth specular: 0.1 straight against 0.4 + 0.5 diffuse.
  EXPECT_NEAR(under("trans", {0.8, 0.8, 0.8, 0, 0, 0.5, 0.2}), 1.5 * 0.4, 0.03 * 0.4) << "trans, mostly diffuse";
  const double mirrored = floor_record_radius([](test::SceneWriter& w) {
    add_plane(w, w.add(-1, "mirror", "silver", {0.9, 0.9, 0.9}), "mirror_ceiling", 0.5);
  });
  EXPECT_NEAR(mirrored, open, 1e-3 * open) << "a flat mirror at half the height";
}

// ...and -lr still cuts reflections: a periscope of two mirrors shows a glow wall (no
// light source: every ray sees it) to a camera ray with -lr 2, as rho1 rho2 L, and with
// -lr 1 nothing.
TEST(IcIntegrator, MinusLrCutsTheSecondReflectionOfAPeriscopeAtOne) {
  test::SceneWriter w;
  const double glow_l = 2, rho1 = 0.9, rho2 = 0.8;
  const int glow = w.add(-1, "glow", "wall_glow", {glow_l, glow_l, glow_l, 0});
  w.add(glow, "polygon", "wall", {5, -1, -1, 5, -1, 3, 5, 3, 3, 5, 3, -1});
  // Mirror 1 at x = 1 turns +x into +y (normal (-1, 1, 0)), mirror 2 at y = 1 turns +y
  // into +x (normal (1, -1, 0)); their fronts face the ray.
  const int m1 = w.add(-1, "mirror", "m1", {rho1, rho1, rho1});
  w.add(m1, "polygon", "first", {0.8, -0.2, 0.2, 1.2, 0.2, 0.2, 1.2, 0.2, -0.2, 0.8, -0.2, -0.2});
  const int m2 = w.add(-1, "mirror", "m2", {rho2, rho2, rho2});
  w.add(m2, "polygon", "second", {1.2, 1.2, 0.2, 0.8, 0.8, 0.2, 0.8, 0.8, -0.2, 1.2, 1.2, -0.2});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  const Ray ray{{0, 0, 0}, {1, 0, 0}};
  for (const int lr : {1, 2}) {
    IcSettings s;
    s.limits.max_reflections = lr;
    auto cache = cache_for(**scene, s);
    EXPECT_NEAR(trace_once(**scene, s, ray, *cache).g, lr == 2 ? rho1 * rho2 * glow_l : 0.0, 1e-4) << lr;
  }
}

// A diffuse plane under a uniform sky of radiance L (a `glow` source of radius 0, which
// Radiance does not treat as a light source, so only the ambient sees it): rho L.
TEST(IcIntegrator, PlaneUnderUniformSkyReflectsRhoL) {
  test::SceneWriter w;
  const double sky_l = 1.5, rho = 0.6;
  const int sky = w.add(-1, "glow", "sky", {sky_l, sky_l, sky_l, 0});
  w.add(sky, "source", "dome", {0, 0, 1, 180});
  const int grey = w.add(-1, "plastic", "grey", {rho, rho, rho, 0, 0});
  w.add(grey, "polygon", "ground", {-10, -10, 0, 10, -10, 0, 10, 10, 0, -10, 10, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  IcSettings s;
  s.ambient_bounces = 1;
  auto cache = cache_for(**scene, s);
  const Ray ray{{0, -1, 1}, normalize(Vec3f{0, 1, -1})};
  // Every hemisphere sample escapes to the sky: the stratified estimate is exact.
  EXPECT_NEAR(trace_once(**scene, s, ray, *cache).g, rho * sky_l, 1e-4);
  // With no bounce, -av stands in for the indirect light.
  s.ambient_bounces = 0;
  s.ambient_value = Rgb(0.3f);
  EXPECT_NEAR(trace_once(**scene, s, ray, *cache).g, rho * 0.3, 1e-6);
}

// An unjittered (-dj 0), undivided (-ds 0) distant source is sampled at its centre, as
// rpict aims: a wall's edge that hides the source's far half but not its centre leaves
// the point lit, and one that hides the centre leaves it dark. (The single cell's middle
// once lay 0.7 of the radius off the centre and moved every hard shadow.)
TEST(IcIntegrator, UnjitteredDistantSourceIsAimedAtItsCentre) {
  const double radiance = 2, rho = 0.5, half_angle = 10 * kPi / 180;
  for (const double offset_deg : {-4.0, 4.0}) {  // the wall's edge, from the centre
    test::SceneWriter w;
    const int sun = w.add(-1, "light", "sun", {radiance, radiance, radiance});
    w.add(sun, "source", "disc", {0, 0, 1, 2 * half_angle * 180 / kPi});
    const int grey = w.add(-1, "plastic", "grey", {rho, rho, rho, 0, 0});
    w.add(grey, "polygon", "ground", {-10, -10, 0, 10, -10, 0, 10, 10, 0, -10, 10, 0});
    // A black wall over x > e at height 1 (a roof): from the origin it hides the source's
    // directions with x / z > e, i.e. beyond offset_deg from the zenith towards +x.
    const double e = std::tan(offset_deg * kPi / 180);
    const int black = w.add(-1, "plastic", "black", {0, 0, 0, 0, 0});
    w.add(black, "polygon", "roof", {e, -10, 1, 10, -10, 1, 10, 10, 1, e, 10, 1});
    auto scene = Scene::build(w.description);
    ASSERT_TRUE(scene) << scene.error().message;
    IcSettings s;
    s.direct.jitter = 0;
    s.direct.sampling = 0;
    auto cache = cache_for(**scene, s);
    const Ray ray{{0, -0.5f, 0.5f}, normalize(Vec3f{0, 0.5f, -0.5f})};
    const double lit = rho * radiance * 2 * kPi * (1 - std::cos(half_angle)) / kPi;
    const float got = trace_once(**scene, s, ray, *cache).g;
    if (offset_deg > 0)
      EXPECT_NEAR(got, lit, 0.02 * lit) << "the centre is seen: all the source's light";
    else
      EXPECT_NEAR(got, 0, 1e-6) << "the centre is hidden";
  }
}

// Direct light from an area source split by -ds: Lambert's formula; and ambient rays
// that reach the source add nothing (it was counted as direct light), so -ab 1 gives the
// same value when nothing else reflects.
TEST(IcIntegrator, AreaLightMatchesLambertAndIsCountedOnce) {
  test::SceneWriter w;
  const double le = 10, rho = 0.5;
  const int lamp = w.add(-1, "light", "lamp", {le, le, le});
  // 1 x 1 m panel at 1.5 m, facing down (clockwise seen from above).
  w.add(lamp, "polygon", "panel", {-0.5, -0.5, 1.5, -0.5, 0.5, 1.5, 0.5, 0.5, 1.5, 0.5, -0.5, 1.5});
  const int grey = w.add(-1, "plastic", "grey", {rho, rho, rho, 0, 0});
  // A floor 100 m wide: ray offsets scale with the scene (5e-4 here), and a shadow ray
  // must still stop short of the light 1.5 m away (it once overshot into the panel).
  w.add(grey, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  const std::vector<Vec3d> panel{{-0.5, -0.5, 1.5}, {-0.5, 0.5, 1.5}, {0.5, 0.5, 1.5}, {0.5, -0.5, 1.5}};
  const Vec3d p{0.7, 0.2, 0};
  const double expected = rho / kPiD * test::lambert_polygon_irradiance(panel, p, {0, 0, 1}, le);
  IcSettings s;
  s.direct.sampling = 0.02f;  // small pieces: the centre rule's error is O(ds^2)
  s.direct.threshold = 0;     // test every piece
  auto cache = cache_for(**scene, s);
  const Ray ray{Vec3f(p) + Vec3f{0, 0, 1}, {0, 0, -1}};
  const double direct = trace_once(**scene, s, ray, *cache).g;
  EXPECT_NEAR(direct, expected, 2e-3 * expected);
  s.ambient_bounces = 1;
  auto cache1 = cache_for(**scene, s);
  EXPECT_NEAR(trace_once(**scene, s, ray, *cache1).g, direct, 1e-6 * expected);
}

// A parallelogram source is split as Radiance splits a flat source (srcsamp.c,
// flt_partit): halved across its longer side while a part's half side exceeds ds / 2 of
// its distance (a camera ray's weight is 1), at most 64 parts. Counted by hand for a floor
// point under the middle of the light, -ds .25 (half sides up to 0.125 of the distance):
// a 1 x 1 m square at 10 m stays whole; at 3 m its half side 0.5 exceeds 0.375, halves of
// 0.25 do not exceed 0.377: four parts; at 1 m sixteen; a 2 x 0.5 m rectangle at 3 m is
// cut across its length only, into four 0.5 x 0.5 m parts. The value is Lambert's within
// the midpoint rule's error on each part, about 2/3 (h/d)^2 per axis for half side h at
// distance d.
Rgb trace_counted(const Scene& scene, const IcSettings& settings, const Ray& ray, RayCounters& rays) {
  IcCounters counters;
  Sampler sampler(1, 0, 0, 0);
  auto cache = cache_for(scene, settings);
  const IcContext context{scene, settings, *cache, nullptr};
  return trace_ic(context, ray, sampler, rays, counters);
}

TEST(IcIntegrator, AParallelogramSourceSplitsAsRadiancesFlatSources) {
  const double le = 10, rho = 0.5;
  struct Case {
    double half_x, half_y, height;
    int parts;
    double part_half;  // a part's half side
  };
  for (const Case& k : {Case{0.5, 0.5, 10, 1, 0.5}, Case{0.5, 0.5, 3, 4, 0.25}, Case{0.5, 0.5, 1, 16, 0.125},
                        Case{1, 0.25, 3, 4, 0.25}}) {
    test::SceneWriter w;
    const int lamp = w.add(-1, "light", "lamp", {le, le, le});
    const double x = k.half_x, y = k.half_y, h = k.height;
    w.add(lamp, "polygon", "panel", {-x, -y, h, -x, y, h, x, y, h, x, -y, h});  // facing down
    const int grey = w.add(-1, "plastic", "grey", {rho, rho, rho, 0, 0});
    w.add(grey, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
    auto scene = Scene::build(w.description);
    ASSERT_TRUE(scene) << scene.error().message;
    ASSERT_EQ((*scene)->lights().size(), 1u);
    EXPECT_EQ((*scene)->lights()[0].shape, LightShape::parallelogram);
    IcSettings s;
    s.direct.threshold = 0;  // test every piece
    // As an ambient sample's hit of weight 1 sees it (the camera's pieces are finer).
    SurfaceHit hit;
    hit.position = {0, 0, 0};
    hit.normal = {0, 0, 1};
    hit.flat = true;
    Sampler sampler(1, 0, 0, 0);
    RayCounters rays;
    const Material& grey_m = (*scene)->materials()[(*scene)->lights()[0].material == 0 ? 1 : 0];
    const double got = direct_light(**scene, grey_m, hit, {0, 0, 1}, 1, {}, s.direct, sampler, rays).g;
    SCOPED_TRACE(testing::Message() << 2 * x << " x " << 2 * y << " m at " << h << " m");
    EXPECT_EQ(rays.shadow, k.parts);
    const double expected = rho / kPiD *
                            test::lambert_polygon_irradiance({{-x, -y, h}, {-x, y, h}, {x, y, h}, {x, -y, h}},
                                                             {0, 0, 0}, {0, 0, 1}, le);
    const double ratio = k.part_half / h;
    EXPECT_NEAR(got, expected, 2 * (2.0 / 3.0) * ratio * ratio * expected);
  }
}

// A glossy floor (roughness 0.05) seen from the camera in the mirror direction of a 2 x 1
// m light's centre: its highlight against a brute-force integral of the same BSDF over
// the light (800 x 400 points). At -ds .25 Radiance's rule keeps the pieces wider than
// the lobe, and the highlight is what the piece centres happen to meet; the camera's
// view splits pieces to the lobe's angle (measured: 48 pieces, 0.45 % under the integral).
// The same point seen by an ambient sample (`seen` false, Radiance's rule: 8 pieces) is
// 5.5 % under it: the test would catch the rule lost.
TEST(IcIntegrator, AHighlightSeenByTheCameraIsSplitToTheLobe) {
  const double le = 10;
  test::SceneWriter w;
  const int lamp = w.add(-1, "light", "lamp", {le, le, le});
  const double x0 = 0.5, x1 = 2.5, y0 = -0.5, y1 = 0.5, h = 2;
  w.add(lamp, "polygon", "panel", {x0, y0, h, x0, y1, h, x1, y1, h, x1, y0, h});  // facing down
  const int gloss = w.add(-1, "plastic", "gloss", {0.5, 0.5, 0.5, 0.05, 0.05});
  w.add(gloss, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  const Vec3f eye{-1.5f, 0, 2}, p{0, 0, 0};
  const Vec3f wo = normalize(eye - p), n{0, 0, 1};
  const Material& m = (*scene)->materials()[(*scene)->lights()[0].material == 0 ? 1 : 0];
  ASSERT_EQ(m.kind, MaterialKind::plastic);
  const NormalLobes lobes = normal_lobes(m, wo.z);
  double exact = 0;
  constexpr int kU = 800, kV = 400;
  const double cell = (x1 - x0) * (y1 - y0) / (kU * kV);
  for (int i = 0; i < kU; ++i)
    for (int j = 0; j < kV; ++j) {
      const Vec3f q{float(x0 + (x1 - x0) * (i + 0.5) / kU), float(y0 + (y1 - y0) * (j + 0.5) / kV), float(h)};
      const Vec3f d = q - p;
      const float d2 = length_squared(d);
      const Vec3f wi = d / std::sqrt(d2);
      exact += eval_lobes(lobes, n, wo, wi, wo.z, 0, false).g * le * wi.z * cell / d2;
    }
  IcSettings s;  // -ds .25
  s.direct.threshold = 0;
  RayCounters seen_rays;
  const double seen = trace_counted(**scene, s, Ray{eye, -wo}, seen_rays).g;
  EXPECT_NEAR(seen, exact, 0.03 * exact) << "the camera's view of the highlight";
  // As an ambient sample sees it, with Radiance's pieces (direct_light's default).
  SurfaceHit hit;
  hit.position = p;
  hit.normal = n;
  hit.flat = true;
  Sampler sampler(1, 0, 0, 0);
  RayCounters rays;
  const double unseen = direct_light(**scene, m, hit, wo, 1, {}, s.direct, sampler, rays).g;
  EXPECT_GT(std::fabs(unseen - exact), 3 * std::fabs(seen - exact));
  EXPECT_LT(rays.shadow, seen_rays.shadow);
}

// The pieces left untested are weighed by their light's hit rate over the render so far
// (source.c's ntests/nhits). A floor point under a bright 0.2 m square light (4 pieces at
// -ds .05) has a dim 2 x 2 m panel to one side, a tenth as bright and hidden by a black
// blocker, in 64 pieces (8 x 8, half sides 0.125 m at 3.6 m or more) too dim for -dt .05
// to test. Its light is the square's alone: what every piece tested (-dt 0) gives, and
// Lambert's. Without hit rates the panel's pieces get the tested pieces' rate, 1, and add
// its unshadowed tenth; once a render has found the panel's rays blocked (here: the -dt 0
// call), they add nothing.
TEST(IcIntegrator, UntestedPiecesOfAHiddenLightAddWhatTheirLightsHitRateSays) {
  const double le = 100, rho = 0.5;
  test::SceneWriter w;
  const int lamp = w.add(-1, "light", "lamp", {le, le, le});
  w.add(lamp, "polygon", "square", {-0.1, -0.1, 2, -0.1, 0.1, 2, 0.1, 0.1, 2, 0.1, -0.1, 2});  // facing down
  const double le_dim = 2.5;
  const int dim = w.add(-1, "light", "dim", {le_dim, le_dim, le_dim});
  w.add(dim, "polygon", "panel", {3, -1, 2, 3, 1, 2, 5, 1, 2, 5, -1, 2});
  const int black = w.add(-1, "plastic", "black", {0, 0, 0, 0, 0});
  w.add(black, "polygon", "blocker", {1, -1, 1, 3, -1, 1, 3, 1, 1, 1, 1, 1});
  const int grey = w.add(-1, "plastic", "grey", {rho, rho, rho, 0, 0});
  w.add(grey, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  ASSERT_EQ((*scene)->lights().size(), 2u);
  const auto grey_m = std::find_if((*scene)->materials().begin(), (*scene)->materials().end(),
                                   [](const Material& m) { return m.kind == MaterialKind::plastic && m.color.g > 0; });
  ASSERT_NE(grey_m, (*scene)->materials().end());
  SurfaceHit hit;
  hit.position = {0, 0, 0};
  hit.normal = {0, 0, 1};
  hit.flat = true;
  DirectSettings all;
  all.sampling = 0.05f;
  all.threshold = 0;
  DirectSettings usual = all;
  usual.threshold = 0.05f;
  const auto light = [&](const DirectSettings& d, SourceTally* tally, std::int64_t& shadow_rays) {
    Sampler sampler(1, 0, 0, 0);
    RayCounters rays;
    const double g = direct_light(**scene, *grey_m, hit, {0, 0, 1}, 1, {}, d, sampler, rays, false, tally).g;
    shadow_rays = rays.shadow;
    return g;
  };
  SourceTally tally;
  std::int64_t rays_all = 0, rays_usual = 0, rays_unweighed = 0;
  const double every_piece = light(all, &tally, rays_all);
  EXPECT_EQ(rays_all, 4 + 64);
  EXPECT_EQ(tally.rate(0), 1.0);  // the square (the first light)
  EXPECT_EQ(tally.rate(1), 0.0);  // the hidden panel
  const double square = rho / kPiD *
                        test::lambert_polygon_irradiance({{-0.1, -0.1, 2}, {-0.1, 0.1, 2}, {0.1, 0.1, 2}, {0.1, -0.1, 2}},
                                                         {0, 0, 0}, {0, 0, 1}, le);
  EXPECT_NEAR(every_piece, square, 2 * (2.0 / 3.0) * 0.025 * 0.025 * square);  // the midpoint rule's bound
  const double weighed = light(usual, &tally, rays_usual);
  EXPECT_EQ(rays_usual, 4);  // the square's pieces only
  EXPECT_NEAR(weighed, every_piece, 1e-6 * every_piece);
  const double unweighed = light(usual, nullptr, rays_unweighed);
  EXPECT_EQ(rays_unweighed, rays_usual);
  // The panel unshadowed: its Lambert value from the floor point.
  const double panel = rho / kPiD *
                       test::lambert_polygon_irradiance({{3, -1, 2}, {3, 1, 2}, {5, 1, 2}, {5, -1, 2}}, {0, 0, 0},
                                                        {0, 0, 1}, le_dim);
  const double ratio = 0.125 / std::sqrt(13.0);
  EXPECT_NEAR(unweighed - every_piece, panel, 2 * (2.0 / 3.0) * ratio * ratio * panel);
}

// A light triangle that pierces the floor: the floor's point sees only the part above its
// plane, a trapezoid, in closed form. In the first case the floor passes through the
// midpoints of the edges, so the first split leaves one quarter wholly below (dropped
// whole); in the second through the quarter points, so two of the first quarters straddle
// it and must be split on, not dropped. Turned to face away, the light gives nothing.
TEST(IcIntegrator, LightPiercingTheSurfaceLightsItFromTheAbovePartOnly) {
  const double le = 10, rho = 0.5;
  struct Case {
    Vec3d a, b, c;  // facing -x, towards p
    double cut;     // the floor crosses edges ca and cb at this fraction from a and b
  };
  const Case cases[] = {{{3, -0.25, 0.5}, {3, 0.25, 0.5}, {3, 0, -0.5}, 0.5},
                        {{3, -0.125, 0.25}, {3, 0.125, 0.25}, {3, 0, -0.75}, 0.25}};
  const Vec3d p{0, 0, 0};
  for (const Case& k : cases) {
    for (const bool facing : {true, false}) {
      test::SceneWriter w;
      const int lamp = w.add(-1, "light", "lamp", {le, le, le});
      const Vec3d first = facing ? k.a : k.b, second = facing ? k.b : k.a;
      w.add(lamp, "polygon", "panel",
            {first.x, first.y, first.z, second.x, second.y, second.z, k.c.x, k.c.y, k.c.z});
      const int grey = w.add(-1, "plastic", "grey", {rho, rho, rho, 0, 0});
      w.add(grey, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
      auto scene = Scene::build(w.description);
      ASSERT_TRUE(scene) << scene.error().message;
      IcSettings s;
      // Every triangle splits the most times (64 pieces 0.015-0.02 of their 3 m distance
      // across): the centre rule's error is then about 6e-4 of the value.
      s.direct.sampling = 0.02f;
      s.direct.threshold = 0;  // test every piece
      auto cache = cache_for(**scene, s);
      const Ray ray{Vec3f(p) + Vec3f{0, 0, 1}, {0, 0, -1}};
      const double got = trace_once(**scene, s, ray, *cache).g;
      if (!facing) {
        EXPECT_EQ(got, 0.0);
        continue;
      }
      const std::vector<Vec3d> above{k.a, k.b, k.b + (k.c - k.b) * k.cut, k.a + (k.c - k.a) * k.cut};
      const double expected = rho / kPiD * test::lambert_polygon_irradiance(above, p, {0, 0, 1}, le);
      EXPECT_NEAR(got, expected, 2e-3 * expected) << "cut " << k.cut;
    }
  }
}

// Radiance's illum (source.c): a window whose light `ic` samples as a source. Here a 1 x 1
// m window in an otherwise open ceiling, facing down, radiance L; behind it a smaller sky
// panel (a glow of radius 0, which no one samples as a source) of the same radiance, seen
// from the floor point only through the window. The floor gets the window's light by
// Lambert's formula with -ab 0; with -ab 1 the ambient rays that meet the window's front
// add nothing (its light was counted), where without the illum they would find the sky;
// the camera looks through the window at the sky.
std::vector<Vec3d> window_corners(double z) { return {{-0.5, -0.5, z}, {-0.5, 0.5, z}, {0.5, 0.5, z}, {0.5, -0.5, z}}; }

test::SceneWriter window_scene(double le, double rho, bool window_faces_down, bool with_window = true) {
  test::SceneWriter w;
  const int sky = w.add(-1, "glow", "sky", {le, le, le, 0});
  // At z 1.55, 0.9 m across: from p below, all of it lies behind the window.
  w.add(sky, "polygon", "sky_panel", {-0.45, -0.45, 1.55, -0.45, 0.45, 1.55, 0.45, 0.45, 1.55, 0.45, -0.45, 1.55});
  if (with_window) {
    const int window = w.add(-1, "illum", "window", {le, le, le}, {"void"});
    std::vector<double> v;
    auto corners = window_corners(1.5);
    if (!window_faces_down) std::reverse(corners.begin(), corners.end());
    for (const Vec3d& c : corners) v.insert(v.end(), {c.x, c.y, c.z});
    w.add(window, "polygon", "pane", v);
  }
  const int grey = w.add(-1, "plastic", "grey", {rho, rho, rho, 0, 0});
  w.add(grey, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
  return w;
}

TEST(IcIntegrator, AnIllumWindowIsSampledAsASourceAndCountedOnce) {
  const double le = 3, rho = 0.5;
  auto scene = Scene::build(window_scene(le, rho, true).description);
  ASSERT_TRUE(scene) << scene.error().message;
  EXPECT_EQ((*scene)->stats().illum_sources, 1) << "the square window is one parallelogram";
  const Vec3d p{0.7, 0.2, 0};
  const double expected = rho / kPiD * test::lambert_polygon_irradiance(window_corners(1.5), p, {0, 0, 1}, le);
  IcSettings s;
  s.direct.sampling = 0.02f;  // small pieces: the centre rule's error is O(ds^2)
  s.direct.threshold = 0;
  auto cache = cache_for(**scene, s);
  const Ray down{Vec3f(p) + Vec3f{0, 0, 1}, {0, 0, -1}};
  const double direct = trace_once(**scene, s, down, *cache).g;
  EXPECT_NEAR(direct, expected, 2e-3 * expected);
  s.ambient_bounces = 1;
  s.divisions = 1024;
  auto cache1 = cache_for(**scene, s);
  EXPECT_NEAR(trace_once(**scene, s, down, *cache1).g, direct, 1e-6 * expected)
      << "an ambient ray that meets the window's front adds nothing";
  // The camera sees the sky through the (void) illum.
  EXPECT_NEAR(trace_once(**scene, s, Ray{{0, 0, 1}, {0, 0, 1}}, *cache1).g, le, 1e-6 * le);
}

// Turned to face the sky, the window lights nothing below it, and an ambient ray meets its
// back: there it is its alternate material (void: it passes), and the floor sees the sky
// as it would with no window at all (the same hemisphere samples: equal to float noise).
TEST(IcIntegrator, AnIllumSeenFromBehindIsItsAlternateMaterial) {
  const double le = 3, rho = 0.5;
  IcSettings s;
  s.ambient_bounces = 1;
  s.divisions = 1024;
  const Ray down{{0.7f, 0.2f, 1}, {0, 0, -1}};
  auto turned = Scene::build(window_scene(le, rho, false).description);
  auto bare = Scene::build(window_scene(le, rho, false, false).description);
  ASSERT_TRUE(turned && bare);
  auto cache = cache_for(**turned, s);
  auto bare_cache = cache_for(**bare, s);
  const double got = trace_once(**turned, s, down, *cache).g;
  const double without = trace_once(**bare, s, down, *bare_cache).g;
  const double sky = rho / kPiD *
                     test::lambert_polygon_irradiance({{-0.45, -0.45, 1.55}, {0.45, -0.45, 1.55}, {0.45, 0.45, 1.55},
                                                       {-0.45, 0.45, 1.55}},
                                                      {0.7, 0.2, 0}, {0, 0, 1}, le);
  ASSERT_GT(without, 0.5 * sky) << "the ambient rays find the sky";
  EXPECT_NEAR(got, without, 1e-4 * without);
}

// `path` never samples an illum (its light would be counted twice): it finds the sky
// behind the window through it, by next-event estimation of the sky panel and by bounces.
// The mean over many paths of one pixel is the sky's Lambert value, within 4 standard
// errors; sampling the illum too would double it. (The sky lies 5 cm behind the window:
// shadow rays that crossed it from a new origin off its plane once ended past the sky's
// plane when slanted, and a fifth of them were shadowed, 12 % of the light.)
TEST(IcIntegrator, PathFindsTheLightBehindAnIllumAndDoesNotSampleIt) {
  const double le = 3, rho = 0.5;
  auto scene = Scene::build(window_scene(le, rho, true).description);
  ASSERT_TRUE(scene) << scene.error().message;
  for (const Light& l : (*scene)->lights()) {
    if (l.illum) {
      EXPECT_EQ(l.select_probability, 0.0f);
    }
  }
  // With illums alone there is nothing for next-event estimation to choose.
  test::SceneWriter alone;
  const int window = alone.add(-1, "illum", "window", {le, le, le}, {"void"});
  alone.add(window, "polygon", "pane", {-0.5, -0.5, 1.5, -0.5, 0.5, 1.5, 0.5, 0.5, 1.5, 0.5, -0.5, 1.5});
  auto only_illum = Scene::build(alone.description);
  ASSERT_TRUE(only_illum) << only_illum.error().message;
  EXPECT_EQ((*only_illum)->lights().size(), 1u);
  EXPECT_TRUE((*only_illum)->light_cdf().empty());
  const Vec3d p{0.7, 0.2, 0};
  const double expected = rho / kPiD *
                          test::lambert_polygon_irradiance({{-0.45, -0.45, 1.55}, {0.45, -0.45, 1.55},
                                                            {0.45, 0.45, 1.55}, {-0.45, 0.45, 1.55}},
                                                           p, {0, 0, 1}, le);
  const Ray down{Vec3f(p) + Vec3f{0, 0, 1}, {0, 0, -1}};
  constexpr int kPaths = 20000;
  double sum = 0, sum2 = 0;
  RayCounters rays;
  for (int k = 0; k < kPaths; ++k) {
    Sampler sampler(7, 0, 0, std::uint32_t(k));
    const double v = trace_path(**scene, down, sampler, PathSettings{}, rays).g;
    sum += v;
    sum2 += v * v;
  }
  const double mean = sum / kPaths;
  const double error = std::sqrt(std::max(0.0, sum2 / kPaths - mean * mean) / kPaths);
  EXPECT_NEAR(mean, expected, 4 * error + 1e-3 * expected) << "standard error " << error;
}

// A ray that passes an invisible illum goes on along its own line, as Radiance's
// raytrans() does. A floor 200 m wide (ray offsets of 1e-3) is white up to x = 1.9995 and
// black beyond; a ray from (0, 0, 2) down at 45 degrees crosses a void illum at z = 1 and
// meets the floor at x = 2, on the black side. Restarted from an origin moved 1e-3 off the
// illum, as it once was, its line met the floor at x = 1.999, on the white side. Both
// integrators must see what they see without the illum: black.
TEST(IcIntegrator, ARayPassingAnInvisibleIllumKeepsItsLine) {
  for (const bool with_illum : {true, false}) {
    test::SceneWriter w;
    const int sun = w.add(-1, "light", "sun", {1e4, 1e4, 1e4});
    w.add(sun, "source", "disc", {0, 0, 1, 1});
    const int white = w.add(-1, "plastic", "white", {0.8, 0.8, 0.8, 0, 0});
    const int black = w.add(-1, "plastic", "black", {0, 0, 0, 0, 0});
    w.add(white, "polygon", "lit", {-100, -100, 0, 1.9995, -100, 0, 1.9995, 100, 0, -100, 100, 0});
    w.add(black, "polygon", "dark", {1.9995, -100, 0, 100, -100, 0, 100, 100, 0, 1.9995, 100, 0});
    if (with_illum) {
      const int window = w.add(-1, "illum", "window", {0, 0, 0}, {"void"});
      w.add(window, "polygon", "pane", {-10, -10, 1, 10, -10, 1, 10, 10, 1, -10, 10, 1});
    }
    auto scene = Scene::build(w.description);
    ASSERT_TRUE(scene) << scene.error().message;
    const Ray ray{{0, 0, 2}, normalize(Vec3f{1, 0, -1})};
    IcSettings s;
    auto cache = cache_for(**scene, s);
    EXPECT_EQ(trace_once(**scene, s, ray, *cache).g, 0.0f) << (with_illum ? "through the illum" : "alone");
    RayCounters rays;
    Sampler sampler(3, 0, 0, 0);
    EXPECT_EQ(trace_path(**scene, ray, sampler, PathSettings{}, rays).g, 0.0f)
        << (with_illum ? "through the illum" : "alone");
  }
}

struct Rendered {
  Image image;
  RenderStats stats;
};

Rendered render(const Scene& scene, const View& view, ImageSize size, RenderSettings settings) {
  std::unique_ptr<IrradianceCache> cache;
  if (settings.method == Method::ic) {
    cache = cache_for(scene, settings.ic);
    settings.cache = cache.get();
  }
  RenderStats stats;
  auto image = render_image(scene, view, size, settings, stats);
  EXPECT_TRUE(image);
  return {std::move(*image), stats};
}

struct Cornell {
  std::unique_ptr<Scene> scene;
  View view;
};

Cornell load_cornell() {
  const auto dir = test::shared_scenes_dir() / "cornell";
  const std::vector<std::filesystem::path> files{dir / "cornell.rad"};
  auto description = load_scene_files(files, {});
  EXPECT_TRUE(description) << description.error().message;
  auto scene = Scene::build(*description);
  EXPECT_TRUE(scene);
  auto v = read_view_file(dir / "cornell.vf");
  EXPECT_TRUE(v);
  auto view = setup_view(*v);
  EXPECT_TRUE(view);
  return {std::move(*scene), *view};
}

double mean_luminance(const Image& im) {
  double sum = 0;
  for (int j = 0; j < im.height; ++j)
    for (int i = 0; i < im.width; ++i) sum += brightness(im.at(i, j));
  return sum / (double(im.width) * im.height);
}

struct MeanAndError {
  double mean = 0, standard_error = 0;
};

/// Mean luminance over `runs` renders with seeds 1..runs, and its standard error from
/// the spread between the runs.
MeanAndError mean_over_seeds(const Scene& scene, const View& view, ImageSize size,
                             RenderSettings settings, int runs) {
  std::vector<double> means;
  for (int r = 1; r <= runs; ++r) {
    settings.seed = std::uint64_t(r);
    means.push_back(mean_luminance(render(scene, view, size, settings).image));
  }
  double m = 0;
  for (const double v : means) m += v;
  m /= runs;
  double var = 0;
  for (const double v : means) var += (v - m) * (v - m);
  var /= runs - 1;
  return {m, std::sqrt(var / runs)};
}

// -ab N follows the light over N + 1 surfaces (the camera's hit, N ambient hits, direct
// light at the last), which in an all-diffuse scene are exactly the paths of `path -lr N`
// (N reflected rays, direct light at each of the N + 1 vertices). Without the cache
// (-aa 0: every ambient value sampled afresh) and with fine source pieces, `ic` is an
// unbiased estimator of the same image, so the means agree within their noise, measured
// from the spread of renders with other seeds (5 standard errors: the runs are few).
// (With the cache, interpolation adds a bias of its own, charted in bench/README.md.)
TEST(IcIntegrator, CornellMeanMatchesPathWithSameBouncesWithoutCache) {
  if (!std::filesystem::exists(test::shared_scenes_dir() / "cornell")) GTEST_SKIP() << "no shared scenes";
  auto c = load_cornell();
  const ImageSize size{24, 24};
  RenderSettings ic;
  ic.method = Method::ic;
  ic.spp = 2;
  ic.ic.ambient_bounces = 2;
  ic.ic.accuracy = 0;
  ic.ic.divisions = 32;
  ic.ic.super_samples = 0;
  ic.ic.direct.sampling = 0.05f;
  ic.ic.direct.threshold = 0;
  const MeanAndError a = mean_over_seeds(*c.scene, c.view, size, ic, 6);
  RenderSettings path;
  path.spp = 32;
  path.path.max_reflections = 2;
  path.path.min_weight = 0;
  const MeanAndError b = mean_over_seeds(*c.scene, c.view, size, path, 3);
  const double se = std::hypot(a.standard_error, b.standard_error);
  EXPECT_NEAR(a.mean, b.mean, 5 * se) << "ic " << a.mean << " +- " << a.standard_error << ", path "
                                      << b.mean << " +- " << b.standard_error;
  // Ambient rays that find the bright ceiling round the lamp make -aa 0 noisy: the
  // standard error measured 4% of the mean here, so this catches errors over ~20%
  // (a light counted twice, a bounce lost); the sharp checks are the closed forms above.
  EXPECT_LT(se, 0.06 * b.mean);
}

// The deterministic mode: the same picture for one and for two threads, bit for bit.
TEST(IcIntegrator, DeterministicModeIgnoresThreadCount) {
  if (!std::filesystem::exists(test::shared_scenes_dir() / "cornell")) GTEST_SKIP() << "no shared scenes";
  auto c = load_cornell();
  const ImageSize size{40, 40};
  RenderSettings s;
  s.method = Method::ic;
  s.spp = 1;
  s.deterministic = true;
  s.ic.ambient_bounces = 1;
  s.ic.divisions = 64;
  s.ic.super_samples = 16;
  s.threads = 1;
  const auto one = render(*c.scene, c.view, size, s);
  s.threads = 2;
  const auto two = render(*c.scene, c.view, size, s);
  int differ = 0;
  for (int j = 0; j < size.y; ++j)
    for (int i = 0; i < size.x; ++i) {
      const Rgb p = one.image.at(i, j), q = two.image.at(i, j);
      differ += p.r != q.r || p.g != q.g || p.b != q.b;
    }
  EXPECT_EQ(differ, 0);
  EXPECT_EQ(one.stats.records_after, two.stats.records_after);
}

}  // namespace
}  // namespace rod
