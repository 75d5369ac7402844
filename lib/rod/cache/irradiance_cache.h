#pragma once
/// IrradianceCache: the store and lookup of irradiance records (Ward, Rubinstein &
/// Clear 1988), with the guards of the best implementations against their known
/// failures. Many threads look up and insert at once; a cache may sit on a read-only
/// parent (tile-local records over a shared cache) for the deterministic mode.
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <unordered_map>
#include <vector>

#include "rod/cache/irradiance_record.h"
#include "rod/core/sharded_shared_mutex.h"

namespace rod {

/// Which guards a cache applies; each can be switched off to measure what it buys.
struct CacheGuards {
  /// Ward 1988's "behind" test: a record whose point lies in front of the shading point
  /// (a crease) is not used.
  bool behind = true;
  /// Křivánek et al. 2006: a new record's radius is at most a neighbour's radius plus
  /// their distance, and the neighbour's likewise (radii follow the geometry smoothly).
  bool neighbour_clamp = true;
  /// Radius at most value / |translational gradient| and the gradient capped to match
  /// (Křivánek et al. 2006; Radiance 5 does the same): no extrapolation past zero.
  bool gradient_limit = true;
  /// A record flagged in the direction of the shading point (a hemisphere sample hit
  /// a wall inside its reach) is used only if a test ray between them just off the
  /// surfaces is not blocked, nor, at level 0, one 20 degrees of their distance above them.
  bool leak = true;
  /// A level-0 record nearer to an occluder than -aa times -ar's minimum radius may be
  /// smaller than that minimum: down to its nearest hemisphere hit over -aa, so that its
  /// reach stops at the occluder, but not below a quarter of the minimum (RoD's own;
  /// Radiance always clamps to the minimum).
  bool near_occluder = true;
  /// With gradient_limit, for level-0 records: the limit also takes Ward & Heckbert's
  /// translational gradient, which sees what an occluder's edge uncovers as the point
  /// moves, when it is larger than the patch gradient of the hessian records (RoD's own;
  /// Radiance's Hessian records see occluders' edges through their triangles).
  bool occlusion_gradient = true;
};

/// How a new record's radius and translational gradient are made (hemisphere_sampler.h).
enum class RecordModel : std::uint8_t {
  /// Ward 1988's harmonic mean distance and Ward & Heckbert 1992's gradients: the
  /// records of the 2005 paper's Radiance.
  ward,
  /// The radius where the value's second-order change reaches -aa squared, and the
  /// gradient of the same model (each sample a fixed small patch): Radiance 5's idea.
  hessian,
};

struct CacheSettings {
  float accuracy = 0.2f;    ///< -aa: a record serves where its error estimate is below this
  float min_radius = 0;     ///< scene units, from -ar: scene size / ar
  float max_radius = 0;     ///< scene units: min(64 min_radius, 0.2 scene size), Radiance's
  RecordModel model = RecordModel::hessian;
  CacheGuards guards;
};

/// Radiance's radius limits (ambient.c, setambres) for a scene whose bounding cube has
/// side `scene_size` and an ambient resolution `ar` (0: no lower limit).
void set_radius_limits(CacheSettings& settings, float scene_size, int ar);

/// Counters since construction (relaxed atomics; exact once threads have joined).
/// Lookups and hits are counted by the callers, per thread (IcCounters): a shared
/// counter on every lookup would bounce one cache line between all cores.
struct CacheCounters {
  std::int64_t inserts = 0;      ///< records inserted (local and from batches)
  std::int64_t duplicates = 0;   ///< batch records skipped as already present
  std::int64_t leak_tests = 0;   ///< test rays cast by the leak guard
  std::int64_t leaks_plugged = 0;
  std::int64_t contended = 0;    ///< lock acquisitions that had to wait
};

/// Tests whether the segment between two points is blocked (the leak guard's ray).
using SegmentBlocked = std::function<bool(const Vec3f& from, const Vec3f& to)>;

class IrradianceCache {
 public:
  /// A cache over the cube that holds the box [lo, hi]; records outside still work (they
  /// live in the root). `parent`, when given, is read as well and never written.
  IrradianceCache(const Vec3f& lo, const Vec3f& hi, const CacheSettings& settings,
                  const IrradianceCache* parent = nullptr);
  ~IrradianceCache();
  IrradianceCache(const IrradianceCache&) = delete;
  IrradianceCache& operator=(const IrradianceCache&) = delete;

  /// Interpolated E/pi at `p` with unit normal `n` (the side being lit) for ambient
  /// `level`, from the records whose error estimate is below -aa; false when none serves.
  /// `blocked` is the leak guard's test ray (may be empty: then no leak test).
  /// `reach_scale` >= 1 lets records serve that many times farther than their reach (the
  /// distance term of the error divided by it): a selective render's less important
  /// pixels (RenderSettings::reach_rays). `ray_weight`: the weight of the ray being shaded
  /// (Radiance's rweight); a record of `level` whose weight is below 0.9 times it is not
  /// used (0: every record serves).
  bool lookup(const Vec3f& p, const Vec3f& n, int level, const SegmentBlocked& blocked,
              Rgb& value, float reach_scale = 1, float ray_weight = 0) const;

  /// Inserts a record made here, applying neighbour clamping; returns it as stored.
  IrradianceRecord insert(IrradianceRecord record);

  /// Inserts records made elsewhere (the farm, a file) as they are, skipping those
  /// already present (same_record). Returns how many were inserted.
  std::size_t insert_batch(std::span<const IrradianceRecord> records);

  /// Records inserted at positions [cursor, size()), in insertion order: what a farm
  /// worker sends since it last sent. Insertion order is the cursor's only meaning.
  std::vector<IrradianceRecord> records_since(std::size_t cursor) const;
  std::size_t size() const;
  /// Records made here (insert(), not insert_batch()) from the cursor'th on, in the
  /// order made: what a farm worker shares while batches from its peers are merged
  /// into the same cache at the same time.
  std::vector<IrradianceRecord> local_records_since(std::size_t cursor) const;
  std::size_t local_size() const;

  const CacheSettings& settings() const { return m_settings; }
  CacheCounters counters() const;

 private:
  struct Node;
  struct Sums {
    Rgb value;
    float weight = 0;
  };
  /// The leak guard's test for record `r` at `distance` from the shading point (p, n):
  /// true when one of its rays is blocked (with `raised`, also the ray 20 degrees up).
  bool leaks(const Vec3f& p, const Vec3f& n, const IrradianceRecord& r, float distance,
             const SegmentBlocked& blocked, bool raised) const;
  void gather(const Vec3f& p, const Vec3f& n, int level, const SegmentBlocked& blocked,
              float reach_scale, float ray_weight, Sums& sums) const;
  void place(std::uint32_t index);
  void clamp_neighbours(IrradianceRecord& record, std::uint32_t self, bool modify_others);
  float reach(const IrradianceRecord& r) const { return r.radius * m_settings.accuracy; }
  void note_contended() const;

  CacheSettings m_settings;
  const IrradianceCache* m_parent = nullptr;
  Vec3f m_origin;        ///< lowest corner of the root cube
  float m_size = 1;      ///< side of the root cube
  /// Readers (lookups) lock one slot each; inserts lock all. Its per-slot counters hold
  /// the leak tests, the leaks plugged and the contended acquisitions (kLeakTests, ...).
  mutable ShardedSharedMutex m_mutex;
  std::vector<IrradianceRecord> m_records;
  std::vector<std::uint32_t> m_local;  ///< indices of the records insert() made, in order
  /// One loose octree per normal bin (6 cube faces x 3 x 3 cells), with each bin's
  /// centre direction and the cosine below which a lookup's normal cannot reach it.
  static constexpr std::uint32_t kNormalBins = 54;
  std::array<std::vector<Node>, kNormalBins> m_trees;
  std::array<Vec3f, kNormalBins> m_bin_centre;
  std::array<float, kNormalBins> m_bin_cos;
  /// Cosine and sine of the angle from a bin's centre to its farthest corner.
  std::array<float, kNormalBins> m_bin_spread_cos, m_bin_spread_sin;
  std::unordered_map<std::uint64_t, std::uint32_t> m_by_key;
  std::int64_t m_inserts = 0, m_duplicates = 0;  // under the exclusive lock
};

}  // namespace rod
