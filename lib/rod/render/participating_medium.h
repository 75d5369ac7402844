#pragma once
/// Radiance's participating media: a medium that fills the scene (rpict's -me -ma -mg
/// -ms) and `mist` volumes inside it, as raytrace.c's rayparticipate(), source.c's
/// srcscatter() and m_mist.c compute them. A ray's light falls by exp(-extinction x
/// length); what scattering brings in is -av times the albedo, and single scattering of
/// the light sources that an enclosing mist names, sampled every -ms along the ray with
/// a shadow ray each. Shadow rays lose only the absorbed part (extinction x (1 - albedo)),
/// as Radiance's do. No multiple scattering beyond -av: Radiance has none either (its
/// photon map aside).
#include <array>
#include <cstdint>
#include <span>

#include "rod/render/direct_lighting.h"

namespace rod {

/// rpict's medium options, with its defaults (none).
struct MediumSettings {
  Rgb extinction;             ///< -me: per unit length, absorption plus scattering
  Rgb albedo;                 ///< -ma: scattering over extinction
  float eccentricity = 0;     ///< -mg: Henyey-Greenstein's g (0: isotropic, towards 1: forward)
  float sample_distance = 0;  ///< -ms: between in-scattering samples along a ray (0: one per ray)
};

/// The medium a ray travels in: RAY's cext, albedo, gecc and slights. It starts as the
/// scene's (-me -ma -mg) and changes where the ray crosses a mist's boundary (crossed()).
class Medium {
 public:
  static constexpr std::size_t kMaxSources = Mist::kMaxSources;

  explicit Medium(const MediumSettings& scene_medium)
      : m_scene(&scene_medium), m_extinction(scene_medium.extinction), m_albedo(scene_medium.albedo),
        m_eccentricity(scene_medium.eccentricity) {}

  const Rgb& extinction() const { return m_extinction; }
  const Rgb& albedo() const { return m_albedo; }
  float eccentricity() const { return m_eccentricity; }
  /// The light sources scattered here (indices into Scene::scatter_sources()).
  std::span<const std::uint32_t> sources() const { return {m_sources.data(), m_count}; }
  const MediumSettings& scene_medium() const { return *m_scene; }
  /// No extinction: a ray here neither loses nor gains light (rayparticipate()'s test,
  /// intens(cext) <= 1 / FHUGE).
  bool absent() const { return !(m_extinction.max_component() > 1e-10f); }

  /// The medium past a boundary of `mist` met from its front (`entering`) or from
  /// behind, its extinction there `extinction` (its patterns applied). A ray that leaves
  /// a mist with sources that it did not know it was in (it started inside) was in it up
  /// to here: this medium becomes so first (m_mist.c's "fix old"). Leaving, extinction
  /// falls by the mist's but not below the scene's, and the albedo and eccentricity
  /// that the mist set return to the scene's.
  Medium crossed(const Mist& mist, const Rgb& extinction, bool entering);

  /// The fraction of light left after `length` (infinity: a ray that escaped, taken as
  /// Radiance's FHUGE, 1e10), per channel: exp(-extinction length); for a shadow ray,
  /// exp(-extinction (1 - albedo) length).
  Rgb transmittance(float length, bool shadow) const;

  /// What rayorigin() leaves of the weight of a ray spawned at the end of `length` in
  /// this medium: exp(-least extinction x length) once that exponent passes 0.1 (1 below,
  /// 0 past 92), so that rays far into a fog count less against -lw and the ambient
  /// records' division counts.
  float weight_factor(float length) const;

 private:
  void add(std::span<const std::uint32_t> sources);
  bool remove(std::uint32_t source);

  const MediumSettings* m_scene;
  Rgb m_extinction, m_albedo;
  float m_eccentricity = 0;
  std::size_t m_count = 0;
  bool m_overflowed = false;  ///< a source was left out (more than kMaxSources at once)
  std::array<std::uint32_t, kMaxSources> m_sources{};
};

/// What a segment of a ray does in `medium`: the light from beyond it times
/// `transmittance`, plus `gained`.
struct Participation {
  Rgb transmittance{1.0f};
  Rgb gained;
};

/// rayparticipate() for a ray (not a shadow ray) from `ray.org` along unit `ray.dir` over
/// `length` (infinity when it escaped): -av (`ambient_value`) times the albedo times
/// (1 - transmittance), and, over a finite length, srcscatter()'s single scattering of the
/// medium's sources: max(1, length / -ms + 0.5) samples (at most 16) at stratified points,
/// a shadow ray from each to the whole of each light (aimed as Radiance aims at a source it
/// does not split, moved by -dj: `ds.jitter`), weighed by Henyey-Greenstein's phase function.
Participation participate(const Scene& scene, const Medium& medium, const Ray& ray, float length,
                          const Rgb& ambient_value, const DirectSettings& ds, Sampler& sampler,
                          RayCounters& counters);

}  // namespace rod
