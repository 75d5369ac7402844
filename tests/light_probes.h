#pragma once
/// What the light-source tests measure: path's estimate of a floor point's radiance and
/// ic's direct light there, and a scene read from files, shared by their test files.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <utility>
#include <vector>

#include "rod/render/ic_integrator.h"
#include "rod/render/path_integrator.h"
#include "rod/scene/scene.h"
#include "rod/scene/scene_loader.h"

namespace rod::test {

/// Mean and standard error of n paths along `ray` with -lr 1 (direct light and one
/// bounce; the floors of these tests have only direct light), seeded by `seed`.
inline std::pair<double, double> path_estimate(const Scene& scene, const Ray& ray, int n, std::uint32_t seed) {
  PathSettings settings;
  settings.max_reflections = 1;
  RayCounters counters;
  double sum = 0, sum2 = 0;
  for (int k = 0; k < n; ++k) {
    Sampler s(seed, 0, 4242, std::uint32_t(k));
    const double v = trace_path(scene, ray, s, settings, counters).g;
    sum += v;
    sum2 += v * v;
  }
  const double mean = sum / n;
  return {mean, std::sqrt(std::max(0.0, sum2 / n - mean * mean) / n)};
}

/// ic's radiance along `ray` with -ab 0 and fine pieces, all tested, unjittered: its
/// direct light, the centre rule's error O(ds^2).
inline Rgb ic_direct(const Scene& scene, const Ray& ray) {
  IcSettings s;
  s.ambient_bounces = 0;
  s.direct.sampling = 0.02f;
  s.direct.threshold = 0;
  s.direct.jitter = 0;
  IrradianceCache cache(scene.bounds_min(), scene.bounds_max(), cache_settings_for(scene, s));
  RayCounters rays;
  IcCounters counters;
  Sampler sampler(1, 0, 0, 0);
  return trace_ic(IcContext{scene, s, cache, nullptr}, ray, sampler, rays, counters);
}

/// `file` of `dir` loaded and built; null (and a failed expectation) when either fails.
inline std::unique_ptr<Scene> scene_in(const std::filesystem::path& dir, const char* file = "scene.rad") {
  LoadOptions options;
  options.working_dir = dir;
  auto desc = load_radiance(std::vector<std::filesystem::path>{file}, options);
  EXPECT_TRUE(desc) << desc.error().message;
  if (!desc) return nullptr;
  auto scene = Scene::build(*desc);
  EXPECT_TRUE(scene) << scene.error().message;
  return scene ? std::move(*scene) : nullptr;
}

}  // namespace rod::test
