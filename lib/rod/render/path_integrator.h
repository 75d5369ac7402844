#pragma once
/// The unbiased reference integrator `path`: next-event estimation with multiple
/// importance sampling (power heuristic, Veach 1997), BSDF sampling, Russian roulette
/// with Radiance's -lr/-lw meanings.
#include <cstdint>

#include "rod/render/sampler.h"
#include "rod/scene/scene.h"

namespace rod {

class Medium;

struct PathSettings {
  /// Radiance's -lr: > 0 limits reflections to that many; <= 0 means no fixed limit and
  /// Russian roulette ends paths (rpict's meaning); a hard cap of kMaxDepth remains as a
  /// guard against endless paths between perfect mirrors.
  int max_reflections = 7;
  /// Radiance's -lw: a path whose weight (largest throughput component) falls below it
  /// continues with probability weight / lw, its throughput divided by that probability.
  float min_weight = 1e-4f;
  /// rpict's -i: the irradiance (W/m^2) at the first surface a camera ray meets, instead
  /// of its radiance, as raytrace.c's raytirrad() computes it: that surface shaded as a
  /// Lambertian reflector of reflectance pi, its patterns and textures left out; the
  /// materials Radiance calls transparent (Material::passes_for_irradiance) passed straight
  /// through; light sources seen as they are.
  bool irradiance = false;
  /// rpict's -dv: light sources seen by every ray (true, the default); with -dv- they are
  /// black to every ray but a shadow ray (source.c's srcignore()), so that they light the
  /// scene through the direct calculation only. A glow stays visible where it is no
  /// source: a radius >= 0 and farther than it.
  bool sources_visible = true;
  /// rpict's -bv: back faces seen (true, the default: shaded two-sided, a light's back
  /// black); with -bv- every ray but a shadow ray passes through the back face of the
  /// kinds Material::back_passes_when_hidden() names, as Radiance's material routines do.
  /// Shadow rays are stopped by back faces either way, but for the back of glass and trans,
  /// which they pass whole (glass.c and normal.c test -bv before the ray's kind).
  bool back_faces_visible = true;
  static constexpr int kMaxDepth = 1000;
};

/// source.c's srcignore() for -dv-: true when a ray that is no shadow ray, having come
/// `distance`, must see the emitter `m` black.
inline bool source_hidden(const PathSettings& s, const Material& m, float distance) {
  return !s.sources_visible && !(m.kind == MaterialKind::glow && m.glow_radius >= -1e-6f && distance > m.glow_radius);
}

/// -bv-: true when a ray (no shadow ray) along `dir` passes the surface of material `m`
/// whose geometric normal is `n`, being behind it.
inline bool back_face_passed(const PathSettings& s, const Material& m, const Vec3f& dir, const Vec3f& n) {
  // With -dv- too a light is black from either side: m_light() ignores it before it
  // looks at the side.
  if (!s.sources_visible && m.kind == MaterialKind::light) return false;
  return !s.back_faces_visible && m.back_passes_when_hidden() && dot(dir, n) > 0;
}

struct RayCounters {
  std::int64_t camera = 0;
  std::int64_t shadow = 0;
  std::int64_t bounce = 0;
  std::int64_t total() const { return camera + shadow + bounce; }
  RayCounters& operator+=(const RayCounters& o) {
    camera += o.camera;
    shadow += o.shadow;
    bounce += o.bounce;
    return *this;
  }
};

/// Radiance arriving along `camera_ray` (which must have a unit direction).
Rgb trace_path(const Scene& scene, const Ray& camera_ray, Sampler& sampler,
               const PathSettings& settings, RayCounters& counters);

/// A ray leaving surface point `p` (front normal `n`) in direction `dir`, offset to the
/// side `dir` points to so that it does not hit the surface it leaves.
Ray spawn_ray(const Scene& scene, const Vec3f& p, const Vec3f& n, const Vec3f& dir,
              float tfar = 1e30f);

/// The ray that goes on straight through the surface of `hit` (invisible, thin glass's or
/// pure `trans`'s transmission): the same line, from the hit point, its tnear past the
/// surface by spawn_ray()'s offset, as Radiance's raytrans() keeps the line. (A new
/// origin moved off the surface shifts the line: behind a window, that changed which
/// leaves of the cabin's trees a pixel saw.) `tfar` is measured from the hit point.
Ray pass_ray(const Scene& scene, const SurfaceHit& hit, const Vec3f& dir, float tfar = 1e30f);

/// What reaches the end of shadow ray `ray`: 1 when nothing is in the way, the product
/// of straight-through transmittances when only thin glass (or pure specular `trans`)
/// is, 0 when anything opaque is. `back_faces_pass` (-bv-): the back of `glass` and
/// `trans` lets it through whole, as glass.c and normal.c do. `medium` (when given): the
/// medium at the ray's origin, whose absorption (and that of the mists it crosses) the
/// ray loses on its way (participating_medium.h).
Rgb shadow_transmittance(const Scene& scene, Ray ray, RayCounters& counters, bool back_faces_pass = false,
                         const Medium* medium = nullptr);

}  // namespace rod
