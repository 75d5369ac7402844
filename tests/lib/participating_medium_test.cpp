// Participating media (-me -ma -mg -ms, mist) against closed forms: a ray through a
// medium keeps exp(-sigma d) of what it sees and gains -av times the albedo times
// (1 - exp(-sigma d)); a shadow ray loses only the absorbed part; mists add and take
// away extinction where rays cross them, also for a ray that starts inside one; single
// scattering of the sun in a mist sphere against a quadrature of its integral, for an
// isotropic and a forward-scattering mist; and ic against rtrace on a scene with all
// of it.
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "rod/render/participating_medium.h"
#include "rod/scene/scene.h"
#include "light_probes.h"
#include "test_paths.h"

namespace rod {
namespace {

/// A glow wall of radiance (1, 2, 4) at y = `y` facing -y (not a light source: radius 0).
std::string glow_wall(double y) {
  return fmt::format("void glow wall_glow\n0\n0\n4 1 2 4 0\n"
                     "wall_glow polygon wall\n0\n0\n12 -60 {0} -60 60 {0} -60 60 {0} 60 -60 {0} 60\n",
                     y);
}

std::unique_ptr<Scene> scene_of(const char* name, const std::string& text) {
  const auto dir = test::temp_dir(name);
  test::write_text(dir / "scene.rad", text);
  return test::scene_in(dir);
}

/// -ab 0 and the scene's medium: extinction `e`, albedo `a`, -av `av`.
IcSettings medium_settings(const Rgb& e, const Rgb& a, const Rgb& av = {}) {
  IcSettings s = test::ic_direct_settings();
  s.medium.extinction = e;
  s.medium.albedo = a;
  s.ambient_value = av;
  return s;
}

void expect_rgb_near(const Rgb& got, const Rgb& want, double rel) {
  EXPECT_NEAR(got.r, want.r, rel * want.r + 1e-7);
  EXPECT_NEAR(got.g, want.g, rel * want.g + 1e-7);
  EXPECT_NEAR(got.b, want.b, rel * want.b + 1e-7);
}

Rgb exp_rgb(const Rgb& e, double d) {
  return {float(std::exp(-e.r * d)), float(std::exp(-e.g * d)), float(std::exp(-e.b * d))};
}

TEST(ParticipatingMedium, ARayKeepsExpMinusExtinctionTimesLengthOfWhatItSees) {
  const auto scene = scene_of("MediumAbsorbs", glow_wall(5));
  ASSERT_NE(scene, nullptr);
  const Rgb e{0.1f, 0.2f, 0.05f};
  const IcSettings s = medium_settings(e, Rgb{});
  for (const Vec3f target : {Vec3f{0, 5, 0}, Vec3f{2, 5, -3}, Vec3f{-20, 5, 10}}) {
    const double d = length(target);
    const Rgb got = test::ic_trace(*scene, Ray{{0, 0, 0}, normalize(target)}, s);
    expect_rgb_near(got, Rgb{1, 2, 4} * exp_rgb(e, d), 1e-4);
  }
  // No medium: the wall as it is.
  expect_rgb_near(test::ic_trace(*scene, Ray{{0, 0, 0}, {0, 1, 0}}, test::ic_direct_settings()), Rgb{1, 2, 4}, 1e-6);
}

TEST(ParticipatingMedium, ScatteringBringsInTheAmbientValueTimesTheAlbedo) {
  const auto scene = scene_of("MediumAmbient", glow_wall(5));
  ASSERT_NE(scene, nullptr);
  const Rgb e{0.1f, 0.3f, 0.2f}, a{0.6f, 0.3f, 0.9f}, av{0.5f, 0.2f, 0.1f};
  const IcSettings s = medium_settings(e, a, av);
  for (const Vec3f target : {Vec3f{0, 5, 0}, Vec3f{4, 5, 1}}) {
    const double d = length(target);
    const Rgb t = exp_rgb(e, d);
    const Rgb got = test::ic_trace(*scene, Ray{{0, 0, 0}, normalize(target)}, s);
    expect_rgb_near(got, Rgb{1, 2, 4} * t + av * a * (Rgb(1.0f) - t), 1e-4);
  }
  // A ray that escapes passes through an endless medium: all of it is in-scattered -av.
  expect_rgb_near(test::ic_trace(*scene, Ray{{0, 0, 0}, {0, -1, 0}}, s), av * a, 1e-6);
}

/// `light` over an 18 m grey floor at z = 0, and the ray that sees the floor's origin from
/// 1 m up and 1 m aside.
std::string grey_floor(const std::string& light) {
  return light + "void plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
                 "grey polygon floor\n0\n0\n12 -9 -9 0 9 -9 0 9 9 0 -9 9 0\n";
}
const Ray kFloorRay{{0, -1, 1}, normalize(Vec3f{0, 1, -1})};

TEST(ParticipatingMedium, AShadowRayLosesOnlyWhatTheMediumAbsorbs) {
  // A small sphere lamp 3 m above a grey floor, seen from 1 m up and 1 m aside: with the
  // medium, the floor's radiance falls by exp(-sigma sqrt 2) on the way to the eye and by
  // exp(-sigma (1 - albedo) 2.9) on the light's way from the lamp's near side.
  const auto scene =
      scene_of("MediumShadow", grey_floor("void light lamp\n0\n0\n3 100 100 100\nlamp sphere bulb\n0\n0\n4 0 0 3 0.1\n"));
  ASSERT_NE(scene, nullptr);
  const Ray& ray = kFloorRay;
  const double clear = test::ic_trace(*scene, ray, test::ic_direct_settings()).g;
  // The closed form without a medium: rho / pi times E = pi L sin^2 alpha (sin alpha = r / d).
  EXPECT_NEAR(clear, 0.5 * 100 * (0.1 / 3) * (0.1 / 3), 0.01 * clear);
  for (const float albedo : {0.0f, 0.5f, 1.0f}) {
    const float sigma = 0.2f;
    const double foggy = test::ic_trace(*scene, ray, medium_settings(Rgb(sigma), Rgb(albedo))).g;
    const double expected = clear * std::exp(-sigma * std::sqrt(2.0)) * std::exp(-sigma * (1 - albedo) * 2.9);
    EXPECT_NEAR(foggy, expected, 1e-3 * expected) << "albedo " << albedo;
  }
}

TEST(ParticipatingMedium, TheSunReachesNothingThroughAnEndlessAbsorbingMedium) {
  // rayparticipate(): a shadow ray to a distant source is endless, so any absorption
  // takes all of it; with albedo 1 nothing is absorbed and the floor is sunlit.
  const auto scene = scene_of(
      "MediumSun", grey_floor("void light sunlum\n0\n0\n3 1000 1000 1000\nsunlum source sun\n0\n0\n4 0 0 1 0.5\n"));
  ASSERT_NE(scene, nullptr);
  const Ray& ray = kFloorRay;
  const double clear = test::ic_trace(*scene, ray, test::ic_direct_settings()).g;
  // Without a medium: rho / pi times L omega (the sun overhead).
  const double omega = 2 * M_PI * (1 - std::cos(0.25 * M_PI / 180));
  ASSERT_NEAR(clear, 0.5 / M_PI * 1000 * omega, 0.01 * clear);
  EXPECT_EQ(test::ic_trace(*scene, ray, medium_settings(Rgb(0.01f), Rgb(0.5f))).g, 0.0f);
  const double scattering = test::ic_trace(*scene, ray, medium_settings(Rgb(0.1f), Rgb(1.0f))).g;
  EXPECT_NEAR(scattering, clear * std::exp(-0.1 * std::sqrt(2.0)), 1e-3 * clear);
}

TEST(ParticipatingMedium, MistsAddExtinctionWhereRaysCrossThemAndNestedOnesAddUp) {
  // Concentric mist spheres of radius 3 (extinction 0.1) and 1 (0.2, 0.1, 0.05, tinted
  // by a pattern that halves red) at y = 10 in a -me 0.02 medium, a glow wall at y = 20:
  // exp(-(0.02 20 + 0.1 6 + inner 2)).
  const auto scene = scene_of("MistNested",
                              "void mist outer_mist\n0\n0\n3 .1 .1 .1\n"
                              "outer_mist sphere outer\n0\n0\n4 0 10 0 3\n"
                              "void colorfunc half_red\n4 .5 1 1 .\n0\n0\n"
                              "half_red mist inner_mist\n0\n0\n3 .4 .1 .05\n"
                              "inner_mist sphere inner\n0\n0\n4 0 10 0 1\n" +
                                  glow_wall(20));
  ASSERT_NE(scene, nullptr);
  ASSERT_EQ(scene->mists().size(), 2u);
  const Rgb global(0.02f);
  const Rgb got = test::ic_trace(*scene, Ray{{0, 0, 0}, {0, 1, 0}}, medium_settings(global, Rgb{}));
  const Rgb inner{0.2f, 0.1f, 0.05f};
  const Rgb want = Rgb{1, 2, 4} * exp_rgb(global, 20) * exp_rgb(Rgb(0.1f), 6) * exp_rgb(inner, 2);
  expect_rgb_near(got, want, 1e-4);
  // A ray past the inner sphere crosses the outer one only, along a chord of 2 sqrt(9 - 4).
  const Vec3f target{2, 10, 0};
  const Rgb side = test::ic_trace(*scene, Ray{{0, 0, 0}, normalize(Vec3f{2, 10, 0})}, medium_settings(global, Rgb{}));
  const double chord = 2 * std::sqrt(9.0 - 4.0 * 100.0 / 104.0);  // the line's distance from the centre is 20 / sqrt 104
  const double d = length(target) * 2;                            // to the wall at y = 20
  expect_rgb_near(side, Rgb{1, 2, 4} * exp_rgb(global, d) * exp_rgb(Rgb(0.1f), chord), 1e-4);
}

TEST(ParticipatingMedium, ARayStartingInAMistWithSourcesCountsItFromWhereItLeaves) {
  // m_mist.c's "fix old": leaving a mist whose sources it did not have, the ray learns it
  // was inside. A mist without sources gives no sign, so such a ray misses it (as
  // Radiance's do: its manual asks for -me when the view starts in one). Leaving, the
  // extinction falls back to -me's.
  const std::string lamp = "void light lamp\n0\n0\n3 10 10 10\nlamp sphere bulb\n0\n0\n4 0 -8 0 0.1\n";
  for (const bool sources : {true, false}) {
    const auto scene = scene_of(sources ? "MistInsideSources" : "MistInside",
                                lamp + "void mist fog\n" + (sources ? "1 bulb" : "0") +
                                    "\n0\n3 .3 .3 .3\nfog sphere ball\n0\n0\n4 0 0 0 2\n" + glow_wall(5));
    ASSERT_NE(scene, nullptr);
    for (const float me : {0.0f, 0.1f}) {
      SCOPED_TRACE(fmt::format("{}, -me {}", sources ? "with a source" : "without sources", me));
      // Albedo 0: no scattering, only absorption: the mist's over its radius, -me's all the way.
      const Rgb got = test::ic_trace(*scene, Ray{{0, 0, 0}, {0, 1, 0}}, medium_settings(Rgb(me), Rgb{}));
      const Rgb mist = sources ? exp_rgb(Rgb(0.3f), 2) : Rgb(1.0f);
      expect_rgb_near(got, Rgb{1, 2, 4} * mist * exp_rgb(Rgb(me), 5), 1e-4);
    }
  }
}

TEST(ParticipatingMedium, LeavingAMistRestoresTheScenesAlbedo) {
  // -me .1 -ma .2 -av 1; a mist sphere of radius 2 at y = 10 adds .3 and sets albedo .9;
  // a glow wall at y = 20. Stretches of 8, 4 and 8 m: what each gains, dimmed by those
  // before it.
  const auto scene = scene_of("MistAlbedo", "void mist fog\n0\n0\n6 .3 .3 .3 .9 .9 .9\n"
                                            "fog sphere ball\n0\n0\n4 0 10 0 2\n" +
                                                glow_wall(20));
  ASSERT_NE(scene, nullptr);
  const Rgb got = test::ic_trace(*scene, Ray{{0, 0, 0}, {0, 1, 0}}, medium_settings(Rgb(0.1f), Rgb(0.2f), Rgb(1.0f)));
  const double t1 = std::exp(-0.1 * 8), t2 = std::exp(-0.4 * 4), t3 = t1;
  const double glow = 0.2 * (1 - t1) + t1 * (0.9 * (1 - t2) + t2 * 0.2 * (1 - t3));
  expect_rgb_near(got, Rgb{1, 2, 4} * float(t1 * t2 * t3) + Rgb(float(glow)), 1e-4);
}

TEST(ParticipatingMedium, ARayThatAMistTakesBelowMinusLwSeesNothingBeyond) {
  // rayorigin(): a ray's weight falls by exp(-extinction x length); m_mist.c's ray on past
  // the boundary is not traced below -lw. A 2 m chord at extinction 4 leaves exp(-8) =
  // 3.4e-4 of the weight, above -lw 1e-4, and the wall shows through, dimmed so; at 5,
  // exp(-10) = 4.5e-5, below: nothing.
  for (const double sigma : {4.0, 5.0}) {
    SCOPED_TRACE(fmt::format("extinction {}", sigma));
    const auto scene = scene_of(sigma < 4.5 ? "MistWeightAbove" : "MistWeightBelow",
                                fmt::format("void mist fog\n0\n0\n3 {0} {0} {0}\nfog sphere ball\n0\n0\n4 0 2 0 1\n",
                                            sigma) +
                                    glow_wall(5));
    ASSERT_NE(scene, nullptr);
    IcSettings s = medium_settings(Rgb{}, Rgb{});
    s.limits.min_weight = 1e-4f;
    const Rgb got = test::ic_trace(*scene, Ray{{0, 0, 0}, {0, 1, 0}}, s);
    expect_rgb_near(got, sigma < 4.5 ? Rgb{1, 2, 4} * exp_rgb(Rgb(float(sigma)), 2) : Rgb{}, 1e-3);
  }
}

TEST(ParticipatingMedium, AHitFarIntoAFogKeepsItsOwnWeightAndItsRaysLoseIt) {
  // rayorigin() lowers the weight of the rays a hit spawns, not the hit's own: a wall 10 m
  // into a fog of extinction .3 (exp(-3) = 0.05 of the weight left) makes its ambient
  // record with all of -ad, as it does in clear air (Radiance's doambient() takes the
  // shaded ray's weight); with -lw .04 its ambient rays, weighing 0.05 x 0.5, are cut.
  const auto scene = scene_of("FogWeight", "void plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
                                           "grey polygon wall\n0\n0\n12 -60 10 -60 60 10 -60 60 10 60 -60 10 60\n");
  ASSERT_NE(scene, nullptr);
  const auto ambient_rays = [&](float sigma, float lw) {
    IcSettings s = medium_settings(Rgb(sigma), Rgb{});
    s.ambient_bounces = 1;
    s.accuracy = 0;
    s.divisions = 64;
    s.super_samples = 0;
    s.limits.min_weight = lw;
    RayCounters counted;
    test::ic_trace(*scene, Ray{{0, 0, 0}, {0, 1, 0}}, s, 0, &counted);
    return counted.bounce;
  };
  const auto clear = ambient_rays(0, 1e-4f);
  EXPECT_GE(clear, 48);
  EXPECT_EQ(ambient_rays(0.3f, 1e-4f), clear);
  EXPECT_EQ(ambient_rays(0.3f, 0.04f), 0);
  EXPECT_EQ(ambient_rays(0, 0.04f), clear);
}

TEST(ParticipatingMedium, InScatteringTakesOneSampleEveryMsUpTo16) {
  // A 4 m chord through a mist that scatters the sun: each sample's shadow ray (which
  // crosses the mist's boundary once) -ms 0: 1 sample; -ms 1: 4; -ms 1.6: 3; -ms .05: 80,
  // taken 16.
  const auto scene = scene_of("MistSamples", "void light sunlum\n0\n0\n3 1000 1000 1000\n"
                                             "sunlum source sun\n0\n0\n4 0 .6 .8 0.5\n"
                                             "void mist shaft\n1 sun\n0\n6 .3 .3 .3 .8 .8 .8\n"
                                             "shaft sphere ball\n0\n0\n4 0 0 0 2\n");
  ASSERT_NE(scene, nullptr);
  const auto shadow_rays = [&](float ms) {
    IcSettings s = medium_settings(Rgb{}, Rgb{});
    s.medium.sample_distance = ms;
    RayCounters counted;
    test::ic_trace(*scene, Ray{{0, -5, 0}, {0, 1, 0}}, s, 0, &counted);
    return counted.shadow;
  };
  const auto one = shadow_rays(0);
  ASSERT_GT(one, 0u);
  EXPECT_EQ(shadow_rays(1), 4 * one);
  EXPECT_EQ(shadow_rays(1.6f), 3 * one);  // 4 / 1.6 + 1/2, rounded down
  EXPECT_EQ(shadow_rays(0.05f), 16 * one);
}

/// Single scattering of the sun (direction `sun`, radiance L, solid angle omega) along a
/// ray from the y axis's (0, -2, 0) to (0, 2, 0) through a mist sphere of radius 2 at the
/// origin (extinction sigma, albedo a, Henyey-Greenstein g): the integral over t of
/// sigma a L omega p(cos) exp(-sigma t) exp(-sigma (1 - a) s(t)), s(t) the way from the
/// point to the sphere's edge towards the sun, by the midpoint rule on 20000 steps.
double sun_in_mist(const Vec3f& sun, double L, double omega, double sigma, double a, double g) {
  const double cos = sun.y, p = (1 - g * g) / std::pow(1 + g * g - 2 * g * cos, 1.5) / (4 * M_PI);
  const int n = 20000;
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    const double t = 4.0 * (i + 0.5) / n, y = -2 + t;
    const double xs = y * sun.y, s = -xs + std::sqrt(xs * xs - y * y + 4);
    sum += sigma * a * L * omega * p * std::exp(-sigma * t) * std::exp(-sigma * (1 - a) * s);
  }
  return sum * 4.0 / n;
}

TEST(ParticipatingMedium, SunlightScatteredInAMistMatchesItsIntegral) {
  const Vec3f sun = normalize(Vec3f{0, 0.6f, 0.8f});
  const double half_angle = 0.25 * M_PI / 180, omega = 2 * M_PI * (1 - std::cos(half_angle));
  for (const double g : {0.0, 0.6}) {
    SCOPED_TRACE(fmt::format("g {}", g));
    const auto scene = scene_of(g > 0 ? "MistSunForward" : "MistSun",
                                fmt::format("void light sunlum\n0\n0\n3 1000 1000 1000\n"
                                            "sunlum source sun\n0\n0\n4 0 .6 .8 0.5\n"
                                            "void mist shaft\n1 sun\n0\n7 .3 .3 .3 .8 .8 .8 {}\n"
                                            "shaft sphere ball\n0\n0\n4 0 0 0 2\n",
                                            g));
    ASSERT_NE(scene, nullptr);
    IcSettings s = medium_settings(Rgb{}, Rgb{});
    s.medium.sample_distance = 0.05f;  // 80 asked for, 16 (source.c's most) taken
    // The mean of 256 rays, each with 16 stratified samples along its 4 m in the mist.
    const int runs = 256;
    double sum = 0, sum2 = 0;
    for (int k = 0; k < runs; ++k) {
      const double v = test::ic_trace(*scene, Ray{{0, -5, 0}, {0, 1, 0}}, s, std::uint32_t(k)).g;
      sum += v;
      sum2 += v * v;
    }
    const double mean = sum / runs, se = std::sqrt(std::max(0.0, sum2 / runs - mean * mean) / runs);
    const double expected = sun_in_mist(sun, 1000, omega, 0.3, 0.8, g);
    // Four standard errors of the mean, and the float sums' 0.1 %.
    EXPECT_NEAR(mean, expected, 4 * se + 1e-3 * expected) << "standard error " << se;
    // Without the sun's name the mist scatters nothing of it.
    if (g == 0) {
      const auto unnamed = scene_of("MistSunUnnamed", "void light sunlum\n0\n0\n3 1000 1000 1000\n"
                                                      "sunlum source sun\n0\n0\n4 0 .6 .8 0.5\n"
                                                      "void mist shaft\n0\n0\n7 .3 .3 .3 .8 .8 .8 0\n"
                                                      "shaft sphere ball\n0\n0\n4 0 0 0 2\n");
      ASSERT_NE(unnamed, nullptr);
      EXPECT_EQ(test::ic_trace(*unnamed, Ray{{0, -5, 0}, {0, 1, 0}}, s).g, 0.0f);
    }
  }
}

/// The mean (green) of `repeat` ic rays, sampler k for the k-th.
double ic_mean(const Scene& scene, const Ray& ray, const IcSettings& s, int repeat) {
  double sum = 0;
  for (int k = 0; k < repeat; ++k) sum += test::ic_trace(scene, ray, s, std::uint32_t(k)).g;
  return sum / repeat;
}

/// rtrace's values (green) for `rays`, each the mean of `repeat` repetitions of it.
std::vector<double> rtrace_means(const std::string& bin, const std::filesystem::path& dir, const std::vector<Ray>& rays,
                                 const std::string& options, int repeat) {
  std::string text;
  for (const Ray& r : rays)
    for (int k = 0; k < repeat; ++k)
      text += fmt::format("{} {} {} {:.9g} {:.9g} {:.9g}\n", r.org.x, r.org.y, r.org.z, r.dir.x, r.dir.y, r.dir.z);
  std::istringstream in(test::rtrace_rays(bin, dir, "scene.rad", text, options));
  std::vector<double> means;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    double sum = 0;
    for (int k = 0; k < repeat; ++k) {
      double r = 0, g = 0, b = 0;
      if (!(in >> r >> g >> b)) return {};
      sum += g;
    }
    means.push_back(sum / repeat);
  }
  return means;
}

/// A sun and a lamp, a mist sphere that scatters both over a grey floor, in a global
/// medium, against rtrace: rays through the mist to the floor, past it and into the sky.
TEST(ParticipatingMediumPeer, FogAndAScatteringMistMatchRtrace) {
  const std::string bin = test::radiance_bin_dir("rtrace").string();
  if (bin.empty()) GTEST_SKIP() << "Radiance's rtrace not found (pip install pyradiance, or set ROD_RADIANCE_BIN)";
  const auto dir = test::temp_dir("MediumPeer");
  test::write_text(dir / "scene.rad",
                   "void light sunlum\n0\n0\n3 1000 1000 1000\nsunlum source sun\n0\n0\n4 .3 .5 .81 0.5\n"
                   "void light lamp\n0\n0\n3 200 200 200\nlamp sphere bulb\n0\n0\n4 2 2 1 0.1\n"
                   "void mist shaft\n2 sun bulb\n0\n7 .3 .25 .2 .8 .8 .8 .4\n"
                   "shaft sphere ball\n0\n0\n4 0 1 0 1.5\n"
                   "void plastic grey\n0\n0\n5 .5 .5 .5 0 0\n"
                   "grey polygon floor\n0\n0\n12 -20 -20 -1 20 -20 -1 20 20 -1 -20 20 -1\n");
  const auto scene = test::scene_in(dir);
  ASSERT_NE(scene, nullptr);
  std::vector<Ray> rays;
  const Vec3f eye{0, -6, 0.5f};
  for (const Vec3f target : {Vec3f{0, 1, 0}, Vec3f{0.8f, 1, 0.6f}, Vec3f{-1, 1, -0.5f}, Vec3f{0, 4, -1},
                             Vec3f{3, 3, -1}, Vec3f{0, 1, 3}})
    rays.push_back(Ray{eye, normalize(target - eye)});
  const int repeat = 64;
  // Albedo 1 outside the mist keeps the sun (an endless shadow ray); .9 loses it there.
  for (const float albedo : {1.0f, 0.9f}) {
    SCOPED_TRACE(fmt::format("-ma {}", albedo));
    const std::string options = fmt::format(
        "-ab 0 -av .02 .02 .02 -me .03 .03 .03 -ma {0} {0} {0} -mg .2 -ms .1 -dj 0 -ds .02 -dt 0 -dc 1 -lw 1e-5", albedo);
    const std::vector<double> theirs = rtrace_means(bin, dir, rays, options, repeat);
    ASSERT_EQ(theirs.size(), rays.size()) << "rtrace failed";
    IcSettings s = medium_settings(Rgb(0.03f), Rgb(albedo), Rgb(0.02f));
    s.medium.eccentricity = 0.2f;
    s.medium.sample_distance = 0.1f;
    double sum_ours = 0, sum_theirs = 0;
    for (std::size_t i = 0; i < rays.size(); ++i) {
      const double ours = ic_mean(*scene, rays[i], s, repeat);
      // Both the same estimator, each the mean of 64: within 1 %, the sums within 0.5 %.
      EXPECT_NEAR(ours, theirs[i], 0.01 * theirs[i]) << "ray " << i;
      sum_ours += ours;
      sum_theirs += theirs[i];
    }
    EXPECT_NEAR(sum_ours / sum_theirs, 1, 0.005);
  }
}

}  // namespace
}  // namespace rod
