#include "rod/render/direct_lighting.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <initializer_list>
#include <limits>
#include <vector>

#include "rod/render/bsdf.h"
#include "rod/render/light_sampling.h"

namespace rod {
namespace {

struct Piece {
  Vec3f wi;
  float distance = 0;  ///< to the aimed point; infinity for distant sources
  Rgb contribution;    ///< f |cos| L omega, unshadowed
  float brightness = 0;
  std::uint32_t light = 0;  ///< index in Scene::lights(), or past them a virtual source's
  std::int32_t relay = -1;  ///< the virtual source (VirtualSources::sources()) it is seen in
};

// 4^3 = 64 pieces per triangle at most: Radiance partitions a source into at most 64
// (source.h, MAXSPART).
constexpr int kMaxSplits = 3;

/// The shading point's material, its lobes computed once for all the pieces. For the
/// pieces of a virtual source, the point stands mirrored through the source's chain
/// (SurfaceHit::position and `n` there), and a piece's direction is folded back to the
/// real point's before the lobes see it.
struct Surface {
  NormalLobes lobes;
  Vec3f n;        ///< facing wo, where the pieces are found (mirrored for a virtual source)
  Vec3f shade_n;  ///< facing wo, at the real point
  float cos_o;    ///< max(n . wo, 0.001), normal.c's floor
  bool transmits = false;  ///< any light through the surface (transmission lobes)
  const VirtualSources* virtuals = nullptr;  ///< with `relay`: whose source the pieces are seen in
  const VirtualSource* relay = nullptr;
  /// A point in a medium, no surface (whole_light_piece()): a piece carries L omega alone.
  bool radiance_only = false;
};

void add_piece(const Surface& m, const SurfaceHit& hit, const Vec3f& wo, const Vec3f& wi,
               float distance, float omega, const Rgb& radiance, std::vector<Piece>& out) {
  const Vec3f real = m.relay ? m.virtuals->fold_direction(*m.relay, wi) : wi;
  Rgb f = m.radiance_only ? Rgb(1.0f) : eval_lobes(m.lobes, m.shade_n, wo, real, m.cos_o, omega, hit.flat);
  if (m.relay) f = f * m.relay->tint;
  if (f.is_black() || !(omega > 0)) return;
  Piece p{real, distance, f * radiance * omega, 0};
  p.brightness = brightness(p.contribution);
  if (p.brightness > 0) out.push_back(p);
}

/// True when no point of the convex hull of `corners` lies above the plane through `o`
/// with normal `n`: no corner does, hence no convex combination of them (a piece's
/// jittered target is one, since -dj <= 1).
bool below(const Vec3f& o, const Vec3f& n, std::initializer_list<Vec3f> corners) {
  return std::all_of(corners.begin(), corners.end(), [&](const Vec3f& c) { return dot(c - o, n) <= 0; });
}

/// The piece of light l around `target` (a point of a part of `area` m^2 of its surface).
void add_target(const Surface& m, const SurfaceHit& hit, const Vec3f& wo, const Scene& scene, const Light& l,
                const Vec3f& target, float area, std::vector<Piece>& out) {
  const Vec3f to = target - hit.position;
  // Lights emit from the front only, and a surface that transmits nothing gets no light
  // from behind it: both tested before the square root and the BSDF.
  if (dot(to, l.normal) >= 0) return;
  if (!m.transmits && dot(to, m.n) <= 0) return;
  const float dist = length(to);
  if (!(dist > 0)) return;
  const Vec3f wi = to / dist;
  const float cos_l = -dot(wi, l.normal);
  if (cos_l <= 0) return;
  add_piece(m, hit, wo, wi, dist, area * cos_l / (dist * dist), scene.emission(l, target, wi, dist), out);
}

/// Splits triangle abc (`area` m^2) of light l in four at its edges' midpoints while it
/// is larger than a part that srcsamp.c's flt_partit() would keep (a parallelogram whose
/// half sides are at most `ratio` times its distance, the triangle being half of one: an
/// area above 2 ratio^2 d^2), at most kMaxSplits times, and adds a piece for each part
/// left; parts wholly below an opaque surface are dropped. (The side of the triangle's
/// area measures it, not its longest edge: a thin triangle would split too finely.)
void split_triangle(const Surface& m, const SurfaceHit& hit, const Vec3f& wo, const Scene& scene, const Light& l,
                    const Vec3f& a, const Vec3f& b, const Vec3f& c, float area,
                    int depth, const DirectSettings& ds, float ratio, Sampler& s, std::vector<Piece>& out) {
  // A part below a surface that transmits nothing would give no piece: not split further.
  if (!m.transmits && below(hit.position, m.n, {a, b, c})) return;
  const Vec3f centre = (a + b + c) / 3.0f;
  if (ratio > 0 && depth < kMaxSplits && area > 2 * ratio * ratio * length_squared(centre - hit.position)) {
    const Vec3f ab = (a + b) * 0.5f, bc = (b + c) * 0.5f, ca = (c + a) * 0.5f;
    const float quarter = area * 0.25f;
    split_triangle(m, hit, wo, scene, l, a, ab, ca, quarter, depth + 1, ds, ratio, s, out);
    split_triangle(m, hit, wo, scene, l, ab, b, bc, quarter, depth + 1, ds, ratio, s, out);
    split_triangle(m, hit, wo, scene, l, ca, bc, c, quarter, depth + 1, ds, ratio, s, out);
    split_triangle(m, hit, wo, scene, l, ab, bc, ca, quarter, depth + 1, ds, ratio, s, out);
    return;
  }
  Vec3f target = centre;
  if (ds.jitter > 0) {
    const float su = std::sqrt(s.next()), v = s.next();
    const Vec3f random = a * (1 - su) + b * (su * (1 - v)) + c * (su * v);
    target = centre + (random - centre) * ds.jitter;
  }
  add_target(m, hit, wo, scene, l, target, area, out);
}

/// srcsamp.c's flt_partit(): the part of a parallelogram light with centre `c` and half
/// sides `u`, `v` is halved across its longer side while either half side exceeds `ratio`
/// times the part's distance and `parts` (64 for the whole light, source.h's MAXSPART)
/// allows; a piece aims at each part's centre, moved by up to -dj of its half sides.
void split_parallelogram(const Surface& m, const SurfaceHit& hit, const Vec3f& wo, const Scene& scene,
                         const Light& l, const Vec3f& c, const Vec3f& u, const Vec3f& v, int parts,
                         const DirectSettings& ds, float ratio, Sampler& s, std::vector<Piece>& out) {
  if (!m.transmits && below(hit.position, m.n, {c - u - v, c + u - v, c + u + v, c - u + v})) return;
  const float limit = ratio * ratio * length_squared(c - hit.position);
  const float u2 = length_squared(u), v2 = length_squared(v);
  if (ratio > 0 && parts >= 2 && (u2 > limit || v2 > limit)) {
    const bool across_u = u2 > v2;
    const Vec3f half = (across_u ? u : v) * 0.5f;
    const Vec3f& other = across_u ? v : u;
    for (const float side : {-1.0f, 1.0f}) {
      if (across_u) split_parallelogram(m, hit, wo, scene, l, c + half * side, half, other, parts / 2, ds, ratio, s, out);
      else split_parallelogram(m, hit, wo, scene, l, c + half * side, other, half, parts / 2, ds, ratio, s, out);
    }
    return;
  }
  Vec3f target = c;
  if (ds.jitter > 0) {
    const float a = ds.jitter * (1 - 2 * s.next()), b = ds.jitter * (1 - 2 * s.next());
    target = c + u * a + v * b;
  }
  add_target(m, hit, wo, scene, l, target, 4 * length(cross(u, v)), out);
}

/// A ring (or disc) light in parts of equal area: `bands` rings of equal area, each cut
/// into `sectors`, so many that a part's side is within `ratio` of the light's distance
/// twice over (as flt_partit() keeps a part's half side), with bands and sectors in the
/// proportion that makes the parts about as wide as long, at most 64 (source.h's
/// MAXSPART). A piece aims at each part's centroid, moved by up to -dj towards a random
/// point of it. (Radiance aims at a square of the disc's area squeezed into the circle:
/// srcsamp.c's "circular aiming".)
void split_disc(const Surface& m, const SurfaceHit& hit, const Vec3f& wo, const Scene& scene, const Light& l,
                const DirectSettings& ds, float ratio, Sampler& s, std::vector<Piece>& out) {
  const Frame f = Frame::from_normal(l.normal);
  const Vec3f u = f.s, v = f.t;
  const Vec3f su = u * l.radius, sv = v * l.radius;
  if (!m.transmits && below(hit.position, m.n, {l.p0 - su - sv, l.p0 + su - sv, l.p0 + su + sv, l.p0 - su + sv})) return;
  const float inner = l.inner_radius, outer = l.radius;
  int bands = 1, sectors = 1;
  if (ratio > 0) {
    const float side = 2 * ratio * length(l.p0 - hit.position);
    const float wanted = std::min(64.0f, std::ceil(l.area / std::max(side * side, 1e-20f)));
    if (wanted > 1) {
      // A part is (outer - inner) / bands deep and pi (inner + outer) / sectors wide.
      const float aspect = kPi * (inner + outer) / (outer - inner);
      bands = int(std::clamp(std::round(std::sqrt(wanted / aspect)), 1.0f, 8.0f));
      sectors = int(std::clamp(std::ceil(wanted / float(bands)), 1.0f, float(64 / bands)));
    }
  }
  const float inner2 = inner * inner, span2 = outer * outer - inner2;
  const float part_area = l.area / float(bands * sectors);
  const float width = 2 * kPi / float(sectors);
  for (int band = 0; band < bands; ++band) {
    const float a = std::sqrt(inner2 + span2 * float(band) / float(bands));
    const float b = std::sqrt(inner2 + span2 * float(band + 1) / float(bands));
    // The centroid of an annular sector of angle `width`: its radius, then the chord's pull.
    const float centroid = 2.0f / 3.0f * (b * b * b - a * a * a) / (b * b - a * a) *
                           (sectors == 1 ? 0.0f : std::sin(0.5f * width) / (0.5f * width));
    for (int k = 0; k < sectors; ++k) {
      const float mid = width * (float(k) + 0.5f);
      Vec3f target = l.p0 + u * (centroid * std::cos(mid)) + v * (centroid * std::sin(mid));
      if (ds.jitter > 0) {
        const float r = std::sqrt(a * a + s.next() * (b * b - a * a)), phi = width * (float(k) + s.next());
        const Vec3f random = l.p0 + u * (r * std::cos(phi)) + v * (r * std::sin(phi));
        target = target + (random - target) * ds.jitter;
      }
      add_target(m, hit, wo, scene, l, target, part_area, out);
    }
  }
}

/// A cylinder light's side in segments along its axis, each as long as flt_partit()
/// would keep a part (half its length within `ratio` of its distance; at most 64), each
/// one piece: its solid angle the segment's angular width (2 asin(r / d), d its axis's
/// distance) times its angular length (length x sin(angle to the axis) / d), aimed at the
/// middle of its axis (moved along it by up to -dj) as Radiance aims inside a cylinder
/// (cylsetsrc()), the shadow ray stopping where that line meets the side. The end
/// segments also gain or lose half the ends' ellipses (below). Against a quadrature of
/// the side: within 2 % where the tube is seen more than about 20 degrees off its axis,
/// within 10 % nearer end-on, where it sends little light.
void split_cylinder(const Surface& m, const SurfaceHit& hit, const Vec3f& wo, const Scene& scene, const Light& l,
                    const DirectSettings& ds, float ratio, Sampler& s, std::vector<Piece>& out) {
  float across = 0;
  cylinder_facing(l, hit.position, across);
  if (!(across > l.radius)) return;  // inside the cylinder: its side faces away
  const Vec3f axis = l.p1 - l.p0;
  const float length_total = length(axis);
  const Vec3f centre = (l.p0 + l.p1) * 0.5f;
  int n = 1;
  if (ratio > 0) {
    const float limit = 2 * ratio * length(centre - hit.position);
    n = int(std::clamp(std::ceil(length_total / std::max(limit, 1e-12f)), 1.0f, 64.0f));  // clamped as a float
  }
  const float r2 = l.radius * l.radius;
  struct Segment {
    Vec3f wi;
    float dist = 0, omega = 0;
  };
  std::array<Segment, 64> segments;
  for (int k = 0; k < n; ++k) {
    Segment& seg = segments[std::size_t(k)];
    float a = 0.5f;
    if (ds.jitter > 0) a += ds.jitter * (s.next() - 0.5f);
    const Vec3f to_axis = l.p0 + axis * ((float(k) + a) / float(n)) - hit.position;
    const float d_axis = length(to_axis);
    if (!(d_axis > l.radius)) continue;
    seg.wi = to_axis / d_axis;
    // Where wi meets the side: the nearer root of |o' + t w'|^2 = r^2, o' and w' the
    // origin's and the direction's parts square to the axis.
    const Vec3f o = -to_axis - l.normal * dot(-to_axis, l.normal);
    const Vec3f w = seg.wi - l.normal * dot(seg.wi, l.normal);
    const float ww = length_squared(w);
    if (!(ww > 1e-12f)) continue;  // along the axis: it sees the open end only
    const float half_b = dot(o, w) / ww, c = (length_squared(o) - r2) / ww;
    seg.dist = -half_b - std::sqrt(std::max(0.0f, half_b * half_b - c));
    if (!(seg.dist > 0)) continue;
    const float sin_axis = length(cross(seg.wi, l.normal));
    seg.omega = 2 * std::asin(std::min(1.0f, l.radius / d_axis)) * (length_total / float(n)) * sin_axis / d_axis;
  }
  // The open ends, seen from beyond one of them: the near one's opening hides half its
  // ellipse of the side (taken from the segments nearest it, as far as it reaches), the
  // far one's rim shows half of its own past the segments' rectangles.
  const auto ellipse = [&](const Vec3f& end) {
    const Vec3f to_end = end - hit.position;
    const float d2 = length_squared(to_end);
    return 0.5f * kPi * r2 * std::fabs(dot(to_end, l.normal)) / (d2 * std::sqrt(d2));
  };
  const bool p1_near = dot(hit.position - l.p1, l.normal) > 0;
  const bool p0_near = dot(hit.position - l.p0, l.normal) < 0;
  if (p1_near || p0_near) {
    Segment& far_end = segments[p1_near ? 0 : std::size_t(n - 1)];
    if (far_end.dist > 0) far_end.omega += ellipse(p1_near ? l.p0 : l.p1);
    float hidden = ellipse(p1_near ? l.p1 : l.p0);
    for (int i = 0; i < n && hidden > 0; ++i) {
      Segment& seg = segments[std::size_t(p1_near ? n - 1 - i : i)];
      const float taken = std::min(seg.omega, hidden);
      seg.omega -= taken;
      hidden -= taken;
    }
  }
  for (int k = 0; k < n; ++k) {
    const Segment& seg = segments[std::size_t(k)];
    if (!(seg.omega > 0)) continue;
    add_piece(m, hit, wo, seg.wi, seg.dist, seg.omega,
              scene.emission(l, hit.position + seg.wi * seg.dist, seg.wi, seg.dist), out);
  }
}

/// A cone of directions (a sphere seen from outside, or a distant source) in n x n
/// cells of equal solid angle, one direction per cell.
void split_cone(const Surface& m, const SurfaceHit& hit, const Vec3f& wo, const Vec3f& axis,
                float one_minus_cos_max, float distance, const Scene& scene, const Light& l,
                const DirectSettings& ds, float ratio, Sampler& s, std::vector<Piece>& out) {
  // The radiance along each direction: where it meets a sphere's near side, or the sky.
  // (`distance`, to the sphere's nearest point, is the shadow rays' length.)
  const auto radiance = [&](const Vec3f& wi) {
    if (std::isinf(distance)) return scene.emission(l, hit.position, wi, distance);
    const float t = sphere_near_distance(wi, l.p0 - hit.position, l.radius * l.radius);
    return scene.emission(l, hit.position + wi * t, wi, t);
  };
  const float cos_max = 1 - one_minus_cos_max;
  const float angle = 2 * std::acos(std::clamp(cos_max, -1.0f, 1.0f));
  int n = 1;
  if (ratio > 0) n = int(std::clamp(std::ceil(angle / ratio), 1.0f, 8.0f));  // at most 64, as above
  const float omega = 2 * kPi * one_minus_cos_max / float(n * n);
  const Frame f = Frame::from_normal(axis);
  if (n == 1 && !(ds.jitter > 0)) {
    // One unjittered direction: the cone's axis, the source's centre, where rpict aims
    // (the middle of the single (u, v) cell below lies on the ring of half the solid
    // angle, 0.7 of the radius off the centre: the sun's shadows moved by 0.19 degrees).
    add_piece(m, hit, wo, axis, distance, 2 * kPi * one_minus_cos_max, radiance(axis), out);
    return;
  }
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      float u = (float(i) + 0.5f) / float(n), v = (float(j) + 0.5f) / float(n);
      if (ds.jitter > 0) {
        u += (s.next() - 0.5f) * ds.jitter / float(n);
        v += (s.next() - 0.5f) * ds.jitter / float(n);
      }
      const float omc = u * one_minus_cos_max;  // uniform in solid angle
      const float cos_t = 1 - omc;
      const float sin_t = std::sqrt(std::max(0.0f, omc * (2 - omc)));
      const float phi = 2 * kPi * v;
      const Vec3f wi = normalize(f.to_world({sin_t * std::cos(phi), sin_t * std::sin(phi), cos_t}));
      add_piece(m, hit, wo, wi, distance, omega, radiance(wi), out);
    }
  }
}

/// The pieces of light l (of material lm) seen from `hit`, each shadow-tested later.
void add_light(const Surface& m, const SurfaceHit& hit, const Vec3f& wo, const Scene& scene, const Light& l,
               const Material& lm, const DirectSettings& ds, float ratio, Sampler& s, std::vector<Piece>& pieces) {
  switch (l.shape) {
    case LightShape::triangle: {
      if (lm.kind != MaterialKind::light &&  // a light is a source at any distance
          !is_direct_source(lm, length((l.p0 + l.p1 + l.p2) / 3.0f - hit.position)))
        break;
      // A point with no corner of the triangle in front of the light (its polygon's
      // normal) has no piece in front either: every piece aims at a convex combination
      // of the corners. Tested once here, not at each of up to 64 pieces (on the
      // corridor, the hemisphere samples that hit the ceiling above its lights).
      if (below(hit.position, -l.normal, {l.p0, l.p1, l.p2})) break;
      split_triangle(m, hit, wo, scene, l, l.p0, l.p1, l.p2, l.area, 0, ds, ratio, s, pieces);
      break;
    }
    case LightShape::parallelogram: {
      const Vec3f u = (l.p1 - l.p0) * 0.5f, v = (l.p2 - l.p0) * 0.5f, c = l.p0 + u + v;
      if (lm.kind != MaterialKind::light && !is_direct_source(lm, length(c - hit.position))) break;
      if (below(hit.position, -l.normal, {l.p0, l.p1, l.p2, l.p1 + l.p2 - l.p0})) break;
      constexpr int kMaxParts = 64;  // source.h's MAXSPART
      split_parallelogram(m, hit, wo, scene, l, c, u, v, kMaxParts, ds, ratio, s, pieces);
      break;
    }
    case LightShape::sphere: {
      const Vec3f to_centre = l.p0 - hit.position;
      const float d2 = length_squared(to_centre);
      const float r2 = l.radius * l.radius;
      if (d2 <= r2) break;
      const float d = std::sqrt(d2);
      if (!is_direct_source(lm, d)) break;
      const float sin2 = r2 / d2;
      split_cone(m, hit, wo, to_centre / d, sin2 / (1 + std::sqrt(1 - sin2)), d - l.radius, scene, l,
                 ds, ratio, s, pieces);
      break;
    }
    case LightShape::disc:
      if (!is_direct_source(lm, length(l.p0 - hit.position))) break;
      if (dot(hit.position - l.p0, l.normal) <= 0) break;  // behind its front
      split_disc(m, hit, wo, scene, l, ds, ratio, s, pieces);
      break;
    case LightShape::cylinder:
      if (!is_direct_source(lm, length((l.p0 + l.p1) * 0.5f - hit.position))) break;
      split_cylinder(m, hit, wo, scene, l, ds, ratio, s, pieces);
      break;
    case LightShape::distant:
      if (!is_direct_source(lm, std::numeric_limits<float>::infinity())) break;
      split_cone(m, hit, wo, l.direction, l.one_minus_cos, std::numeric_limits<float>::infinity(),
                 scene, l, ds, ratio, s, pieces);
      break;
  }
}

}  // namespace

void SourceTally::count(std::uint32_t light, bool hit) {
  if (light >= m_tests.size()) {
    m_tests.resize(light + 1, 0);
    m_hits.resize(light + 1, 0);
  }
  ++m_tests[light];
  if (hit) ++m_hits[light];
}

double SourceTally::rate(std::uint32_t light) const {
  if (light >= m_tests.size() || m_tests[light] == 0) return 1;
  return double(m_hits[light]) / double(m_tests[light]);
}

bool is_direct_source(const Material& m, float distance) {
  if (m.kind == MaterialKind::light) return true;
  if (m.kind != MaterialKind::glow) return false;
  // A glow of radius 0 is never tested for shadow, and one of negative radius never lights
  // anything (reference manual; marksources() takes neither as a source).
  return m.glow_radius > 0 && distance <= m.glow_radius;
}

bool whole_light_piece(const Scene& scene, std::uint32_t light, const Vec3f& point, float jitter, Sampler& s,
                       Vec3f& wi, float& distance, Rgb& light_times_omega) {
  thread_local std::vector<Piece> pieces;
  pieces.clear();
  Surface m;
  m.radiance_only = true;
  m.transmits = true;  // light from every side
  m.n = m.shade_n = Vec3f{0, 0, 1};
  m.cos_o = 1;
  SurfaceHit at;
  at.position = point;
  at.normal = m.n;
  DirectSettings ds;
  ds.jitter = jitter;
  const Light& l = scene.lights()[light];
  add_light(m, at, m.n, scene, l, scene.materials()[l.material], ds, 0.0f, s, pieces);  // ratio 0: one piece
  if (pieces.empty()) return false;
  wi = pieces.front().wi;
  distance = pieces.front().distance;
  light_times_omega = pieces.front().contribution;
  return true;
}

Rgb direct_light(const Scene& scene, const Material& material, const SurfaceHit& hit, const Vec3f& wo,
                 float ray_weight, const Rgb& so_far, const DirectSettings& ds, Sampler& s,
                 RayCounters& counters, bool seen, SourceTally* tally, const NormalLobes* lobes) {
  thread_local std::vector<Piece> pieces;
  pieces.clear();
  Surface m;
  m.n = dot(wo, hit.normal) >= 0 ? hit.normal : -hit.normal;  // two-sided, as Radiance
  m.shade_n = m.n;
  m.cos_o = std::max(dot(m.n, wo), 0.001f);
  m.lobes = lobes != nullptr ? *lobes : lobes_at(material, hit.normal, wo);
  m.transmits = m.lobes.transmits();
  // Rays that matter less get coarser pieces: srcsamp.c's flatpart() splits while a
  // part's half side / distance exceeds ds / (2 weight), so that its side is at most
  // ds / weight of its distance.
  float ratio = ds.sampling / (2 * std::max(ray_weight, 1e-3f));
  const bool glossy = !m.lobes.pure && (!m.lobes.specular_reflect.is_black() || !m.lobes.specular_transmit.is_black());
  // What the camera sees directly gets pieces half Radiance's size (a quarter of its
  // area): one direct call per pixel, against hundreds for the ambient samples behind it.
  // With Radiance's pieces the shared Cornell box's walls near the light made RoD's
  // relMSE 0.00137 (rpict 0.00182); with these, 0.00041, for 3 % more shadow rays on
  // the cabin.
  if (seen) ratio *= 0.5f;
  if (seen && glossy && ratio > 0)
    ratio = std::min(ratio, std::sqrt(m.lobes.aniso ? std::min(m.lobes.alpha2, m.lobes.alpha_v2) : m.lobes.alpha2));
  const auto materials = scene.materials();
  const auto lights = scene.lights();
  for (std::size_t index = 0; index < lights.size(); ++index) {
    const std::size_t first_piece = pieces.size();
    add_light(m, hit, wo, scene, lights[index], materials[lights[index].material], ds, ratio, s, pieces);
    for (std::size_t k = first_piece; k < pieces.size(); ++k) pieces[k].light = std::uint32_t(index);
  }
  // The lights seen in mirrors: found from the point mirrored through each chain.
  if (ds.virtual_sources != nullptr) {
    const auto relayed = ds.virtual_sources->sources();
    for (std::size_t index = 0; index < relayed.size(); ++index) {
      const VirtualSource& v = relayed[index];
      SurfaceHit mirrored = hit;
      if (!ds.virtual_sources->unfold(v, hit.position, mirrored.position)) continue;
      mirrored.normal = ds.virtual_sources->unfold_direction(v, hit.normal);
      Surface seen_in = m;
      seen_in.n = ds.virtual_sources->unfold_direction(v, m.n);
      seen_in.virtuals = ds.virtual_sources;
      seen_in.relay = &v;
      const std::size_t first_piece = pieces.size();
      Light light = lights[v.light];
      if (v.prism) light.direction = v.centre;  // the sun where the prism shows it
      add_light(seen_in, mirrored, wo, scene, light, materials[light.material], ds, ratio, s, pieces);
      for (std::size_t k = first_piece; k < pieces.size(); ++k) {
        pieces[k].light = std::uint32_t(lights.size() + index);
        pieces[k].relay = std::int32_t(index);
      }
    }
  }
  if (pieces.empty()) return {};
  std::sort(pieces.begin(), pieces.end(),
            [](const Piece& a, const Piece& b) { return a.brightness > b.brightness; });
  // tail[i]: the unshadowed brightness of pieces i.. (source.c's accumulated tail).
  thread_local std::vector<float> tail;
  const std::size_t count = pieces.size();
  tail.assign(count + 1, 0.0f);
  for (std::size_t i = count; i-- > 0;) tail[i] = tail[i + 1] + pieces[i].brightness;
  const auto check = std::size_t(std::pow(double(count), double(ds.certainty)) + 0.5);
  const float threshold = ds.threshold / std::max(ray_weight, 1e-6f);
  constexpr std::size_t kMinTested = 2;  // source.c's MINSHADCNT
  Rgb sum;
  // source.c's hit statistics: the tested pieces' hits and the sum of their lights' rates.
  std::size_t hits = 0;
  double expected_hits = 0;
  const auto rate = [&](std::uint32_t light) { return tally ? tally->rate(light) : 1.0; };
  std::size_t i = 0;
  for (; i < count; ++i) {
    const float rest = i + check >= count ? tail[i] : tail[i] - tail[i + check];
    if (i >= kMinTested && rest < threshold * brightness(so_far + sum)) break;
    const Piece& p = pieces[i];
    Rgb through;
    if (p.relay >= 0) {  // seen in a mirror: the shadow ray follows the chain
      const VirtualSource& v = ds.virtual_sources->sources()[std::size_t(p.relay)];
      through = ds.virtual_sources->transmittance(scene, v, hit.position, hit.normal, p.wi, p.distance, counters,
                                                  ds.back_faces_pass, ds.medium);
    } else {
      Ray shadow = spawn_ray(scene, hit.position, hit.normal, p.wi);
      if (std::isfinite(p.distance)) {
        // Aim from the offset origin at the piece's point and stop just short of it: the
        // offset (1e-5 of the scene's size) can exceed 1e-4 of a short distance, and a ray
        // aimed from the surface point would then reach the light's own surface.
        const Vec3f to = hit.position + p.wi * p.distance - shadow.org;
        const float len = length(to);
        shadow.dir = to / len;
        shadow.tfar = len * (1 - 1e-4f);
      }
      ++counters.shadow;
      if (shadow.tfar > 0) through = shadow_transmittance(scene, shadow, counters, ds.back_faces_pass, ds.medium);
    }
    const bool hit = !through.is_black();
    if (tally) tally->count(p.light, hit);
    expected_hits += rate(p.light);
    if (!hit) continue;
    ++hits;
    sum += p.contribution * through;
  }
  if (i == count) return sum;
  // The untested rest, each piece at its light's hit rate times how much better than
  // their lights' rates the tested ones fared here (source.c; 0.5 when their lights'
  // rays all failed so far).
  const double here = expected_hits > 1e-6 ? double(hits) / expected_hits : 0.5;
  for (; i < count; ++i)
    sum += pieces[i].contribution * float(std::min(1.0, here * rate(pieces[i].light)));
  return sum;
}

}  // namespace rod
