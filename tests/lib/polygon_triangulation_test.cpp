// Polygon triangulation: the triangles cover exactly the polygon's area.
#include <gtest/gtest.h>

#include <cmath>

#include "rod/scene/polygon_triangulation.h"

namespace rod {
namespace {

double triangle_area_sum(const std::vector<Vec3d>& v, const PolygonTriangles& t) {
  double sum = 0;
  for (const auto& tri : t.triangles) {
    const Vec3d c = cross(v[tri[1]] - v[tri[0]], v[tri[2]] - v[tri[0]]);
    sum += 0.5 * length(c);
    EXPECT_GT(dot(c, t.normal), 0) << "triangle orientation follows the polygon's";
  }
  return sum;
}

/// Shoelace area of a planar polygon in the z = 0 plane.
double shoelace(const std::vector<Vec3d>& v) {
  double a = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const auto& p = v[i];
    const auto& q = v[(i + 1) % v.size()];
    a += p.x * q.y - q.x * p.y;
  }
  return 0.5 * std::fabs(a);
}

TEST(PolygonTriangulation, ConvexQuadNormalFollowsRightHandRule) {
  const std::vector<Vec3d> v = {{0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {0, 1, 0}};
  const auto t = triangulate_polygon(v);
  ASSERT_EQ(t.triangles.size(), 2u);
  EXPECT_NEAR(t.normal.z, 1, 1e-12);
  EXPECT_NEAR(triangle_area_sum(v, t), 2, 1e-12);
}

TEST(PolygonTriangulation, NonConvexLShape) {
  const std::vector<Vec3d> v = {{0, 0, 0}, {3, 0, 0}, {3, 1, 0}, {1, 1, 0}, {1, 3, 0}, {0, 3, 0}};
  const auto t = triangulate_polygon(v);
  EXPECT_EQ(t.triangles.size(), 4u);
  EXPECT_NEAR(triangle_area_sum(v, t), shoelace(v), 1e-12);
}

// A square with a square hole cut in through a seam: the outer ring, a bridge to the
// hole, the hole in the opposite direction, and back along the same bridge (as Radiance
// scenes write windows in walls).
TEST(PolygonTriangulation, HoleThroughSeam) {
  const std::vector<Vec3d> v = {{0, 0, 0}, {4, 0, 0}, {4, 4, 0}, {0, 4, 0}, {0, 0, 0},
                                {1, 1, 0}, {1, 3, 0}, {3, 3, 0}, {3, 1, 0}, {1, 1, 0}};
  const auto t = triangulate_polygon(v);
  EXPECT_EQ(t.forced_ears, 0);
  EXPECT_NEAR(triangle_area_sum(v, t), 16 - 4, 1e-9);
}

TEST(PolygonTriangulation, TiltedStarPolygonKeepsArea) {
  // A 5-pointed star (non-convex, 10 vertices), rotated out of the xy plane.
  std::vector<Vec3d> flat, tilted;
  for (int k = 0; k < 10; ++k) {
    const double a = kPiD / 2 + k * kPiD / 5;
    const double r = k % 2 == 0 ? 1.0 : 0.4;
    flat.push_back({r * std::cos(a), r * std::sin(a), 0});
  }
  const double c = std::cos(0.7), s = std::sin(0.7);
  for (const auto& p : flat) tilted.push_back({p.x, c * p.y - s * p.z + 5, s * p.y + c * p.z - 2});
  const auto t = triangulate_polygon(tilted);
  EXPECT_EQ(t.triangles.size(), 8u);
  EXPECT_NEAR(triangle_area_sum(tilted, t), shoelace(flat), 1e-9);
  EXPECT_NEAR(t.area, shoelace(flat), 1e-9);
}

TEST(PolygonTriangulation, DegenerateIsEmpty) {
  EXPECT_TRUE(triangulate_polygon(std::vector<Vec3d>{{0, 0, 0}, {1, 1, 1}, {2, 2, 2}}).triangles.empty());
  EXPECT_TRUE(triangulate_polygon(std::vector<Vec3d>{{0, 0, 0}, {1, 0, 0}}).triangles.empty());
}

}  // namespace
}  // namespace rod
