#pragma once
/// Radiance polygons (any number of vertices, convex or not, holes cut in through a
/// seam of repeated vertices) split once into triangles.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "rod/math/vec.h"

namespace rod {

struct PolygonTriangles {
  /// Unit normal by Newell's method: vertices counter-clockwise seen from the front,
  /// as Radiance defines a polygon's orientation.
  Vec3d normal;
  double area = 0;
  /// Index triples into the polygon's vertices, each counter-clockwise about `normal`.
  std::vector<std::array<std::uint32_t, 3>> triangles;
  /// Ears that had to be cut without passing the ear test (self-intersecting input).
  int forced_ears = 0;
};

/// Ear clipping in the polygon's plane (Meisters' two-ears theorem; the ear test is
/// earcut's, which also accepts the weakly simple polygons that seams make). Returns an
/// empty triangle list for a degenerate polygon (zero area).
PolygonTriangles triangulate_polygon(std::span<const Vec3d> vertices);

}  // namespace rod
