#include "rod/math/transform.h"

#include <cmath>

namespace rod {
namespace {

Transform rotation(int axis, double deg) {
  const double a = deg * kPiD / 180.0;
  const double c = std::cos(a), s = std::sin(a);
  Transform t;
  const int i = (axis + 1) % 3, j = (axis + 2) % 3;
  t.m[i][i] = c;
  t.m[i][j] = -s;
  t.m[j][i] = s;
  t.m[j][j] = c;
  return t;
}

double determinant(const Transform& t) {
  const auto& m = t.m;
  return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
         m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
         m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

}  // namespace

Transform Transform::translate(const Vec3d& t) {
  Transform r;
  r.m[0][3] = t.x;
  r.m[1][3] = t.y;
  r.m[2][3] = t.z;
  return r;
}
Transform Transform::rotate_x(double deg) { return rotation(0, deg); }
Transform Transform::rotate_y(double deg) { return rotation(1, deg); }
Transform Transform::rotate_z(double deg) { return rotation(2, deg); }
Transform Transform::scale(double s) {
  Transform r;
  for (int i = 0; i < 3; ++i) r.m[i][i] = s;
  return r;
}
Transform Transform::mirror(int axis) {
  Transform r;
  r.m[axis][axis] = -1;
  return r;
}

Transform Transform::then(const Transform& b) const {
  Transform r;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 4; ++j) {
      double v = j == 3 ? b.m[i][3] : 0.0;
      for (int k = 0; k < 3; ++k) v += b.m[i][k] * m[k][j];
      r.m[i][j] = v;
    }
  }
  return r;
}

Vec3d Transform::point(const Vec3d& p) const {
  return vector(p) + Vec3d{m[0][3], m[1][3], m[2][3]};
}

Vec3d Transform::vector(const Vec3d& v) const {
  return {m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
          m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
          m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z};
}

namespace {

/// The cofactor matrix of the linear part: its inverse transpose times the determinant.
std::array<std::array<double, 3>, 3> cofactors(const Transform& t) {
  const auto& a = t.m;
  return {{{a[1][1] * a[2][2] - a[1][2] * a[2][1], a[1][2] * a[2][0] - a[1][0] * a[2][2],
            a[1][0] * a[2][1] - a[1][1] * a[2][0]},
           {a[0][2] * a[2][1] - a[0][1] * a[2][2], a[0][0] * a[2][2] - a[0][2] * a[2][0],
            a[0][1] * a[2][0] - a[0][0] * a[2][1]},
           {a[0][1] * a[1][2] - a[0][2] * a[1][1], a[0][2] * a[1][0] - a[0][0] * a[1][2],
            a[0][0] * a[1][1] - a[0][1] * a[1][0]}}};
}

}  // namespace

Vec3d Transform::normal(const Vec3d& n) const {
  const auto c = cofactors(*this);
  const double inv_det = 1.0 / determinant(*this);
  return Vec3d{c[0][0] * n.x + c[0][1] * n.y + c[0][2] * n.z, c[1][0] * n.x + c[1][1] * n.y + c[1][2] * n.z,
               c[2][0] * n.x + c[2][1] * n.y + c[2][2] * n.z} * inv_det;
}

Transform Transform::inverse() const {
  const auto c = cofactors(*this);
  const double inv_det = 1.0 / determinant(*this);
  Transform r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r.m[std::size_t(i)][std::size_t(j)] = c[std::size_t(j)][std::size_t(i)] * inv_det;
  const Vec3d t = r.vector(Vec3d{m[0][3], m[1][3], m[2][3]});
  r.m[0][3] = -t.x;
  r.m[1][3] = -t.y;
  r.m[2][3] = -t.z;
  return r;
}

double Transform::scale_factor() const { return std::cbrt(std::fabs(determinant(*this))); }

bool Transform::mirrors() const { return determinant(*this) < 0; }

bool Transform::is_identity() const { return m == Transform{}.m; }

}  // namespace rod
