// rpict's -bv- (rays but shadow rays pass back faces) in both integrators: a room of
// single-sided walls seen from outside shows what a camera inside sees; back faces still
// cast shadows; the CLI's switch.
#include <gtest/gtest.h>

#include <filesystem>

#include "rod/render/ic_integrator.h"
#include "rod/render/path_integrator.h"
#include "light_probes.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

/// A floor and a wall at y = 2 facing the room (-y), a lamp inside, and a shelf at z = 1
/// over x 0.5..2.5 whose front faces down (the lamp sees its back).
constexpr const char* kRoom =
    "void plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
    "grey polygon floor\n0\n0\n12 -3 -3 0 3 -3 0 3 3 0 -3 3 0\n"
    "grey polygon wall\n0\n0\n12 3 2 0 3 2 3 -3 2 3 -3 2 0\n"
    "grey polygon shelf\n0\n0\n12 .5 -1 1 .5 1 1 2.5 1 1 2.5 -1 1\n"
    "void light lamp\n0\n0\n3 50 50 50\n"
    "lamp sphere bulb\n0\n0\n4 0 0 2.5 .1\n";

Rgb ic_seen(const Scene& scene, const Ray& ray, bool back_visible) {
  IcSettings s;
  s.limits.back_faces_visible = back_visible;
  return test::ic_trace(scene, ray, s);
}

double path_seen(const Scene& scene, const Ray& ray, bool back_visible) {
  PathSettings settings;
  settings.back_faces_visible = back_visible;
  settings.max_reflections = 1;
  return test::path_mean(scene, ray, settings, 256, 9, 1).first;
}

TEST(BackFaces, HiddenBackFacesAreSeenThroughButStillCastShadows) {
  const fs::path dir = test::temp_dir("BackFaces");
  test::write_text(dir / "scene.rad", kRoom);
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  // From outside, through the wall's back, to the floor point (0, 0.5, 0); and from inside.
  const Vec3f point{0, 0.5f, 0};
  const Vec3f from_outside{0, 5, 1.5f}, from_inside{0, 1.5f, 0.5f};
  const Ray outside{from_outside, normalize(point - from_outside)}, inside{from_inside, normalize(point - from_inside)};
  const float seen_inside = ic_seen(*scene, inside, true).g;
  EXPECT_GT(seen_inside, 0.01f);
  EXPECT_NEAR(ic_seen(*scene, outside, false).g, seen_inside, 1e-3f * seen_inside);
  EXPECT_LT(ic_seen(*scene, outside, true).g, 0.5f * seen_inside);  // -bv+: the wall's dim back
  EXPECT_NEAR(path_seen(*scene, outside, false), path_seen(*scene, inside, false), 1e-3 * seen_inside);
  // Under the shelf, whose back faces the lamp: in its shadow either way.
  const Ray under{{1.5f, 0, 0.5f}, {0, 0, -1}};
  EXPECT_FLOAT_EQ(ic_seen(*scene, under, false).g, 0.0f);
  // path (one bounce): the same as with -bv+, every ray in the room meeting front faces.
  EXPECT_FLOAT_EQ(float(path_seen(*scene, under, false)), float(path_seen(*scene, under, true)));
}

// A shelf whose back faces the floor and whose front faces the lamp: path's BSDF rays from
// the floor pass its back, but the lamp they then meet is one whose shadow rays the shelf
// stops, so it is not counted (Radiance counts it neither way): nothing else lights the
// floor there, so both methods give 0.
TEST(BackFaces, ALightPastABackFaceIsNotCountedByTheRayThatPassedIt) {
  const fs::path dir = test::temp_dir("BackFacesLamp");
  test::write_text(dir / "scene.rad",
                   "void plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
                   "grey polygon floor\n0\n0\n12 -3 -3 0 3 -3 0 3 3 0 -3 3 0\n"
                   "grey polygon shelf\n0\n0\n12 -2 -2 1 2 -2 1 2 2 1 -2 2 1\n"
                   "void light lamp\n0\n0\n3 50 50 50\n"
                   "lamp sphere bulb\n0\n0\n4 0 0 2 .5\n");
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  const Ray down{{0.2f, 0.1f, 0.5f}, {0, 0, -1}};
  EXPECT_FLOAT_EQ(ic_seen(*scene, down, false).g, 0.0f);
  EXPECT_FLOAT_EQ(float(path_seen(*scene, down, false)), 0.0f);
}

// With -bv- a shadow ray passes the back of glass and trans whole (glass.c and normal.c
// test -bv before the ray's kind), not trans2's (aniso.c answers a shadow ray first): a
// pane at z = 1 facing the lamp above it, the floor below seeing its back.
TEST(BackFaces, ShadowRaysPassTheBackOfGlassAndTransWhole) {
  const std::string room =
      "void plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
      "grey polygon floor\n0\n0\n12 -3 -3 0 3 -3 0 3 3 0 -3 3 0\n"
      "void light lamp\n0\n0\n3 50 50 50\n"
      "lamp sphere bulb\n0\n0\n4 0 0 2 .1\n";
  const std::string pane = "cover polygon pane\n0\n0\n12 -1 -1 1 1 -1 1 1 1 1 -1 1 1\n";
  const auto build = [&](const char* name, const std::string& text) {
    const fs::path dir = test::temp_dir(name);
    test::write_text(dir / "scene.rad", text);
    return test::scene_in(dir);
  };
  const auto open = build("BackFacesOpen", room);
  ASSERT_NE(open, nullptr);
  const Ray down{{0.1f, 0.05f, 0.5f}, {0, 0, -1}};
  const float unshaded = test::ic_trace(*open, down, test::ic_direct_settings()).g;
  ASSERT_GT(unshaded, 0.01f);
  const struct {
    const char* name;
    const char* cover;
    bool passes;  // with -bv-
  } covers[] = {{"glass", "void glass cover\n0\n0\n3 .6 .6 .6\n", true},
                {"rough trans", "void trans cover\n0\n0\n7 .8 .8 .8 0 .1 .5 .2\n", true},
                {"trans2", "void trans2 cover\n4 1 0 0 .\n0\n8 .8 .8 .8 0 .1 .1 .5 .2\n", false}};
  for (const auto& c : covers) {
    SCOPED_TRACE(c.name);
    const auto covered = build("BackFacesCover", room + c.cover + pane);
    ASSERT_NE(covered, nullptr);
    IcSettings hidden = test::ic_direct_settings();
    hidden.limits.back_faces_visible = false;
    const float with_hidden = test::ic_trace(*covered, down, hidden).g;
    const float with_shown = test::ic_trace(*covered, down, test::ic_direct_settings()).g;
    if (c.passes) {
      EXPECT_NEAR(with_hidden, unshaded, 1e-4f * unshaded);
    } else {
      EXPECT_FLOAT_EQ(with_hidden, 0.0f);
    }
    EXPECT_LT(with_shown, 0.95f * unshaded);  // -bv+: attenuated (glass) or blocked
  }
}

TEST(BackFaces, TheCliSwitchesItAsRpictDoes) {
  const fs::path dir = test::temp_dir("BackFacesCli");
  test::write_text(dir / "scene.rad", kRoom);
  test::expect_switch_in_stats(dir, "-vtv -vp 0 5 1.5 -vd 0 -1 0 -vh 5 -vv 5 -x 4 -y 4 --spp 1 -o out.exr scene.rad",
                               "back_faces_visible",
                               {{"", true}, {"-bv-", false}, {"-bv", false}, {"-bv -bv", true}, {"-bvf", false},
                                {"-bv- -bvt", true}});
}

}  // namespace
}  // namespace rod
