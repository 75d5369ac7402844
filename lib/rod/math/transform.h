#pragma once
/// Affine transforms in double precision, as Radiance's xf()/xform build them:
/// translations, rotations about the axes in degrees, uniform scale and mirrors.
#include <array>

#include "rod/math/vec.h"

namespace rod {

class Transform {
 public:
  /// Identity.
  Transform() = default;

  static Transform translate(const Vec3d& t);
  static Transform rotate_x(double deg);
  static Transform rotate_y(double deg);
  static Transform rotate_z(double deg);
  static Transform scale(double s);
  /// Mirror about the plane through the origin normal to axis 0 (x), 1 (y) or 2 (z).
  static Transform mirror(int axis);

  /// `then(b)` applies *this first and b second (Radiance's order: transforms apply
  /// in the order they are written).
  Transform then(const Transform& b) const;

  Vec3d point(const Vec3d& p) const;
  Vec3d vector(const Vec3d& v) const;
  /// Transforms a normal by the inverse transpose (the mirror image under a mirror), not
  /// normalised.
  Vec3d normal(const Vec3d& n) const;
  /// The inverse transform (the linear part must be invertible).
  Transform inverse() const;
  /// The uniform scale factor (cube root of |det|): radii scale by it.
  double scale_factor() const;
  /// True when the transform mirrors (det < 0): surfaces flip orientation.
  bool mirrors() const;
  bool is_identity() const;

  /// Row-major 3x4: m[r][c], last column the translation.
  std::array<std::array<double, 4>, 3> m{{{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}}};
};

}  // namespace rod
