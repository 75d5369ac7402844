// Virtual light sources (-dr): the sun and a small sphere lamp seen in planar mirrors
// light a ceiling as their mirror images would, against the closed form of a light
// relayed by mirrors (E = rho_1 ... rho_k L omega cos) and against rtrace; -dr 0 and a
// chain deeper than -dr relay nothing; an ambient ray that a relaying mirror reflects
// does not count that light again.
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "rod/render/renderer.h"
#include "rod/render/virtual_sources.h"
#include "rod/view/view.h"
#include "rod/scene/scene.h"
#include "light_probes.h"
#include "test_paths.h"

namespace rod {
namespace {

constexpr double kSunRadiance = 1000;           // W/sr/m^2
constexpr double kSunHalfAngleDeg = 0.25;       // a 0.5-degree sun
constexpr double kMirror = 0.9, kWhite = 0.5;   // the mirror's and the ceiling's reflectance

/// The sun at 60 degrees elevation from -y, a 2 x 2 m floor mirror at z = 0 and a white
/// ceiling panel at z = 3 (its underside lit only by the sun the mirror reflects: the sun
/// rays reflected from the mirror go up at 60 degrees towards +y and reach z = 3 at
/// y = mirror's y + 1.732). `extra`: more of the scene.
std::string sun_mirror_scene(const std::string& extra = "") {
  return fmt::format(
             "void light sunlum\n0\n0\n3 {0} {0} {0}\n"
             "sunlum source sun\n0\n0\n4 0 -0.5 0.8660254 {1}\n"
             "void mirror silver\n0\n0\n3 {2} {2} {2}\n"
             "silver polygon floor_mirror\n0\n0\n12 -1 -1 0 1 -1 0 1 1 0 -1 1 0\n"
             "void plastic white\n0\n0\n5 {3} {3} {3} 0 0\n"
             "white polygon ceiling\n0\n0\n12 -2 0.5 3 -2 3 3 2 3 3 2 0.5 3\n",
             kSunRadiance, 2 * kSunHalfAngleDeg, kMirror, kWhite) +
         extra;
}

/// The sun's solid angle (sr).
double sun_omega() { return 2 * M_PI * (1 - std::cos(kSunHalfAngleDeg * M_PI / 180)); }

/// A small sphere lamp of radiance L and radius r at (1, 0, 1), and a black shade over it
/// (a ring of radius 0.3 at z = 1.05, facing down) that keeps its light off a ceiling.
std::string shaded_lamp(double L, double r) {
  return fmt::format("void light lamp\n0\n0\n3 {0} {0} {0}\nlamp sphere bulb\n0\n0\n4 1 0 1 {1}\n"
                     "void plastic black\n0\n0\n5 0 0 0 0 0\n"
                     "black ring shade\n0\n0\n8 1 0 1.05 0 0 -1 0 0.3\n",
                     L, r);
}

/// ic's radiance (green) of the ceiling's underside at (x, y) seen from below, -ab 0.
double ceiling_radiance(const Scene& scene, float x, float y, int relays) {
  IcSettings s = test::ic_direct_settings();
  s.relays = relays;
  const Vec3f eye{x * 0.5f, y - 0.3f, 1.5f};
  return test::ic_trace(scene, Ray{eye, normalize(Vec3f{x, y, 3} - eye)}, s).g;
}

TEST(VirtualSources, SunInAFloorMirrorLightsTheCeilingAsTheClosedFormSays) {
  const auto dir = test::temp_dir("VirtualSunMirror");
  test::write_text(dir / "scene.rad", sun_mirror_scene());
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  ASSERT_EQ(scene->mirrors().size(), 1u);
  // Where the reflected sun lands: E = rho_m L omega cos(30 deg), and the plastic's
  // radiance rho_w E / pi.
  const double expected = kWhite / M_PI * kMirror * kSunRadiance * sun_omega() * std::cos(M_PI / 6);
  const float tan30 = std::tan(float(M_PI) / 6) * 3;  // 1.732: the reflection's run to the ceiling
  for (const float x : {-0.8f, 0.0f, 0.6f})
    for (const float y : {-0.8f, 0.1f, 0.9f}) {
      const double lit = ceiling_radiance(*scene, x, y + tan30, 1);
      EXPECT_NEAR(lit, expected, 0.01 * expected) << "at mirror point " << x << " " << y;
      // -dr 0: no virtual sources, and at -ab 0 nothing else lights the underside.
      EXPECT_EQ(ceiling_radiance(*scene, x, y + tan30, 0), 0.0);
    }
  // Beyond the mirror's reflection (its edge 0.1 away, more than the sun's spread there):
  // dark, as the mirror image is seen only through the mirror.
  for (const auto& [x, y] : {std::pair{0.0f, 1.1f + tan30}, std::pair{1.15f, 0.0f + tan30}})
    EXPECT_EQ(ceiling_radiance(*scene, x, y, 1), 0.0) << x << " " << y;
}

TEST(VirtualSources, AnObstacleBetweenMirrorAndSunShadowsTheRelayedLight) {
  // A black plate over the mirror's -x half, in the path of the sun to it (and of no view
  // ray): the ceiling is dark where the plate shades the mirror and lit elsewhere.
  const auto dir = test::temp_dir("VirtualSunShade");
  test::write_text(dir / "scene.rad",
                   sun_mirror_scene("void plastic black\n0\n0\n5 0 0 0 0 0\n"
                                    "black polygon shade\n0\n0\n12 -1.2 -2.5 1 -1.2 -0.5 1 0 -0.5 1 0 -2.5 1\n"));
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  const float tan30 = std::tan(float(M_PI) / 6) * 3;
  const double expected = kWhite / M_PI * kMirror * kSunRadiance * sun_omega() * std::cos(M_PI / 6);
  // Mirror point (-0.5, 0): the sun reaches it through z = 1 at y = -0.577, under the plate.
  EXPECT_EQ(ceiling_radiance(*scene, -0.5f, tan30, 1), 0.0);
  EXPECT_NEAR(ceiling_radiance(*scene, 0.5f, tan30, 1), expected, 0.01 * expected);
}

/// A periscope: the floor mirror sends the sun up to a mirror on a slant above it, which
/// sends it sideways onto a white wall at x = 4. With -dr 2 the wall gets the sun relayed
/// twice; with -dr 1 none (a first-generation source cannot reach it).
TEST(VirtualSources, TwoMirrorsRelayTheSunWithMinusDr2Only) {
  const auto dir = test::temp_dir("VirtualPeriscope");
  // The floor mirror's reflected sun goes along (0, 0.5, 0.866); a mirror of normal
  // n = normalize(d_out - d_in) with d_out = (1, 0, 0) sends it along +x.
  const Vec3f in{0, 0.5f, 0.8660254f}, out{1, 0, 0};
  const Vec3f n = normalize(out - in);
  // Its plane through (0, 1.732, 3), the point above the floor mirror's centre: a 1.6 m
  // square on it.
  const Vec3f c{0, 1.7320508f, 3};
  // Corners counter-clockwise about n (u x v = n): its front faces the incoming light.
  ASSERT_LT(dot(n, in), 0);
  const Vec3f u = normalize(cross(n, Vec3f{0, 0, 1}));
  const Vec3f v = cross(n, u);
  std::string slant;
  for (const auto& [a, b] : {std::pair{-0.8f, -0.8f}, std::pair{0.8f, -0.8f}, std::pair{0.8f, 0.8f}, std::pair{-0.8f, 0.8f}}) {
    const Vec3f p = c + u * a + v * b;
    slant += fmt::format(" {:.7g} {:.7g} {:.7g}", p.x, p.y, p.z);
  }
  test::write_text(dir / "scene.rad",
                   fmt::format("void light sunlum\n0\n0\n3 {0} {0} {0}\n"
                               "sunlum source sun\n0\n0\n4 0 -0.5 0.8660254 {1}\n"
                               "void mirror silver\n0\n0\n3 {2} {2} {2}\n"
                               "silver polygon floor_mirror\n0\n0\n12 -1 -1 0 1 -1 0 1 1 0 -1 1 0\n"
                               "silver polygon slant\n0\n0\n12{3}\n"
                               "void plastic white\n0\n0\n5 {4} {4} {4} 0 0\n"
                               "white polygon wall\n0\n0\n12 4 0 1 4 0 5 4 3.5 5 4 3.5 1\n",
                               kSunRadiance, 2 * kSunHalfAngleDeg, kMirror, slant, kWhite));
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  ASSERT_EQ(scene->mirrors().size(), 2u);
  // The wall faces -x (its corners counter-clockwise seen from x < 4): the sun arrives
  // along +x, normal incidence: E = rho^2 L omega.
  const double expected = kWhite / M_PI * kMirror * kMirror * kSunRadiance * sun_omega();
  const Vec3f eye{2, 1.7f, 3};
  IcSettings s = test::ic_direct_settings();
  for (const auto& [y, z] : {std::pair{1.7320508f, 3.0f}, std::pair{1.4f, 2.8f}, std::pair{2.0f, 3.3f}}) {
    const Ray ray{eye, normalize(Vec3f{4, y, z} - eye)};
    s.relays = 2;
    EXPECT_NEAR(test::ic_trace(*scene, ray, s).g, expected, 0.01 * expected) << y << " " << z;
    s.relays = 1;  // only the edge of the real sun's cone, grazing the wall
    EXPECT_LT(test::ic_trace(*scene, ray, s).g, 1e-6 * expected) << y << " " << z;
  }
}

/// A small sphere lamp above a ring mirror on the floor, a white ceiling: the lamp's
/// image in the ring lights the ceiling as a lamp at its mirror position would, seen
/// through the ring only: E = rho L pi r^2 cos / D^2, D the distance to the image.
TEST(VirtualSources, ALampInARingMirrorLightsTheCeilingFromItsImage) {
  const auto dir = test::temp_dir("VirtualRing");
  constexpr double L = 5000, r = 0.02;
  // The lamp at (1, 0, 1) shines on the ring (radius 0.5 at the origin); a black shade
  // over it keeps its direct light off the ceiling (and off the test rays).
  test::write_text(dir / "scene.rad",
                   shaded_lamp(L, r) +
                       fmt::format("void mirror silver\n0\n0\n3 {0} {0} {0}\n"
                               "silver ring disc_mirror\n0\n0\n8 0 0 0 0 0 1 0 0.5\n"
                               "void plastic white\n0\n0\n5 {1} {1} {1} 0 0\n"
                               "white polygon ceiling\n0\n0\n12 -4 -2 3 -4 2 3 0 2 3 0 -2 3\n",
                               kMirror, kWhite));
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  ASSERT_EQ(scene->mirrors().size(), 1u);
  // The image stands at (1, 0, -1); a ceiling point q sees it through the ring where the
  // line from q to it meets z = 0 within 0.5 of the origin.
  const Vec3f image{1, 0, -1};
  IcSettings s = test::ic_direct_settings();
  int lit = 0;
  for (const float x : {-3.5f, -2.8f, -2.0f, -1.2f, -0.6f, -0.2f}) {
    const Vec3f q{x, 0.1f, 3};
    const Vec3f to = image - q;
    const double d = length(to);
    const Vec3f at = q + to * (3.0f / 4.0f);  // z = 0
    const bool through = length(Vec3f{at.x, at.y, 0}) < 0.45f;
    const bool outside = length(Vec3f{at.x, at.y, 0}) > 0.55f;
    const double cos_q = 4 / d;  // the ceiling's normal is -z
    const double expected = through ? kWhite / M_PI * kMirror * L * M_PI * r * r * cos_q / (d * d) : 0;
    const Vec3f eye{x + 0.3f, 0.3f, 2};
    const double ours = test::ic_trace(*scene, Ray{eye, normalize(q - eye)}, s).g;
    if (through) {
      ++lit;
      EXPECT_NEAR(ours, expected, 0.01 * expected) << x;
    } else if (outside) {
      EXPECT_EQ(ours, 0.0) << x;
    }
  }
  EXPECT_EQ(lit, 3);
}

/// A small light panel facing down 0.3 above a floor mirror, in a scene 30 across (ray
/// offsets of 3e-4): its image lights the ceiling, E = rho L A cos_l cos_q / D^2 (the
/// panel 5 cm across, D about 3.4). The shadow ray's last segment aims at the panel from
/// the mirror: reckoned along the unfolded line, the offsets had carried it onto the
/// panel's own surface, and every relayed piece of a flat light near a mirror was lost.
TEST(VirtualSources, APanelNearAMirrorLightsTheCeilingInALargeScene) {
  const auto dir = test::temp_dir("VirtualPanel");
  constexpr double L = 2000, a = 0.05, h = 0.3;
  test::write_text(dir / "scene.rad",
                   fmt::format("void light panel_light\n0\n0\n3 {0} {0} {0}\n"
                               "panel_light polygon panel\n0\n0\n12 2 0 {1} 2 {2} {1} {3} {2} {1} {3} 0 {1}\n"
                               "void mirror silver\n0\n0\n3 {4} {4} {4}\n"
                               "silver polygon floor_mirror\n0\n0\n12 -1 -1 0 3 -1 0 3 1 0 -1 1 0\n"
                               "void plastic white\n0\n0\n5 {5} {5} {5} 0 0\n"
                               "white polygon ceiling\n0\n0\n12 -2 -2 3 -2 2 3 4 2 3 4 -2 3\n"
                               "void plastic black\n0\n0\n5 0 0 0 0 0\n"
                               "black polygon far_ground\n0\n0\n12 -30 -30 -1 30 -30 -1 30 30 -1 -30 30 -1\n",
                               L, h, a, 2 + a, kMirror, kWhite));
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  ASSERT_EQ(scene->scale(), 30.0f);
  // The panel's corners go clockwise seen from above: it faces down, onto the mirror.
  const Vec3f image{2 + float(a) / 2, float(a) / 2, -float(h)};
  IcSettings s = test::ic_direct_settings();
  // (Points the panel itself does not shade: above it, its back hides part of the image.)
  for (const float x : {1.2f, 1.5f, 2.6f}) {
    const Vec3f q{x, 0.2f, 3};
    const double d = length(q - image), dz = 3 + h;
    const double expected = kWhite / M_PI * kMirror * L * a * a * (dz / d) * (dz / d) / (d * d);
    const Vec3f eye{x, -0.3f, 2};
    EXPECT_NEAR(test::ic_trace(*scene, Ray{eye, normalize(q - eye)}, s).g, expected, 0.01 * expected) << x;
  }
}

/// Two mirrors at right angles (a floor and a wall) and a small lamp: with -dr 2 the
/// ceiling also sees the lamp's image in both, at the lamp mirrored through the two planes:
/// the difference from -dr 1 is rho^2 L pi r^2 cos / D^2 (the lamp's direct light kept off
/// the ceiling by a shade, which also hides its image in the wall from that point).
TEST(VirtualSources, TwoMirrorsAtRightAnglesShowALampsDoubleImageWithMinusDr2) {
  const auto dir = test::temp_dir("VirtualCorner");
  constexpr double L = 5000, r = 0.02;
  test::write_text(dir / "scene.rad",
                   shaded_lamp(L, r) +
                       fmt::format("void mirror silver\n0\n0\n3 {0} {0} {0}\n"
                               "silver polygon floor_mirror\n0\n0\n12 0 -1 0 4 -1 0 4 1 0 0 1 0\n"
                               "silver polygon wall_mirror\n0\n0\n12 0 -1 0 0 1 0 0 1 3 0 -1 3\n"
                               "void plastic white\n0\n0\n5 {1} {1} {1} 0 0\n"
                               "white polygon ceiling\n0\n0\n12 0.5 -2 3 0.5 2 3 4 2 3 4 -2 3\n",
                               kMirror, kWhite));
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  ASSERT_EQ(scene->mirrors().size(), 2u);
  const Vec3f q{2, 0.1f, 3}, twice{-1, 0, -1};
  const double d = length(q - twice);
  const double expected = kWhite / M_PI * kMirror * kMirror * L * M_PI * r * r * (4 / d) / (d * d);
  const Vec3f eye{2.3f, 0.3f, 2};
  const Ray ray{eye, normalize(q - eye)};
  IcSettings s = test::ic_direct_settings();
  s.relays = 1;
  const double one = test::ic_trace(*scene, ray, s).g;
  s.relays = 2;
  const double two = test::ic_trace(*scene, ray, s).g;
  EXPECT_GT(one, 0.0);  // the floor's image (the wall's is behind the shade from here)
  EXPECT_NEAR(two - one, expected, 0.01 * expected);
}

/// No light counted twice, without a peer: a dark ceiling (reflectance 0.05) lit by a
/// lamp's image in a ring mirror, in a black world. At -ab 1 its ambient rays add only the
/// ceiling seen in the mirror (at most rho_m rho_c of the direct light: 4.5 %), not the
/// lamp's image again; seeing it, as RoD's ambient rays did, doubled the value.
TEST(VirtualSources, AmbientRaysDoNotCountTheLightARelayingMirrorBrings) {
  const auto dir = test::temp_dir("VirtualNoTwice");
  test::write_text(dir / "scene.rad",
                   "void light lamp\n0\n0\n3 50 50 50\nlamp sphere bulb\n0\n0\n4 1.5 0 1 0.15\n"
                   "void plastic black\n0\n0\n5 0 0 0 0 0\nblack ring shade\n0\n0\n8 1.5 0 1.2 0 0 -1 0 1.2\n"
                   "void mirror silver\n0\n0\n3 .9 .9 .9\nsilver ring disc_mirror\n0\n0\n8 0 0 0 0 0 1 0 1\n"
                   "void plastic dark\n0\n0\n5 .05 .05 .05 0 0\n"
                   "dark polygon ceiling\n0\n0\n12 -4 -2 3 -4 2 3 0 2 3 0 -2 3\n");
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  for (const float x : {-3.0f, -2.2f, -1.5f}) {
    const Vec3f eye{x + 0.2f, 0.2f, 2};
    const Ray ray{eye, normalize(Vec3f{x, 0, 3} - eye)};
    IcSettings s = test::ic_direct_settings();
    const double direct = test::ic_trace(*scene, ray, s).g;
    s.ambient_bounces = 1;
    s.accuracy = 0;
    s.divisions = 4096;
    s.super_samples = 0;
    const double with_ambient = test::ic_trace(*scene, ray, s).g;
    ASSERT_GT(direct, 0.0) << x;
    EXPECT_GE(with_ambient, direct) << x;
    EXPECT_LE(with_ambient, 1.05 * direct) << x;
  }
}

/// The renderer makes the virtual sources itself (render_image with -dr 1 against -dr 0):
/// a parallel view of the ceiling's patch that the sun in the floor mirror lights.
TEST(VirtualSources, TheRendererLightsFromThem) {
  const auto dir = test::temp_dir("VirtualRender");
  test::write_text(dir / "scene.rad", sun_mirror_scene());
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  View v;
  v.type = 'l';
  v.vp = {0, 1.73, 1};
  v.vd = {0, 0, 1};
  v.vu = {0, 1, 0};
  v.vh = v.vv = 0.5;
  auto view = setup_view(v);
  ASSERT_TRUE(view);
  const double expected = kWhite / M_PI * kMirror * kSunRadiance * sun_omega() * std::cos(M_PI / 6);
  for (const int relays : {0, 1}) {
    RenderSettings r;
    r.method = Method::ic;
    r.ic = test::ic_direct_settings();
    r.ic.relays = relays;
    r.threads = 1;
    IrradianceCache cache(scene->bounds_min(), scene->bounds_max(), cache_settings_for(*scene, r.ic));
    r.cache = &cache;
    RenderStats stats;
    auto image = render_image(*scene, *view, {4, 4}, r, stats);
    ASSERT_TRUE(image);
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 4; ++i)
        EXPECT_NEAR(image->at(i, j).g, relays ? expected : 0.0, 0.01 * expected) << i << " " << j;
  }
}

/// -dp's pretest (vstestvis()): a mirror under a black roof that no sun ray reaches makes
/// no virtual source with the pretest and one without; the open mirror makes one either
/// way, and under the roof the ceiling is as dark with the pretest as without.
TEST(VirtualSources, ThePretestDropsAMirrorTheSunNeverReaches) {
  const std::string roof = "void plastic black\n0\n0\n5 0 0 0 0 0\n"
                           "black polygon roof\n0\n0\n12 -6 -6 3.5 6 -6 3.5 6 6 3.5 -6 6 3.5\n";
  for (const bool roofed : {false, true}) {
    const auto dir = test::temp_dir("VirtualPretest");
    test::write_text(dir / "scene.rad", sun_mirror_scene(roofed ? roof : ""));
    const auto scene = test::scene_in(dir);
    ASSERT_NE(scene, nullptr);
    EXPECT_EQ(VirtualSources::make(*scene, 1, 0).sources().size(), 1u);
    EXPECT_EQ(VirtualSources::make(*scene, 1, 512).sources().size(), roofed ? 0u : 1u);
  }
}

/// A prism1 pane that turns the sun's light over in x (dx = -Dx: the same turn brings a
/// floor's shadow ray back to the sun) and passes 0.8 of it: the floor under it is lit by
/// the sun where the prism shows it (m_direct.c's dir_proj()), E = 0.8 L omega cos, the
/// real sun being shut out by the pane; with -dr 0, not at all.
TEST(VirtualSources, ASunlitPrismPaneLightsTheFloorFromWhereItShowsTheSun) {
  const auto dir = test::temp_dir("VirtualPrism");
  test::write_text(dir / "scene.rad",
                   fmt::format("void light sunlum\n0\n0\n3 {0} {0} {0}\n"
                               "sunlum source sun\n0\n0\n4 -0.5 0 0.8660254 {1}\n"
                               "void prism1 turn\n5 .8 -Dx Dy Dz .\n0\n0\n"
                               "turn polygon pane\n0\n0\n12 -1 -1 1 1 -1 1 1 1 1 -1 1 1\n"
                               "void plastic white\n0\n0\n5 {2} {2} {2} 0 0\n"
                               "white polygon floor\n0\n0\n12 -4 -4 0 4 -4 0 4 4 0 -4 4 0\n",
                               kSunRadiance, 2 * kSunHalfAngleDeg, kWhite));
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  ASSERT_EQ(scene->mirrors().size(), 1u);
  const double expected = kWhite / M_PI * 0.8 * kSunRadiance * sun_omega() * std::cos(M_PI / 6);
  IcSettings s = test::ic_direct_settings();
  for (const float x : {-0.3f, 0.0f, 0.3f}) {
    const Vec3f q{x, 0.1f, 0}, eye{x + 0.2f, -1.5f, 0.5f};
    const Ray ray{eye, normalize(q - eye)};
    s.relays = 1;
    EXPECT_NEAR(test::ic_trace(*scene, ray, s).g, expected, 0.01 * expected) << x;
    s.relays = 0;
    EXPECT_EQ(test::ic_trace(*scene, ray, s).g, 0.0) << x;
  }
}

/// Radiance's mirror with an alternate material (m_mirror()'s string argument): views and
/// shadow rays see the alternate, the lights it relays light the ceiling as a mirror's.
/// With plastic: the mirror looks like that plastic (the same radiance as a plastic
/// floor, -ab 0). With void: views and the sun pass it to a grey floor below, which is
/// then lit as if the mirror were not there.
TEST(VirtualSources, AMirrorsAlternateMaterialIsSeenWhileItRelaysTheSun) {
  const float tan30 = std::tan(float(M_PI) / 6) * 3;
  const double relayed = kWhite / M_PI * kMirror * kSunRadiance * sun_omega() * std::cos(M_PI / 6);
  const std::string grey = "void plastic grey\n0\n0\n5 .4 .4 .4 0 0\n"
                           "grey polygon floor\n0\n0\n12 -6 -6 -0.5 6 -6 -0.5 6 6 -0.5 -6 6 -0.5\n";
  // The sun's light on a horizontal plastic of reflectance rho: rho / pi L omega sin(60).
  const double on_floor = kSunRadiance * sun_omega() * std::sin(M_PI / 3) / M_PI;
  IcSettings s = test::ic_direct_settings();
  const Vec3f eye{0.3f, -0.2f, 1};
  const Ray down{eye, normalize(Vec3f{0.1f, 0.2f, 0} - eye)};  // at the mirror's surface
  for (const bool void_alt : {false, true}) {
    SCOPED_TRACE(void_alt ? "void" : "pink plastic");
    const auto dir = test::temp_dir("VirtualAlternate");
    std::string scene_text = sun_mirror_scene(grey);
    const std::string plain = "void mirror silver\n0\n0\n";
    ASSERT_NE(scene_text.find(plain), std::string::npos);
    scene_text.replace(scene_text.find(plain), plain.size(),
                       void_alt ? "void mirror silver\n1 void\n0\n"
                                : "void plastic pink\n0\n0\n5 .9 .5 .6 0 0\nvoid mirror silver\n1 pink\n0\n");
    test::write_text(dir / "scene.rad", scene_text);
    const auto scene = test::scene_in(dir);
    ASSERT_NE(scene, nullptr);
    for (const float x : {-0.5f, 0.4f})
      EXPECT_NEAR(ceiling_radiance(*scene, x, 0.2f + tan30, 1), relayed, 0.01 * relayed);
    const Rgb seen = test::ic_trace(*scene, down, s);
    if (void_alt) {
      EXPECT_NEAR(seen.g, 0.4 * on_floor, 0.01 * 0.4 * on_floor);  // the floor below, sunlit
    } else {
      EXPECT_NEAR(seen.r, 0.9 * on_floor, 0.01 * 0.9 * on_floor);  // the pink plastic, sunlit
      EXPECT_NEAR(seen.g, 0.5 * on_floor, 0.01 * 0.5 * on_floor);
    }
  }
}

/// ic at -ab 1 against rtrace at rays from `eye` towards `targets`: each within 3 %, the
/// mean within 1.5 %.
void expect_ambient_matches_rtrace(const std::filesystem::path& dir, const std::string& bin, const Vec3f& eye,
                                   const std::vector<Vec3f>& targets) {
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  std::string text;
  const std::vector<Ray> rays = test::rays_towards(eye, targets, text);
  const std::string out =
      test::rtrace_rays(bin, dir, "scene.rad", text, "-ab 1 -aa 0 -ad 8192 -as 0 -lw 1e-5 -dr 1 -dj 0 -ds .02 -dt 0 -dc 1");
  IcSettings s = test::ic_direct_settings();
  s.ambient_bounces = 1;
  s.accuracy = 0;
  s.divisions = 8192;
  s.super_samples = 0;
  s.relays = 1;
  test::expect_ic_matches_rtrace(*scene, rays, out, s, 0.03, 0.015);
}

/// At -ab 1 against rtrace: an ambient ray that a relaying mirror reflects sees what the
/// virtual source lights, but not the light again. Before, RoD's ambient rays saw lights
/// in mirrors: with the lamp below, whose image fills 0.2 % of the ceiling's hemisphere,
/// that counted the light through the ring twice (the test fails so); the sun's image
/// its ambient rays rarely found.
TEST(VirtualSourcesPeer, AmbientLightThroughMirrorsMatchesRtrace) {
  const std::string bin = test::radiance_bin_dir("rtrace").string();
  if (bin.empty()) GTEST_SKIP() << "Radiance's rtrace not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const std::string floor = "void plastic grey\n0\n0\n5 .4 .4 .4 0 0\n"
                            "grey polygon floor\n0\n0\n12 -6 -6 -0.01 6 -6 -0.01 6 6 -0.01 -6 6 -0.01\n";
  {
    SCOPED_TRACE("the sun in a floor mirror");
    const auto dir = test::temp_dir("VirtualSunPeer");
    test::write_text(dir / "scene.rad", sun_mirror_scene(floor));
    std::vector<Vec3f> targets;
    for (const float x : {-0.5f, 0.3f})
      for (const float y : {1.0f, 1.8f, 2.6f}) targets.push_back(Vec3f{x, y, 3});
    expect_ambient_matches_rtrace(dir, bin, {0.1f, 1.5f, 1.5f}, targets);
  }
  {
    // Views see the pink plastic, its ambient rays the room; the ceiling's ambient rays
    // meet the mirror (m_mirror()'s alternate is for views and shadow rays).
    SCOPED_TRACE("the sun in a floor mirror with an alternate plastic");
    const auto dir = test::temp_dir("VirtualAlternatePeer");
    std::string scene_text = sun_mirror_scene(floor);
    const std::string plain = "void mirror silver\n0\n0\n";
    scene_text.replace(scene_text.find(plain), plain.size(),
                       "void plastic pink\n0\n0\n5 .9 .5 .6 0 0\nvoid mirror silver\n1 pink\n0\n");
    test::write_text(dir / "scene.rad", scene_text);
    std::vector<Vec3f> targets;
    for (const float x : {-0.5f, 0.3f})
      for (const float y : {1.0f, 2.6f}) targets.push_back(Vec3f{x, y, 3});
    for (const float x : {-0.6f, 0.5f}) targets.push_back(Vec3f{x, 0.2f, 0});
    expect_ambient_matches_rtrace(dir, bin, {0.1f, 1.5f, 1.5f}, targets);
  }
  {
    SCOPED_TRACE("a lamp in a ring mirror");
    const auto dir = test::temp_dir("VirtualRingPeer");
    test::write_text(dir / "scene.rad",
                     "void light lamp\n0\n0\n3 50 50 50\nlamp sphere bulb\n0\n0\n4 1.5 0 1 0.15\n"
                     "void plastic black\n0\n0\n5 0 0 0 0 0\n"
                     "black ring shade\n0\n0\n8 1.5 0 1.2 0 0 -1 0 1.2\n"
                     "void mirror silver\n0\n0\n3 .9 .9 .9\nsilver ring disc_mirror\n0\n0\n8 0 0 0 0 0 1 0 1\n"
                     "void plastic white\n0\n0\n5 .5 .5 .5 0 0\n"
                     "white polygon ceiling\n0\n0\n12 -4 -2 3 -4 2 3 0 2 3 0 -2 3\n" + floor);
    std::vector<Vec3f> targets;
    for (const float x : {-3.0f, -2.2f, -1.5f})
      for (const float y : {-0.4f, 0.4f}) targets.push_back(Vec3f{x, y, 3});
    expect_ambient_matches_rtrace(dir, bin, {-2.0f, 0.0f, 2.0f}, targets);
  }
}

}  // namespace
}  // namespace rod
