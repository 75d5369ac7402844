// The irradiance cache against hand-computed cases, and the hemisphere sampler's value
// and gradients against closed forms (uniform sky, a half-bright sky, Lambert's formula).
#include <gtest/gtest.h>

#include <cmath>
#include <thread>
#include <vector>

#include "rod/cache/hemisphere_sampler.h"
#include "rod/cache/irradiance_cache.h"
#include "closed_forms.h"

namespace rod {
namespace {

CacheSettings settings(CacheGuards guards = {}, RecordModel model = RecordModel::hessian) {
  CacheSettings s;
  s.accuracy = 0.2f;
  s.min_radius = 0.01f;
  s.max_radius = 10;
  s.guards = guards;
  s.model = model;
  return s;
}

/// sumambient()'s largest normal angle for a ray of weight `w` at -aa `a` (radians).
double radiance_max_angle(double a, double w) {
  const double m = 10 * kPiD / 180 + a;
  return w < 0.6 ? (m - kPiD / 2) * std::pow(w, 0.13) + kPiD / 2 : m;
}

IrradianceRecord record(Vec3f p, Vec3f n, float value, float radius, int level = 0) {
  IrradianceRecord r;
  r.position = p;
  r.normal = n;
  r.value = Rgb(value);
  r.radius = radius;
  r.level = std::uint8_t(level);
  return r;
}

const Vec3f kUp{0, 0, 1};

TEST(IrradianceCache, LookupInsideRadiusReturnsRecord) {
  IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings());
  cache.insert(record({0, 0, 0}, kUp, 2, 1));
  Rgb v;
  ASSERT_TRUE(cache.lookup({0.05f, 0, 0}, kUp, 0, {}, v));
  EXPECT_FLOAT_EQ(v.g, 2.0f);
  // Error 0.25 / 1 = 0.25 > -aa 0.2: outside its reach.
  EXPECT_FALSE(cache.lookup({0.25f, 0, 0}, kUp, 0, {}, v));
}

TEST(IrradianceCache, NormalDifferenceEndsReach) {
  auto tilted = [](double deg) {
    return Vec3f{float(std::sin(deg * kPiD / 180)), 0, float(std::cos(deg * kPiD / 180))};
  };
  {
    // Ward: sqrt(1 - cos 20deg) = 0.245 > 0.2; sqrt(1 - cos 10deg) = 0.123 < 0.2.
    IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings({}, RecordModel::ward));
    cache.insert(record({0, 0, 0}, kUp, 2, 1));
    Rgb v;
    EXPECT_FALSE(cache.lookup({0, 0, 0}, tilted(20), 0, {}, v));
    EXPECT_TRUE(cache.lookup({0, 0, 0}, tilted(10), 0, {}, v));
  }
  // Radiance 5: 10 degrees plus -aa radians (21.5 degrees) for a ray that matters, about
  // 39 degrees for one of weight 0.1, as sumambient() opens the angle.
  IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings());
  cache.insert(record({0, 0, 0}, kUp, 2, 1));
  Rgb v;
  const double strict = radiance_max_angle(0.2, 1) * 180 / kPiD, open = radiance_max_angle(0.2, 0.1) * 180 / kPiD;
  EXPECT_NEAR(strict, 21.46, 0.01);
  EXPECT_NEAR(open, 39.2, 0.1);
  // sumambient() measures the angle as sqrt(2 - 2 cos), a little under the angle itself:
  // 21.5 and 39.2 "degrees" are 21.5 and 39.7 degrees.
  EXPECT_TRUE(cache.lookup({0, 0, 0}, tilted(strict - 0.3), 0, {}, v, 1, 1.0f));
  EXPECT_FALSE(cache.lookup({0, 0, 0}, tilted(strict + 0.3), 0, {}, v, 1, 1.0f));
  // A deeper ray that matters little (level 1, weight 0.1): the level-0 record serves it.
  EXPECT_TRUE(cache.lookup({0, 0, 0}, tilted(open - 0.3), 1, {}, v, 1, 0.1f));
  EXPECT_FALSE(cache.lookup({0, 0, 0}, tilted(open + 1), 1, {}, v, 1, 0.1f));
}

TEST(IrradianceCache, RecordInFrontOfPointIsNotUsed) {
  // A crease: the shading point lies 0.05 below the record's plane.
  for (const bool guard : {true, false}) {
    CacheGuards g;
    g.behind = guard;
    IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings(g));
    cache.insert(record({0, 0, 0}, kUp, 2, 1));
    Rgb v;
    EXPECT_EQ(cache.lookup({0.1f, 0, -0.05f}, kUp, 0, {}, v), !guard);
  }
}

TEST(IrradianceCache, GradientsExtrapolate) {
  IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings());
  IrradianceRecord r = record({0, 0, 0}, kUp, 2, 1);
  r.trans_gradient = {1, 0, 0};
  r.rot_gradient = {0, 0.5f, 0};
  cache.insert(r);
  Rgb v;
  ASSERT_TRUE(cache.lookup({0.1f, 0, 0}, kUp, 0, {}, v));
  EXPECT_NEAR(v.r, 2 * 1.1, 1e-5);  // one record: the weight cancels
  const float a = 5 * kPi / 180;
  const Vec3f n{std::sin(a), 0, std::cos(a)};  // kUp x n = (0, sin a, 0)
  ASSERT_TRUE(cache.lookup({0, 0, 0}, n, 0, {}, v));
  EXPECT_NEAR(v.r, 2 * (1 + 0.5 * std::sin(a)), 1e-5);
}

TEST(IrradianceCache, DeeperLevelsServeOnlyDeeperLookups) {
  IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings());
  cache.insert(record({0, 0, 0}, kUp, 3, 1, 1));
  Rgb v;
  EXPECT_FALSE(cache.lookup({0, 0, 0}, kUp, 0, {}, v));
  EXPECT_TRUE(cache.lookup({0, 0, 0}, kUp, 1, {}, v));
  EXPECT_TRUE(cache.lookup({0, 0, 0}, kUp, 2, {}, v));
}

TEST(IrradianceCache, ACoarseRecordServesOnlyRaysThatMatterAsLittle) {
  // Radiance's rule (ambient.c, sumambient): a record made for a ray of weight w, with
  // fewer divisions, serves rays of its level up to weight w / 0.9, and any deeper level.
  IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings());
  IrradianceRecord coarse = record({0, 0, 0}, kUp, 2, 1);
  coarse.weight = 0.05f;
  cache.insert(coarse);
  Rgb v;
  EXPECT_FALSE(cache.lookup({0, 0, 0}, kUp, 0, {}, v, 1, 1.0f));
  EXPECT_FALSE(cache.lookup({0, 0, 0}, kUp, 0, {}, v, 1, 0.06f));   // 0.9 x 0.06 > 0.05
  EXPECT_TRUE(cache.lookup({0, 0, 0}, kUp, 0, {}, v, 1, 0.055f));   // 0.9 x 0.055 < 0.05
  EXPECT_TRUE(cache.lookup({0, 0, 0}, kUp, 0, {}, v, 1, 0.05f));
  EXPECT_TRUE(cache.lookup({0, 0, 0}, kUp, 1, {}, v, 1, 1.0f));     // a deeper lookup
  EXPECT_TRUE(cache.lookup({0, 0, 0}, kUp, 0, {}, v));              // weight 0: any record
  // A record of full weight beside it serves the ray the coarse one does not.
  cache.insert(record({0.01f, 0, 0}, kUp, 3, 1));
  ASSERT_TRUE(cache.lookup({0, 0, 0}, kUp, 0, {}, v, 1, 1.0f));
  EXPECT_FLOAT_EQ(v.g, 3.0f);
}

TEST(IrradianceCache, WeightsAverageTwoRecords) {
  // Equal distances from both: equal weights, the mean of the values.
  IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings(CacheGuards{true, false, true, true, false, false}));
  cache.insert(record({-0.05f, 0, 0}, kUp, 1, 1));
  cache.insert(record({0.05f, 0, 0}, kUp, 3, 1));
  Rgb v;
  ASSERT_TRUE(cache.lookup({0, 0.01f, 0}, kUp, 0, {}, v));
  EXPECT_NEAR(v.r, 2.0, 1e-5);
}

TEST(IrradianceCache, NeighbourClampingLimitsRadii) {
  for (const bool guard : {true, false}) {
    CacheGuards g;
    g.neighbour_clamp = guard;
    IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings(g));
    cache.insert(record({0, 0, 0}, kUp, 1, 0.1f));
    const IrradianceRecord b = cache.insert(record({0.15f, 0, 0}, kUp, 1, 1.0f));
    // Reaches 0.02 + 0.2 > 0.15 overlap: R_b <= R_a + d = 0.25 (Křivánek et al. 2006).
    EXPECT_FLOAT_EQ(b.radius, guard ? 0.25f : 1.0f);
  }
}

TEST(IrradianceCache, LeakTestRejectsBlockedRecords) {
  IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings());
  IrradianceRecord r = record({0, 0, 0}, kUp, 5, 1);
  r.corral = 0xffff;  // a wall in every direction
  cache.insert(r);
  Rgb v;
  int tests = 0;
  EXPECT_FALSE(cache.lookup({0.1f, 0, 0}, kUp, 0, [&](const Vec3f&, const Vec3f&) { ++tests; return true; }, v));
  EXPECT_TRUE(cache.lookup({0.1f, 0, 0}, kUp, 0, [&](const Vec3f&, const Vec3f&) { ++tests; return false; }, v));
  // The first lookup stops at its first ray; the second casts both (low and raised).
  EXPECT_EQ(tests, 3);
  EXPECT_EQ(cache.counters().leak_tests, 3);
  EXPECT_EQ(cache.counters().leaks_plugged, 1);
}

/// Whether the segment a-b meets the axis-aligned box [lo, hi] (slab test).
bool segment_meets_box(const Vec3f& a, const Vec3f& b, const Vec3f& lo, const Vec3f& hi) {
  float t0 = 0, t1 = 1;
  for (int k = 0; k < 3; ++k) {
    const float o = a[k], d = b[k] - a[k];
    if (std::abs(d) < 1e-12f) {
      if (o < lo[k] || o > hi[k]) return false;
      continue;
    }
    float ta = (lo[k] - o) / d, tb = (hi[k] - o) / d;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

TEST(IrradianceCache, LeakTestSeesAnOccluderStandingOffTheSurface) {
  // A floor (z = 0) and a slab whose underside is 2 cm above it, from x = 0.095 on: the
  // shading point at x = 0.1 lies 5 mm inside the slot, the record 10 cm away on the open
  // floor (reach 0.2, flagged all round). The ray just off the floor (1 cm up) passes
  // under the slab; the raised one (0.364 x 0.1 = 3.6 cm up) starts inside it.
  const Vec3f lo{0.095f, -1, 0.02f}, hi{1, 1, 0.5f};
  int rays = 0;
  const SegmentBlocked slab = [&](const Vec3f& a, const Vec3f& b) {
    ++rays;
    return segment_meets_box(a, b, lo, hi);
  };
  IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings());
  IrradianceRecord r = record({0, 0, 0}, kUp, 5, 1);
  r.corral = 0xffff;
  cache.insert(r);
  Rgb v;
  EXPECT_FALSE(cache.lookup({0.1f, 0, 0}, kUp, 0, slab, v));
  EXPECT_EQ(rays, 2);
  EXPECT_FALSE(slab({0.1f, 0, 0.01f}, {0, 0, 0.01f}));  // the low ray alone lets it through
  // Deeper lookups cast the low ray alone (their values are averaged over a hemisphere).
  rays = 0;
  EXPECT_TRUE(cache.lookup({0.1f, 0, 0}, kUp, 1, slab, v));
  EXPECT_EQ(rays, 1);
  // Outside the slot, at x = 0.09 (before the slab), both rays pass.
  EXPECT_TRUE(cache.lookup({0.09f, 0, 0}, kUp, 0, slab, v));
  EXPECT_FLOAT_EQ(v.g, 5.0f);
}

TEST(IrradianceCache, BatchInsertSkipsDuplicatesAndCursorsCount) {
  IrradianceCache a({-1, -1, -1}, {1, 1, 1}, settings());
  for (int i = 0; i < 10; ++i) a.insert(record({0.1f * float(i) - 0.5f, 0, 0}, kUp, float(i), 0.05f));
  const auto all = a.records_since(0);
  ASSERT_EQ(all.size(), 10u);
  EXPECT_EQ(a.records_since(7).size(), 3u);
  EXPECT_TRUE(a.records_since(10).empty());
  IrradianceCache b({-1, -1, -1}, {1, 1, 1}, settings());
  EXPECT_EQ(b.insert_batch(all), 10u);
  EXPECT_EQ(b.insert_batch(all), 0u);
  EXPECT_EQ(b.size(), 10u);
  EXPECT_EQ(b.counters().duplicates, 10);
}

TEST(IrradianceCache, LocalCursorSkipsRecordsMergedFromElsewhere) {
  IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings());
  cache.insert(record({-0.5f, 0, 0}, kUp, 1, 0.05f));
  cache.insert_batch(std::vector<IrradianceRecord>{record({0, 0.5f, 0}, kUp, 7, 0.05f),
                                                   record({0, -0.5f, 0}, kUp, 8, 0.05f)});
  cache.insert(record({0.5f, 0, 0}, kUp, 2, 0.05f));
  EXPECT_EQ(cache.size(), 4u);
  ASSERT_EQ(cache.local_size(), 2u);
  const auto mine = cache.local_records_since(0);
  ASSERT_EQ(mine.size(), 2u);
  EXPECT_FLOAT_EQ(mine[0].value.r, 1.0f);
  EXPECT_FLOAT_EQ(mine[1].value.r, 2.0f);
  const auto later = cache.local_records_since(1);
  ASSERT_EQ(later.size(), 1u);
  EXPECT_FLOAT_EQ(later[0].value.r, 2.0f);
  EXPECT_TRUE(cache.local_records_since(2).empty());
}

TEST(IrradianceCache, ParentIsReadNotWritten) {
  IrradianceCache parent({-1, -1, -1}, {1, 1, 1}, settings());
  parent.insert(record({0, 0, 0}, kUp, 2, 1));
  IrradianceCache child({-1, -1, -1}, {1, 1, 1}, settings(), &parent);
  Rgb v;
  EXPECT_TRUE(child.lookup({0.05f, 0, 0}, kUp, 0, {}, v));
  child.insert(record({0.5f, 0.5f, 0}, kUp, 4, 1));
  EXPECT_EQ(parent.size(), 1u);
  EXPECT_EQ(child.size(), 1u);
}

TEST(IrradianceCache, ConcurrentInsertsAndLookupsLoseNothing) {
  IrradianceCache cache({-10, -10, -10}, {10, 10, 10}, settings(CacheGuards{true, false, true, true, false, false}));
  constexpr int kThreads = 4, kEach = 2000;
  std::vector<std::thread> threads;
  std::atomic<int> misses_of_own{0};
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      Sampler s(1, 0, std::uint64_t(t), 0);
      for (int i = 0; i < kEach; ++i) {
        const Vec3f p{20 * s.next() - 10, 20 * s.next() - 10, 20 * s.next() - 10};
        cache.insert(record(p, kUp, 1, 0.01f + s.next()));
        Rgb v;
        if (!cache.lookup(p, kUp, 0, {}, v)) misses_of_own.fetch_add(1);
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(cache.size(), std::size_t(kThreads * kEach));
  EXPECT_EQ(misses_of_own.load(), 0);  // a record always serves its own position
}

/// Records of radii over three orders of magnitude, some outside the root cube, with
/// normals all round (and some within a few degrees of a normal bin's edge), at ambient
/// levels 0-3; every lookup, at a level 0-3, must equal Ward's weighted mean over all
/// records of its level or below, computed directly from the records as stored (with
/// neighbour clamping, later records shrink earlier ones' radii).
/// `reach_scale`: the lookups' (IrradianceCache::lookup), the distance term divided by it.
void expect_octree_matches_brute_force(const CacheGuards& guards, int min_served, float reach_scale = 1,
                                       RecordModel model = RecordModel::hessian) {
  const CacheSettings cs = settings(guards, model);
  IrradianceCache cache({0, 0, 0}, {4, 4, 1}, cs);
  Sampler s(7, 0, 0, 0);
  auto random_normal = [&] {
    // A third uniform on the sphere, a third near a cube face's edge (x = y), a third
    // round a corner where four of the normal bins meet (u = v = 1/3 on the +x face).
    const float z = 2 * s.next() - 1, phi = 2 * kPi * s.next(), r = std::sqrt(1 - z * z);
    const float pick = s.next();
    if (pick < 1.0f / 3) return Vec3f{r * std::cos(phi), r * std::sin(phi), z};
    if (pick < 2.0f / 3) return normalize(Vec3f{1, 1, 0.2f * (s.next() - 0.5f)});
    return normalize(Vec3f{1, 1.0f / 3 + 0.4f * (s.next() - 0.5f), 1.0f / 3 + 0.4f * (s.next() - 0.5f)});
  };
  for (int i = 0; i < 3000; ++i) {
    const Vec3f p{5 * s.next() - 0.5f, 5 * s.next() - 0.5f, 0.01f * s.next()};
    const float radius = 0.01f * std::pow(300.0f, s.next());
    IrradianceRecord r = record(p, random_normal(), 1 + 9 * s.next(), radius, int(4 * s.next()));
    if (s.next() < 0.3f) r.weight = 0.01f + 0.2f * s.next();  // coarse: made for a weak ray
    cache.insert(r);
  }
  const std::vector<IrradianceRecord> all = cache.records_since(0);
  int served = 0;
  for (int i = 0; i < 4000; ++i) {
    const Vec3f p{5 * s.next() - 0.5f, 5 * s.next() - 0.5f, 0.01f * s.next()};
    const Vec3f n = random_normal();
    const int level = int(4 * s.next());
    const float ray_weight = s.next() < 0.5f ? 1.0f : 0.25f * s.next();
    double sum = 0, weight = 0;
    for (const IrradianceRecord& r : all) {
      if (r.level > level) continue;
      if (r.level == level && r.weight < 0.9f * ray_weight) continue;
      const double cos_n = dot(r.normal, n), a = cs.accuracy;
      const double distance = length(p - r.position) / (r.radius * reach_scale);
      double w = 0;
      if (model == RecordModel::ward) {
        if (cos_n <= 1 - a * a) continue;
        const double e = distance + std::sqrt(std::max(0.0, 1 - cos_n));
        if (e >= a) continue;
        w = 1 / std::max(e, 1e-4) - 1 / a;
      } else {
        const double max_angle = radiance_max_angle(a, ray_weight);
        const double angle = std::sqrt(std::max(0.0, 2 - 2 * cos_n));
        if (cos_n <= 0 || angle >= max_angle || distance >= a) continue;
        w = (1 - angle / max_angle) * (1 - distance / a);
      }
      sum += w * r.value.g;
      weight += w;
    }
    Rgb v;
    const bool found = cache.lookup(p, n, level, {}, v, reach_scale, ray_weight);
    ASSERT_EQ(found, weight > 1e-6) << "at " << p.x << " " << p.y << " " << p.z << ", weight " << weight;
    if (!found) continue;
    ++served;
    EXPECT_NEAR(v.g, sum / weight, 1e-3 * sum / weight) << "at " << p.x << " " << p.y;
  }
  EXPECT_GT(served, min_served);  // enough lookups found records for the test to mean something
}

TEST(IrradianceCache, OctreeFindsWhatABruteForceSumFinds) {
  expect_octree_matches_brute_force(CacheGuards{false, false, false, false, false, false}, 300);
  expect_octree_matches_brute_force(CacheGuards{false, false, false, false, false, false}, 300, 1, RecordModel::ward);
}

TEST(IrradianceCache, OctreeFindsWhatABruteForceSumFindsWithReachesScaledUp) {
  // A selective render's less important pixels: records within 2.2 x their reach, some
  // of them beyond their octree cell's loose box, are found as a sum over all finds them.
  expect_octree_matches_brute_force(CacheGuards{false, false, false, false, false, false}, 600, 2.2f);
  expect_octree_matches_brute_force(CacheGuards{false, false, false, false, false, false}, 600, 2.2f,
                                    RecordModel::ward);
}

TEST(IrradianceCache, AReachScaleLetsARecordServeFartherWithTheWeightOfTheScaledDistance) {
  for (const RecordModel model : {RecordModel::ward, RecordModel::hessian}) {
    IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings({}, model));
    cache.insert(record({0, 0, 0}, kUp, 2, 1));
    cache.insert(record({0.5f, 0, 0}, kUp, 4, 1));
    Rgb v;
    // At x = 0.3 both records are beyond -aa 0.2 (distances 0.3, 0.2); scaled by 2 they
    // are 0.15 and 0.1: Ward's weights 1/0.15 - 5 and 1/0.1 - 5, Radiance's hat functions
    // 1 - 0.15/0.2 and 1 - 0.1/0.2.
    EXPECT_FALSE(cache.lookup({0.3f, 0, 0}, kUp, 0, {}, v));
    ASSERT_TRUE(cache.lookup({0.3f, 0, 0}, kUp, 0, {}, v, 2));
    const bool ward = model == RecordModel::ward;
    const double w0 = ward ? 1 / 0.15 - 5 : 0.25, w1 = ward ? 1 / 0.1 - 5 : 0.5;
    EXPECT_NEAR(v.g, (2 * w0 + 4 * w1) / (w0 + w1), 1e-4);
  }
  IrradianceCache cache({-1, -1, -1}, {1, 1, 1}, settings());
  cache.insert(record({0, 0, 0}, kUp, 2, 1));
  Rgb v;
  // A scale below 1 is taken as 1: never less than -aa's reach (at x = 0.15 the error is
  // 0.15; halved reaches would make it 0.3).
  ASSERT_TRUE(cache.lookup({0.15f, 0, 0}, kUp, 0, {}, v, 0.5f));
  EXPECT_FLOAT_EQ(v.g, 2.0f);
}

TEST(IrradianceCache, OctreeFindsWhatABruteForceSumFindsAfterNeighbourClamping) {
  // Clamping shrinks most of these crowded records' radii: about 65 of 4,000 lookups serve.
  expect_octree_matches_brute_force(CacheGuards{false, true, false, false, false, false}, 40);
}

HemisphereSettings dense() {
  HemisphereSettings h;
  h.divisions = 4096;
  h.super_samples = 0;
  return h;
}

/// A floor point at the origin beside a wall, the plane x = `wall`, that a shadow's edge
/// crosses straight across from the point (as at the colonnade's plinths); sky elsewhere.
HemisphereTrace wall_beside(const float& wall) {
  return [&wall](const Vec3f& dir, SampleHit& h) {
    if (dir.x <= 0) return Rgb(0.5f);  // the sky
    h.distance = wall / dir.x;
    h.normal = {-1, 0, 0};
    return Rgb(dir.y > 0 ? 5.0f : 0.1f);
  };
}

/// The near guard on (occlusion and neighbour clamping off), -ar's minimum radius 0.2 m.
CacheSettings near_guard_settings() {
  CacheSettings cs = settings(CacheGuards{true, false, true, true, true, false});
  cs.min_radius = 0.2f;
  cs.max_radius = 5;
  return cs;
}

TEST(HemisphereSampler, NearOccluderGuardStopsALevel0RecordsReachAtTheWall) {
  // The floor point 2 cm from the wall, with -ar's minimum radius 0.2 m: the minimum would
  // give a reach of 4 cm at -aa .2, along the wall's foot across the shadow's edge. The
  // record's own (Hessian) radius is smaller; with the guard the reach is the nearest
  // hit's distance: a near-horizontal sample meets the wall just beyond 2 cm.
  float wall = 0.02f;
  const HemisphereTrace trace = wall_beside(wall);
  const CacheSettings cs = near_guard_settings();
  Sampler s(4, 0, 0, 0);
  const auto near = sample_hemisphere({0, 0, 0}, kUp, 0, 1, dense(), cs, s, trace);
  ASSERT_TRUE(near.ok);
  EXPECT_GE(near.record.radius * cs.accuracy, wall * (1 - 1e-5f));
  EXPECT_LT(near.record.radius * cs.accuracy, 1.25f * wall);
  // Without the guard, and at level 1 with it, the minimum radius holds.
  CacheSettings off = cs;
  off.guards.near_occluder = false;
  Sampler s2(4, 0, 0, 0);
  EXPECT_FLOAT_EQ(sample_hemisphere({0, 0, 0}, kUp, 0, 1, dense(), off, s2, trace).record.radius, 0.2f);
  Sampler s3(4, 0, 0, 0);
  EXPECT_GE(sample_hemisphere({0, 0, 0}, kUp, 1, 1, dense(), cs, s3, trace).record.radius, 0.2f);
  // A wall 2 mm away: the reach would be 2 mm, but the radius stops at a quarter of the
  // minimum (0.05 m, a reach of 1 cm).
  wall = 0.002f;
  Sampler s4(4, 0, 0, 0);
  EXPECT_FLOAT_EQ(sample_hemisphere({0, 0, 0}, kUp, 0, 1, dense(), cs, s4, trace).record.radius, 0.05f);
}

TEST(HemisphereSampler, NearOccluderGuardStopsAtThePixelsFootprint) {
  // The same floor point 2 cm from a wall. Seen through a pixel 3 cm wide there, the guard
  // shrinks the reach to the pixel (0.15 m radius at -aa .2), not to the wall; through a
  // pixel 10 cm wide, to -ar's minimum radius (0.2 m), never beyond it.
  const float wall = 0.02f;
  const HemisphereTrace trace = wall_beside(wall);
  const CacheSettings cs = near_guard_settings();
  HemisphereSettings hs = dense();
  hs.min_reach = 0.03f;
  Sampler s(4, 0, 0, 0);
  EXPECT_FLOAT_EQ(sample_hemisphere({0, 0, 0}, kUp, 0, 1, hs, cs, s, trace).record.radius, 0.15f);
  hs.min_reach = 0.1f;
  Sampler s2(4, 0, 0, 0);
  EXPECT_FLOAT_EQ(sample_hemisphere({0, 0, 0}, kUp, 0, 1, hs, cs, s2, trace).record.radius, 0.2f);
  // A footprint below the wall's distance leaves the wall's reach.
  hs.min_reach = 0.005f;
  Sampler s3(4, 0, 0, 0);
  const float r = sample_hemisphere({0, 0, 0}, kUp, 0, 1, hs, cs, s3, trace).record.radius;
  EXPECT_GE(r * cs.accuracy, wall * (1 - 1e-5f));
  EXPECT_LT(r * cs.accuracy, 1.25f * wall);
}

/// `cs` with the occlusion guard on.
CacheSettings with_occlusion(CacheSettings cs) {
  cs.guards.occlusion_gradient = true;
  return cs;
}

/// One level-0 hemisphere at the origin (the same samples: sampler seed `seed`) made into
/// a record three ways: with ward records, with cs's (hessian) records, and with those
/// and the occlusion guard.
struct ThreeRecords {
  HemisphereResult ward, plain, guarded;
};
ThreeRecords three_records(const CacheSettings& cs, std::uint64_t seed, const HemisphereTrace& trace) {
  CacheSettings ward = cs;
  ward.model = RecordModel::ward;
  Sampler s1(seed, 0, 0, 0), s2(seed, 0, 0, 0), s3(seed, 0, 0, 0);
  return {sample_hemisphere({0, 0, 0}, kUp, 0, 1, dense(), ward, s1, trace),
          sample_hemisphere({0, 0, 0}, kUp, 0, 1, dense(), cs, s2, trace),
          sample_hemisphere({0, 0, 0}, kUp, 0, 1, dense(), with_occlusion(cs), s3, trace)};
}

TEST(HemisphereSampler, OcclusionGuardLimitsALevelZeroRadiusByWardAndHeckbertsGradient) {
  // A floor point in a slot: a dark shelf 5 cm up covers x < 0.1, the bright sky beyond.
  // Moving towards the mouth uncovers sky fast; Ward & Heckbert's gradient (the ward
  // records' own) sees it, the hessian records' patch gradient much less.
  auto trace = [](const Vec3f& dir, SampleHit& h) {
    const float t = 0.05f / std::max(dir.z, 1e-6f);
    if (dir.x * t < 0.1f) {
      h.distance = t;
      h.normal = {0, 0, -1};
      return Rgb(0.05f);
    }
    return Rgb(1.0f);
  };
  CacheSettings cs = settings(CacheGuards{true, false, true, true, false, false});
  cs.min_radius = 1e-3f;
  const auto [w, plain, guarded] = three_records(cs, 5, trace);
  ASSERT_TRUE(w.ok && plain.ok && guarded.ok);
  const float g_ward = length(w.record.trans_gradient);
  ASSERT_GT(g_ward, 0);
  EXPECT_GT(plain.record.radius * g_ward, 1.5f);     // without the guard: past the slot's mouth
  EXPECT_LE(guarded.record.radius * g_ward, 1.001f);  // with it: within 1 / |gradient|
  // The guard acts on level-0 records only: a deeper one keeps the patch gradient's radius.
  Sampler s4(5, 0, 0, 0), s5(5, 0, 0, 0);
  const auto plain_deeper = sample_hemisphere({0, 0, 0}, kUp, 1, 1, dense(), cs, s4, trace);
  const auto guarded_deeper = sample_hemisphere({0, 0, 0}, kUp, 1, 1, dense(), with_occlusion(cs), s5, trace);
  ASSERT_TRUE(plain_deeper.ok && guarded_deeper.ok);
  EXPECT_GT(plain_deeper.record.radius * g_ward, 1.5f);
  EXPECT_EQ(guarded_deeper.record.radius, plain_deeper.record.radius);
}

TEST(HemisphereSampler, OcclusionGuardIgnoresABrightnessEdgeWithoutAnOccluder) {
  // A ceiling 1 m up, bright for x > 0 and dark for x < 0: Ward & Heckbert's gradient is
  // large across the pattern, but nothing is uncovered as the point moves. Only near the
  // horizon are neighbouring hits more than twice as far apart, and there the terms weigh
  // little, so the guard leaves the patch gradient's radius alone.
  auto trace = [](const Vec3f& dir, SampleHit& h) {
    h.distance = 1 / std::max(dir.z, 1e-6f);
    h.normal = {0, 0, -1};
    return Rgb(dir.x > 0 ? 1.0f : 0.01f);
  };
  CacheSettings cs = settings(CacheGuards{true, false, true, true, false, false});
  cs.min_radius = 1e-3f;
  cs.max_radius = 100;
  const auto [w, plain, guarded] = three_records(cs, 6, trace);
  ASSERT_TRUE(w.ok && plain.ok && guarded.ok);
  // Limited by every stratum boundary (the ward records' gradient) the radius would shrink
  // to 1 / |gradient|.
  EXPECT_GT(plain.record.radius * length(w.record.trans_gradient), 1.0f);
  EXPECT_EQ(guarded.record.radius, plain.record.radius);
}

TEST(HemisphereSampler, UniformSkyGivesItsRadiance) {
  Sampler s(3, 0, 0, 0);
  const auto r = sample_hemisphere({0, 0, 0}, kUp, 0, 1, dense(), settings(), s,
                                   [](const Vec3f&, SampleHit&) {
                                     return Rgb(1.5f);
                                   });
  ASSERT_TRUE(r.ok);
  EXPECT_NEAR(r.record.value.g, 1.5, 1e-5);
  EXPECT_NEAR(length(r.record.rot_gradient), 0, 1e-5);
  EXPECT_NEAR(length(r.record.trans_gradient), 0, 1e-5);
  EXPECT_FLOAT_EQ(r.record.radius, settings().max_radius);  // nothing hit: as far as allowed
}

// A sky bright (L = 1) over x > 0 only: E/pi at a normal tilted by a towards +x is
// (1 + sin a) / 2, so value = 0.5 and d value / da = 0.5: rot_gradient = (0, 1, 0).
TEST(HemisphereSampler, RotationalGradientOfHalfSky) {
  Sampler s(5, 0, 0, 0);
  const auto r = sample_hemisphere({0, 0, 0}, kUp, 0, 1, dense(), settings(), s,
                                   [](const Vec3f& dir, SampleHit&) {
                                     return Rgb(dir.x > 0 ? 1.0f : 0.0f);
                                   });
  ASSERT_TRUE(r.ok);
  EXPECT_NEAR(r.record.value.r, 0.5, 0.01);
  EXPECT_NEAR(r.record.rot_gradient.y, 1.0, 0.05);
  EXPECT_NEAR(r.record.rot_gradient.x, 0.0, 0.05);
}

// A bright square on a ceiling at height 1, off to the +x side, over a dark room of the
// same height: value and translational gradient against Lambert's formula and its
// finite difference.
TEST(HemisphereSampler, TranslationalGradientMatchesLambertFiniteDifference) {
  const std::vector<Vec3d> square{{0.2, -0.5, 1}, {1.2, -0.5, 1}, {1.2, 0.5, 1}, {0.2, 0.5, 1}};
  auto trace = [](const Vec3f& dir, SampleHit& h) {
    // Everything is the ceiling plane z = 1; bright inside the square.
    h.distance = 1 / std::max(dir.z, 1e-6f);
    h.normal = {0, 0, -1};
    const Vec3f hit = dir * h.distance;
    return Rgb(hit.x >= 0.2f && hit.x <= 1.2f && hit.y >= -0.5f && hit.y <= 0.5f ? 1.0f : 0.0f);
  };
  Sampler s(9, 0, 0, 0);
  HemisphereSettings h = dense();
  h.divisions = 16384;
  const auto r = sample_hemisphere({0, 0, 0}, kUp, 0, 1, h, settings(CacheGuards{true, false, false, true, false, false}), s, trace);
  ASSERT_TRUE(r.ok);
  const double e0 = test::lambert_polygon_irradiance(square, {0, 0, 0}, {0, 0, 1}, 1);
  EXPECT_NEAR(r.record.value.r * kPi, e0, 0.01 * e0);
  const double step = 1e-3;
  const double dex = (test::lambert_polygon_irradiance(square, {step, 0, 0}, {0, 0, 1}, 1) -
                      test::lambert_polygon_irradiance(square, {-step, 0, 0}, {0, 0, 1}, 1)) / (2 * step);
  const double relative = dex / e0;  // the record stores gradients relative to the value
  // The patch model's gradient (the default, RecordModel::hessian) is the derivative of
  // an estimate of the same integral, so it converges to the closed form.
  EXPECT_NEAR(r.record.trans_gradient.x, relative, 0.02 * std::fabs(relative));
  EXPECT_NEAR(r.record.trans_gradient.y, 0.0, 0.02 * std::fabs(relative));
  // Ward & Heckbert's estimate is exact only where the edges of the light run along the
  // strata's walls; the square's side edges cross them obliquely, and the estimate
  // converges (M -> infinity) to 1.73 against the true 1.48 here: +17%, measured with
  // 1024 to 262144 divisions. The bound says "right direction, within that error".
  CacheSettings ward = settings(CacheGuards{true, false, false, true, false, false});
  ward.model = RecordModel::ward;
  Sampler s2(9, 0, 0, 0);
  const auto w = sample_hemisphere({0, 0, 0}, kUp, 0, 1, h, ward, s2, trace);
  EXPECT_GT(w.record.trans_gradient.x, 0);
  EXPECT_NEAR(w.record.trans_gradient.x, relative, 0.2 * std::fabs(relative));
  EXPECT_NEAR(w.record.trans_gradient.y, 0.0, 0.1 * std::fabs(relative));

  // The Hessian against second differences of Lambert's formula: the patches' sum is
  // an estimate of the same integral, so it converges to them (the rest of the ceiling
  // is black and, a parallel plane, adds nothing to the geometric 1% either).
  const double dx = 2e-2;
  auto e_at = [&](double x, double y) {
    return test::lambert_polygon_irradiance(square, {x, y, 0}, {0, 0, 1}, 1);
  };
  const double hxx = (e_at(dx, 0) - 2 * e0 + e_at(-dx, 0)) / (dx * dx) / e0;
  const double hyy = (e_at(0, dx) - 2 * e0 + e_at(0, -dx)) / (dx * dx) / e0;
  const double hxy = (e_at(dx, dx) - e_at(dx, -dx) - e_at(-dx, dx) + e_at(-dx, -dx)) / (4 * dx * dx) / e0;
  const Frame f = Frame::from_normal(kUp);
  // The record's tangent axes are f.s and f.t; turn the closed form's x/y into them.
  const double sx = f.s.x, sy = f.s.y, tx = f.t.x, ty = f.t.y;
  const double want_ss = sx * sx * hxx + 2 * sx * sy * hxy + sy * sy * hyy;
  const double want_tt = tx * tx * hxx + 2 * tx * ty * hxy + ty * ty * hyy;
  const double want_st = sx * tx * hxx + (sx * ty + sy * tx) * hxy + sy * ty * hyy;
  const double scale = std::max(std::fabs(hxx), std::fabs(hyy));
  EXPECT_NEAR(r.hessian[0], 0.99 * want_ss, 0.05 * scale);
  EXPECT_NEAR(r.hessian[1], 0.99 * want_st, 0.05 * scale);
  EXPECT_NEAR(r.hessian[2], 0.99 * want_tt, 0.05 * scale);
}

// Super-samples go where the light changes; a stratum's count must not depend on its
// own samples, or the mean leans (dark with Radiance's rule: a stratum whose first sample
// caught the light gets more and is pulled back). Over many seeds the record's value must
// average to Lambert's exact irradiance of a small bright square, within 4 standard
// errors, with and without super-sampling.
TEST(HemisphereSampler, SuperSamplingKeepsTheValueUnbiased) {
  const std::vector<Vec3d> square{{0.2, -0.05, 1}, {0.3, -0.05, 1}, {0.3, 0.05, 1}, {0.2, 0.05, 1}};
  auto trace = [](const Vec3f& dir, SampleHit& h) {
    h.distance = 1 / std::max(dir.z, 1e-6f);
    h.normal = {0, 0, -1};
    const Vec3f hit = dir * h.distance;
    return Rgb(hit.x >= 0.2f && hit.x <= 0.3f && hit.y >= -0.05f && hit.y <= 0.05f ? 1.0f : 0.0f);
  };
  const double exact = test::lambert_polygon_irradiance(square, {0, 0, 0}, {0, 0, 1}, 1) / kPi;
  for (const int super : {0, 64}) {
    HemisphereSettings hs;
    hs.divisions = 64;
    hs.super_samples = super;
    constexpr int kSeeds = 4000;
    double sum = 0, sum2 = 0;
    for (int seed = 0; seed < kSeeds; ++seed) {
      Sampler s(std::uint64_t(seed), 0, 0, 0);
      const double v = sample_hemisphere({0, 0, 0}, kUp, 0, 1, hs, settings(), s, trace).record.value.g;
      sum += v;
      sum2 += v * v;
    }
    const double mean = sum / kSeeds;
    const double standard_error = std::sqrt((sum2 / kSeeds - mean * mean) / kSeeds);
    EXPECT_NEAR(mean, exact, 4 * standard_error) << "-as " << super << ": mean " << mean
                                                   << " against " << exact;
  }
}

// A small bright sphere (radius rho, radiance 1) at height h over a black world. Its
// true irradiance is E(x) = pi rho^2 h / (h^2 + x^2)^(3/2), relative Hessian -3/h^2. The
// estimator holds each patch fixed while the point moves (as Ward & Heckbert's gradient
// does), and for a convex emitter that misses the silhouette sliding round: the fixed
// patches' own second derivative, summed here over the sphere's surface (a different
// parametrisation from the sampler's directions), is about -4/h^2. The estimate must
// match that sum, and it is conservative: a smaller radius than the true curvature's.
TEST(HemisphereSampler, HessianOfASmallSphereOverhead) {
  const float h = 2, rho = 0.25f;
  const Vec3f centre{0, 0, h};
  auto trace = [&](const Vec3f& dir, SampleHit& hit) {
    const float b = dot(dir, centre), c = length_squared(centre) - rho * rho;
    const float disc = b * b - c;
    if (disc < 0) return Rgb{};
    hit.distance = b - std::sqrt(disc);
    hit.normal = normalize(dir * hit.distance - centre);
    return Rgb(1.0f);
  };
  // The fixed patches' sum: E_fixed(x) = sum over visible surface elements dA of
  // (n . D)(m . D) / (pi |D|^4), D = P - x, m the outward normal turned to face x.
  auto fixed_e = [&](double x) {
    constexpr int kN = 600;
    double sum = 0;
    for (int i = 0; i < kN; ++i) {
      const double cos_t = 1 - 2 * (i + 0.5) / kN, sin_t = std::sqrt(1 - cos_t * cos_t);
      for (int j = 0; j < kN; ++j) {
        const double phi = 2 * kPi * (j + 0.5) / kN;
        const Vec3d m{sin_t * std::cos(phi), sin_t * std::sin(phi), cos_t};
        const Vec3d p = Vec3d{0, 0, h} + m * double(rho);
        if (dot(m, -p) <= 0) continue;  // not seen from the record's point (x = 0)
        const Vec3d d = p - Vec3d{x, 0, 0};
        const double d2 = dot(d, d);
        sum += d.z * -dot(m, d) / (d2 * d2);
      }
    }
    return sum * (4 * kPi * rho * rho / (kN * kN)) / kPi;
  };
  const double step = 0.05, f0 = fixed_e(0);
  const double fixed_hessian = (fixed_e(step) - 2 * f0 + fixed_e(-step)) / (step * step) / f0;
  const double want = 0.99 * fixed_hessian;  // and 1% geometric: the same sphere, times its E
  Sampler s(11, 0, 0, 0);
  HemisphereSettings hs = dense();
  hs.divisions = 65536;
  CacheSettings cs = settings(CacheGuards{true, false, false, true, false, false});
  const auto r = sample_hemisphere({0, 0, 0}, kUp, 0, 1, hs, cs, s, trace);
  ASSERT_TRUE(r.ok);
  EXPECT_NEAR(r.record.value.g, rho * rho / (h * h), 0.02 * rho * rho / (h * h));
  EXPECT_NEAR(r.hessian[0], want, 0.03 * std::fabs(want));
  EXPECT_NEAR(r.hessian[2], want, 0.03 * std::fabs(want));
  EXPECT_NEAR(r.hessian[1], 0, 0.03 * std::fabs(want));
  const float true_radius = std::sqrt(2.0f / 3.0f) * h;
  EXPECT_LT(r.radius_hessian, true_radius);
  EXPECT_NEAR(r.radius_hessian, std::sqrt(2 / std::fabs(want)), 0.02 * h);
  EXPECT_NEAR(r.record.radius, r.radius_hessian, 1e-4f);  // within the limits: as computed
}

// Under a uniformly bright ceiling (an infinite parallel plane) and inside a uniformly
// bright sphere the irradiance does not change with position: no curvature, no limit
// on the radius from the Hessian, while the harmonic rule still shrinks it to the
// ceiling's distance.
TEST(HemisphereSampler, HessianVanishesWhereIrradianceIsConstant) {
  auto ceiling = [](const Vec3f& dir, SampleHit& hit) {
    hit.distance = 1 / std::max(dir.z, 1e-6f);
    hit.normal = {0, 0, -1};
    return Rgb(1.0f);
  };
  auto sphere = [](const Vec3f& dir, SampleHit& hit) {
    hit.distance = 1;
    hit.normal = -dir;
    return Rgb(1.0f);
  };
  for (const bool is_sphere : {false, true}) {
    Sampler s(13, 0, 0, 0);
    CacheSettings cs = settings(CacheGuards{true, false, false, true, false, false});
    const auto r = is_sphere ? sample_hemisphere({0, 0, 0}, kUp, 0, 1, dense(), cs, s, sphere)
                             : sample_hemisphere({0, 0, 0}, kUp, 0, 1, dense(), cs, s, ceiling);
    ASSERT_TRUE(r.ok);
    // -4/h^2 per sample on average for the sphere's and the ceiling's own terms: their
    // sum must cancel to well below that.
    EXPECT_LT(std::fabs(r.hessian[0]), 0.1f) << (is_sphere ? "sphere" : "ceiling");
    EXPECT_LT(std::fabs(r.hessian[1]), 0.1f);
    EXPECT_LT(std::fabs(r.hessian[2]), 0.1f);
    EXPECT_GT(r.radius_hessian, 4.0f);
    cs.model = RecordModel::ward;
    Sampler s2(13, 0, 0, 0);
    const auto harmonic = is_sphere ? sample_hemisphere({0, 0, 0}, kUp, 0, 1, dense(), cs, s2, sphere)
                                    : sample_hemisphere({0, 0, 0}, kUp, 0, 1, dense(), cs, s2, ceiling);
    // Harmonic mean of the distances: 1 inside the sphere, 1 / mean(cos theta) = 1.5
    // under the ceiling (cosine-weighted samples).
    EXPECT_NEAR(harmonic.record.radius, is_sphere ? 1.0f : 1.5f, 0.01f);
  }
}

}  // namespace
}  // namespace rod
