#pragma once
/// Hemisphere sampling for new irradiance records: stratified cosine-weighted samples
/// (Radiance's -ad divisions, -as super-samples placed where neighbouring strata differ
/// most), the rotational gradient of Ward & Heckbert 1992 ("Irradiance gradients", eqs.
/// for the stratified estimator), and the record's radius and translational gradient by
/// one of two models (CacheSettings::model, RecordModel):
///
/// - ward: Ward & Heckbert's translational gradient and Ward 1988's radius, the harmonic
///   mean distance to what the samples hit. That radius knows only geometry: a dark wall
///   nearby shrinks it as much as a bright one, and light from a small bright patch far
///   away (a lit spot on a ceiling) does not shrink it at all, so records there are used
///   far beyond where their value holds: splotches, and a dark bias where the irradiance
///   is convex (a linear extrapolation lies below it).
/// - hessian (the idea of Schwarzhaupt, Jensen & Jarosz 2012, "Practical Hessian-based
///   error control for irradiance caching", which Radiance 5 adopted): the radius at which
///   the second-order term of the irradiance's Taylor expansion reaches -aa squared of
///   the value. The Hessian is estimated from the samples themselves: each sample is a
///   small Lambertian patch at its hit point, oriented by the hit surface's normal and
///   held fixed while the record's point moves (the same assumption as Ward & Heckbert's
///   translational gradient), whose form factor has closed-form first and second
///   derivatives: the second give the Hessian, the first the translational gradient.
///   Radiance integrates over triangles between sample hit points instead; the patch form
///   is simpler, needs no mesh of the hemisphere and converges to the same integral. The
///   record stays round (the larger eigenvalue sets its radius): elliptical records would
///   change the record format and every lookup for a gain that the walls of interiors
///   would show first.
#include <cstdint>
#include <functional>
#include <limits>

#include "rod/cache/irradiance_cache.h"
#include "rod/render/sampler.h"

namespace rod {

struct HemisphereSettings {
  int divisions = 512;      ///< -ad, already scaled by the ambient level's weight
  int super_samples = 128;  ///< -as, likewise
  /// The near guard's floor on a level-0 record's reach, world units: the footprint of
  /// the camera ray's pixel at the record's point (IcContext::footprint_view); 0: none.
  float min_reach = 0;
};

/// What one sample hit: the distance to the first surface (infinity if nothing) and
/// that surface's unit normal, either side (zero if unknown: the sample then counts as a
/// patch facing the record's point).
struct SampleHit {
  float distance = std::numeric_limits<float>::infinity();
  Vec3f normal;
};

/// What the sampler needs from the renderer: the radiance arriving at the record's
/// point from direction `dir`, and what the ray hit.
using HemisphereTrace = std::function<Rgb(const Vec3f& dir, SampleHit& hit)>;

struct HemisphereResult {
  IrradianceRecord record;
  std::int64_t rays = 0;
  bool ok = false;  ///< false when no sample could be traced
  /// The Hessian of the value in the tangent plane (axes Frame::from_normal(n).s and .t:
  /// xx, xy, yy), relative to the value, per scene unit squared; radius_hessian is the
  /// radius it implies, sqrt(2 / largest |eigenvalue|) (infinity for a zero Hessian).
  float hessian[3] = {0, 0, 0};
  float radius_hessian = std::numeric_limits<float>::infinity();
};

/// Samples the hemisphere above `n` at `p` and makes a record for ambient `level` whose
/// radius (by cache.model) is clamped to the cache's limits; `weight` is Radiance's record weight
/// (0.5^level), which scales the radius by 1/sqrt(weight) as ambcomp.c does.
HemisphereResult sample_hemisphere(const Vec3f& p, const Vec3f& n, int level, float weight,
                                   const HemisphereSettings& settings,
                                   const CacheSettings& cache, Sampler& sampler,
                                   const HemisphereTrace& trace);

}  // namespace rod
