#pragma once
/// Renders an image (or one rectangle of it) in parallel over tiles with TBB. Each
/// pixel's samples depend only on (seed, frame, pixel, sample), so the result is the
/// same bit for bit for any thread count and any tiling.
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "rod/core/expected.h"
#include "rod/image/image.h"
#include "rod/image/pixel_rect.h"
#include "rod/image/scalar_map.h"
#include "rod/cache/irradiance_cache.h"
#include "rod/render/ic_integrator.h"
#include "rod/render/path_integrator.h"
#include "rod/render/pixel_filter.h"
#include "rod/scene/scene.h"
#include "rod/view/view.h"

namespace rod {

enum class Method : std::uint8_t {
  path,  ///< unbiased path tracing (the reference)
  ic,    ///< Radiance's split: direct + specular rays + irradiance cache
};

struct RenderSettings {
  Method method = Method::path;
  int spp = 1;                ///< samples (primary rays) per pixel, 1..65536
  std::uint64_t seed = 0;
  std::uint32_t frame = 0;
  int threads = 0;            ///< 0: all cores
  PathSettings path;
  IcSettings ic;
  /// ic: the cache to read and extend (required for Method::ic; kept across frames).
  IrradianceCache* cache = nullptr;
  /// ic: the scene's virtual light sources at ic.relays and ic.pretest, made once by a
  /// caller that renders many rects of one scene (a farm worker's tiles); null: each
  /// render_rect() makes them.
  const VirtualSources* virtual_sources = nullptr;
  /// ic: the same image for any thread count. An overture at an eighth of the
  /// resolution fills the cache on one thread; then every tile of the final pass reads
  /// the cache and writes only a tile-local one; the tiles' records are merged in tile
  /// order.
  bool deterministic = false;
  PixelFilter filter = PixelFilter::box;
  /// rpict's -pj: the fraction of the filter's footprint that samples spread over; 1 is
  /// the filter itself, 0 puts every sample at the pixel's centre.
  float pixel_jitter = 1;
  int tile_size = 16;         ///< pixels per side of a scheduling tile (when no tiles given)
  /// Selective rendering: the rays (primary samples) of each pixel, width * height of the
  /// image, row-major; empty: `spp` everywhere. A pixel with 0 rays is left black.
  std::span<const std::uint16_t> rays_per_pixel;
  /// ic with rays_per_pixel: the ray count at which a pixel looks up the cache with -aa
  /// as given (the map's maximum, --max-rpp); a pixel given n < reach_rays rays accepts
  /// level-0 records (reach_rays / n)^(1/4) times farther with hessian records, ^(1/2)
  /// with ward ones: an interpolation error that grows like its pixel's noise,
  /// n^(-1/2), since the error of a hessian record grows with the square of the distance
  /// and a ward record's with the distance (Yee, Pattanaik & Greenberg 2001 scaled
  /// Radiance's -aa per pixel by their saliency map); at most 2. 0: every pixel uses -aa.
  int reach_rays = 0;
  /// With reach_rays: a level-0 lookup accepts records farther only when none serves it
  /// at -aa, instead of making a new record (--selective-aa fallback); false: always.
  bool reach_on_miss = false;
  /// With reach_rays: the ray count each pixel's reach is judged by (same layout); empty:
  /// its rays, first_sample's included. Adaptive gives the importance map's rays, since
  /// its own counts follow noise (an edge's many rays say nothing of where one looks).
  std::span<const std::uint16_t> reach_counts;
  /// The index of each pixel's first sample (same layout; empty: 0): a second pass that
  /// adds samples continues each pixel's random sequence where the first pass stopped.
  std::span<const std::uint16_t> first_sample;
  /// The tiles to schedule, in order (from rod/tiling); empty: a grid of tile_size.
  /// Tiles outside the rectangle being rendered are clipped to it.
  std::span<const PixelRect> tiles;
  /// When given (image-sized): per pixel, the variance of the pixel's mean luminance
  /// (brightness), estimated from its samples (0 with fewer than 2).
  ScalarMap* variance = nullptr;
  /// When given (image-sized): per pixel, the rays its samples traced, per sample
  /// (camera, shadow and bounce rays), without those that made new irradiance-cache
  /// records: a record is made once, and a later pass over the pixel finds it. What a
  /// further ray in the pixel would cost, in rays (adaptive sampling weighs noise by it).
  ScalarMap* cost = nullptr;
};

struct RenderStats {
  double seconds = 0;
  RayCounters rays;
  std::int64_t samples = 0;  ///< primary rays (sum of rays_per_pixel, or pixels x spp)
  int threads = 0;
  IcCounters ic;
  std::int64_t records_before = 0;  ///< cache size when the first render into these stats began
  std::int64_t records_after = 0;
  double seconds_overture = 0;      ///< deterministic mode's first pass
  /// When RenderSettings::tiles was given: each tile's seconds (one thread), in the
  /// tiles' order (the measured side of a tiling's balance); summed over passes.
  std::vector<double> tile_seconds;
};

/// Called from worker threads with the number of pixels finished so far.
using ProgressCallback = std::function<void(std::int64_t done, std::int64_t total)>;

/// Renders `rect` of an image of `size` into `image` (already size.x by size.y).
void render_rect(const Scene& scene, const View& view, ImageSize size,
                 const RenderSettings& settings, const PixelRect& rect, Image& image,
                 RenderStats& stats, const ProgressCallback& progress = {});

/// Renders the whole image. Errors: bad settings (spp, threads).
[[nodiscard]] Expected<Image> render_image(const Scene& scene, const View& view, ImageSize size,
                                           const RenderSettings& settings, RenderStats& stats,
                                           const ProgressCallback& progress = {});

}  // namespace rod
