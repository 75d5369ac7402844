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
namespace {

/// The object the ray through (i + dx, j + dy) of an image of `size` hits first, and
/// the first one it shows through mirrors (reflected) and panes (passed straight
/// through), at most kSeenBounces of them; -1 for none. Returns the rays traced.
int trace_what_is_seen(const Scene& scene, const View& view, ImageSize size, int i, int j, double dx,
                       double dy, std::int32_t& object, std::int32_t& seen) {
  object = seen = -1;
  const auto primary = pixel_ray(view, size, i, j, dx, dy);
  if (!primary) return 0;
  Ray r{Vec3f(primary->org), Vec3f(primary->dir), 0.0f, float(std::min(primary->tmax, 1e30))};
  SurfaceHit hit;
  int rays = 1;
  for (int bounce = 0; scene.intersect(r, hit); ++bounce) {
    if (bounce == 0) object = std::int32_t(hit.object);
    const MaterialKind kind = scene.materials()[hit.material].kind;
    const bool mirror = kind == MaterialKind::mirror;
    if (!mirror && kind != MaterialKind::glass && kind != MaterialKind::invisible) {
      seen = std::int32_t(hit.object);
      break;
    }
    if (bounce == kSeenBounces) break;
    const Vec3f dir = mirror ? r.dir - hit.normal * (2 * dot(r.dir, hit.normal)) : r.dir;
    r = spawn_ray(scene, hit.position, hit.normal, dir);
    ++rays;
  }
  return rays;
}

}  // namespace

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
  render.ic.direct.sampling = 0;
  render.ic.direct.threshold = 1;
  render.ic.direct.jitter = 0;
  render.threads = settings.threads;
  render.pixel_jitter = 0;
  IrradianceCache unused(scene.bounds_min(), scene.bounds_max(), cache_settings_for(scene, render.ic));
  render.cache = &unused;
  const ImageSize small{(size.x + settings.scale - 1) / settings.scale,
                        (size.y + settings.scale - 1) / settings.scale};
  if (settings.shade) {
    RenderStats stats;
    auto image = render_image(scene, view, small, render, stats);
    if (!image) return unexpected(image.error());
    estimate.image = std::move(*image);
    estimate.rays = stats.rays;
  } else {
    estimate.image = Image(small.x, small.y);
  }

  // What each full-size pixel shows. One ray per estimate pixel first, through the
  // centre of its block of scale x scale image pixels; a block whose 3 x 3 neighbourhood
  // of such rays saw one object (and one through mirrors) takes it for all its pixels,
  // every other block, where objects meet, traces a ray per pixel. So edges are exact
  // at full resolution for a fraction of the rays; an object narrower than a block that
  // falls between the block rays is missed, as at any estimate resolution.
  if (!settings.objects) {
    estimate.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return estimate;
  }
  const int s = settings.scale;
  const std::size_t pixels = std::size_t(size.x) * std::size_t(size.y);
  estimate.object.assign(pixels, -1);
  estimate.seen.assign(pixels, -1);
  std::vector<std::int32_t> coarse_object(estimate.image.pixel_count(), -1), coarse_seen(coarse_object.size(), -1);
  const int threads = settings.threads > 0 ? settings.threads : tbb::this_task_arena::max_concurrency();
  std::atomic<std::int64_t> traced{0};
  tbb::task_arena arena(threads);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, small.y, 4), [&](const tbb::blocked_range<int>& rows) {
      std::int64_t n = 0;
      for (int J = rows.begin(); J < rows.end(); ++J)
        for (int I = 0; I < small.x; ++I) {
          const int i = std::min(size.x - 1, I * s + s / 2), j = std::min(size.y - 1, J * s + s / 2);
          const double dx = s % 2 ? 0.5 : 0.0, dy = s % 2 ? 0.5 : 0.0;  // the block's centre
          const std::size_t q = std::size_t(J) * std::size_t(small.x) + std::size_t(I);
          n += trace_what_is_seen(scene, view, size, i, j, dx, dy, coarse_object[q], coarse_seen[q]);
        }
      traced.fetch_add(n, std::memory_order_relaxed);
    });
    tbb::parallel_for(tbb::blocked_range<int>(0, small.y, 4), [&](const tbb::blocked_range<int>& rows) {
      std::int64_t n = 0;
      for (int J = rows.begin(); J < rows.end(); ++J)
        for (int I = 0; I < small.x; ++I) {
          const std::size_t q = std::size_t(J) * std::size_t(small.x) + std::size_t(I);
          bool uniform = true;
          for (int b = std::max(0, J - 1); b <= std::min(small.y - 1, J + 1) && uniform; ++b)
            for (int a = std::max(0, I - 1); a <= std::min(small.x - 1, I + 1) && uniform; ++a) {
              const std::size_t r = std::size_t(b) * std::size_t(small.x) + std::size_t(a);
              uniform = coarse_object[r] == coarse_object[q] && coarse_seen[r] == coarse_seen[q];
            }
          for (int j = J * s; j < std::min(size.y, (J + 1) * s); ++j)
            for (int i = I * s; i < std::min(size.x, (I + 1) * s); ++i) {
              const std::size_t p = std::size_t(j) * std::size_t(size.x) + std::size_t(i);
              if (uniform || s == 1) {
                estimate.object[p] = coarse_object[q];
                estimate.seen[p] = coarse_seen[q];
              } else {
                n += trace_what_is_seen(scene, view, size, i, j, 0.5, 0.5, estimate.object[p], estimate.seen[p]);
              }
            }
        }
      traced.fetch_add(n, std::memory_order_relaxed);
    });
  });
  estimate.rays.camera += traced.load();
  estimate.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return estimate;
}

}  // namespace rod
