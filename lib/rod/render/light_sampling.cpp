#include "rod/render/light_sampling.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace rod {

bool sample_light(const Scene& scene, const Vec3f& from, Sampler& s, LightSample& out) {
  const auto cdf = scene.light_cdf();
  if (cdf.empty()) return false;
  const float u = s.next();
  const auto index = std::size_t(std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin());
  const std::size_t chosen = std::min(index, cdf.size() - 1);
  const Light& l = scene.lights()[chosen];
  const float u1 = s.next(), u2 = s.next();
  out.light = std::uint32_t(chosen);
  // The radiance towards `from` (with the light's patterns where they apply).
  switch (l.shape) {
    case LightShape::triangle:
    case LightShape::parallelogram:
    case LightShape::disc:
    case LightShape::cylinder: {
      // A point drawn uniformly over `sampled` m^2 of the light's surface.
      Vec3f p, normal = l.normal;
      float sampled = l.area;
      if (l.shape == LightShape::parallelogram) {
        p = l.p0 + (l.p1 - l.p0) * u1 + (l.p2 - l.p0) * u2;
      } else if (l.shape == LightShape::triangle) {
        const float su = std::sqrt(u1);
        p = l.p0 * (1 - su) + l.p1 * (su * (1 - u2)) + l.p2 * (su * u2);
      } else if (l.shape == LightShape::disc) {  // over the ring's area
        const float r2 = l.inner_radius * l.inner_radius;
        const float r = std::sqrt(r2 + u1 * (l.radius * l.radius - r2)), phi = 2 * kPi * u2;
        const Frame f = Frame::from_normal(l.normal);
        p = l.p0 + f.to_world({r * std::cos(phi), r * std::sin(phi), 0});
      } else {
        // Over the half of the side that faces `from`: every point it sees lies there
        // (light_pdf() counts the same density).
        float across = 0;
        const Vec3f e1 = cylinder_facing(l, from, across);
        if (!(across > l.radius)) return false;  // inside: the side faces away
        const Vec3f e2 = cross(l.normal, e1);
        const float phi = kPi * (u2 - 0.5f);
        normal = e1 * std::cos(phi) + e2 * std::sin(phi);
        p = l.p0 + (l.p1 - l.p0) * u1 + normal * l.radius;
        sampled = 0.5f * l.area;
      }
      const Vec3f d = p - from;
      const float d2 = length_squared(d);
      if (!(d2 > 0)) return false;
      out.distance = std::sqrt(d2);
      out.wi = d / out.distance;
      out.point = p;
      const float cos_l = -dot(out.wi, normal);
      if (cos_l <= 0) return false;  // lights emit from their front side only
      out.pdf = l.select_probability * d2 / (sampled * cos_l);
      out.radiance = scene.emission(l, p, out.wi, out.distance);
      return true;
    }
    case LightShape::sphere: {
      const Vec3f to_centre = l.p0 - from;
      const float d2 = length_squared(to_centre);
      const float r2 = l.radius * l.radius;
      if (d2 <= r2) return false;
      const float d = std::sqrt(d2);
      const float sin2_max = r2 / d2;
      const float cos_max = std::sqrt(std::max(0.0f, 1 - sin2_max));
      const float one_minus_cos_max = sin2_max / (1 + cos_max);
      // Uniform in the cone that the sphere subtends (pbrt 4, Sphere::Sample).
      const float one_minus_cos = u1 * one_minus_cos_max;
      const float cos_t = 1 - one_minus_cos;
      const float sin_t = std::sqrt(std::max(0.0f, one_minus_cos * (2 - one_minus_cos)));
      const float phi = 2 * kPi * u2;
      const Frame f = Frame::from_normal(to_centre / d);
      out.wi = normalize(f.to_world({sin_t * std::cos(phi), sin_t * std::sin(phi), cos_t}));
      // Distance to the near intersection with the sphere.
      out.distance = sphere_near_distance(out.wi, to_centre, r2);
      out.point = from + out.wi * out.distance;
      out.pdf = l.select_probability / (2 * kPi * one_minus_cos_max);
      out.radiance = scene.emission(l, out.point, out.wi, out.distance);
      return true;
    }
    case LightShape::distant: {
      const float one_minus_cos = u1 * l.one_minus_cos;
      const float cos_t = 1 - one_minus_cos;
      const float sin_t = std::sqrt(std::max(0.0f, one_minus_cos * (2 - one_minus_cos)));
      const float phi = 2 * kPi * u2;
      const Frame f = Frame::from_normal(l.direction);
      out.wi = normalize(f.to_world({sin_t * std::cos(phi), sin_t * std::sin(phi), cos_t}));
      out.distance = std::numeric_limits<float>::infinity();
      out.pdf = l.select_probability / (2 * kPi * l.one_minus_cos);
      out.radiance = scene.emission(l, from, out.wi, out.distance);
      return true;
    }
  }
  return false;
}

}  // namespace rod
