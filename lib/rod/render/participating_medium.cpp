#include "rod/render/participating_medium.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

#include "rod/core/log.h"

namespace rod {
namespace {

constexpr int kMaxScatterSamples = 16;  // source.c's MAXSSAMP
constexpr float kHuge = 1e10f;          // Radiance's FHUGE: the length of a ray that escaped

/// exp(-x) as rayparticipate() takes it: 1 below FTINY, 0 past 92 (and for an endless ray
/// through any extinction at all).
float extinguished(float x) {
  if (!(x > 1e-6f)) return 1;
  if (x > 92) return 0;
  return std::exp(-x);
}

/// exp(-e t) per channel, a channel with no extinction kept whole however long `t` is; an
/// endless `t` is FHUGE long, as rayparticipate() takes an escaped ray's.
Rgb attenuation(const Rgb& e, float t) {
  t = std::min(t, kHuge);
  const auto one = [&](float k) { return k > 0 ? extinguished(k * t) : 1.0f; };
  return {one(e.r), one(e.g), one(e.b)};
}

/// Henyey-Greenstein's phase function times 4 pi (1 when isotropic), as srcscatter()
/// computes it; `cos_angle` between the ray's direction and the direction to the light.
float phase(float g, float cos_angle) {
  if (!(g > 1e-6f)) return 1;
  // In double, as srcscatter(), and never below its least, (1 - g)^2: float rounding near
  // g = 1 and cos = 1 would make it 0 or negative.
  const double gd = g, d = std::max(1 + gd * gd - 2 * gd * double(cos_angle), (1 - gd) * (1 - gd));
  return float((1 - gd * gd) / (d * std::sqrt(d)));
}

}  // namespace

void Medium::add(std::span<const std::uint32_t> sources) {
  for (const std::uint32_t s : sources) {
    if (std::find(m_sources.begin(), m_sources.begin() + std::ptrdiff_t(m_count), s) !=
        m_sources.begin() + std::ptrdiff_t(m_count))
      continue;
    if (m_count == kMaxSources) {  // m_mist.c stops the render ("scattering source list overflow")
      m_overflowed = true;
      static std::atomic<bool> warned{false};
      if (!warned.exchange(true)) {
        logger()->warn("more than {} light sources scatter at one place: the rest are left out", kMaxSources);
      }
      return;
    }
    m_sources[m_count++] = s;
  }
}

bool Medium::remove(std::uint32_t source) {
  auto* end = m_sources.begin() + std::ptrdiff_t(m_count);
  auto* at = std::find(m_sources.begin(), end, source);
  if (at == end) return false;
  std::copy(at + 1, end, at);
  --m_count;
  return true;
}

Medium Medium::crossed(const Mist& mist, const Rgb& extinction, bool entering) {
  Medium next = *this;
  if (entering) {
    next.m_extinction += extinction;
    if (mist.sets_albedo) next.m_albedo = mist.albedo;
    if (mist.sets_eccentricity) next.m_eccentricity = mist.eccentricity;
    next.add(mist.sources);
    return next;
  }
  std::size_t removed = 0;
  for (const std::uint32_t s : mist.sources) removed += next.remove(s) ? 1 : 0;
  if (removed < mist.sources.size() && !m_overflowed) {  // leaving a mist it did not know it was in
    m_extinction += extinction;
    if (mist.sets_albedo) m_albedo = mist.albedo;
    if (mist.sets_eccentricity) m_eccentricity = mist.eccentricity;
    add(mist.sources);
  }
  const Rgb& floor = m_scene->extinction;
  next.m_extinction = Rgb(std::max(m_extinction.r - extinction.r, floor.r), std::max(m_extinction.g - extinction.g, floor.g),
                          std::max(m_extinction.b - extinction.b, floor.b));
  if (mist.sets_albedo) next.m_albedo = m_scene->albedo;
  if (mist.sets_eccentricity) next.m_eccentricity = m_scene->eccentricity;
  return next;
}

float Medium::weight_factor(float length) const {
  const float re = m_extinction.min_component() * std::min(length, kHuge);
  if (!(re > 0.1f)) return 1;
  return re > 92 ? 0.0f : std::exp(-re);
}

Rgb Medium::transmittance(float length, bool shadow) const {
  if (absent()) return Rgb(1.0f);
  const Rgb e = shadow ? m_extinction * (Rgb(1.0f) - m_albedo) : m_extinction;
  return attenuation(e, length);
}

Participation participate(const Scene& scene, const Medium& medium, const Ray& ray, float length,
                          const Rgb& ambient_value, const DirectSettings& ds, Sampler& sampler,
                          RayCounters& counters) {
  Participation out;
  if (medium.absent()) return out;
  out.transmittance = medium.transmittance(length, false);
  const Rgb& albedo = medium.albedo();
  if (!(albedo.max_component() > 1e-6f)) return out;
  out.gained = albedo * ambient_value * (Rgb(1.0f) - out.transmittance);
  // srcscatter(): nothing for an endless ray, nor for scattering wholly forward.
  if (!(length < kHuge * 0.99f) || medium.eccentricity() >= 1 - 1e-6f || medium.sources().empty()) return out;
  const float step = medium.scene_medium().sample_distance;
  int n = 1;
  if (step > 1e-6f) n = int(std::clamp(std::floor(length / step + 0.5f), 1.0f, float(kMaxScatterSamples)));
  const Rgb scattering = medium.extinction() * albedo;
  const auto lights = scene.lights();
  const auto sources = scene.scatter_sources();
  for (const std::uint32_t source : medium.sources()) {
    const ScatterSource& src = sources[source];
    for (int j = 0; j < n; ++j) {
      const float t = length * (float(j) + sampler.next()) / float(n);
      const Rgb before = attenuation(medium.extinction(), t);  // from the ray's origin to the point
      if (!(before.max_component() > 1e-12f)) break;             // too far in: nothing comes back
      const Vec3f point = ray.org + ray.dir * t;
      for (std::uint32_t k = src.first; k < src.first + src.count && k < lights.size(); ++k) {
        Vec3f wi;
        float distance = 0;
        Rgb l_omega;
        if (!whole_light_piece(scene, k, point, ds.jitter, sampler, wi, distance, l_omega)) continue;
        Ray shadow{point, wi, 0.0f, std::isfinite(distance) ? distance * (1 - 1e-4f) : 1e30f};
        ++counters.shadow;
        const Rgb through = shadow_transmittance(scene, shadow, counters, ds.back_faces_pass, &medium);
        if (through.is_black()) continue;
        const float weight = phase(medium.eccentricity(), dot(ray.dir, wi)) * length / (4 * kPi * float(n));
        out.gained += l_omega * through * scattering * before * weight;
      }
    }
  }
  return out;
}

}  // namespace rod
