#include "rod/guidance/rapid_estimate.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <mutex>
#include <span>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "rod/render/ic_integrator.h"
#include "rod/render/sampler.h"

namespace rod {
namespace {

/// Where the viewer's ray goes from its first hit: reflected by mirrors, straight through
/// panes, at most kSeenBounces of them, to the first other surface (RapidEstimate::seen,
/// -1 when the ray escapes or the bounces run out). Returns the rays traced after the first.
int follow_to_seen(const Scene& scene, Ray r, SurfaceHit hit, std::int32_t& seen) {
  seen = -1;
  int rays = 0;
  for (int bounce = 0;; ++bounce) {
    const MaterialKind kind = scene.materials()[hit.material].kind;
    const bool mirror = kind == MaterialKind::mirror;
    if (!mirror && kind != MaterialKind::glass && kind != MaterialKind::invisible) {
      seen = std::int32_t(hit.object);
      return rays;
    }
    if (bounce == kSeenBounces) return rays;
    const Vec3f dir = mirror ? r.dir - hit.normal * (2 * dot(r.dir, hit.normal)) : r.dir;
    r = mirror ? spawn_ray(scene, hit.position, hit.normal, dir) : pass_ray(scene, hit, dir);
    ++rays;
    if (!scene.intersect(r, hit)) return rays;
  }
}

/// One primary ray of the estimate, through (i + dx, j + dy) of the full image: what it
/// shows goes to `object` and `seen` when they are given, its radiance (rpict -ab 0) to
/// `rgb` (three floats) when that is given, shaded with the random sequence of `sample_pixel`.
struct EstimateRay {
  int i = 0, j = 0;
  double dx = 0.5, dy = 0.5;
  std::int32_t* object = nullptr;
  std::int32_t* seen = nullptr;
  float* rgb = nullptr;
  std::uint64_t sample_pixel = 0;
};

/// Collects estimate rays and traces them a packet at a time: neighbouring primary rays
/// traverse Embree's BVH faster together than one by one.
class EstimateTracer {
 public:
  EstimateTracer(const Scene& scene, const View& view, ImageSize size, const IcContext* shading)
      : m_scene(scene), m_view(view), m_size(size), m_shading(shading) {}
  void add(const EstimateRay& r) {
    m_queue[m_count++] = r;
    if (m_count == m_queue.size()) flush();
  }
  void flush() {
    std::array<Ray, Scene::kPacketSize> rays;
    std::array<std::size_t, Scene::kPacketSize> query_of;
    std::size_t n = 0;
    for (std::size_t q = 0; q < m_count; ++q) {
      const EstimateRay& e = m_queue[q];
      if (e.object) *e.object = *e.seen = -1;
      if (e.rgb) e.rgb[0] = e.rgb[1] = e.rgb[2] = 0;
      const auto primary = pixel_ray(m_view, m_size, e.i, e.j, e.dx, e.dy);
      if (!primary) continue;  // outside a fisheye's circle: black, nothing seen
      rays[n] = Ray{Vec3f(primary->org), Vec3f(primary->dir), 0.0f, float(std::min(primary->tmax, 1e30))};
      query_of[n++] = q;
    }
    std::array<SurfaceHit, Scene::kPacketSize> hits;
    std::array<bool, Scene::kPacketSize> found;
    m_scene.intersect_packet(std::span(rays).first(n), std::span(hits).first(n), std::span(found).first(n));
    rays_traced.camera += std::int64_t(n);
    for (std::size_t k = 0; k < n; ++k) {
      const EstimateRay& e = m_queue[query_of[k]];
      if (e.object && found[k]) {
        *e.object = std::int32_t(hits[k].object);
        rays_traced.camera += follow_to_seen(m_scene, rays[k], hits[k], *e.seen);
      }
      if (e.rgb) {
        // The renderer's sequence for sample 0 of the pixel: two numbers for the pixel
        // filter (unused, the estimate's rays are not jittered), then the shading's.
        Sampler sampler(0, 0, e.sample_pixel, 0);
        sampler.next();
        sampler.next();
        const Rgb c = trace_ic_from(*m_shading, rays[k], found[k] ? &hits[k] : nullptr, sampler, rays_traced, ic);
        e.rgb[0] = c.r;
        e.rgb[1] = c.g;
        e.rgb[2] = c.b;
      }
    }
    m_count = 0;
  }
  RayCounters rays_traced;
  IcCounters ic;

 private:
  const Scene& m_scene;
  const View& m_view;
  ImageSize m_size;
  const IcContext* m_shading;
  std::array<EstimateRay, Scene::kPacketSize> m_queue;
  std::size_t m_count = 0;
};

}  // namespace

Expected<RapidEstimate> rapid_estimate(const Scene& scene, const View& view, ImageSize size,
                                       const EstimateSettings& settings) {
  if (settings.scale < 1 || settings.scale > 64)
    return fail(ErrorCode::invalid_input,
                "--estimate-scale: " + std::to_string(settings.scale) + " not in [1, 64]");
  const auto start = std::chrono::steady_clock::now();
  RapidEstimate estimate;
  estimate.size = size;

  // The picture is rpict -ab 0 of one ray per estimate pixel: direct light and specular
  // rays, no irradiance cache.
  IcSettings ic = settings.ic;
  ic.ambient_bounces = 0;
  ic.direct.sampling = 0;
  ic.direct.threshold = 1;
  ic.direct.jitter = 0;
  IrradianceCache unused(scene.bounds_min(), scene.bounds_max(), cache_settings_for(scene, ic));
  // The lights seen in mirrors too (-dr), as the render lights its pixels.
  const VirtualSources virtuals = VirtualSources::make(scene, ic.relays, ic.pretest);
  IcContext shading{scene, ic, unused, nullptr};
  shading.virtual_sources = &virtuals;
  const ImageSize small{(size.x + settings.scale - 1) / settings.scale,
                        (size.y + settings.scale - 1) / settings.scale};
  estimate.image = Image(small.x, small.y);
  if (!settings.shade && !settings.objects) {
    estimate.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return estimate;
  }

  // What each full-size pixel shows. The estimate pixels' rays go through the centres of
  // their blocks of scale x scale image pixels; a block whose 3 x 3 neighbourhood of such
  // rays saw one object (and one through mirrors) takes it for all its pixels, every
  // other block, where objects meet, traces a ray per pixel. So edges are exact at full
  // resolution for a fraction of the rays; an object narrower than a block that falls
  // between the block rays is missed, as at any estimate resolution.
  const int s = settings.scale;
  const std::size_t pixels = std::size_t(size.x) * std::size_t(size.y);
  std::vector<std::int32_t> coarse_object, coarse_seen;
  if (settings.objects) {
    estimate.object.assign(pixels, -1);
    estimate.seen.assign(pixels, -1);
    coarse_object.assign(estimate.image.pixel_count(), -1);
    coarse_seen.assign(coarse_object.size(), -1);
  }
  const int threads = settings.threads > 0 ? settings.threads : tbb::this_task_arena::max_concurrency();
  std::mutex counted;
  const auto count = [&](const EstimateTracer& t) {
    std::lock_guard lock(counted);
    estimate.rays += t.rays_traced;
  };
  tbb::task_arena arena(threads);
  // A packet holds rays of one estimate row, never of two, so that what a pixel is
  // found to show does not depend on how the rows are split over threads.
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, small.y, 4), [&](const tbb::blocked_range<int>& rows) {
      for (int J = rows.begin(); J < rows.end(); ++J) {
        EstimateTracer tracer(scene, view, size, &shading);
        for (int I = 0; I < small.x; ++I) {
          const std::size_t q = std::size_t(J) * std::size_t(small.x) + std::size_t(I);
          const double d = s % 2 ? 0.5 : 0.0;  // the block's centre
          EstimateRay e{std::min(size.x - 1, I * s + s / 2), std::min(size.y - 1, J * s + s / 2), d, d};
          if (settings.objects) {
            e.object = &coarse_object[q];
            e.seen = &coarse_seen[q];
          }
          if (settings.shade) e.rgb = &estimate.image.rgb[q * 3];
          e.sample_pixel = q;
          tracer.add(e);
        }
        tracer.flush();
        count(tracer);
      }
    });
    if (!settings.objects) return;
    tbb::parallel_for(tbb::blocked_range<int>(0, small.y, 4), [&](const tbb::blocked_range<int>& rows) {
      for (int J = rows.begin(); J < rows.end(); ++J) {
        EstimateTracer tracer(scene, view, size, nullptr);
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
                tracer.add({i, j, 0.5, 0.5, &estimate.object[p], &estimate.seen[p]});
              }
            }
        }
        tracer.flush();
        count(tracer);
      }
    });
  });
  estimate.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return estimate;
}

}  // namespace rod
