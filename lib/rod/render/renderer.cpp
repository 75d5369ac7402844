#include "rod/render/renderer.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <optional>
#include <string>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "rod/core/check.h"
#include "rod/core/log.h"

namespace rod {
namespace {

struct ThreadCounters {
  RayCounters rays;
  IcCounters ic;
  std::int64_t samples = 0;
  SourceTally sources;  ///< this thread's, in a render whose tiles need not be deterministic
};

/// The rays (primary samples) of `pixel` in this pass.
int pixel_rays(const RenderSettings& settings, std::size_t pixel) {
  return settings.rays_per_pixel.empty() ? settings.spp : settings.rays_per_pixel[pixel];
}

/// The samples of one pixel, averaged; `shade` traces one primary ray. Sample k of the
/// pixel always uses Sampler(seed, frame, pixel, k), whatever the pixel's ray count.
template <class Shade>
Rgb render_pixel(const View& view, ImageSize size, const RenderSettings& settings,
                 const FilterSampler& filter, int i, int j, Shade&& shade, std::int64_t& samples) {
  const std::size_t pixel = std::size_t(j) * std::size_t(size.x) + std::size_t(i);
  const int count = pixel_rays(settings, pixel);
  const int first = settings.first_sample.empty() ? 0 : settings.first_sample[pixel];
  Rgb sum;
  double sum_y = 0, sum_y2 = 0;
  for (int k = first; k < first + count; ++k) {
    Sampler sampler(settings.seed, settings.frame, pixel, std::uint32_t(k));
    float wx = 1, wy = 1;
    const float dx = 0.5f + settings.pixel_jitter * filter.sample(sampler.next(), wx);
    const float dy = 0.5f + settings.pixel_jitter * filter.sample(sampler.next(), wy);
    const auto primary = pixel_ray(view, size, i, j, dx, dy);
    if (!primary) continue;  // outside a fisheye's circle: black
    const Ray ray{Vec3f(primary->org), Vec3f(primary->dir), 0.0f, float(std::min(primary->tmax, 1e30))};
    const Rgb value = shade(ray, sampler) * (wx * wy);
    sum += value;
    const double y = brightness(value);
    sum_y += y;
    sum_y2 += y * y;
  }
  samples += count;
  if (settings.variance) {
    // The variance of the mean of `count` samples: the sample variance over count.
    float variance = 0;
    if (count > 1) {
      const double mean = sum_y / count;
      variance = float(std::max(0.0, (sum_y2 - count * mean * mean) / (count - 1)) / count);
    }
    settings.variance->at(i, j) = variance;
  }
  return count > 0 ? sum / float(count) : Rgb{};
}

/// The largest IcContext::reach_scale. Past 2 a record would serve four times the area its
/// Hessian allows, and a lookup's grown boxes (kLoose x 2 of a cell, each side) would
/// overlap most of their neighbours' (16 rays to 1 reach it with hessian records, 4 to 1
/// with ward ones).
constexpr double kMaxReachScale = 2;

/// IcContext::reach_scale of `pixel` (RenderSettings::reach_rays).
float reach_scale(const RenderSettings& settings, std::size_t pixel) {
  if (settings.reach_rays <= 0 || settings.rays_per_pixel.empty()) return 1;
  // A reach count of 0 (importance 0 with --min-rpp 0) is the least important pixel:
  // it reaches as 1 ray does, not as a pixel given none.
  const int rays = !settings.reach_counts.empty()
                       ? std::max<int>(1, settings.reach_counts[pixel])
                       : settings.rays_per_pixel[pixel] + (settings.first_sample.empty() ? 0 : settings.first_sample[pixel]);
  if (rays <= 0 || rays >= settings.reach_rays) return 1;
  const double ratio = double(settings.reach_rays) / rays;
  const double scale = settings.ic.records == RecordModel::ward ? std::sqrt(ratio) : std::sqrt(std::sqrt(ratio));
  return float(std::min(scale, kMaxReachScale));
}

/// The pixels of `r` into `image` (when given), with `cache` and `sources` for ic.
void render_block(const Scene& scene, const View& view, ImageSize size, const RenderSettings& settings,
                  const FilterSampler& filter, const PixelRect& r, IrradianceCache* cache,
                  SourceTally& sources, AmbientAverage* average, const VirtualSources* virtuals, Image* image,
                  ThreadCounters& local) {
  for (int j = r.y0; j < r.y1; ++j) {
    for (int i = r.x0; i < r.x1; ++i) {
      const std::size_t pixel = std::size_t(j) * std::size_t(size.x) + std::size_t(i);
      const int rays = pixel_rays(settings, pixel);
      if (rays == 0) {
        // No rays (most of an adaptive second pass's pixels): black, no noise, no cost.
        if (image) image->set(i, j, Rgb{});
        if (settings.variance) settings.variance->at(i, j) = 0;
        if (settings.cost) settings.cost->at(i, j) = 0;
        continue;
      }
      // A pixel's cost is the difference of this thread's counters across it: nothing the
      // tracer calls runs TBB work of its own, which would count another tile's rays here.
      const std::int64_t traced = local.rays.total() - local.ic.record_rays;
      Rgb value;
      if (settings.method == Method::path) {
        value = render_pixel(view, size, settings, filter, i, j, [&](const Ray& ray, Sampler& s) {
          return trace_path(scene, ray, s, settings.path, local.rays);
        }, local.samples);
      } else {
        IcContext context{scene, settings.ic, *cache, average};
        context.sources = &sources;
        context.virtual_sources = virtuals;
        context.reach_scale = reach_scale(settings, pixel);
        context.reach_on_miss = settings.reach_on_miss;
        // The footprint is the near guard's floor (HemisphereSettings::min_reach), four
        // pixel rays a pixel, made only where a record is: without the guard nothing reads it.
        if (settings.ic.guards.near_occluder) {
          context.footprint_view = &view;
          context.footprint_size = size;
          context.footprint_x = i;
          context.footprint_y = j;
        }
        value = render_pixel(view, size, settings, filter, i, j, [&](const Ray& ray, Sampler& s) {
          return trace_ic(context, ray, s, local.rays, local.ic);
        }, local.samples);
      }
      if (image) image->set(i, j, value);
      if (settings.cost)
        settings.cost->at(i, j) = float(double(local.rays.total() - local.ic.record_rays - traced) / double(rays));
    }
  }
}

/// The tiles to render `rect` in: the given ones clipped to it, or a grid of `grid` pixels.
std::vector<PixelRect> schedule_tiles(const RenderSettings& settings, const PixelRect& rect, int grid) {
  std::vector<PixelRect> tiles;
  if (!settings.tiles.empty()) {
    for (const PixelRect& t : settings.tiles) {
      const PixelRect c{std::max(t.x0, rect.x0), std::max(t.y0, rect.y0), std::min(t.x1, rect.x1),
                        std::min(t.y1, rect.y1)};
      if (!c.empty()) tiles.push_back(c);
    }
    return tiles;
  }
  for (int y = rect.y0; y < rect.y1; y += grid)
    for (int x = rect.x0; x < rect.x1; x += grid)
      tiles.push_back({x, y, std::min(rect.x1, x + grid), std::min(rect.y1, y + grid)});
  return tiles;
}

/// Renders `tiles` in parallel, one task per tile, timing each into `seconds` (when
/// given). Deterministic ic: each tile writes only its own cache over the shared one,
/// merged afterwards in tile order, and counts its shadow rays in its own copy of
/// `sources` (otherwise each thread counts in its own tally).
void render_tiles(const Scene& scene, const View& view, ImageSize size, const RenderSettings& settings,
                  const std::vector<PixelRect>& tiles, bool tile_local_caches, const SourceTally& sources,
                  Image* image, tbb::enumerable_thread_specific<ThreadCounters>& counters, AmbientAverage* average,
                  const VirtualSources* virtuals, const std::function<void(std::int64_t)>& on_done,
                  std::vector<double>* seconds) {
  const FilterSampler filter(settings.filter);
  const int count = int(tiles.size());
  std::vector<std::unique_ptr<IrradianceCache>> locals(tile_local_caches ? tiles.size() : 0);
  tbb::parallel_for(tbb::blocked_range<int>(0, count, 1), [&](const tbb::blocked_range<int>& r) {
    for (int t = r.begin(); t < r.end(); ++t) {
      const PixelRect& tile = tiles[std::size_t(t)];
      IrradianceCache* cache = settings.cache;
      ThreadCounters& local = counters.local();
      SourceTally tile_sources;
      SourceTally* tally = &local.sources;
      if (tile_local_caches) {
        tile_sources = sources;
        tally = &tile_sources;
        locals[std::size_t(t)] = std::make_unique<IrradianceCache>(
            scene.bounds_min(), scene.bounds_max(), settings.cache->settings(), settings.cache);
        cache = locals[std::size_t(t)].get();
      }
      const auto start = std::chrono::steady_clock::now();
      render_block(scene, view, size, settings, filter, tile, cache, *tally, average, virtuals, image, local);
      if (seconds)
        (*seconds)[std::size_t(t)] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (on_done) on_done(tile.area());
    }
  });
  for (const auto& local : locals) settings.cache->insert_batch(local->records_since(0));
}

}  // namespace

void render_rect(const Scene& scene, const View& view, ImageSize size,
                 const RenderSettings& settings, const PixelRect& rect, Image& image,
                 RenderStats& stats, const ProgressCallback& progress) {
  const auto start = std::chrono::steady_clock::now();
  const FilterSampler filter(settings.filter);
  tbb::enumerable_thread_specific<ThreadCounters> counters;
  std::atomic<std::int64_t> done{0};
  const std::int64_t total = std::int64_t(rect.x1 - rect.x0) * (rect.y1 - rect.y0);
  const int threads = settings.threads > 0 ? settings.threads : tbb::info::default_concurrency();
  const bool ic = settings.method == Method::ic;
  ROD_CHECK(!ic || settings.cache != nullptr);
  // Several passes into one RenderStats (adaptive sampling) count from the first.
  if (ic && stats.samples == 0) stats.records_before = std::int64_t(settings.cache->size());
  AmbientAverage average;
  // The lights seen in planar mirrors (with the -dp pretest), made for this call unless
  // the caller made them once for its scene.
  std::optional<VirtualSources> made;
  if (settings.virtual_sources == nullptr)
    made = ic ? VirtualSources::make(scene, settings.ic.relays, settings.ic.pretest) : VirtualSources{};
  const VirtualSources& virtuals = settings.virtual_sources != nullptr ? *settings.virtual_sources : *made;
  if (ic && settings.ic.relays > 0 && scene.unrelayed_mirrors() > 0) {
    static std::atomic<bool> warned{false};
    if (!warned.exchange(true))
      logger()->warn("{}{}: a curved mirror makes no virtual light sources (Radiance: secondary sources not "
                     "supported); ambient rays see the lights in it instead",
                     scene.unrelayed_mirror(),
                     scene.unrelayed_mirrors() > 1 ? fmt::format(" and {} more", scene.unrelayed_mirrors() - 1) : "");
  }
  if (!ic && !scene.mists().empty()) {
    static std::atomic<bool> warned{false};
    if (!warned.exchange(true))
      logger()->warn("--method path: the scene's mist volumes neither absorb nor scatter (participating media "
                     "are --method ic's); their boundaries are invisible");
  }
  if (virtuals.truncated()) {
    static std::atomic<bool> warned{false};
    if (!warned.exchange(true))
      logger()->warn("-dr {}: more than {} virtual light sources, so none are made (ambient rays see the lights "
                     "in mirrors instead, as with -dr 0); lower -dr",
                     settings.ic.relays, kMaxVirtualSources);
  }
  auto report = [&](std::int64_t n) {
    const std::int64_t now = done.fetch_add(n) + n;
    if (progress) progress(now, total);
  };
  tbb::task_arena arena(threads);
  arena.execute([&] {
    const bool deterministic = ic && settings.deterministic;
    SourceTally overture_sources;  // what the deterministic tiles start from
    if (deterministic) {
      // Overture: the view at an eighth of the resolution, one sample per pixel, on one
      // thread in pixel order, straight into the shared cache: deterministic, and it makes
      // the deeper levels' records (which every tile would otherwise make again) once.
      const auto overture_start = std::chrono::steady_clock::now();
      const ImageSize small{std::max(1, size.x / 8), std::max(1, size.y / 8)};
      RenderSettings overture = settings;
      overture.spp = 1;
      overture.rays_per_pixel = {};
      overture.first_sample = {};
      overture.variance = nullptr;
      overture.cost = nullptr;
      ThreadCounters& local = counters.local();
      const std::int64_t image_samples = local.samples;  // the overture's are not the image's
      render_block(scene, view, small, overture, filter, PixelRect{0, 0, small.x, small.y},
                   settings.cache, overture_sources, &average, &virtuals, nullptr, local);
      local.samples = image_samples;
      stats.seconds_overture +=
          std::chrono::duration<double>(std::chrono::steady_clock::now() - overture_start).count();
    }
    const int grid = std::max(1, settings.tile_size) * (deterministic ? 2 : 1);
    const std::vector<PixelRect> tiles = schedule_tiles(settings, rect, grid);
    std::vector<double> tile_seconds(settings.tiles.empty() ? 0 : tiles.size(), 0.0);
    render_tiles(scene, view, size, settings, tiles, deterministic, overture_sources, &image, counters, &average,
                 &virtuals, report,
                 settings.tiles.empty() ? nullptr : &tile_seconds);
    if (stats.tile_seconds.size() < tile_seconds.size()) stats.tile_seconds.resize(tile_seconds.size(), 0.0);
    for (std::size_t t = 0; t < tile_seconds.size(); ++t) stats.tile_seconds[t] += tile_seconds[t];
  });
  for (const auto& c : counters) {
    stats.rays += c.rays;
    stats.ic += c.ic;
    stats.samples += c.samples;
  }
  if (ic) stats.records_after = std::int64_t(settings.cache->size());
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
  const std::size_t pixels = std::size_t(size.x) * std::size_t(size.y);
  if (!settings.rays_per_pixel.empty() && settings.rays_per_pixel.size() != pixels)
    return fail(ErrorCode::invalid_input, "rays-per-pixel map: " +
                                              std::to_string(settings.rays_per_pixel.size()) +
                                              " entries for " + std::to_string(pixels) + " pixels");
  if (!settings.first_sample.empty() && settings.first_sample.size() != pixels)
    return fail(ErrorCode::invalid_input, "first-sample map: wrong size");
  if (!settings.reach_counts.empty() && settings.reach_counts.size() != pixels)
    return fail(ErrorCode::invalid_input, "reach-count map: wrong size");
  if (settings.variance && (settings.variance->width != size.x || settings.variance->height != size.y))
    return fail(ErrorCode::invalid_input, "variance map: not the image's size");
  if (settings.cost && (settings.cost->width != size.x || settings.cost->height != size.y))
    return fail(ErrorCode::invalid_input, "cost map: not the image's size");
  if (settings.method == Method::ic && settings.cache == nullptr)
    return fail(ErrorCode::invalid_input, "--method ic: no irradiance cache given");
  Image image(size.x, size.y);
  render_rect(scene, view, size, settings, PixelRect{0, 0, size.x, size.y}, image, stats, progress);
  return image;
}

}  // namespace rod
