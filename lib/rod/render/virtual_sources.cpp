#include "rod/render/virtual_sources.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "rod/render/sampler.h"

namespace rod {
namespace {

/// A light's bounding sphere (VirtualSource::centre, radius, distant).
struct Bound {
  Vec3f centre;
  float radius = 0;
  bool distant = false;
};

Bound bound_of(const Light& l) {
  switch (l.shape) {
    case LightShape::triangle: {
      const Vec3f c = (l.p0 + l.p1 + l.p2) / 3.0f;
      return {c, std::max({length(l.p0 - c), length(l.p1 - c), length(l.p2 - c)})};
    }
    case LightShape::parallelogram: {
      const Vec3f c = (l.p1 + l.p2) * 0.5f;  // the middle of the diagonal p1..p2
      return {c, std::max(length(l.p1 - c), length(l.p0 - c))};
    }
    case LightShape::sphere:
    case LightShape::disc: return {l.p0, l.radius};
    case LightShape::cylinder: return {(l.p0 + l.p1) * 0.5f, 0.5f * length(l.p1 - l.p0) + l.radius};
    case LightShape::distant: {
      const float sin_half = std::sqrt(std::max(0.0f, 1 - l.cos_half_angle * l.cos_half_angle));
      return {l.direction, sin_half, true};
    }
  }
  return {};
}

/// Some of the light lies in front of the mirror (mir_proj(): an extreme point of the
/// source in front of its plane; here a point of its bounding sphere, or of its cone of
/// directions above the plane's horizon).
bool in_front(const Bound& b, const FlatMirror& m) {
  if (b.distant) return dot(m.normal, b.centre) > -b.radius;
  return dot(m.normal, b.centre) - m.offset > -b.radius;
}

Bound mirrored(const Bound& b, const FlatMirror& m) {
  return {b.distant ? mirrored_direction(m, b.centre) : mirrored_point(m, b.centre), b.radius, b.distant};
}

/// Some of mirror `a`'s disc lies in front of mirror `b`'s plane, so that light can pass
/// from one to the other (virtuals.c's getdisk() asks it of the next relay).
bool disc_in_front(const FlatMirror& a, const FlatMirror& b) {
  const float d = dot(b.normal, a.centre) - b.offset;
  if (d > 0) return true;
  const float c = dot(a.normal, b.normal);
  return d * d < a.radius * a.radius * std::max(0.0f, 1 - c * c);
}

}  // namespace

bool light_reaches_mirror(const Scene& scene, const FlatMirror& m, const Light& l, int samples) {
  const Bound b = bound_of(l);
  const float eps = 1e-5f * scene.scale();
  const Frame f = Frame::from_normal(m.normal);
  Sampler s(0x5eed, 0, std::uint64_t(m.object) << 32 | l.material, 0);
  constexpr int kTries = 32;  // virtuals.c's STESTMAX
  for (int tried = 0, k = 0; k < samples && tried < samples * kTries; ++tried) {
    // A point of the mirror's disc (uniform in area), on its surface.
    const float r = m.radius * std::sqrt(s.next()), phi = 2 * kPi * s.next();
    const Vec3f q = m.centre + f.s * (r * std::cos(phi)) + f.t * (r * std::sin(phi));
    SurfaceHit hit;
    const float across = eps + 1e-4f * m.radius;
    if (!scene.intersect(Ray{q + m.normal * across, -m.normal, 0.0f, 2 * across}, hit) || hit.frame >= 0 ||
        hit.object != m.object)
      continue;
    ++k;
    // Towards the light's centre (a distant light's direction), stopping short of its
    // bounding sphere: an occluder nearer the light than that is not seen, so a source is
    // kept rather than lost.
    Ray ray{hit.position + m.normal * eps, b.centre, 0.0f, std::numeric_limits<float>::infinity()};
    if (!b.distant) {
      const Vec3f to = b.centre - ray.org;
      const float d = length(to);
      if (!(d > b.radius)) return true;
      ray.dir = to / d;
      ray.tfar = d - b.radius * 1.001f;
    }
    if (dot(ray.dir, m.normal) <= 0) continue;  // the light is behind the mirror from here
    RayCounters unused;
    if (!shadow_transmittance(scene, ray, unused).is_black()) return true;
  }
  return false;
}

VirtualSources VirtualSources::make(const Scene& scene, int relays, int pretest) {
  VirtualSources out;
  out.m_mirrors = scene.mirrors();
  if (relays <= 0 || out.m_mirrors.empty()) return out;
  relays = std::min(relays, kMaxRelays);
  const auto lights = scene.lights();
  const auto materials = scene.materials();
  const auto mirrors = out.m_mirrors;
  // -dp: how many pretest rays for light `light` and the mirror it meets first, 0 for
  // none (vstestvis(): 32 r^2 / size^2 of the density for a distant light, the mirror's
  // solid angle seen from the light over 2 pi of it for a local one; at least 16).
  const Vec3f extent = scene.bounds_max() - scene.bounds_min();
  const float size = std::max({extent.x, extent.y, extent.z, 1e-6f});
  const auto pretest_rays = [&](const Bound& b, const FlatMirror& m) {
    if (pretest <= 0) return 0;
    double n = 0;
    if (b.distant) {
      n = 32.0 * m.radius * m.radius / (double(size) * size) * pretest;
    } else {
      const double d2 = length_squared(b.centre - m.centre), r2 = double(m.radius) * m.radius;
      n = d2 <= 1e-12 ? 2 * kPiD * pretest : 2 * kPiD * (1 - std::sqrt(1 / (1 + r2 / d2))) * pretest;
    }
    return int(std::clamp(n + 0.5, 16.0, 4096.0));
  };
  // Whether light i reaches mirror k at all (pretested once per pair; -1 unknown).
  std::vector<std::int8_t> reaches(lights.size() * mirrors.size(), -1);
  // The chain from the light outwards while it grows (VirtualSource::chain is the other
  // way round).
  std::array<std::uint32_t, kMaxRelays> path{};
  const auto project = [&](auto&& self, std::uint32_t light, const Bound& b, int depth, const Rgb& tint) -> void {
    for (std::uint32_t k = 0; k < mirrors.size(); ++k) {
      const FlatMirror& m = mirrors[k];
      if (m.prism) continue;  // prism_sources() below
      if (depth > 0) {
        const FlatMirror& last = mirrors[path[std::size_t(depth - 1)]];
        if (k == path[std::size_t(depth - 1)]) continue;  // objects cannot project themselves
        if (!disc_in_front(m, last) || !disc_in_front(last, m)) continue;
      }
      if (!in_front(b, m)) continue;
      if (depth == 0 && pretest > 0) {
        std::int8_t& known = reaches[std::size_t(light) * mirrors.size() + k];
        if (known < 0) known = light_reaches_mirror(scene, m, lights[light], pretest_rays(b, m)) ? 1 : 0;
        if (!known) continue;  // nor its chains: the light never meets this mirror
      }
      if (out.m_sources.size() >= kMaxVirtualSources) {
        out.m_truncated = true;
        return;
      }
      path[std::size_t(depth)] = k;
      VirtualSource v;
      v.light = light;
      v.relays = depth + 1;
      for (int i = 0; i <= depth; ++i) v.chain[std::size_t(i)] = path[std::size_t(depth - i)];
      const Bound seen = mirrored(b, m);
      v.centre = seen.centre;
      v.radius = seen.radius;
      v.distant = seen.distant;
      v.tint = tint * materials[m.material].color;
      out.m_sources.push_back(v);
      if (depth + 1 < relays) self(self, light, seen, depth + 1, v.tint);
    }
  };
  for (std::uint32_t i = 0; i < lights.size() && !out.m_truncated; ++i)
    project(project, i, bound_of(lights[i]), 0, Rgb(1.0f));
  // Distant lights through prism panes (m_direct.c's dir_proj(): the redirection at the
  // pane's centre of a ray from the light makes the virtual source's direction). Not
  // local lights, and no chains through prisms.
  for (std::uint32_t i = 0; i < lights.size() && !out.m_truncated; ++i) {
    const Light& l = lights[i];
    if (l.shape != LightShape::distant) continue;
    for (std::uint32_t k = 0; k < mirrors.size(); ++k) {
      const FlatMirror& m = mirrors[k];
      if (!m.prism) continue;
      const Vec3f from_light = -l.direction;
      const float old_dot = dot(from_light, m.normal);
      if (std::fabs(old_dot) <= 1e-6f) continue;  // along the pane
      const float across = 1e-5f * scene.scale() + 1e-3f * m.radius;
      SurfaceHit hit;
      if (!scene.intersect(Ray{m.centre - from_light * across, from_light, 0.0f, 2 * across}, hit) ||
          hit.frame >= 0 || hit.object != m.object)
        continue;  // the centre of its disc is off the pane
      Material scratch;
      const Material& shaded = scene.shade(materials[hit.material], hit, from_light, hit.t, scratch);
      for (int b = 0; b < 2; ++b) {
        const float coef = shaded.redirect_coef[std::size_t(b)];
        if (!(coef > 1e-6f)) continue;
        const Vec3f out_dir = shaded.redirect[std::size_t(b)];
        const float new_dot = dot(out_dir, m.normal);
        if (std::fabs(new_dot) <= 1e-6f) continue;
        // pm = I + n h^T (a shear), h = out / (out . n) - in / (in . n), and a mirroring
        // where the light leaves on its own side; applied to the light's direction.
        const Vec3f h = out_dir / new_dot - from_light / old_dot;
        const float vn = dot(l.direction, m.normal);
        Vec3f seen = l.direction + h * vn;
        if ((new_dot > 0) != (old_dot > 0)) seen = seen - m.normal * (2 * vn);
        const float len = length(seen);
        if (!(len > 0) || !std::isfinite(len)) continue;
        if (out.m_sources.size() >= kMaxVirtualSources) {
          out.m_truncated = true;
          break;
        }
        VirtualSource v;
        v.light = i;
        v.relays = 1;
        v.chain[0] = k;
        v.centre = seen / len;
        v.radius = bound_of(l).radius;
        v.distant = true;
        v.tint = Rgb(coef);
        v.prism = true;
        v.branch = b;
        out.m_sources.push_back(v);
      }
    }
  }
  if (out.m_truncated) {
    // Some lights would be relayed by a mirror and others not, and ambient rays cannot
    // tell them apart there: none at all, so that no light is lost both ways.
    out.m_sources.clear();
    return out;
  }
  for (const VirtualSource& v : out.m_sources)
    if (!v.prism)
      for (int i = 0; i < v.relays; ++i) out.m_relaying.push_back(mirrors[v.chain[std::size_t(i)]].object);
  std::sort(out.m_relaying.begin(), out.m_relaying.end());
  out.m_relaying.erase(std::unique(out.m_relaying.begin(), out.m_relaying.end()), out.m_relaying.end());
  return out;
}

bool VirtualSources::relays(const SurfaceHit& hit) const {
  return hit.frame < 0 && std::binary_search(m_relaying.begin(), m_relaying.end(), hit.object);
}

bool VirtualSources::unfold(const VirtualSource& v, const Vec3f& p, Vec3f& unfolded) const {
  if (v.prism) {
    // The receiver stays where it is; the line towards the virtual light must meet the
    // pane within its disc, widened by the light's cone there.
    const FlatMirror& m = m_mirrors[v.chain[0]];
    const float h = dot(m.normal, p) - m.offset;
    const float towards = dot(m.normal, v.centre);
    if (!(h * towards < 0)) return false;  // away from the pane
    const float cos_t = std::fabs(towards), dist = std::fabs(h);
    const float theta = std::acos(std::min(cos_t, 1.0f)), half = std::asin(std::min(v.radius, 1.0f));
    if (theta + half < 0.5f * kPi * 0.999f) {
      const Vec3f q = p + v.centre * (dist / cos_t);
      const float reach = m.radius + dist * (std::tan(theta + half) - std::tan(theta));
      if (length_squared(q - m.centre) > reach * reach * (1 + 1e-4f)) return false;
    }
    unfolded = p;
    return true;
  }
  Vec3f x = p;
  Bound light{v.centre, v.radius, v.distant};
  for (int i = 0; i < v.relays; ++i) {
    const FlatMirror& m = m_mirrors[v.chain[std::size_t(i)]];
    const float h = dot(m.normal, x) - m.offset;
    if (!(h > 0)) return false;  // behind the mirror: it cannot meet its front
    // Where the line towards the light's centre meets the plane, and how far the lines
    // towards the rest of the light (a cone of half angle `half` about it) may stray from
    // it there: at most h (tan(theta + half) - tan(theta)) for a line at theta to the
    // normal, the cone's long side on the plane.
    Vec3f towards_light;  // unit
    float sin_half = 0;
    if (light.distant) {
      towards_light = light.centre;
      sin_half = light.radius;
    } else {
      const float hl = dot(m.normal, light.centre) - m.offset;
      const Vec3f to = light.centre - x;
      const float d = length(to);
      if (hl + light.radius >= 0 || !(d > light.radius)) {
        // Part of the light lies in front of this plane (or around the point): lines
        // towards it need not meet the plane at all. Let the shadow rays decide.
        x = mirrored_point(m, x);
        light = mirrored(light, m);
        continue;
      }
      towards_light = to / d;
      sin_half = light.radius / d;
    }
    const float cos_t = -dot(m.normal, towards_light);
    if (!(cos_t > -sin_half)) return false;  // all of it beyond the plane's horizon
    if (!(cos_t > 0)) {  // a distant light astride the horizon: no bound
      x = mirrored_point(m, x);
      light = mirrored(light, m);
      continue;
    }
    const float theta = std::acos(std::min(cos_t, 1.0f));
    const float half = std::asin(std::min(sin_half, 1.0f));
    if (theta + half < 0.5f * kPi * 0.999f) {
      const Vec3f q = x + towards_light * (h / cos_t);
      const float reach = m.radius + h * (std::tan(theta + half) - std::tan(theta));
      if (length_squared(q - m.centre) > reach * reach * (1 + 1e-4f)) return false;
    }  // else some lines run nearly along the plane: no bound
    x = mirrored_point(m, x);
    light = mirrored(light, m);
  }
  unfolded = x;
  return true;
}

Rgb VirtualSources::through_prism(const Scene& scene, const VirtualSource& v, const Vec3f& p, const Vec3f& n,
                                  const Vec3f& wi, RayCounters& counters, bool back_faces_pass,
                                  const Medium* medium) const {
  const FlatMirror& m = m_mirrors[v.chain[0]];
  const float eps = 1e-5f * scene.scale();
  const Ray ray = spawn_ray(scene, p, n, wi);
  const float towards = dot(ray.dir, m.normal);
  if (!(std::fabs(towards) > 1e-6f)) return {};
  const float at = (m.offset - dot(m.normal, ray.org)) / towards;
  if (!(at > 0)) return {};
  const float margin = eps + 1e-4f * at;
  ++counters.shadow;
  SurfaceHit hit;
  if (!scene.intersect(Ray{ray.org, ray.dir, std::max(0.0f, at - margin), at + margin}, hit) || hit.frame >= 0 ||
      hit.object != m.object)
    return {};
  Rgb t(1.0f);
  if (at - margin > 0) {
    ++counters.shadow;
    t = shadow_transmittance(scene, Ray{ray.org, ray.dir, 0.0f, at - margin}, counters, back_faces_pass, medium);
    if (t.is_black()) return t;
  }
  // m_direct.c's redirect() of the shadow ray: on along the pane's redirection, which
  // must reach the light (a distant one: within its cone), times its coefficient over
  // the centre's (v.tint, in the piece's value already).
  Material scratch;
  const Material& shaded = scene.shade(scene.materials()[hit.material], hit, ray.dir, hit.t, scratch);
  const float coef = shaded.redirect_coef[std::size_t(v.branch)];
  if (!(coef > 0) || !(v.tint.g > 0)) return {};
  const Vec3f out_dir = shaded.redirect[std::size_t(v.branch)];
  const Light& l = scene.lights()[v.light];
  if (dot(out_dir, l.direction) < l.cos_half_angle) return {};
  const Vec3f side = dot(out_dir, m.normal) >= 0 ? m.normal : -m.normal;
  ++counters.shadow;
  t *= shadow_transmittance(scene, Ray{hit.position + side * eps, out_dir, 0.0f,
                                       std::numeric_limits<float>::infinity()},
                            counters, back_faces_pass, medium);
  return t * (coef / v.tint.g);
}

Vec3f VirtualSources::unfold_direction(const VirtualSource& v, Vec3f d) const {
  if (v.prism) return d;
  for (int i = 0; i < v.relays; ++i) d = mirrored_direction(m_mirrors[v.chain[std::size_t(i)]], d);
  return d;
}

Vec3f VirtualSources::fold_direction(const VirtualSource& v, Vec3f d) const {
  if (v.prism) return d;
  for (int i = v.relays; i-- > 0;) d = mirrored_direction(m_mirrors[v.chain[std::size_t(i)]], d);
  return d;
}

Rgb VirtualSources::transmittance(const Scene& scene, const VirtualSource& v, const Vec3f& p, const Vec3f& n,
                                  const Vec3f& wi, float distance, RayCounters& counters,
                                  bool back_faces_pass, const Medium* medium) const {
  const auto materials = scene.materials();
  const float eps = 1e-5f * scene.scale();  // spawn_ray()'s offset
  if (v.prism) return through_prism(scene, v, p, n, wi, counters, back_faces_pass, medium);
  // The point of the light the piece aims at: where the light stands, seen from the
  // receiver mirrored through the chain. The last segment aims at it from its own origin,
  // as direct_light()'s shadow rays do: the origins' offsets would carry an end reckoned
  // along the unfolded line onto the light's surface.
  Vec3f unfolded_p = p;
  for (int i = 0; i < v.relays; ++i) unfolded_p = mirrored_point(m_mirrors[v.chain[std::size_t(i)]], unfolded_p);
  const Vec3f target = unfolded_p + unfold_direction(v, wi) * distance;
  Ray ray = spawn_ray(scene, p, n, wi);
  float left = distance;  // along the unfolded line, from the origin
  Rgb t(1.0f);
  for (int i = 0; i < v.relays; ++i) {
    const FlatMirror& m = m_mirrors[v.chain[std::size_t(i)]];
    const float towards = -dot(ray.dir, m.normal);
    if (!(towards > 0)) return {};  // the mirror's back, or along its plane
    const float at = (dot(m.normal, ray.org) - m.offset) / towards;
    if (!(at > ray.tnear) || !(at < left)) return {};
    // The mirror must be there: a short ray across its plane meets its own surface.
    const float margin = eps + 1e-4f * at;
    ++counters.shadow;
    SurfaceHit hit;
    if (!scene.intersect(Ray{ray.org, ray.dir, std::max(ray.tnear, at - margin), at + margin}, hit) ||
        hit.frame >= 0 || hit.object != m.object)
      return {};
    // Nothing opaque before it.
    if (at - margin > ray.tnear) {
      ++counters.shadow;
      t *= shadow_transmittance(scene, Ray{ray.org, ray.dir, ray.tnear, at - margin}, counters, back_faces_pass, medium);
      if (t.is_black()) return t;
    }
    const Material& base = materials[hit.material];
    if (base.patterns >= 0) {  // a pattern's tint over the colour v.tint has already
      Material scratch;
      SurfaceHit shaded = hit;
      const Rgb c = scene.shade(base, shaded, ray.dir, hit.t, scratch).color;
      const auto ratio = [](float shown, float plain) { return plain > 0 ? shown / plain : 0.0f; };
      t *= Rgb(ratio(c.r, base.color.r), ratio(c.g, base.color.g), ratio(c.b, base.color.b));
    }
    // On from the mirror, reflected, as a new ray off its plane.
    left -= hit.t;
    const Vec3f dir = mirrored_direction(m, ray.dir);
    ray = Ray{hit.position + m.normal * eps, dir, 0.0f, std::numeric_limits<float>::infinity()};
  }
  if (std::isfinite(distance)) {
    const Vec3f to = target - ray.org;
    const float len = length(to);
    if (!(len > 0) || !(dot(to, ray.dir) > 0)) return {};
    ray.dir = to / len;
    ray.tfar = len * (1 - 1e-4f);
  }
  ++counters.shadow;
  return t * shadow_transmittance(scene, ray, counters, back_faces_pass, medium);
}

}  // namespace rod
