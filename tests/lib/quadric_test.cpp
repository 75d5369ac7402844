// Exact quadric intersections against hand-computed distances and normals.
#include <gtest/gtest.h>

#include "rod/accel/quadric.h"
#include "rod/scene/scene.h"
#include "scene_builder.h"

namespace rod {
namespace {

TEST(Quadric, SphereHitFromOutsideAndInside) {
  const Quadric s = make_sphere({0, 0, 0}, 2, false);
  EXPECT_DOUBLE_EQ(intersect_quadric(s, {0, 0, -5}, {0, 0, 1}, 0, 1e30), 3.0);
  EXPECT_DOUBLE_EQ(intersect_quadric(s, {0, 0, 0}, {0, 0, 1}, 0, 1e30), 2.0);
  EXPECT_LT(intersect_quadric(s, {0, 3, -5}, {0, 0, 1}, 0, 1e30), 0);
  EXPECT_LT(intersect_quadric(s, {0, 0, -5}, {0, 0, 1}, 0, 2.9), 0);  // beyond tfar
  const Vec3d n = quadric_normal(s, {0, 0, -2});
  EXPECT_NEAR(n.z, -1, 1e-12);
  const Quadric b = make_sphere({0, 0, 0}, 2, true);  // bubble: normal inward
  EXPECT_NEAR(quadric_normal(b, {0, 0, -2}).z, 1, 1e-12);
}

TEST(Quadric, CylinderAndConeHitTheirSidesOnly) {
  const Quadric cyl = make_cone({0, 0, 0}, {0, 0, 2}, 1, 1, false);
  EXPECT_NEAR(intersect_quadric(cyl, {-3, 0, 1}, {1, 0, 0}, 0, 1e30), 2.0, 1e-12);
  EXPECT_LT(intersect_quadric(cyl, {-3, 0, 2.5}, {1, 0, 0}, 0, 1e30), 0);  // above the top
  EXPECT_LT(intersect_quadric(cyl, {0, 0, -3}, {0, 0, 1}, 0, 1e30), 0);    // open ends
  EXPECT_NEAR(quadric_normal(cyl, {-1, 0, 1}).x, -1, 1e-12);
  // Cone from radius 1 at z=0 to 0.5 at z=1: at z = 0.5 the radius is 0.75.
  const Quadric cone = make_cone({0, 0, 0}, {0, 0, 1}, 1, 0.5, false);
  EXPECT_NEAR(intersect_quadric(cone, {-3, 0, 0.5}, {1, 0, 0}, 0, 1e30), 3 - 0.75, 1e-12);
  // The outward normal tilts up by atan(0.5) on a cone narrowing upwards.
  const Vec3d n = quadric_normal(cone, {0.75, 0, 0.5});
  EXPECT_NEAR(n.z / n.x, 0.5, 1e-12);
  // The mirror-image nappe of the double cone is not part of the surface.
  const Quadric tip = make_cone({0, 0, 0}, {0, 0, 1}, 0, 1, false);
  EXPECT_LT(intersect_quadric(tip, {-3, 0, -0.5}, {1, 0, 0}, 0, 1e30), 0);
}

TEST(Quadric, RingIsAnnulus) {
  const Quadric r = make_ring({0, 0, 1}, {0, 0, 1}, 0.5, 1.0);
  EXPECT_NEAR(intersect_quadric(r, {0.75, 0, 0}, {0, 0, 1}, 0, 1e30), 1.0, 1e-12);
  EXPECT_LT(intersect_quadric(r, {0.25, 0, 0}, {0, 0, 1}, 0, 1e30), 0);  // the hole
  EXPECT_LT(intersect_quadric(r, {1.25, 0, 0}, {0, 0, 1}, 0, 1e30), 0);
}

TEST(Quadric, BoundsContainSurface) {
  const Quadric c = make_cone({1, 2, 3}, {2, 3, 5}, 0.5, 0.25, false);
  Vec3d lo, hi;
  quadric_bounds(c, lo, hi);
  // Points on the rim circles lie inside the box.
  const Frame f = Frame::from_normal(Vec3f(c.axis));
  for (int k = 0; k < 64; ++k) {
    const double a = 2 * kPiD * k / 64;
    const Vec3d off = Vec3d(f.s) * std::cos(a) + Vec3d(f.t) * std::sin(a);
    for (const Vec3d p : {c.p0 + off * c.r0, c.p1 + off * c.r1}) {
      for (int i = 0; i < 3; ++i) {
        EXPECT_GE(p[i], lo[i] - 1e-6);
        EXPECT_LE(p[i], hi[i] + 1e-6);
      }
    }
  }
}

// Through Embree: the nearest of several quadrics and triangles is returned.
TEST(Quadric, EmbreeSceneReturnsNearestAmongQuadricsAndTriangles) {
  test::SceneWriter w;
  const int m = w.add(-1, "plastic", "grey", {0.5, 0.5, 0.5, 0, 0});
  w.add(m, "sphere", "ball", {0, 5, 0, 1});
  w.add(m, "cylinder", "post", {0, 3, -1, 0, 3, 1, 0.5});
  w.add(m, "polygon", "wall", {-5, 8, -5, 5, 8, -5, 5, 8, 5, -5, 8, 5});
  w.add(m, "ring", "washer", {0, 2, 0, 0, -1, 0, 0.1, 0.2});
  auto scene = Scene::build(w.description);
  ASSERT_TRUE(scene) << scene.error().message;
  SurfaceHit hit;
  ASSERT_TRUE((*scene)->intersect(Ray{{0, 0, 0}, {0, 1, 0}}, hit));
  EXPECT_NEAR(hit.t, 2.5, 1e-5);  // the cylinder, through the ring's hole
  EXPECT_EQ(hit.object, 2u);
  ASSERT_TRUE((*scene)->intersect(Ray{{0.15f, 0, 0}, {0, 1, 0}}, hit));
  EXPECT_NEAR(hit.t, 2.0, 1e-5);  // the ring
  ASSERT_TRUE((*scene)->intersect(Ray{{0, 0, 0.8f}, {0, 1, 0}}, hit));
  EXPECT_NEAR(hit.t, 2.5, 1e-5);  // above the ring, still the cylinder (z = 0.8 < 1)
  ASSERT_TRUE((*scene)->intersect(Ray{{3, 0, 0}, {0, 1, 0}}, hit));
  EXPECT_NEAR(hit.t, 8.0, 1e-5);
  EXPECT_NEAR(hit.normal.y, -1.0, 1e-6);  // wall vertices counter-clockwise seen from -y
  EXPECT_FALSE((*scene)->occluded(Ray{{3, 0, 0}, {0, 1, 0}, 0, 7.9f}));
  EXPECT_TRUE((*scene)->occluded(Ray{{3, 0, 0}, {0, 1, 0}, 0, 8.1f}));
}

}  // namespace
}  // namespace rod
