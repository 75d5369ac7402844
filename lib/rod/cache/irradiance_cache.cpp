#include "rod/cache/irradiance_cache.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>

namespace rod {

/// A cell of a loose octree (Ulrich 2000; Radiance's ambient tree is one too): a record
/// lives in the deepest cell that contains its position and whose size times kLoose is at
/// least its reach, so every record's disk lies inside its cell grown by kLoose of the
/// cell's size on each side. A lookup visits the cells whose grown box holds the point. (Growing by
/// the whole size, as Radiance does, puts a point in all 8 children's boxes near a
/// cell's centre; a quarter keeps it to about 1.5 per axis: see kLoose.)
///
/// A cell keeps, beside each record's index, what a lookup rejects most records by (its
/// level, position and squared reach), sorted by level: on the colonnade at -ab 8 a lookup
/// scanned ~350 records, 73 % of them of deeper levels, to use ~10, and lookups took two
/// thirds of the render's time. They are stored a block of kLanes at a time, each field
/// of a block contiguous, so that a lookup tests a block's distances in one pass that the
/// compiler vectorises (on the corner scene at -ab 8 a lookup scanned ~84 entries to use ~3).
struct IrradianceCache::Node {
  // GCC's and Clang's vector extension (on every target, SSE2's registers on x86-64):
  // with plain arrays GCC 12 does not vectorise the test.
  static constexpr int kLanes = 4;
  using Floats = float __attribute__((vector_size(sizeof(float) * kLanes)));
  using Ints = std::int32_t __attribute__((vector_size(sizeof(std::int32_t) * kLanes)));
  struct Block {
    Floats x, y, z;
    /// (a R)^2 when placed: the squared distance within which the record serves. Neighbour
    /// clamping may shrink R later, so it is an upper bound; the exact test follows. An
    /// empty lane has -1, which no distance is below.
    Floats reach2;
    /// An empty lane has the largest level, so that it sorts last.
    Ints level;
    std::array<std::uint32_t, kLanes> index;  ///< into m_records
  };
  std::array<std::int32_t, 8> child{-1, -1, -1, -1, -1, -1, -1, -1};
  std::vector<Block> blocks;
  std::uint32_t count = 0;

  /// Inserts an entry after every entry of its level or lower, before the deeper ones.
  void insert(const Vec3f& position, float reach2, std::int32_t level, std::uint32_t index);
  /// Calls visit(index) for every entry.
  template <class Visit>
  void for_each(Visit&& visit) const {
    for (std::uint32_t k = 0; k < count; ++k) visit(blocks[k / kLanes].index[k % kLanes]);
  }
};

void IrradianceCache::Node::insert(const Vec3f& position, float reach2, std::int32_t level,
                                   std::uint32_t index) {
  if (count % kLanes == 0) {
    Block empty{};
    empty.reach2 = Floats{} - 1.0f;
    empty.level = Ints{} + std::numeric_limits<std::int32_t>::max();
    blocks.push_back(empty);
  }
  // Shift the deeper entries up by one lane, from the end, and put the new one in the gap.
  std::uint32_t k = count++;
  for (; k > 0; --k) {
    const Block& from = blocks[(k - 1) / kLanes];
    const std::uint32_t f = (k - 1) % kLanes;
    if (from.level[f] <= level) break;
    Block& to = blocks[k / kLanes];
    const std::uint32_t t = k % kLanes;
    to.x[t] = from.x[f], to.y[t] = from.y[f], to.z[t] = from.z[f];
    to.reach2[t] = from.reach2[f], to.level[t] = from.level[f], to.index[t] = from.index[f];
  }
  Block& b = blocks[k / kLanes];
  const std::uint32_t l = k % kLanes;
  b.x[l] = position.x, b.y[l] = position.y, b.z[l] = position.z;
  b.reach2[l] = reach2, b.level[l] = level, b.index[l] = index;
}

namespace {

constexpr int kMaxDepth = 24;
// A cell's box grows by this fraction of its size. Smaller puts records in larger cells
// and makes a lookup visit fewer cells but scan more records; with the records packed and
// sorted by level, scanning is the cheaper part. Render seconds, 64 x 64 -ab 8 -aa .2,
// one thread, medians of 3 (0.125 / 0.25 / 0.5): colonnade 3.47 / 3.55 / 4.05, corridor
// 2.29 / 2.41 / 2.76, Cornell 2.75 / 2.83 / 3.06. 0.25: near the best everywhere.
constexpr float kLoose = 0.25f;

// ShardedSharedMutex's per-slot counters.
constexpr std::size_t kLeakTests = 0, kLeaks = 1, kContended = 2;
static_assert(kContended < ShardedSharedMutex::kCounters);

/// Normal bins: the cube map of the normal, 3 x 3 cells a face. A lookup accepts only
/// records within acos(1 - a^2) of its normal (16 degrees at -aa .2), so it visits only
/// the bins that can hold such normals: on curved geometry (a colonnade's columns) the
/// records within reach of a point were thousands, almost all facing elsewhere.
constexpr int kFaceCells = 3;

std::uint32_t normal_bin(const Vec3f& n) {
  const float ax = std::fabs(n.x), ay = std::fabs(n.y), az = std::fabs(n.z);
  int face;
  float major, u, v;
  if (ax >= ay && ax >= az) {
    face = n.x >= 0 ? 0 : 1, major = ax, u = n.y, v = n.z;
  } else if (ay >= az) {
    face = n.y >= 0 ? 2 : 3, major = ay, u = n.x, v = n.z;
  } else {
    face = n.z >= 0 ? 4 : 5, major = az, u = n.x, v = n.y;
  }
  if (!(major > 0)) return 0;  // not a unit normal: any bin is as good
  auto cell = [](float c) { return std::clamp(int((c + 1) * 0.5f * kFaceCells), 0, kFaceCells - 1); };
  return std::uint32_t((face * kFaceCells + cell(u / major)) * kFaceCells + cell(v / major));
}

/// The lowest corner of child `o` (bit 0: +x, bit 1: +y, bit 2: +z) of the cell at
/// `corner` whose children have side `half`.
Vec3f child_corner(const Vec3f& corner, float half, int o) {
  return {corner.x + ((o & 1) ? half : 0), corner.y + ((o & 2) ? half : 0), corner.z + ((o & 4) ? half : 0)};
}

/// A cell's loose box: the cell at `corner` of side `size`, grown by kLoose of its size
/// on every side. Every record in the cell has its whole reach inside it.
struct LooseBox {
  Vec3f lo, hi;
};

LooseBox loose_box(const Vec3f& corner, float size, float loose = kLoose) {
  const float g = loose * size;
  return {corner - Vec3f{g, g, g}, corner + Vec3f{size + g, size + g, size + g}};
}

/// A cell on a traversal's stack: its node, lowest corner and side.
struct Cell {
  std::uint32_t node;
  Vec3f corner;
  float size;
};

/// Calls visit(child, its loose box) for each existing child of `cell`; `loose`: how far
/// the box grows (kLoose, or more for reaches scaled up).
template <class Nodes, class Visit>
void for_each_child(const Nodes& nodes, const Cell& cell, Visit&& visit, float loose = kLoose) {
  const float half = cell.size * 0.5f;
  for (int o = 0; o < 8; ++o) {
    const std::int32_t c = nodes[cell.node].child[std::size_t(o)];
    if (c < 0) continue;
    const Vec3f corner = child_corner(cell.corner, half, o);
    visit(Cell{std::uint32_t(c), corner, half}, loose_box(corner, half, loose));
  }
}

/// Index of the 22.5-degree azimuth sector of `d` in the record's tangent frame.
int sector_of(const IrradianceRecord& r, const Vec3f& d) {
  const Frame f = Frame::from_normal(r.normal);
  float phi = std::atan2(dot(d, f.t), dot(d, f.s));
  if (phi < 0) phi += 2 * kPi;
  return std::min(15, int(phi * (16 / (2 * kPi))));
}

}  // namespace

void set_radius_limits(CacheSettings& s, float scene_size, int ar) {
  // ambient.c, setambres(): minarad = cusize / ar, maxarad = 64 minarad capped at
  // 0.2 cusize; with no -ar the maximum alone applies.
  if (ar <= 0) {
    s.min_radius = 0;
    s.max_radius = 0.2f * scene_size;
  } else {
    s.min_radius = scene_size / float(ar);
    s.max_radius = std::min(64 * s.min_radius, 0.2f * scene_size);
  }
  if (s.min_radius <= 1e-6f) s.min_radius = 1e-5f;
  if (s.max_radius <= s.min_radius) s.max_radius = 64 * s.min_radius;
}

IrradianceCache::IrradianceCache(const Vec3f& lo, const Vec3f& hi, const CacheSettings& settings,
                                 const IrradianceCache* parent)
    : m_settings(settings), m_parent(parent) {
  const Vec3f extent = hi - lo;
  m_size = std::max({extent.x, extent.y, extent.z, 1e-3f}) * 1.01f;
  const Vec3f centre = (lo + hi) * 0.5f;
  m_origin = centre - Vec3f{m_size * 0.5f, m_size * 0.5f, m_size * 0.5f};
  // Each bin's centre direction and how far its directions reach from it (the largest
  // angle to a corner of its cell); a bin is visited when its cone meets the lookup's.
  static_assert(kNormalBins == 6 * kFaceCells * kFaceCells);
  const float tolerance = std::acos(std::clamp(1 - settings.accuracy * settings.accuracy, -1.0f, 1.0f));
  for (std::uint32_t b = 0; b < kNormalBins; ++b) {
    const int face = int(b) / (kFaceCells * kFaceCells);
    const int cu = int(b) / kFaceCells % kFaceCells, cv = int(b) % kFaceCells;
    auto direction = [&](float u, float v) {
      const float sign = face % 2 == 0 ? 1.0f : -1.0f;
      Vec3f d = face < 2 ? Vec3f{sign, u, v} : (face < 4 ? Vec3f{u, sign, v} : Vec3f{u, v, sign});
      return normalize(d);
    };
    auto edge = [](int c, int corner) { return -1 + 2 * float(c + corner) / kFaceCells; };
    const Vec3f centre = direction(-1 + (2 * float(cu) + 1) / kFaceCells, -1 + (2 * float(cv) + 1) / kFaceCells);
    float spread = 0;
    for (int corner = 0; corner < 4; ++corner) {
      const Vec3f c = direction(edge(cu, corner & 1), edge(cv, corner >> 1));
      spread = std::max(spread, std::acos(std::clamp(dot(c, centre), -1.0f, 1.0f)));
    }
    m_bin_centre[b] = centre;
    const float reach = tolerance + spread + 1e-3f;  // a margin for rounding
    m_bin_cos[b] = reach >= kPi ? -2.0f : std::cos(reach);
    m_bin_spread_cos[b] = std::cos(spread + 1e-3f);
    m_bin_spread_sin[b] = std::sin(spread + 1e-3f);
    m_trees[b].emplace_back();
  }
}

IrradianceCache::~IrradianceCache() = default;

void IrradianceCache::place(std::uint32_t index) {
  const IrradianceRecord& r = m_records[index];
  std::vector<Node>& nodes = m_trees[normal_bin(r.normal)];
  const float want = reach(r);
  std::uint32_t node = 0;
  Vec3f corner = m_origin;
  float size = m_size;
  for (int depth = 0; depth < kMaxDepth; ++depth) {
    const float half = size * 0.5f;
    if (half * kLoose < want) break;
    int octant = 0;
    Vec3f next = corner;
    for (int a = 0; a < 3; ++a) {
      const float c = a == 0 ? r.position.x : (a == 1 ? r.position.y : r.position.z);
      const float mid = (a == 0 ? corner.x : (a == 1 ? corner.y : corner.z)) + half;
      if (c >= mid) {
        octant |= 1 << a;
        (a == 0 ? next.x : (a == 1 ? next.y : next.z)) += half;
      }
    }
    // A position outside the root cube stays at the root, which every lookup visits.
    if (depth == 0) {
      const Vec3f rel = r.position - m_origin;
      if (rel.x < 0 || rel.y < 0 || rel.z < 0 || rel.x > m_size || rel.y > m_size || rel.z > m_size)
        break;
    }
    if (nodes[node].child[std::size_t(octant)] < 0) {
      nodes[node].child[std::size_t(octant)] = std::int32_t(nodes.size());
      nodes.emplace_back();
    }
    node = std::uint32_t(nodes[node].child[std::size_t(octant)]);
    corner = next;
    size = half;
  }
  // Entries stay sorted by level, in insertion order within a level: a lookup stops after
  // the first block that ends above its level (most entries, at -ab 8 on the colonnade).
  const float reach_r = reach(r);
  nodes[node].insert(r.position, reach_r * reach_r, r.level, index);
}

void IrradianceCache::gather(const Vec3f& p, const Vec3f& n, int level,
                             const SegmentBlocked& blocked, float reach_scale, float ray_weight,
                             Sums& sums) const {
  // ambient.c, sumambient: a record of the lookup's level made for rays of lower weight
  // (with fewer divisions) does not serve this one.
  const float min_weight = 0.9f * ray_weight;
  const float a = m_settings.accuracy;
  // A record's reach scaled by s lies within its cell grown by s kLoose: visiting those
  // boxes finds every record that can serve.
  const float s = std::max(1.0f, reach_scale), s2 = s * s, loose = kLoose * s;
  const float behind_tolerance = m_settings.min_radius * a;
  // The hessian model accepts as Radiance 5's sumambient() does: the normals within 10
  // degrees plus -aa radians, an angle that opens towards 90 degrees for rays that matter
  // little (weight under 0.6), and separately the distance within -aa record radii; the
  // weight is the product of the two hat functions. The ward model sums the two terms
  // (Ward 1988) within a fixed angle.
  const bool separate = m_settings.model == RecordModel::hessian;
  float max_angle = 0, cos_max = 0, sin_max = 0;
  if (separate) {
    const float w = ray_weight > 0 ? ray_weight : 1.0f;
    max_angle = 10 * kPi / 180 + a;
    if (w < 0.6f) max_angle = (max_angle - kPi / 2) * std::pow(w, 0.13f) + kPi / 2;
    // The test measures the angle as sqrt(2 - 2 cos) = 2 sin(angle / 2), a little under
    // the angle: the bins must reach the angle it lets through (and normals facing).
    const float widest = std::min(kPi / 2, 2 * std::asin(std::min(1.0f, max_angle / 2)));
    cos_max = std::cos(widest);
    sin_max = std::sin(widest);
  }
  // Slots left uninitialised, each cell constructed in place when pushed: zeroing the
  // 4 kB of a Cell array (its corners have default values) was a tenth of a lookup's time.
  // Cell is trivially destructible: nothing to destroy when popped.
  union Slot {
    Slot() {}
    Cell cell;
  };
  Slot stack[8 * kMaxDepth + 8];
  for (std::uint32_t bin = 0; bin < kNormalBins; ++bin) {
    if (separate) {
      // cos(widest + spread): the bin's cone grown by the lookup's angle. Both angles are
      // at most 90 and 55 degrees (a whole cube face), so the sum stays under 180, where
      // the cosine still falls with the angle.
      if (dot(n, m_bin_centre[bin]) < cos_max * m_bin_spread_cos[bin] - sin_max * m_bin_spread_sin[bin]) continue;
    } else if (dot(n, m_bin_centre[bin]) < m_bin_cos[bin]) {
      continue;
    }
    const std::vector<Node>& nodes = m_trees[bin];
    int top = 0;
    std::construct_at(&stack[top++].cell, Cell{0, m_origin, m_size});
    while (top > 0) {
      const Cell it = stack[--top].cell;
      for (const Node::Block& b : nodes[it.node].blocks) {
        // Cheap rejections first, a block at a time: outside the reach a * R_i, or deeper.
        const Node::Floats dx = p.x - b.x, dy = p.y - b.y, dz = p.z - b.z;
        const Node::Floats d2 = dx * dx + dy * dy + dz * dz;
        const Node::Ints near = (d2 < b.reach2 * s2) & (b.level <= level);
        bool any = false;
        for (int l = 0; l < Node::kLanes; ++l) any |= near[l] != 0;
        for (int l = 0; any && l < Node::kLanes; ++l) {
          if (!near[l]) continue;
          const IrradianceRecord& r = m_records[b.index[l]];
          if (r.level == level && r.weight < min_weight) continue;
          const Vec3f d = p - r.position;
          const float cos_n = dot(r.normal, n);
          float w = 0;  // the record's weight in the sum
          if (separate) {
            if (cos_n <= 0) continue;
            // Radians as sumambient() approximates them; cos_n may round above 1.
            const float angle = std::sqrt(std::max(0.0f, 2 - 2 * cos_n));
            if (angle >= max_angle) continue;
            if (m_settings.guards.behind && dot(d, (r.normal + n) * 0.5f) < -behind_tolerance) continue;
            const float distance = std::sqrt(d2[l]) / (r.radius * s);
            if (distance >= a) continue;
            w = (1 - angle / max_angle) * (1 - distance / a);
          } else {
            if (cos_n <= 1 - a * a) continue;  // sqrt(1 - cos) >= a
            if (m_settings.guards.behind && dot(d, (r.normal + n) * 0.5f) < -behind_tolerance) continue;
            // Ward 1988: error = |x - x_i| / R_i + sqrt(1 - n . n_i); used below -aa.
            const float error = std::sqrt(d2[l]) / (r.radius * s) + std::sqrt(std::max(0.0f, 1 - cos_n));
            if (error >= a) continue;
            // Weight 1/e - 1/a falls to zero at the edge of a record's reach, so records
            // fade in and out instead of switching (Křivánek & Gautron 2009, eq. 2.9).
            w = 1 / std::max(error, 1e-4f) - 1 / a;
          }
          if (m_settings.guards.leak && r.corral != 0 && blocked &&
              (r.corral >> sector_of(r, d) & 1u) && leaks(p, n, r, std::sqrt(d2[l]), blocked, level == 0))
            continue;
          float f = 1 + dot(r.trans_gradient, d) + dot(r.rot_gradient, cross(r.normal, n));
          f = std::clamp(f, 0.05f, 20.0f);  // ambient.c's extambient() limits
          sums.value += r.value * (f * w);
          sums.weight += w;
        }
        if (b.level[Node::kLanes - 1] > level) break;  // sorted by level
      }
      for_each_child(nodes, it, [&](const Cell& child, const LooseBox& box) {
        if (p.x < box.lo.x || p.x > box.hi.x || p.y < box.lo.y || p.y > box.hi.y ||
            p.z < box.lo.z || p.z > box.hi.z)
          return;
        std::construct_at(&stack[top++].cell, child);
      }, loose);
    }
  }
}

bool IrradianceCache::leaks(const Vec3f& p, const Vec3f& n, const IrradianceRecord& r,
                            float distance, const SegmentBlocked& blocked, bool raised) const {
  // Test rays between the points, each lifted off its surface at both ends: one just off
  // it (5 % of the record's reach), for a wall that rises from the surface between them;
  // with `raised`, one at 20 degrees of their distance, tan 20 = 0.364, for an occluder
  // that stands off the surface. Radiance's plugaleak() aims its one ray from the shading
  // point to 20 degrees above the record, which passes under an occluder beside the
  // shading point: a point 5 mm inside a 2 cm slot behind a chest's front face took a
  // record from the open wall 14 cm away, at twice the slot's irradiance (the corner
  // scene; bench/README.md). The gather asks for the raised ray at level 0 only, where a
  // lookup's value is a pixel's: at every level it cut the corner's error by 7 % more
  // (0.00088 against 0.00095, 64 x 64) for 17 % more time (the test rays outnumbered the
  // lookups).
  const float low = 0.05f * r.radius * m_settings.accuracy;
  const float high = 0.364f * distance;
  m_mutex.counter(kLeakTests).fetch_add(1, std::memory_order_relaxed);
  bool blocked_any = blocked(p + n * low, r.position + r.normal * low);
  if (!blocked_any && raised && high > low) {
    m_mutex.counter(kLeakTests).fetch_add(1, std::memory_order_relaxed);
    blocked_any = blocked(p + n * high, r.position + r.normal * high);
  }
  if (blocked_any) m_mutex.counter(kLeaks).fetch_add(1, std::memory_order_relaxed);
  return blocked_any;
}

void IrradianceCache::note_contended() const {
  m_mutex.counter(kContended).fetch_add(1, std::memory_order_relaxed);
}

bool IrradianceCache::lookup(const Vec3f& p, const Vec3f& n, int level,
                             const SegmentBlocked& blocked, Rgb& value, float reach_scale,
                             float ray_weight) const {
  Sums sums;
  if (m_parent) {
    if (m_parent->m_mutex.lock_shared()) note_contended();
    m_parent->gather(p, n, level, blocked, reach_scale, ray_weight, sums);
    m_parent->m_mutex.unlock_shared();
  }
  if (m_mutex.lock_shared()) note_contended();
  gather(p, n, level, blocked, reach_scale, ray_weight, sums);
  m_mutex.unlock_shared();
  if (!(sums.weight > 1e-6f)) return false;
  value = sums.value / sums.weight;
  return true;
}

void IrradianceCache::clamp_neighbours(IrradianceRecord& rec, std::uint32_t self,
                                       bool modify_others) {
  // Records near `rec`: every record whose reach plus rec's reach exceeds their distance
  // lies in a cell whose loose box meets the ball (rec.position, reach(rec)).
  const float a = m_settings.accuracy;
  auto visit = [&](const IrradianceCache& cache, bool writable) {
    const float ball = reach(rec);
    for (const std::vector<Node>& nodes : cache.m_trees) {
      std::vector<Cell> stack{{0, cache.m_origin, cache.m_size}};
      while (!stack.empty()) {
        const Cell it = stack.back();
        stack.pop_back();
        nodes[it.node].for_each([&](std::uint32_t index) {
          if (writable && index == self) return;
          const IrradianceRecord& other = cache.m_records[index];
          const float d = length(other.position - rec.position);
          if (d >= a * (rec.radius + other.radius)) return;
          rec.radius = std::min(rec.radius, other.radius + d);
          if (writable && modify_others) {
            IrradianceRecord& o = m_records[index];
            o.radius = std::min(o.radius, rec.radius + d);  // its entry's reach2 stays an upper bound
          }
        });
        for_each_child(nodes, it, [&](const Cell& child, const LooseBox& box) {
          const Vec3f q{std::clamp(rec.position.x, box.lo.x, box.hi.x),
                        std::clamp(rec.position.y, box.lo.y, box.hi.y),
                        std::clamp(rec.position.z, box.lo.z, box.hi.z)};
          if (!(length(q - rec.position) > ball)) stack.push_back(child);
        });
      }
    }
  };
  if (m_parent) {
    if (m_parent->m_mutex.lock_shared()) note_contended();
    visit(*m_parent, false);
    m_parent->m_mutex.unlock_shared();
  }
  visit(*this, true);
}

IrradianceRecord IrradianceCache::insert(IrradianceRecord record) {
  if (m_mutex.lock()) note_contended();
  const auto index = std::uint32_t(m_records.size());
  if (m_settings.guards.neighbour_clamp) clamp_neighbours(record, index, true);
  m_records.push_back(record);
  m_local.push_back(index);
  m_by_key.emplace(record_key(record), index);
  place(index);
  ++m_inserts;
  m_mutex.unlock();
  return record;
}

std::size_t IrradianceCache::insert_batch(std::span<const IrradianceRecord> records) {
  ExclusiveGuard lock(m_mutex);
  std::size_t added = 0;
  for (const IrradianceRecord& r : records) {
    const std::uint64_t key = record_key(r);
    const auto found = m_by_key.find(key);
    if (found != m_by_key.end() && same_record(m_records[found->second], r)) {
      ++m_duplicates;
      continue;
    }
    const auto index = std::uint32_t(m_records.size());
    m_records.push_back(r);
    m_by_key.emplace(key, index);
    place(index);
    ++m_inserts;
    ++added;
  }
  return added;
}

std::vector<IrradianceRecord> IrradianceCache::records_since(std::size_t cursor) const {
  SharedGuard lock(m_mutex);
  if (cursor >= m_records.size()) return {};
  return {m_records.begin() + std::ptrdiff_t(cursor), m_records.end()};
}

std::vector<IrradianceRecord> IrradianceCache::local_records_since(std::size_t cursor) const {
  SharedGuard lock(m_mutex);
  std::vector<IrradianceRecord> out;
  for (std::size_t k = cursor; k < m_local.size(); ++k) out.push_back(m_records[m_local[k]]);
  return out;
}

std::size_t IrradianceCache::local_size() const {
  SharedGuard lock(m_mutex);
  return m_local.size();
}

std::size_t IrradianceCache::size() const {
  SharedGuard lock(m_mutex);
  return m_records.size();
}

CacheCounters IrradianceCache::counters() const {
  SharedGuard lock(m_mutex);
  CacheCounters c;
  c.leak_tests = m_mutex.counter_total(kLeakTests);
  c.leaks_plugged = m_mutex.counter_total(kLeaks);
  c.contended = m_mutex.counter_total(kContended);
  c.inserts = m_inserts;
  c.duplicates = m_duplicates;
  return c;
}

}  // namespace rod
