// rpict's -dv- (light sources black to every ray but a shadow ray, source.c's srcignore())
// in both integrators: the lamp unseen by the camera and in a mirror, the light it gives
// unchanged (ic exactly, path within its noise); a glow that is no source stays visible.
#include <gtest/gtest.h>

#include <filesystem>

#include "rod/render/ic_integrator.h"
#include "rod/render/path_integrator.h"
#include "light_probes.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

/// A grey floor lit by a spherical lamp and a low panel, a mirror facing them, a sky glow
/// of radius 0.
constexpr const char* kRoom =
    "void glow sky_glow\n0\n0\n4 .5 .5 .5 0\n"
    "sky_glow source sky\n0\n0\n4 0 0 1 180\n"
    "void plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
    "grey polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n"
    "void light lamp\n0\n0\n3 50 50 50\n"
    "lamp sphere bulb\n0\n0\n4 0 0 2 .1\n"
    "void light panel_light\n0\n0\n3 5 5 5\n"
    "panel_light polygon panel\n0\n0\n12 1.5 1 1 3.5 1 1 3.5 -1 1 1.5 -1 1\n"
    "void mirror silver\n0\n0\n3 .9 .9 .9\n"
    "silver polygon glass\n0\n0\n12 -4.5 -1 0 -4.5 1 0 -4.5 1 4 -4.5 -1 4\n";

Rgb ic_seen(const Scene& scene, const Ray& ray, bool visible, int bounces = 0) {
  IcSettings s;
  s.ambient_bounces = bounces;
  s.limits.sources_visible = visible;
  return test::ic_trace(scene, ray, s);
}

std::pair<double, double> path_seen(const Scene& scene, const Ray& ray, bool visible, int n) {
  PathSettings settings;
  settings.sources_visible = visible;
  settings.max_reflections = 1;
  return test::path_mean(scene, ray, settings, n, 5, 3);
}

TEST(SourceVisibility, HiddenSourcesStillLightTheScene) {
  const fs::path dir = test::temp_dir("SourceVisibility");
  test::write_text(dir / "scene.rad", kRoom);
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  // The camera's view of the lamp, direct and in the mirror: 50 and 0.9 x 50, or black.
  const Ray at_lamp{{0, -3, 2}, {0, 1, 0}};
  const Ray via_mirror{{-1, 0, 2}, {-1, 0, 0}};  // back from the mirror at x = -4.5 to the lamp
  EXPECT_FLOAT_EQ(ic_seen(*scene, at_lamp, true).g, 50.0f);
  EXPECT_FLOAT_EQ(ic_seen(*scene, at_lamp, false).g, 0.0f);
  EXPECT_NEAR(ic_seen(*scene, via_mirror, true).g, 45.0f, 1e-3f);
  EXPECT_FLOAT_EQ(ic_seen(*scene, via_mirror, false).g, 0.0f);
  EXPECT_FLOAT_EQ(float(path_seen(*scene, at_lamp, false, 4).first), 0.0f);
  // The sky glow (radius 0: never a source) stays visible.
  const Ray up{{0, -3, 1}, normalize(Vec3f{0, -1, 1})};
  EXPECT_FLOAT_EQ(ic_seen(*scene, up, false).g, 0.5f);
  EXPECT_FLOAT_EQ(float(path_seen(*scene, up, false, 4).first), 0.5f);
  // The floor's light from the lamps: ic's direct and ambient calculation unchanged (the
  // mirror faces away from these points); path's estimate
  // the same within its noise (next-event estimation carries the lamps alone; kept at its
  // MIS weight it lost 10 % at x = 0.3, 0.371 against 0.414).
  for (const float x : {0.3f, 2.5f, -2.0f}) {
    SCOPED_TRACE(x);
    const Ray down{{x, 0.2f, 0.9f}, {0, 0, -1}};  // below the panel (at z = 1)
    // (-ab 1: ambient rays never count sources, so hiding them changes nothing there.)
    EXPECT_FLOAT_EQ(ic_seen(*scene, down, false, 1).g, ic_seen(*scene, down, true, 1).g);
    const auto [seen, seen_error] = path_seen(*scene, down, true, 20000);
    const auto [hidden, hidden_error] = path_seen(*scene, down, false, 20000);
    EXPECT_NEAR(hidden, seen, 4 * std::hypot(seen_error, hidden_error));
    EXPECT_GT(hidden, 0.01);
  }
}

// The CLI: -dv- hides, -dv+ shows, a bare -dv toggles; the stats say which.
TEST(SourceVisibility, TheCliSwitchesItAsRpictDoes) {
  const fs::path dir = test::temp_dir("SourceVisibilityCli");
  test::write_text(dir / "scene.rad", kRoom);
  test::expect_switch_in_stats(dir, "-vtv -vp 0 -3 2 -vd 0 1 0 -vh 5 -vv 5 -x 4 -y 4 --spp 1 -o out.exr scene.rad",
                               "sources_visible",
                               {{"", true}, {"-dv-", false}, {"-dv", false}, {"-dv -dv", true}, {"-dv- -dv+", true},
                                {"-dvn", false}});
}

}  // namespace
}  // namespace rod
