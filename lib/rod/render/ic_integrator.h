#pragma once
/// The Radiance-style integrator `ic` (rpict's split of the light): direct light from
/// the sources (Radiance's -dt -dc -dj -ds), specular reflection and transmission traced
/// as rays, and indirect diffuse light from the irradiance cache with -ab bounces, a
/// cache at every ambient level as in Radiance.
#include <atomic>
#include <cstdint>

#include "rod/cache/hemisphere_sampler.h"
#include "rod/cache/irradiance_cache.h"
#include "rod/render/direct_lighting.h"
#include "rod/render/participating_medium.h"
#include "rod/render/path_integrator.h"
#include "rod/view/view.h"

namespace rod {

/// rpict's parameters with the defaults `rpict -defaults` prints (Radiance 5.4).
struct IcSettings {
  int ambient_bounces = 0;        ///< -ab
  float accuracy = 0.2f;          ///< -aa; 0: no cache, every value computed afresh
  int resolution = 64;            ///< -ar
  int divisions = 512;            ///< -ad
  int super_samples = 128;        ///< -as
  Rgb ambient_value;              ///< -av (W/sr/m^2)
  int ambient_value_weight = 0;   ///< -aw
  float specular_threshold = 0.15f;  ///< -st: rough specular below it is not traced
  DirectSettings direct;          ///< -dt -dc -dj -ds
  int relays = 1;                 ///< -dr: mirrors a light's virtual sources pass, 0..kMaxRelays
  int pretest = 512;              ///< -dp: virtual sources' pretest density (0: none)
  MediumSettings medium;          ///< -me -ma -mg -ms: the medium that fills the scene
  PathSettings limits;            ///< -lr -lw
  CacheGuards guards;
  RecordModel records = RecordModel::hessian;  ///< --ic-records
};

struct IcCounters {
  std::int64_t ambient_rays = 0;
  std::int64_t records_made = 0;  ///< computed (stored, or used once with -aa 0)
  std::int64_t lookups = 0;
  std::int64_t hits = 0;
  std::int64_t far_hits = 0;  ///< hits served only by IcContext::reach_on_miss's farther reach
  /// Rays (of every kind) traced to make the level-0 records kept in the cache, the deeper
  /// records they needed included: the part of a pixel's cost that another ray in it
  /// would not pay again (0 with -aa 0, where nothing is kept).
  std::int64_t record_rays = 0;
  IcCounters& operator+=(const IcCounters& o) {
    ambient_rays += o.ambient_rays;
    records_made += o.records_made;
    lookups += o.lookups;
    hits += o.hits;
    far_hits += o.far_hits;
    record_rays += o.record_rays;
    return *this;
  }
};

/// Shared by all threads of one render: the running geometric mean of computed ambient
/// values that -aw blends into -av (ambient.c's avsum/navsum).
struct AmbientAverage {
  std::atomic<double> log_sum{0};
  std::atomic<std::int64_t> count{0};
};

struct IcContext {
  const Scene& scene;
  const IcSettings& settings;
  IrradianceCache& cache;  ///< written when a lookup fails (unused with -aa 0)
  AmbientAverage* average = nullptr;
  /// Level-0 lookups (the camera ray's surface, and what mirrors show of it) accept
  /// records this many times farther than -aa does (>= 1): a selective render's pixels
  /// that get fewer rays (RenderSettings::reach_rays). Records are made as always.
  float reach_scale = 1;
  /// reach_scale only for a lookup that finds no record at -aa, before a new record is
  /// made (RenderSettings::reach_on_miss).
  bool reach_on_miss = false;
  /// The shadow-ray statistics that weigh untested source pieces (direct_light()); the
  /// caller's thread's own, never shared between threads.
  SourceTally* sources = nullptr;
  /// The lights seen in planar mirrors (made once for the render from -dr); none when null.
  const VirtualSources* virtual_sources = nullptr;
  /// The camera ray's pixel (x, y) of an image of `footprint_size` seen by
  /// `footprint_view`: its footprint at distance t is width + t * angle (pixel_footprint),
  /// world units across the ray, and the near guard does not shrink a record made at the
  /// camera ray's own surface below a reach of one footprint (HemisphereSettings::min_reach).
  /// Computed only when such a record is made (one level-0 lookup in some thousands of a
  /// warm frame): four view rays for every pixel were 2 % of an adaptive frame's
  /// instructions. No view: no floor.
  const View* footprint_view = nullptr;
  ImageSize footprint_size{};
  int footprint_x = 0, footprint_y = 0;
};

/// Radiance arriving along `camera_ray` (unit direction).
Rgb trace_ic(const IcContext& context, const Ray& camera_ray, Sampler& sampler,
             RayCounters& rays, IcCounters& counters);

/// trace_ic for a camera ray whose first intersection the caller has found already
/// (`first_hit`, nullptr when the ray escaped), e.g. in a packet of primary rays. That
/// ray is the caller's to count.
Rgb trace_ic_from(const IcContext& context, const Ray& camera_ray, const SurfaceHit* first_hit,
                  Sampler& sampler, RayCounters& rays, IcCounters& counters);

/// The cache settings that IcSettings and a scene imply (accuracy, radius limits from
/// -ar and the scene's bounding cube, guards).
CacheSettings cache_settings_for(const Scene& scene, const IcSettings& settings);

}  // namespace rod
