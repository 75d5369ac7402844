#pragma once
/// Exact quadric surfaces of Radiance (sphere/bubble, cone/cup, cylinder/tube, ring),
/// intersected analytically in double precision: no tessellation.
#include <cstdint>

#include "rod/math/vec.h"

namespace rod {

struct Quadric {
  enum class Kind : std::uint8_t { sphere, cone, ring };
  Kind kind = Kind::sphere;
  /// Normal points inward: bubble, cup, tube (Radiance's inside-out variants).
  bool inward = false;
  Vec3d p0;       ///< sphere: centre; cone: base centre; ring: centre
  Vec3d p1;       ///< cone: top centre
  Vec3d axis;     ///< cone: unit p1 - p0; ring: unit normal
  double length = 0;  ///< cone: |p1 - p0|
  double r0 = 0;  ///< sphere: radius; cone: radius at p0; ring: inner radius
  double r1 = 0;  ///< cone: radius at p1; ring: outer radius
  std::uint32_t material = 0;
  std::int32_t light = -1;
  std::uint32_t object = 0;
};

/// Makes a cone (cylinder when r0 == r1) from its end points; length must be > 0.
Quadric make_cone(const Vec3d& p0, const Vec3d& p1, double r0, double r1, bool inward);
Quadric make_sphere(const Vec3d& centre, double radius, bool inward);
Quadric make_ring(const Vec3d& centre, const Vec3d& normal, double r_inner, double r_outer);

/// Nearest intersection distance in (tnear, tfar) or a negative value when none.
double intersect_quadric(const Quadric& q, const Vec3d& org, const Vec3d& dir, double tnear,
                         double tfar);

/// Unit front-side normal at a point on the surface.
Vec3d quadric_normal(const Quadric& q, const Vec3d& p);

/// Axis-aligned bounds.
void quadric_bounds(const Quadric& q, Vec3d& lo, Vec3d& hi);

}  // namespace rod
