#pragma once
/// Radiance's direct component (source.c, direct()): every light source is split into
/// pieces no larger than -ds / (2 ray weight) times their distance (srcsamp.c), one
/// shadow ray goes to each piece (at its centre, or jittered within it by -dj), and the
/// pieces are tested in order of their unshadowed contribution until what is left is
/// below -dt of the total; the untested rest is added scaled as source.c scales it, by
/// the hit rate of each one's source over the render so far (SourceTally) times how much
/// better than their sources' rates the tested pieces fared here. -dc, the certainty,
/// sets how many of the tail are weighed in that stopping test (n^dc).
#include <cstdint>
#include <vector>

#include "rod/render/bsdf.h"
#include "rod/render/path_integrator.h"
#include "rod/render/sampler.h"
#include "rod/render/virtual_sources.h"
#include "rod/scene/scene.h"

namespace rod {

class Medium;

struct DirectSettings {
  float threshold = 0.05f;  ///< -dt
  float certainty = 0.5f;   ///< -dc
  float jitter = 0;         ///< -dj, 0..1
  float sampling = 0.25f;   ///< -ds, size/distance ratio of a piece; 0: one per light
  bool back_faces_pass = false;  ///< -bv-: shadow rays pass the back of glass and trans (ic sets it from -bv)
  /// The lights seen in planar mirrors (-dr), lit from as the lights are; none when null.
  const VirtualSources* virtual_sources = nullptr;
  /// The medium at the shading point (participating_medium.h), which shadow rays cross;
  /// none when null.
  const Medium* medium = nullptr;
};

/// How often shadow rays to each light got through (source.c's ntests and nhits, which
/// Radiance keeps for a whole render): the pieces left untested at a point are weighed
/// by their light's rate. One tally per thread, or per tile in a deterministic render.
class SourceTally {
 public:
  /// One shadow ray to light `light`, `hit` when it got through.
  void count(std::uint32_t light, bool hit);
  /// The fraction of light `light`'s shadow rays that got through; 1 before any.
  double rate(std::uint32_t light) const;

 private:
  std::vector<std::uint64_t> m_tests, m_hits;  // by light index, grown on demand
};

/// True when light `l` is a direct source seen from `distance` away: `light` always,
/// `glow` only within its maximum radius (negative: everywhere; zero: never), as
/// Radiance decides. Rays of the ambient and rough-specular kinds must not count what
/// this calls a source (it is counted here), others (camera, mirror) see it.
bool is_direct_source(const Material& m, float distance);

/// Reflected (and transmitted) radiance towards `wo` from all direct sources at `hit`,
/// for a plastic/metal/trans material. `ray_weight` is the ray's weight in the image
/// (-dt is relative to it), `so_far` what the ray already carries. `seen`: the ray is
/// the camera's or a mirror's view of it, so what it gets shows as it is; its pieces are
/// then half the size -ds makes them, and no wider than the material's rough specular
/// lobe (an angle of its roughness). Radiance does not do this: aimed at
/// a wide piece's centre, a narrow lobe's highlight is all or nothing across the piece
/// (the shared cabin's wood floor reflects its windows 9 % too brightly at -ds .25).
/// `tally` (when given) gets this call's shadow rays and weighs its untested pieces;
/// without one every light's rate counts as 1 (a virtual source has its own entry, after
/// the lights'). `lobes` (when given) replaces the lobes
/// the material has at `hit` (a BSDF proxy's reflection alone at its surface, its
/// transmission alone from the point behind).
Rgb direct_light(const Scene& scene, const Material& m, const SurfaceHit& hit, const Vec3f& wo,
                 float ray_weight, const Rgb& so_far, const DirectSettings& settings,
                 Sampler& sampler, RayCounters& counters, bool seen = false,
                 SourceTally* tally = nullptr, const NormalLobes* lobes = nullptr);

/// The whole of light `light` seen from `point` in a medium (no surface there) as one
/// piece, aimed as srcscatter() aims at a source it does not split (nopart(): its centre,
/// moved by up to `jitter` of its size, -dj): the unit direction `wi` to it, the
/// `distance` there (infinity for a distant source) and its radiance times its solid
/// angle. False when `point` gets none of its light (behind it; a glow beyond its radius).
bool whole_light_piece(const Scene& scene, std::uint32_t light, const Vec3f& point, float jitter, Sampler& sampler,
                       Vec3f& wi, float& distance, Rgb& light_times_omega);

}  // namespace rod
