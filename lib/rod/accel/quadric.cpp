#include "rod/accel/quadric.h"

#include <cmath>

namespace rod {
namespace {

/// Roots of a t^2 + b t + c = 0 in ascending order (numerically stable form,
/// Press et al., Numerical Recipes 5.6); false when there are none.
bool solve_quadratic(double a, double b, double c, double& t0, double& t1) {
  if (a == 0) {
    if (b == 0) return false;
    t0 = t1 = -c / b;
    return true;
  }
  const double disc = b * b - 4 * a * c;
  if (disc < 0) return false;
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  t0 = q / a;
  t1 = q != 0 ? c / q : t0;
  if (t0 > t1) std::swap(t0, t1);
  return true;
}

double sphere_hit(const Quadric& s, const Vec3d& org, const Vec3d& dir, double tnear,
                  double tfar) {
  const Vec3d oc = org - s.p0;
  double t0 = 0, t1 = 0;
  if (!solve_quadratic(dot(dir, dir), 2 * dot(oc, dir), dot(oc, oc) - s.r0 * s.r0, t0, t1))
    return -1;
  if (t0 > tnear && t0 < tfar) return t0;
  if (t1 > tnear && t1 < tfar) return t1;
  return -1;
}

double cone_hit(const Quadric& c, const Vec3d& org, const Vec3d& dir, double tnear,
                double tfar) {
  // Points x with h = (x - p0).a in [0, L] and |(x - p0) - h a| = r0 + k h.
  const double k = (c.r1 - c.r0) / c.length;
  const Vec3d q = org - c.p0;
  const double qa = dot(q, c.axis), da = dot(dir, c.axis);
  const Vec3d qr = q - c.axis * qa, dr = dir - c.axis * da;
  const double a = dot(dr, dr) - k * k * da * da;
  const double b = 2 * (dot(qr, dr) - k * da * (c.r0 + k * qa));
  const double cc = dot(qr, qr) - (c.r0 + k * qa) * (c.r0 + k * qa);
  double t0 = 0, t1 = 0;
  if (!solve_quadratic(a, b, cc, t0, t1)) return -1;
  for (double t : {t0, t1}) {
    if (t <= tnear || t >= tfar) continue;
    const double h = qa + t * da;
    // The double cone's other nappe lies where the radius would be negative.
    if (h >= 0 && h <= c.length && c.r0 + k * h >= 0) return t;
  }
  return -1;
}

double ring_hit(const Quadric& r, const Vec3d& org, const Vec3d& dir, double tnear,
                double tfar) {
  const double dn = dot(dir, r.axis);
  if (dn == 0) return -1;
  const double t = dot(r.p0 - org, r.axis) / dn;
  if (t <= tnear || t >= tfar) return -1;
  const double d2 = length_squared(org + dir * t - r.p0);
  return (d2 >= r.r0 * r.r0 && d2 <= r.r1 * r.r1) ? t : -1;
}

}  // namespace

Quadric make_cone(const Vec3d& p0, const Vec3d& p1, double r0, double r1, bool inward) {
  Quadric q;
  q.kind = Quadric::Kind::cone;
  q.inward = inward;
  q.p0 = p0;
  q.p1 = p1;
  q.length = length(p1 - p0);
  q.axis = (p1 - p0) / q.length;
  q.r0 = r0;
  q.r1 = r1;
  return q;
}

Quadric make_sphere(const Vec3d& centre, double radius, bool inward) {
  Quadric q;
  q.kind = Quadric::Kind::sphere;
  q.inward = inward;
  q.p0 = centre;
  q.r0 = radius;
  return q;
}

Quadric make_ring(const Vec3d& centre, const Vec3d& normal, double r_inner, double r_outer) {
  Quadric q;
  q.kind = Quadric::Kind::ring;
  q.p0 = centre;
  q.axis = normalize(normal);
  q.r0 = r_inner;
  q.r1 = r_outer;
  return q;
}

double intersect_quadric(const Quadric& q, const Vec3d& org, const Vec3d& dir, double tnear,
                         double tfar) {
  switch (q.kind) {
    case Quadric::Kind::sphere: return sphere_hit(q, org, dir, tnear, tfar);
    case Quadric::Kind::cone: return cone_hit(q, org, dir, tnear, tfar);
    case Quadric::Kind::ring: return ring_hit(q, org, dir, tnear, tfar);
  }
  return -1;
}

Vec3d quadric_normal(const Quadric& q, const Vec3d& p) {
  Vec3d n;
  switch (q.kind) {
    case Quadric::Kind::sphere:
      n = p - q.p0;
      break;
    case Quadric::Kind::cone: {
      const double k = (q.r1 - q.r0) / q.length;
      const double h = dot(p - q.p0, q.axis);
      const Vec3d radial = (p - q.p0) - q.axis * h;
      // Gradient of |radial|^2 - (r0 + k h)^2, halved.
      n = radial - q.axis * (k * (q.r0 + k * h));
      break;
    }
    case Quadric::Kind::ring:
      return q.axis;
  }
  n = normalize(n);
  return q.inward ? -n : n;
}

void quadric_bounds(const Quadric& q, Vec3d& lo, Vec3d& hi) {
  switch (q.kind) {
    case Quadric::Kind::sphere: {
      const Vec3d r{q.r0, q.r0, q.r0};
      lo = q.p0 - r;
      hi = q.p0 + r;
      return;
    }
    case Quadric::Kind::cone:
    case Quadric::Kind::ring: {
      // A disc of radius r about c with unit normal a spans r*sqrt(1 - a_i^2) on axis i.
      const Vec3d a = q.axis;
      auto disc = [&](const Vec3d& c, double r, Vec3d& l, Vec3d& h) {
        const Vec3d e{r * std::sqrt(std::max(0.0, 1 - a.x * a.x)),
                      r * std::sqrt(std::max(0.0, 1 - a.y * a.y)),
                      r * std::sqrt(std::max(0.0, 1 - a.z * a.z))};
        l = c - e;
        h = c + e;
      };
      Vec3d l0, h0, l1, h1;
      if (q.kind == Quadric::Kind::ring) {
        disc(q.p0, q.r1, lo, hi);
        return;
      }
      disc(q.p0, q.r0, l0, h0);
      disc(q.p1, q.r1, l1, h1);
      lo = min(l0, l1);
      hi = max(h0, h1);
      return;
    }
  }
}

}  // namespace rod
