#include "rod/guidance/rapid_estimate.h"

#include <algorithm>
#include <chrono>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "rod/render/renderer.h"

namespace rod {

Expected<RapidEstimate> rapid_estimate(const Scene& scene, const View& view, ImageSize size,
                                       const EstimateSettings& settings) {
  if (settings.scale < 1 || settings.scale > 64)
    return fail(ErrorCode::invalid_input,
                "--estimate-scale: " + std::to_string(settings.scale) + " not in [1, 64]");
  const auto start = std::chrono::steady_clock::now();
  RapidEstimate estimate;
  estimate.size = size;

  // The picture: one ray through each estimate pixel's centre, -ab 0.
  RenderSettings render;
  render.method = Method::ic;
  render.ic = settings.ic;
  render.ic.ambient_bounces = 0;
  render.threads = settings.threads;
  render.pixel_jitter = 0;
  IrradianceCache unused(scene.bounds_min(), scene.bounds_max(), cache_settings_for(scene, render.ic));
  render.cache = &unused;
  const ImageSize small{(size.x + settings.scale - 1) / settings.scale,
                        (size.y + settings.scale - 1) / settings.scale};
  RenderStats stats;
  auto image = render_image(scene, view, small, render, stats);
  if (!image) return unexpected(image.error());
  estimate.image = std::move(*image);
  estimate.rays = stats.rays;

  // What each full-size pixel sees: one primary ray per pixel, no shading.
  estimate.object.assign(std::size_t(size.x) * std::size_t(size.y), -1);
  const int threads = settings.threads > 0 ? settings.threads : tbb::this_task_arena::max_concurrency();
  tbb::task_arena arena(threads);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, size.y, 8), [&](const tbb::blocked_range<int>& rows) {
      for (int j = rows.begin(); j < rows.end(); ++j) {
        for (int i = 0; i < size.x; ++i) {
          const auto primary = pixel_ray(view, size, i, j);
          if (!primary) continue;
          const Ray ray{Vec3f(primary->org), Vec3f(primary->dir), 0.0f,
                        float(std::min(primary->tmax, 1e30))};
          SurfaceHit hit;
          if (scene.intersect(ray, hit))
            estimate.object[std::size_t(j) * std::size_t(size.x) + std::size_t(i)] =
                std::int32_t(hit.object);
        }
      }
    });
  });
  estimate.rays.camera += std::int64_t(size.x) * size.y;
  estimate.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return estimate;
}

}  // namespace rod
