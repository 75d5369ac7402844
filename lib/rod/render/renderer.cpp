#include "rod/render/renderer.h"

#include <atomic>
#include <chrono>
#include <string>

#include <tbb/blocked_range2d.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

namespace rod {

void render_rect(const Scene& scene, const View& view, ImageSize size,
                 const RenderSettings& settings, const PixelRect& rect, Image& image,
                 RenderStats& stats, const ProgressCallback& progress) {
  const auto start = std::chrono::steady_clock::now();
  const FilterSampler filter(settings.filter);
  tbb::enumerable_thread_specific<RayCounters> counters;
  std::atomic<std::int64_t> done{0};
  const std::int64_t total = std::int64_t(rect.x1 - rect.x0) * (rect.y1 - rect.y0);
  const int threads = settings.threads > 0 ? settings.threads : tbb::info::default_concurrency();
  tbb::task_arena arena(threads);
  arena.execute([&] {
    const int grain = std::max(1, settings.tile_size);
    tbb::parallel_for(
        tbb::blocked_range2d<int>(rect.y0, rect.y1, grain, rect.x0, rect.x1, grain),
        [&](const tbb::blocked_range2d<int>& r) {
          RayCounters& local = counters.local();
          for (int j = r.rows().begin(); j < r.rows().end(); ++j) {
            for (int i = r.cols().begin(); i < r.cols().end(); ++i) {
              const std::uint64_t pixel = std::uint64_t(j) * std::uint64_t(size.x) + std::uint64_t(i);
              Rgb sum;
              for (int k = 0; k < settings.spp; ++k) {
                Sampler sampler(settings.seed, settings.frame, pixel, std::uint32_t(k));
                float wx = 1, wy = 1;
                const float dx = 0.5f + filter.sample(sampler.next(), wx);
                const float dy = 0.5f + filter.sample(sampler.next(), wy);
                const auto primary = pixel_ray(view, size, i, j, dx, dy);
                if (!primary) continue;  // outside a fisheye's circle: black
                Ray ray{Vec3f(primary->org), Vec3f(primary->dir), 0.0f,
                        float(std::min(primary->tmax, 1e30))};
                sum += trace_path(scene, ray, sampler, settings.path, local) * (wx * wy);
              }
              image.set(i, j, sum / float(settings.spp));
            }
          }
          const std::int64_t n = std::int64_t(r.rows().size()) * std::int64_t(r.cols().size());
          const std::int64_t now = done.fetch_add(n) + n;
          if (progress) progress(now, total);
        });
  });
  for (const auto& c : counters) stats.rays += c;
  stats.samples += total * settings.spp;
  stats.threads = threads;
  stats.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

Expected<Image> render_image(const Scene& scene, const View& view, ImageSize size,
                             const RenderSettings& settings, RenderStats& stats,
                             const ProgressCallback& progress) {
  if (settings.spp < 1 || settings.spp > 65536)
    return fail(ErrorCode::invalid_input,
                "--spp: " + std::to_string(settings.spp) + " not in [1, 65536]");
  if (settings.threads < 0 || settings.threads > 4096)
    return fail(ErrorCode::invalid_input,
                "--threads: " + std::to_string(settings.threads) + " not in [0, 4096]");
  if (size.x < 1 || size.y < 1 || size.x > 32768 || size.y > 32768)
    return fail(ErrorCode::limit_exceeded, "image size " + std::to_string(size.x) + "x" +
                                               std::to_string(size.y) + " not in [1, 32768]^2");
  Image image(size.x, size.y);
  render_rect(scene, view, size, settings, PixelRect{0, 0, size.x, size.y}, image, stats, progress);
  return image;
}

}  // namespace rod
