#include "rod/guidance/rapid_estimate.h"

#include <algorithm>
#include <atomic>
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

  // What each full-size pixel shows: one primary ray per pixel (followed through mirrors
  // and panes), no shading.
  estimate.object.assign(std::size_t(size.x) * std::size_t(size.y), -1);
  estimate.seen.assign(estimate.object.size(), -1);
  const int threads = settings.threads > 0 ? settings.threads : tbb::this_task_arena::max_concurrency();
  std::atomic<std::int64_t> followed{0};  // rays continued past mirrors and panes
  tbb::task_arena arena(threads);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, size.y, 8), [&](const tbb::blocked_range<int>& rows) {
      std::int64_t more = 0;
      for (int j = rows.begin(); j < rows.end(); ++j) {
        for (int i = 0; i < size.x; ++i) {
          const auto primary = pixel_ray(view, size, i, j);
          if (!primary) continue;
          const Ray ray{Vec3f(primary->org), Vec3f(primary->dir), 0.0f,
                        float(std::min(primary->tmax, 1e30))};
          const std::size_t p = std::size_t(j) * std::size_t(size.x) + std::size_t(i);
          Ray r = ray;
          SurfaceHit hit;
          for (int bounce = 0; bounce <= kSeenBounces && scene.intersect(r, hit); ++bounce) {
            if (bounce == 0) estimate.object[p] = std::int32_t(hit.object);
            const MaterialKind kind = scene.materials()[hit.material].kind;
            const bool mirror = kind == MaterialKind::mirror;
            if (!mirror && kind != MaterialKind::glass && kind != MaterialKind::invisible) {
              estimate.seen[p] = std::int32_t(hit.object);
              break;
            }
            const Vec3f dir = mirror ? r.dir - hit.normal * (2 * dot(r.dir, hit.normal)) : r.dir;
            r = spawn_ray(scene, hit.position, hit.normal, dir);
            ++more;
          }
        }
      }
      followed.fetch_add(more, std::memory_order_relaxed);
    });
  });
  estimate.rays.camera += std::int64_t(size.x) * size.y;
  estimate.rays.bounce += followed.load();
  estimate.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return estimate;
}

}  // namespace rod
