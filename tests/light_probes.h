#pragma once
/// What the light-source tests measure: path's estimate of a floor point's radiance and
/// ic's direct light there, and a scene read from files, shared by their test files.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "rod/render/ic_integrator.h"
#include "rod/render/path_integrator.h"
#include "rod/scene/radiance_parser.h"
#include "rod/scene/scene.h"
#include "rod/scene/scene_loader.h"
#include "test_paths.h"

namespace rod::test {

/// Mean and standard error of path's estimate (green) along `ray` from n paths with
/// `settings`, path k seeded (seed, 0, stream, k).
inline std::pair<double, double> path_mean(const Scene& scene, const Ray& ray, const PathSettings& settings, int n,
                                           std::uint32_t seed, std::uint32_t stream = 4242) {
  RayCounters counters;
  double sum = 0, sum2 = 0;
  for (int k = 0; k < n; ++k) {
    Sampler s(seed, 0, stream, std::uint32_t(k));
    const double v = trace_path(scene, ray, s, settings, counters).g;
    sum += v;
    sum2 += v * v;
  }
  const double mean = sum / n;
  return {mean, std::sqrt(std::max(0.0, sum2 / n - mean * mean) / n)};
}

/// Mean and standard error of n paths along `ray` with -lr 1 (direct light and one
/// bounce; the floors of these tests have only direct light), seeded by `seed`.
inline std::pair<double, double> path_estimate(const Scene& scene, const Ray& ray, int n, std::uint32_t seed) {
  PathSettings settings;
  settings.max_reflections = 1;
  return path_mean(scene, ray, settings, n, seed);
}

/// ic's radiance along `ray` with settings `s` (its -dr's virtual sources), a fresh
/// cache, sampler (1, 0, 0, `sample`); the rays it traced added to `counted`.
inline Rgb ic_trace(const Scene& scene, const Ray& ray, const IcSettings& s, std::uint32_t sample = 0,
                    RayCounters* counted = nullptr) {
  IrradianceCache cache(scene.bounds_min(), scene.bounds_max(), cache_settings_for(scene, s));
  RayCounters own;
  RayCounters& rays = counted != nullptr ? *counted : own;
  IcCounters counters;
  Sampler sampler(1, 0, 0, sample);
  const VirtualSources virtuals = VirtualSources::make(scene, s.relays, s.pretest);
  IcContext context{scene, s, cache, nullptr};
  context.virtual_sources = &virtuals;
  return trace_ic(context, ray, sampler, rays, counters);
}

/// The settings of ic_direct(): -ab 0, fine pieces, all tested, unjittered.
inline IcSettings ic_direct_settings() {
  IcSettings s;
  s.ambient_bounces = 0;
  s.direct.sampling = 0.02f;
  s.direct.threshold = 0;
  s.direct.jitter = 0;
  return s;
}

/// ic's radiance along `ray` with -ab 0 and fine pieces, all tested, unjittered: its
/// direct light, the centre rule's error O(ds^2).
inline Rgb ic_direct(const Scene& scene, const Ray& ray) { return ic_trace(scene, ray, ic_direct_settings()); }

/// Rays from `eye` towards each of `targets`, and the same as rtrace's input lines.
inline std::vector<Ray> rays_towards(const Vec3f& eye, const std::vector<Vec3f>& targets, std::string& text) {
  std::vector<Ray> rays;
  for (const Vec3f& t : targets) {
    const Vec3f d = normalize(t - eye);
    rays.push_back(Ray{eye, d});
    text += fmt::format("{} {} {} {:.9g} {:.9g} {:.9g}\n", eye.x, eye.y, eye.z, d.x, d.y, d.z);
  }
  return rays;
}

/// ic's radiance (green, settings `s`) along each of `rays` against rtrace's output `out`
/// for them (rtrace_rays(), one "r g b" line each): each within `each` of rtrace's value
/// (relative), the sums' ratio within `mean` of 1.
inline void expect_ic_matches_rtrace(const Scene& scene, const std::vector<Ray>& rays, const std::string& out,
                                     const IcSettings& s, double each, double mean) {
  std::istringstream in(out);
  double sum_ours = 0, sum_theirs = 0;
  for (const Ray& ray : rays) {
    double r = 0, g = 0, b = 0;
    ASSERT_TRUE(in >> r >> g >> b) << "rtrace gave: " << out.substr(0, 400);
    const double ours = ic_trace(scene, ray, s).g;
    EXPECT_NEAR(ours, g, each * g);
    sum_ours += ours;
    sum_theirs += g;
  }
  EXPECT_NEAR(sum_ours / sum_theirs, 1, mean);
}

/// The scene file `file` of `dir` loaded as `rod render` there loads it.
inline Expected<SceneDescription> description_in(const std::filesystem::path& dir, const char* file = "scene.rad") {
  LoadOptions options;
  options.working_dir = dir;
  return load_radiance(std::vector<std::filesystem::path>{file}, options);
}

inline std::unique_ptr<Scene> scene_in(const std::filesystem::path& dir, const char* file = "scene.rad") {
  auto desc = description_in(dir, file);
  EXPECT_TRUE(desc) << desc.error().message;
  if (!desc) return nullptr;
  auto scene = Scene::build(*desc);
  EXPECT_TRUE(scene) << scene.error().message;
  return scene ? std::move(*scene) : nullptr;
}

/// A floor (modifier `floor_mat`, defined by `material`) under a small bright lamp 1.5
/// above the origin, written to `dir`, and rays from (0, -3, eye_z) towards 49 floor
/// points about the lamp's mirror highlight, with rtrace's output for them (OPTIONS).
struct LampFloorProbe {
  std::unique_ptr<Scene> scene;
  std::vector<Ray> rays;
  std::string rtrace;
};
inline LampFloorProbe lamp_floor_probe(const std::filesystem::path& bin, const std::filesystem::path& dir,
                                       const std::string& material, double eye_z, const std::string& options) {
  write_text(dir / "scene.rad", "void light lamp\n0\n0\n3 10000 10000 10000\nlamp sphere bulb\n0\n0\n4 0 0 1.5 .015\n" +
                                    material + "floor_mat polygon floor\n0\n0\n12 -5 -5 0 5 -5 0 5 5 0 -5 5 0\n");
  std::vector<Vec3f> targets;
  for (int j = 0; j < 7; ++j)
    for (int i = 0; i < 7; ++i) targets.push_back(Vec3f{-0.9f + 0.3f * i, -2.2f + 0.3f * j, 0});
  LampFloorProbe probe;
  std::string text;
  probe.rays = rays_towards({0, -3, float(eye_z)}, targets, text);
  probe.rtrace = rtrace_rays(bin, dir, "scene.rad", text, options);
  probe.scene = scene_in(dir);
  return probe;
}

/// `text` (one object named "b" and anything it needs) on a unit sphere of modifier `b`,
/// as file test.rad: it parses, the scene is refused, and the message holds `message`.
inline void expect_build_refused(const std::string& text, const std::string& message) {
  SCOPED_TRACE(text);
  auto desc = parse_radiance_text(text + "b sphere s\n0\n0\n4 0 0 0 1\n", "test.rad", LoadOptions{});
  ASSERT_TRUE(desc) << desc.error().message;
  auto scene = Scene::build(*desc);
  ASSERT_FALSE(scene);
  EXPECT_NE(scene.error().message.find(message), std::string::npos) << scene.error().message;
}

}  // namespace rod::test
