// Rays per second on a real scene: RoD's camera and path rays (intersection + shading +
// sampling) next to raw rtcIntersect1 on the same Embree scene with the same rays.
//
//   rays_bench --dir SCENE_DIR --view VIEW_FILE [--allow-commands] FILE... [benchmark flags]
//
// bench/run_rays_bench.sh runs it on the office (the largest shared scene that loads).
#include <benchmark/benchmark.h>
#include <embree3/rtcore.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "rod/accel/embree_scene.h"
#include "rod/render/path_integrator.h"
#include "rod/render/sampler.h"
#include "rod/scene/scene.h"
#include "rod/scene/scene_loader.h"
#include "rod/view/view.h"

namespace {

std::unique_ptr<rod::Scene> g_scene;
std::vector<rod::Ray> g_camera_rays;
std::vector<rod::Ray> g_bounce_rays;
constexpr int kWidth = 200, kHeight = 150;

void make_rays(const rod::View& view) {
  const rod::ImageSize size = rod::image_size(view, kWidth, kHeight);
  for (int j = 0; j < size.y; ++j)
    for (int i = 0; i < size.x; ++i)
      if (auto r = rod::pixel_ray(view, size, i, j))
        g_camera_rays.push_back({rod::Vec3f(r->org), rod::Vec3f(r->dir)});
  // Incoherent rays: from each camera hit, a uniformly random direction on the side the
  // camera sees (what diffuse bounces look like to the BVH).
  std::uint32_t k = 0;
  for (const auto& ray : g_camera_rays) {
    rod::SurfaceHit hit;
    if (!g_scene->intersect(ray, hit)) continue;
    rod::Sampler s(1, 0, k++, 0);
    const float z = s.next(), phi = 2 * rod::kPi * s.next();
    const float r = std::sqrt(std::max(0.0f, 1 - z * z));
    rod::Vec3f n = rod::dot(hit.normal, ray.dir) < 0 ? hit.normal : -hit.normal;
    const rod::Frame f = rod::Frame::from_normal(n);
    const rod::Vec3f dir = f.to_world({r * std::cos(phi), r * std::sin(phi), z});
    g_bounce_rays.push_back(rod::spawn_ray(*g_scene, hit.position, n, dir));
  }
}

void raw_embree(benchmark::State& state, const std::vector<rod::Ray>& rays) {
  auto* scene = static_cast<RTCScene>(g_scene->accel().native_scene());
  std::int64_t hits = 0;
  for (auto _ : state) {
    for (const auto& ray : rays) {
      RTCIntersectContext context;
      rtcInitIntersectContext(&context);
      RTCRayHit rh{};
      rh.ray.org_x = ray.org.x;
      rh.ray.org_y = ray.org.y;
      rh.ray.org_z = ray.org.z;
      rh.ray.dir_x = ray.dir.x;
      rh.ray.dir_y = ray.dir.y;
      rh.ray.dir_z = ray.dir.z;
      rh.ray.tnear = ray.tnear;
      rh.ray.tfar = ray.tfar;
      rh.ray.mask = 0xFFFFFFFFu;
      rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(scene, &context, &rh);
      hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
    }
  }
  benchmark::DoNotOptimize(hits);
  state.counters["rays_per_s"] =
      benchmark::Counter(double(rays.size()), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_RawEmbreeCameraRays(benchmark::State& state) { raw_embree(state, g_camera_rays); }
void BM_RawEmbreeBounceRays(benchmark::State& state) { raw_embree(state, g_bounce_rays); }

/// RoD's closest-hit query: Embree plus the hit record (position, normal, material).
void BM_RodIntersectBounceRays(benchmark::State& state) {
  std::int64_t hits = 0;
  for (auto _ : state)
    for (const auto& ray : g_bounce_rays) {
      rod::SurfaceHit hit;
      hits += g_scene->intersect(ray, hit);
    }
  benchmark::DoNotOptimize(hits);
  state.counters["rays_per_s"] = benchmark::Counter(double(g_bounce_rays.size()),
                                                    benchmark::Counter::kIsIterationInvariantRate);
}

/// Full `path` samples (one per camera ray), counting every ray they trace: camera,
/// shadow and bounce; range(0) is -lr (1: direct light and one bounce; -1: unbounded).
void BM_RodPathTracing(benchmark::State& state) {
  rod::PathSettings settings;
  settings.max_reflections = int(state.range(0));
  rod::RayCounters counters;
  std::uint32_t round = 0;
  for (auto _ : state) {
    std::uint64_t pixel = 0;
    for (const auto& ray : g_camera_rays) {
      rod::Sampler s(1, 0, pixel++, round);
      benchmark::DoNotOptimize(rod::trace_path(*g_scene, ray, s, settings, counters));
    }
    ++round;
  }
  const double rays = double(counters.total());
  state.counters["rays_per_s"] = benchmark::Counter(rays, benchmark::Counter::kIsRate);
  state.counters["rays_per_sample"] = rays / double(counters.camera);
}

}  // namespace

int main(int argc, char** argv) {
  std::filesystem::path dir, view_file;
  std::vector<std::filesystem::path> files;
  rod::LoadOptions options;
  std::vector<char*> bench_args = {argv[0]};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--dir" && i + 1 < argc) dir = argv[++i];
    else if (a == "--view" && i + 1 < argc) view_file = argv[++i];
    else if (a == "--allow-commands") options.allow_commands = true;
    else if (a.rfind("--benchmark", 0) == 0) bench_args.push_back(argv[i]);
    else files.emplace_back(a);
  }
  if (files.empty() || view_file.empty()) {
    std::fprintf(stderr, "usage: rays_bench --dir DIR --view VIEW [--allow-commands] FILE...\n");
    return 2;
  }
  if (!dir.empty()) std::filesystem::current_path(dir);
  auto desc = rod::load_scene_files(files, options);
  if (!desc) {
    std::fprintf(stderr, "rays_bench: %s\n", desc.error().message.c_str());
    return 2;
  }
  auto scene = rod::Scene::build(*desc);
  auto view = rod::read_view_file(view_file).and_then(rod::setup_view);
  if (!scene || !view) {
    std::fprintf(stderr, "rays_bench: cannot build the scene or read the view\n");
    return 2;
  }
  g_scene = std::move(*scene);
  make_rays(*view);
  benchmark::RegisterBenchmark("RawEmbree/camera", BM_RawEmbreeCameraRays)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("RawEmbree/bounce", BM_RawEmbreeBounceRays)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("RodIntersect/bounce", BM_RodIntersectBounceRays)->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("RodPath/lr", BM_RodPathTracing)->Arg(1)->Arg(-1)->Unit(benchmark::kMillisecond);
  int bargc = int(bench_args.size());
  benchmark::Initialize(&bargc, bench_args.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  g_scene.reset();
  return 0;
}
