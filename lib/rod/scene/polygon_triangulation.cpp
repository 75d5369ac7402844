#include "rod/scene/polygon_triangulation.h"

#include <cmath>

namespace rod {
namespace {

struct P2 {
  double x, y;
};

double orient(const P2& a, const P2& b, const P2& c) {
  return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}

bool same(const P2& a, const P2& b) { return a.x == b.x && a.y == b.y; }

bool inside_or_on(const P2& a, const P2& b, const P2& c, const P2& p) {
  return orient(a, b, p) >= 0 && orient(b, c, p) >= 0 && orient(c, a, p) >= 0;
}

}  // namespace

// Written by hand: no Debian-packaged library triangulates a 3-D polygon with seams
// (CGAL is far too heavy for this, earcut is not packaged for C++).
PolygonTriangles triangulate_polygon(std::span<const Vec3d> v) {
  PolygonTriangles result;
  const std::size_t n = v.size();
  if (n < 3) return result;
  Vec3d newell{};
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3d& a = v[i];
    const Vec3d& b = v[(i + 1) % n];
    newell.x += (a.y - b.y) * (a.z + b.z);
    newell.y += (a.z - b.z) * (a.x + b.x);
    newell.z += (a.x - b.x) * (a.y + b.y);
  }
  const double len = length(newell);
  double extent = 0;
  for (const auto& p : v) extent = std::max({extent, std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)});
  if (!(len > 1e-12 * std::max(1.0, extent * extent))) return result;
  result.normal = newell / len;
  result.area = 0.5 * len;
  if (n == 3) {
    result.triangles.push_back({0, 1, 2});
    return result;
  }
  // Project onto the plane of the two axes other than the normal's largest component,
  // keeping counter-clockwise order.
  const Vec3d an{std::fabs(result.normal.x), std::fabs(result.normal.y), std::fabs(result.normal.z)};
  const int drop = (an.x >= an.y && an.x >= an.z) ? 0 : (an.y >= an.z ? 1 : 2);
  const int ax = (drop + 1) % 3, ay = (drop + 2) % 3;
  const bool flip = result.normal[drop] < 0;
  std::vector<P2> pts(n);
  for (std::size_t i = 0; i < n; ++i) pts[i] = {v[i][ax], flip ? -v[i][ay] : v[i][ay]};

  std::vector<std::uint32_t> ring(n);
  for (std::size_t i = 0; i < n; ++i) ring[i] = std::uint32_t(i);
  std::size_t misses = 0, i = 0;
  while (ring.size() > 3) {
    const std::size_t m = ring.size();
    const std::uint32_t ia = ring[(i + m - 1) % m], ib = ring[i % m], ic = ring[(i + 1) % m];
    const P2 &a = pts[ia], &b = pts[ib], &c = pts[ic];
    bool ear = orient(a, b, c) > 0;
    for (std::size_t k = 0; ear && k < m; ++k) {
      const std::uint32_t ip = ring[k];
      if (ip == ia || ip == ib || ip == ic) continue;
      const P2& p = pts[ip];
      if (same(p, a) || same(p, b) || same(p, c)) continue;
      const P2& prev = pts[ring[(k + m - 1) % m]];
      const P2& next = pts[ring[(k + 1) % m]];
      if (inside_or_on(a, b, c, p) && orient(prev, p, next) <= 0) ear = false;
    }
    // After a full lap without an ear the polygon is not simple: cut one anyway so
    // that triangulation always ends (such input is garbage in, some area out).
    if (!ear && misses >= m) {
      ear = true;
      ++result.forced_ears;
    }
    if (ear) {
      if (orient(a, b, c) != 0) result.triangles.push_back({ia, ib, ic});
      const std::size_t j = i % m;
      ring.erase(ring.begin() + std::ptrdiff_t(j));
      misses = 0;
      i = j % (m - 1);
    } else {
      ++misses;
      i = (i + 1) % m;
    }
  }
  if (orient(pts[ring[0]], pts[ring[1]], pts[ring[2]]) != 0)
    result.triangles.push_back({ring[0], ring[1], ring[2]});
  return result;
}

}  // namespace rod
