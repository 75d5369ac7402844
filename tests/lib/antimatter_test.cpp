// Radiance's antimatter (m_clip.c), mixtures (raymixture()) and the material types RoD
// renders as the nearest one it has: geometry where the answer is known, and the mapping
// of each type's arguments.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "rod/render/ic_integrator.h"
#include "rod/render/path_integrator.h"
#include "rod/scene/scene.h"
#include "scene_builder.h"

namespace rod {
namespace {

/// A wall 0.2 thick (x from -0.1 to 0.1, a closed box of `wall_mat`), a blue backdrop at
/// x = -2, and an antimatter box (y, z within +-0.3 of 0, x from -0.2 to 0.2) that cuts a
/// square hole through the wall; `shown` its first modifier ("void" or "wall_mat").
SceneDescription wall_with_hole(const std::string& shown) {
  test::SceneWriter w;
  const int wall = w.add(-1, "plastic", "wall_mat", {0.5, 0.5, 0.5, 0, 0});
  const int blue = w.add(-1, "plastic", "blue", {0.1, 0.1, 0.8, 0, 0});
  std::vector<std::string> cut{shown};
  if (shown != "wall_mat") cut.push_back("wall_mat");
  const int eraser = w.add(-1, "antimatter", "eraser", {}, cut);
  // An axis-aligned box of material m from lo to hi, faces outward (counter-clockwise
  // seen from outside).
  const auto box = [&](int m, const std::string& name, const Vec3d& lo, const Vec3d& hi) {
    const double x0 = lo.x, y0 = lo.y, z0 = lo.z, x1 = hi.x, y1 = hi.y, z1 = hi.z;
    w.add(m, "polygon", name + "_xm", {x0, y0, z0, x0, y0, z1, x0, y1, z1, x0, y1, z0});
    w.add(m, "polygon", name + "_xp", {x1, y0, z0, x1, y1, z0, x1, y1, z1, x1, y0, z1});
    w.add(m, "polygon", name + "_ym", {x0, y0, z0, x1, y0, z0, x1, y0, z1, x0, y0, z1});
    w.add(m, "polygon", name + "_yp", {x0, y1, z0, x0, y1, z1, x1, y1, z1, x1, y1, z0});
    w.add(m, "polygon", name + "_zm", {x0, y0, z0, x0, y1, z0, x1, y1, z0, x1, y0, z0});
    w.add(m, "polygon", name + "_zp", {x0, y0, z1, x1, y0, z1, x1, y1, z1, x0, y1, z1});
  };
  box(wall, "wall", {-0.1, -3, -3}, {0.1, 3, 3});
  box(eraser, "hole", {-0.2, -0.3, -0.3}, {0.2, 0.3, 0.3});
  w.add(blue, "polygon", "backdrop", {-2, -5, -5, -2, 5, -5, -2, 5, 5, -2, -5, 5});  // facing +x
  return w.description;
}

std::string hit_name(const Scene& scene, const SceneDescription& d, const Ray& ray) {
  SurfaceHit hit;
  if (!scene.intersect(ray, hit)) return "nothing";
  return d.objects[hit.object].name + "/" + d.objects[scene.materials()[hit.material].object].name;
}

// Through the hole a ray meets the backdrop; beside it, the wall; shadow rays alike. A
// ray that starts inside the antimatter box (in the wall's cut part) passes too.
TEST(Antimatter, CutsAHoleThroughTheWallForEveryRay) {
  const SceneDescription d = wall_with_hole("void");
  auto scene = Scene::build(d);
  ASSERT_TRUE(scene) << scene.error().message;
  const Ray through{{2, 0.1f, -0.1f}, {-1, 0, 0}}, beside{{2, 1, 0}, {-1, 0, 0}};
  EXPECT_EQ(hit_name(**scene, d, through), "backdrop/blue");
  EXPECT_EQ(hit_name(**scene, d, beside), "wall_xp/wall_mat");
  Ray shadow = through;
  shadow.tfar = 3.9f;  // short of the backdrop
  EXPECT_FALSE((*scene)->occluded(shadow));
  shadow = beside;
  shadow.tfar = 3.9f;
  EXPECT_TRUE((*scene)->occluded(shadow));
  const Ray from_inside{{0.15f, 0.2f, 0}, {-1, 0, 0}};  // in the eraser, outside the wall
  EXPECT_EQ(hit_name(**scene, d, from_inside), "backdrop/blue");
  const Ray in_the_cut{{0, 0.2f, 0}, {-1, 0, 0}};  // in the eraser and the wall's cut part
  EXPECT_EQ(hit_name(**scene, d, in_the_cut), "backdrop/blue");
  // Packets (the rapid estimate's) see the same.
  std::vector<Ray> rays{through, beside};
  std::vector<SurfaceHit> hits(2);
  bool found[2] = {false, false};
  (*scene)->intersect_packet(rays, hits, found);
  ASSERT_TRUE(found[0] && found[1]);
  EXPECT_EQ(d.objects[hits[0].object].name, "backdrop");
  EXPECT_EQ(d.objects[hits[1].object].name, "wall_xp");
}

// With mod1 the wall's own material, a ray that leaves the antimatter inside the wall sees
// the hole's side as wall, facing the ray (m_clip(): flipsurface()); with void it passes.
TEST(Antimatter, ItsFirstModifierShowsTheCutFaces) {
  const SceneDescription d = wall_with_hole("wall_mat");
  auto scene = Scene::build(d);
  ASSERT_TRUE(scene) << scene.error().message;
  // Slanted up into the hole: enters the eraser's front (x = 0.2) at z = 0.26, passes the
  // wall's front (x = 0.1, z = 0.28: cut), and meets the eraser's top (z = 0.3) from below
  // at x = 0, inside the wall.
  const Ray slant{{0.5f, 0, 0.2f}, normalize(Vec3f{-1, 0, 0.2f})};
  SurfaceHit hit;
  ASSERT_TRUE((*scene)->intersect(slant, hit));
  EXPECT_EQ(d.objects[hit.object].name, "hole_zp");
  EXPECT_EQ(d.objects[(*scene)->materials()[hit.material].object].name, "wall_mat");
  EXPECT_LT(dot(hit.normal, slant.dir), 0) << "the cut face faces the ray";
  EXPECT_NEAR(hit.position.z, 0.3f, 1e-4f);
  EXPECT_LT(hit.position.x, 0.1f);
  // A ray that starts on a cut face (in the eraser and in the wall: a reflection off the
  // hole's side) crosses to the opposite cut face and sees it, as Radiance's count up the
  // ray tree does; it does not go on into the wall.
  const Ray across{{0, 0, 0.29f}, {0, 0, -1}};
  ASSERT_TRUE((*scene)->intersect(across, hit));
  EXPECT_EQ(d.objects[hit.object].name, "hole_zm");
  EXPECT_NEAR(hit.position.z, -0.3f, 1e-4f);
  // Straight through the middle it leaves the eraser outside the wall: no cut face.
  EXPECT_EQ(hit_name(**scene, d, Ray{{2, 0, 0}, {-1, 0, 0}}), "backdrop/blue");
  // With void, the same slanted ray goes on to the wall's surface past the hole's edge.
  const SceneDescription v = wall_with_hole("void");
  auto open = Scene::build(v);
  ASSERT_TRUE(open) << open.error().message;
  ASSERT_TRUE((*open)->intersect(slant, hit));
  EXPECT_NE(v.objects[hit.object].name, "hole_zp");
}

// A lamp behind the wall lights a screen in front of it through the hole only: path sees
// the lamp's light at the screen's point in line with the hole, none at one beside it.
TEST(Antimatter, LightPassesTheHoleOnly) {
  SceneDescription d = wall_with_hole("void");
  test::SceneWriter w;
  w.description = d;
  const int lamp = w.add(-1, "light", "lamp", {50, 50, 50});
  w.add(lamp, "polygon", "panel", {-1, -0.1, -0.1, -1, 0.1, -0.1, -1, 0.1, 0.1, -1, -0.1, 0.1});  // facing +x
  const int grey = w.add(-1, "plastic", "grey", {0.5, 0.5, 0.5, 0, 0});
  w.add(grey, "polygon", "screen", {1, -5, -5, 1, -5, 5, 1, 5, 5, 1, 5, -5});  // facing -x
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  PathSettings settings;
  settings.max_reflections = 1;
  const auto seen = [&](float y) {
    RayCounters counters;
    double sum = 0;
    for (int k = 0; k < 200; ++k) {
      Sampler s(9, 0, 1, std::uint32_t(k));
      sum += trace_path(**scene, Ray{{0.5f, y, 0}, {1, 0, 0}}, s, settings, counters).g;
    }
    return sum / 200;
  };
  EXPECT_GT(seen(0), 0.01);      // the lamp through the hole
  EXPECT_EQ(seen(2.0f), 0.0);    // behind the wall
}

// The types RoD approximates: each loads, as the kind and arguments its warning names
// (the function materials are evaluated: brdf_function_test.cpp).
TEST(ApproximatedMaterials, EachTypeBecomesTheNearestKindRoDHas) {
  struct Case {
    std::string type;
    std::vector<double> reals;
    std::vector<std::string> strings;
    MaterialKind kind;
    float roughness;
  };
  const std::vector<Case> cases{
      {"interface", {0.9, 0.8, 0.7, 1.5, 1, 1, 1, 1.2}, {}, MaterialKind::dielectric, 0.0f},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.type);
    test::SceneWriter w;
    const int m = w.add(-1, c.type, "m", c.reals, c.strings);
    w.add(m, "sphere", "ball", {0, 0, 0, 1});
    auto scene = Scene::build(w.description);
    ASSERT_TRUE(scene) << scene.error().message;
    SurfaceHit hit;
    ASSERT_TRUE((*scene)->intersect(Ray{{0, 0, 5}, {0, 0, -1}}, hit));
    const Material& mat = (*scene)->materials()[hit.material];
    EXPECT_EQ(mat.kind, c.kind);
    EXPECT_NEAR(mat.roughness, c.roughness, 1e-4f);
    if (c.type == "interface") {
      EXPECT_NEAR(mat.ior, 1.25f, 1e-6f);  // n1 / n2
    }
  }
  // A mist's surface is kept, invisible, where rays change medium (participating_medium_test.cpp).
  test::SceneWriter w;
  const int mist = w.add(-1, "mist", "fog", {0.1, 0.2, 0.3});
  w.add(mist, "sphere", "cloud", {0, 0, 0, 1});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  ASSERT_EQ((*scene)->mists().size(), 1u);
  SurfaceHit hit;
  ASSERT_TRUE((*scene)->intersect(Ray{{0, 0, 5}, {0, 0, -1}}, hit));
  EXPECT_NEAR(hit.t, 4, 1e-4);
  const Material& m = (*scene)->materials()[hit.material];
  EXPECT_EQ(m.kind, MaterialKind::invisible);
  EXPECT_EQ(m.mist, 0);
  EXPECT_NEAR(m.color.b, 0.3f, 1e-6f);  // its extinction, which patterns tint
}

/// The material a ray from above shows at the top of a unit sphere whose modifier is a
/// `type` mixture of `strings`; found false when the ray passes.
struct Shown {
  bool found = false;
  Material material;
  std::string name;
};
Shown shown_by(const std::string& type, const std::vector<std::string>& strings) {
  test::SceneWriter w;
  w.add(-1, "plastic", "red", {0.8, 0.1, 0.1, 0.02, 0.05});
  w.add(-1, "plastic", "green", {0.1, 0.8, 0.1, 0.06, 0.15});
  w.add(-1, "mirror", "silver", {0.9, 0.9, 0.9});
  const int mix = w.add(-1, type, "mix", {}, strings);
  w.add(mix, "sphere", "ball", {0, 0, 0, 1});
  auto scene = Scene::build(w.description);
  EXPECT_TRUE(scene) << scene.error().message;
  Shown out;
  if (!scene) return out;
  SurfaceHit hit;
  const Ray ray{{0, 0, 5}, {0, 0, -1}};
  out.found = (*scene)->intersect(ray, hit);
  if (!out.found) return out;
  Material scratch;
  out.material = (*scene)->shade((*scene)->materials()[hit.material], hit, ray.dir, hit.t, scratch);
  out.found = out.material.kind != MaterialKind::invisible;  // the integrators pass those
  out.name = w.description.objects[out.material.object].name;
  return out;
}

// mixfunc as raymixture(): the foreground at a coefficient of 1 (and above), the
// background at 0 (and below), two plastics mixed parameter by parameter between; a void
// side is seen through; other pairs show the larger share.
TEST(Mixture, TheCoefficientChoosesOrMixesTheTwoMaterials) {
  EXPECT_EQ(shown_by("mixfunc", {"red", "green", "1", "."}).name, "red");
  EXPECT_EQ(shown_by("mixfunc", {"red", "green", "3", "."}).name, "red");
  EXPECT_EQ(shown_by("mixfunc", {"red", "green", "0", "."}).name, "green");
  EXPECT_EQ(shown_by("mixfunc", {"red", "green", "-1", "."}).name, "green");
  const Shown quarter = shown_by("mixfunc", {"red", "green", ".25", "."});
  ASSERT_TRUE(quarter.found);
  EXPECT_EQ(quarter.material.kind, MaterialKind::plastic);
  EXPECT_NEAR(quarter.material.color.r, 0.25f * 0.8f + 0.75f * 0.1f, 1e-6f);
  EXPECT_NEAR(quarter.material.color.g, 0.25f * 0.1f + 0.75f * 0.8f, 1e-6f);
  EXPECT_NEAR(quarter.material.specularity, 0.25f * 0.02f + 0.75f * 0.06f, 1e-6f);
  EXPECT_NEAR(quarter.material.roughness, 0.25f * 0.05f + 0.75f * 0.15f, 1e-6f);
  // Where it varies: Pz is 1 at the sphere's top, so "if(Pz-.5, 1, 0)" shows red there.
  EXPECT_EQ(shown_by("mixfunc", {"red", "green", "if(Pz-.5,1,0)", "."}).name, "red");
  EXPECT_EQ(shown_by("mixfunc", {"red", "green", "if(Pz-1.5,1,0)", "."}).name, "green");
  // A void side: seen through where it shows.
  EXPECT_FALSE(shown_by("mixfunc", {"void", "green", "1", "."}).found);
  EXPECT_EQ(shown_by("mixfunc", {"void", "green", "0", "."}).name, "green");
  // Mirror and plastic do not mix: the larger share stands for both.
  EXPECT_EQ(shown_by("mixfunc", {"silver", "green", ".7", "."}).name, "silver");
  EXPECT_EQ(shown_by("mixfunc", {"silver", "green", ".3", "."}).name, "green");
}

// A screen that is void where x > 0 (a cut-out) between a lamp and the floor: its shadow
// falls on the floor where x < 0 only (path's shadow and bounce rays).
TEST(Mixture, ShadowRaysPassItsVoidSide) {
  test::SceneWriter w;
  w.add(-1, "plastic", "black", {0, 0, 0, 0, 0});
  const int cut = w.add(-1, "mixfunc", "cut", {}, {"void", "black", "if(Px,1,0)", "."});
  const int lamp = w.add(-1, "light", "lamp", {100, 100, 100});
  const int grey = w.add(-1, "plastic", "grey", {0.5, 0.5, 0.5, 0, 0});
  w.add(cut, "polygon", "screen", {-5, -5, 1, 5, -5, 1, 5, 5, 1, -5, 5, 1});
  w.add(lamp, "polygon", "panel", {-0.1, -0.1, 2, -0.1, 0.1, 2, 0.1, 0.1, 2, 0.1, -0.1, 2});
  w.add(grey, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  const auto floor_at = [&](float x) {
    RayCounters counters;
    PathSettings settings;
    settings.max_reflections = 1;
    double sum = 0;
    for (int k = 0; k < 64; ++k) {
      Sampler s(2, 0, 3, std::uint32_t(k));
      sum += trace_path(**scene, Ray{{x, -0.2f, 0.2f}, normalize(Vec3f{0, 0.2f, -0.2f})}, s, settings, counters).g;
    }
    return sum / 64;
  };
  EXPECT_GT(floor_at(1.0f), 0.05);   // under the cut-out: lit (about 0.5 / pi x 100 x 0.04 / 5)
  EXPECT_EQ(floor_at(-1.0f), 0.0);   // under the black half
}

// A mixture's dielectric side is the medium a ray travels inside: a clear dielectric of
// index 1 (no reflection, no absorption) in front of a lamp passes its radiance whole.
// (The mixture's own material once stood for the medium: 0.5 per metre was absorbed.)
TEST(Mixture, ADielectricSideIsTheMediumInside) {
  test::SceneWriter w;
  w.add(-1, "dielectric", "clear", {1, 1, 1, 1, 0});
  const int mix = w.add(-1, "mixfunc", "mix", {}, {"clear", "void", "1", "."});
  const int lamp = w.add(-1, "light", "lamp", {7, 7, 7});
  w.add(mix, "sphere", "ball", {0, 0, 0, 1});
  w.add(lamp, "polygon", "panel", {-5, -5, -3, 5, -5, -3, 5, 5, -3, -5, 5, -3});  // facing +z
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  PathSettings settings;
  RayCounters counters;
  Sampler s(1, 0, 0, 0);
  EXPECT_NEAR(trace_path(**scene, Ray{{0, 0, 5}, {0, 0, -1}}, s, settings, counters).g, 7.0f, 1e-4f);
}

// prism1 and prism2 as m_prism.c traces them: a ray that meets the pane goes on in the
// direction its functions give, times their coefficient. A pane at z = 1 between a glow
// floor (2) below and a glow ceiling (4) above; prism1 sends every ray down at 0.5,
// prism2 down at 0.25 and up at 0.5: 1 and 0.25 x 2 + 0.5 x 4 = 2.5, for ic exactly and
// for path on the mean (it follows one of the two, chosen by their shares).
TEST(Prism, ARayGoesOnWhereItsFunctionsSendIt) {
  for (const bool two : {false, true}) {
    SCOPED_TRACE(two ? "prism2" : "prism1");
    test::SceneWriter w;
    const std::vector<std::string> strings =
        two ? std::vector<std::string>{".25", "0", "0", "-1", ".5", "Dx", "Dy", "-Dz", "."}
            : std::vector<std::string>{".5", "0", "0", "-1", "."};
    const int prism = w.add(-1, two ? "prism2" : "prism1", "pane_mat", {}, strings);
    const int low = w.add(-1, "glow", "low", {2, 2, 2, 0});
    const int high = w.add(-1, "glow", "high", {4, 4, 4, 0});
    w.add(prism, "polygon", "pane", {-5, -5, 1, 5, -5, 1, 5, 5, 1, -5, 5, 1});
    w.add(low, "polygon", "floor", {-50, -50, 0, 50, -50, 0, 50, 50, 0, -50, 50, 0});
    w.add(high, "polygon", "ceiling", {-50, -50, 3, -50, 50, 3, 50, 50, 3, 50, -50, 3});
    auto scene = Scene::build(w.description);
    ASSERT_TRUE(scene) << scene.error().message;
    // From above the pane, slanted down onto it: -Dz of a downward ray points up.
    const Ray ray{{0, -1, 2}, normalize(Vec3f{0, 1, -1})};
    const double expected = two ? 2.5 : 1.0;
    IcSettings ic;
    IrradianceCache cache((*scene)->bounds_min(), (*scene)->bounds_max(), cache_settings_for(**scene, ic));
    RayCounters rays;
    IcCounters counters;
    Sampler sampler(1, 0, 0, 0);
    EXPECT_NEAR(trace_ic(IcContext{**scene, ic, cache, nullptr}, ray, sampler, rays, counters).g, expected, 1e-5);
    PathSettings settings;
    double sum = 0;
    for (int k = 0; k < 3000; ++k) {
      Sampler s(4, 0, 2, std::uint32_t(k));
      sum += trace_path(**scene, ray, s, settings, rays).g;
    }
    EXPECT_NEAR(sum / 3000, expected, two ? 0.06 : 1e-5);  // prism2: 4.5 standard errors (0.0129)
  }
}

// A pattern between a surface and its mixture tints whichever side shows, as
// raymixture() shades both sides with the ray's pattern colour.
TEST(Mixture, APatternAboveTheMixtureTintsBothSides) {
  for (const char* coefficient : {"1", "0"}) {
    SCOPED_TRACE(coefficient);
    test::SceneWriter w;
    w.add(-1, "plastic", "red", {0.8, 0.1, 0.1, 0, 0});
    w.add(-1, "plastic", "green", {0.1, 0.8, 0.1, 0, 0});
    const int mix = w.add(-1, "mixfunc", "mix", {}, {"red", "green", coefficient, "."});
    const int half = w.add(mix, "brightfunc", "half", {}, {".5", "."});
    w.add(half, "sphere", "ball", {0, 0, 0, 1});
    auto scene = Scene::build(w.description);
    ASSERT_TRUE(scene) << scene.error().message;
    SurfaceHit hit;
    const Ray ray{{0, 0, 5}, {0, 0, -1}};
    ASSERT_TRUE((*scene)->intersect(ray, hit));
    Material scratch;
    const Material& m = (*scene)->shade((*scene)->materials()[hit.material], hit, ray.dir, hit.t, scratch);
    EXPECT_NEAR(m.color.r, coefficient[0] == '1' ? 0.4f : 0.05f, 1e-6f);
    EXPECT_NEAR(m.color.g, coefficient[0] == '1' ? 0.05f : 0.4f, 1e-6f);
  }
}

}  // namespace
}  // namespace rod
