#include "rod/render/path_integrator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "rod/render/bsdf.h"
#include "rod/render/light_sampling.h"
#include "rod/render/participating_medium.h"

namespace rod {
namespace {

float power_heuristic(float a, float b) {
  const float a2 = a * a, b2 = b * b;
  return a2 + b2 > 0 ? a2 / (a2 + b2) : 0;
}

bool finite(const Rgb& c) { return std::isfinite(c.r) && std::isfinite(c.g) && std::isfinite(c.b); }

}  // namespace

/// What reaches the end of a shadow ray: 1 when nothing is in the way, the product of the
/// straight-through transmittances when only thin glass (or pure specular `trans`) is,
/// 0 when anything opaque is. As Radiance lets source rays through glass; exact, since
/// such surfaces do not deflect light.
Rgb shadow_transmittance(const Scene& scene, Ray ray, RayCounters& counters, bool back_faces_pass,
                         const Medium* medium) {
  // In a medium, or where a mist may change it, every stretch of the ray loses what the
  // medium absorbs there (rayparticipate() for a shadow ray).
  std::optional<Medium> here;
  if (medium != nullptr && (!medium->absent() || !scene.mists().empty())) here = *medium;
  // Nothing in the way crossed no mist either (their boundaries are surfaces).
  if (!scene.occluded(ray)) return here ? here->transmittance(ray.tfar, true) : Rgb(1.0f);
  if (!here && !scene.has_straight_transmitters() && !back_faces_pass) return {};
  Rgb t(1.0f);
  const auto materials = scene.materials();
  // A mist's boundaries count among the surfaces passed: more of them in a medium.
  const int most = here ? 64 : 16;
  for (int crossings = 0; crossings < most; ++crossings) {
    SurfaceHit hit;
    if (!scene.intersect(ray, hit)) return here ? t * here->transmittance(ray.tfar, true) : t;
    ++counters.shadow;
    // A pattern tints what passes (a coloured pane), as for camera rays.
    SurfaceHit shaded = hit;
    std::optional<Material> scratch;
    const Material* met = &materials[hit.material];
    // A shadow ray sees a mirror's alternate material (m_mirror()).
    if (met->kind == MaterialKind::mirror && met->alternate >= 0) met = &materials[std::size_t(met->alternate)];
    const Material& m = scene.shade(*met, shaded, ray.dir, hit.t, scratch);
    const bool proxy = m.is_proxy();  // a BSDF proxy: passed whole
    const bool back_passed = back_faces_pass && m.shadow_passes_back_face && dot(ray.dir, hit.normal) > 0;
    if (here) {
      if (m.mist >= 0) {  // m_mist.c: the medium changes here; it counted up to here first
        const Medium next = here->crossed(scene.mists()[std::size_t(m.mist)], m.color, dot(ray.dir, hit.normal) < 0);
        t *= here->transmittance(hit.t, true);
        here = next;
      } else {
        t *= here->transmittance(hit.t, true);
      }
    }
    if (proxy || back_passed || m.mist >= 0) {
      // passed whole
    } else if (m.through) {  // an aBSDF: its through component (m_bsdf.c passes shadow rays with it)
      t *= bsdf_through(m, shaded.normal, -ray.dir).peak;
    } else {
      t *= straight_transmittance(m, std::fabs(dot(ray.dir, hit.normal)));
    }
    if (t.is_black()) return t;
    // On along the same line, to the same end: a new origin moved off the surface would
    // move the end too, for a slanted ray past a light just behind a pane.
    ray = pass_ray(scene, hit, ray.dir, ray.tfar - hit.t);
    if (ray.tnear >= ray.tfar) return t;
  }
  return {};  // more surfaces than a shadow ray passes
}

Ray pass_ray(const Scene& scene, const SurfaceHit& hit, const Vec3f& dir, float tfar) {
  const float eps = 1e-5f * scene.scale();  // as spawn_ray()'s, measured off the surface
  return Ray{hit.position, dir, eps / std::max(std::fabs(dot(dir, hit.normal)), 0.01f), tfar};
}

Ray spawn_ray(const Scene& scene, const Vec3f& p, const Vec3f& n, const Vec3f& dir, float tfar) {
  // An offset of ~100 float ulps of the scene's largest coordinate clears the surface
  // without visible light leaks at the scales Radiance scenes use (mm to km).
  const float eps = 1e-5f * scene.scale();
  const Vec3f side = dot(dir, n) >= 0 ? n : -n;
  return Ray{p + side * eps, dir, 0.0f, tfar};
}

Rgb trace_path(const Scene& scene, const Ray& camera_ray, Sampler& s, const PathSettings& settings,
               RayCounters& counters) {
  const auto materials = scene.materials();
  const auto lights = scene.lights();
  Rgb radiance, beta(1.0f);
  Ray ray = camera_ray;
  bool specular = true;      // the previous vertex was delta (or the camera): no MIS
  float prev_pdf = 0;        // BSDF pdf of the direction that made `ray`
  Vec3f prev_position = ray.org;
  std::int32_t medium = -1;  // dielectric the ray travels inside, or -1
  int reflections = 0;
  bool passed_back_face = false;  // -bv-: since the last vertex that scattered
  bool scattered = false;         // a vertex scattered the path other than as a mirror does
  ++counters.camera;
  for (int depth = 0; depth < PathSettings::kMaxDepth; ++depth) {
    SurfaceHit hit;
    if (!scene.intersect(ray, hit)) {
      for (const std::uint32_t li : scene.distant_lights()) {
        const Light& l = lights[li];
        if (dot(ray.dir, l.direction) < l.cos_half_angle) continue;
        if (!specular && materials[l.material].lights_nothing()) continue;
        if (source_hidden(settings, materials[l.material], std::numeric_limits<float>::infinity())) continue;
        if (passed_back_face && !specular) continue;  // -bv-: as for a light met past a back face
        const float w = specular ? 1.0f : power_heuristic(prev_pdf, scene.light_pdf(li, ray.org, ray.dir, ray.org));
        radiance += beta * scene.emission(l, ray.org, ray.dir, std::numeric_limits<float>::infinity()) * w;
      }
      break;
    }
    if (medium >= 0) {
      const Rgb& t = materials[std::size_t(medium)].color;
      beta *= Rgb(std::pow(t.r, hit.t), std::pow(t.g, hit.t), std::pow(t.b, hit.t));
    }
    Material scratch;
    const Material* base = &materials[hit.material];
    // A mirror with an alternate material is that material here (Material::alternate).
    if (base->kind == MaterialKind::mirror && base->alternate >= 0) base = &materials[std::size_t(base->alternate)];
    // -i: until the path first scatters (straight passes aside), the materials Radiance
    // calls transparent are passed and any other but an emitter is a Lambertian.
    const bool irradiance = settings.irradiance && reflections == 0 && specular;
    std::optional<Material> shown_base;
    // The side a mixture shows decides -i, -bv- and whether a BSDF proxy is passed.
    if ((irradiance || !settings.back_faces_visible || scene.has_straight_transmitters()) &&
        base->kind == MaterialKind::mixture) {
      shown_base = scene.shade(*base, hit, ray.dir, hit.t, scratch);  // the side shown here
      base = &*shown_base;
    }
    const bool back_passed = back_face_passed(settings, *base, ray.dir, hit.normal);
    // A BSDF proxy: passed by a view (a path that has not scattered yet) and from the
    // side it hides; transmission through it goes on from beyond it.
    const bool proxy = base->is_proxy();
    const bool proxy_passed = base->proxy_passes(scattered, ray.dir, hit.normal);
    const Vec3f beyond = proxy ? scene.proxy_beyond(hit, *base) : hit.position;
    // What passes every ray (an illum's void alternate, a mixture's void side) passes
    // here too, before -i would make it a Lambertian.
    const bool invisible = base->kind == MaterialKind::invisible || base->kind == MaterialKind::antimatter;
    if (proxy_passed) {
      ray = pass_ray(scene, hit, ray.dir);
      continue;
    }
    if ((irradiance && (base->passes_for_irradiance || invisible)) || back_passed) {
      // -bv-: a light found past the back face by this BSDF ray is one whose shadow ray
      // that face stops: Radiance counts it neither way (its shadow ray is blocked, its
      // ambient and specular rays never count sources), so neither does path.
      // A back face that shadow rays pass too (glass, trans, BSDF, aBSDF) hides nothing
      // from next-event estimation: the light beyond it is both strategies'.
      passed_back_face = passed_back_face || (back_passed && !base->shadow_passes_back_face);
      ray = pass_ray(scene, hit, ray.dir);
      continue;
    }
    std::optional<Material> lambertian;  // -i: made only then (a Material is not small)
    if (irradiance && !base->emits()) lambertian = Material::lambertian_for_irradiance(base->object);
    const Material& m = scene.shade(lambertian ? *lambertian : *base, hit, ray.dir, hit.t, scratch);
    const Vec3f wo = -ray.dir;
    const bool front = dot(wo, hit.normal) > 0;
    if (m.emits()) {
      // Radiance's light and glow emit from the front and reflect nothing. A glow of
      // negative radius lights nothing (reference manual): only a camera's view, or a
      // mirror's of it, sees it.
      if (front && (specular || !m.lights_nothing()) && !source_hidden(settings, m, hit.t) &&
          !(passed_back_face && !specular)) {
        float w = 1;
        if (!specular && hit.light >= 0) {
          w = power_heuristic(prev_pdf, scene.light_pdf(std::uint32_t(hit.light), prev_position,
                                                        ray.dir, hit.position));
          // The spotlight's focus falls off as next-event estimation sees it (emission()),
          // so that both strategies estimate the same light; a camera ray or a mirror's
          // sees it unscaled, as Radiance's m_light() does.
          w *= m.spot_focus_scale(source_distance(lights[std::size_t(hit.light)], prev_position, hit.position));
        }
        radiance += beta * m.color * w;
      }
      break;
    }
    // The last vertex that -lr lets scatter: its BSDF-sampled ray will not be traced, so
    // next-event estimation must carry the whole direct light there, not its MIS share.
    const bool last = settings.max_reflections > 0 && reflections >= settings.max_reflections;
    // Next-event estimation from `origin`; `side` (a proxy's): +1 only light on the side
    // wo is on, -1 only light from the other side, 0 both.
    const auto next_event = [&](const Vec3f& origin, int side) {
      LightSample ls;
      if (sample_light(scene, origin, s, ls)) {
        const float facing = dot(ls.wi, hit.normal) * dot(wo, hit.normal);
        if ((side > 0 && facing <= 0) || (side < 0 && facing >= 0)) return;
        float bsdf_pdf = 0;
        const Rgb f = eval_bsdf(m, hit.normal, wo, ls.wi, bsdf_pdf);
        if (!f.is_black()) {
          Ray shadow = spawn_ray(scene, origin, hit.normal, ls.wi);
          if (!std::isinf(ls.distance)) {
            // Aim from the offset origin at the sampled point itself and stop just short
            // of it, so that the light's own surface does not shadow it.
            const Vec3f to_light = ls.point - shadow.org;
            const float len = length(to_light);
            shadow.dir = to_light / len;
            shadow.tfar = len * (1 - 1e-4f);
          }
          ++counters.shadow;
          if (shadow.tfar > 0) {
            // Past a BSDF proxy the shadow ray meets its detail geometry while a BSDF ray
            // scatters by its data and goes on: the two stand-ins for the same light, one
            // weight each. (Weighting the shadow ray whole, as if the BSDF ray could not
            // reach the light, made a plate lit through a proxy 1.36 x rpict's, against
            // 1.04 with the power heuristic.)
            const Rgb through = shadow_transmittance(scene, shadow, counters, !settings.back_faces_visible);
            if (!through.is_black()) {
              // A source the BSDF's ray would not see (-dv-) is all next-event estimation's.
              const bool hidden = source_hidden(settings, materials[lights[ls.light].material], ls.distance);
              const float w = last || hidden ? 1.0f : power_heuristic(ls.pdf, bsdf_pdf);
              radiance += beta * f * through * ls.radiance * (w / ls.pdf);
            }
          }
        }
      }
    };
    if (!m.is_delta() && !lights.empty()) {
      if (proxy) {  // reflection at the surface, transmission from beyond it
        next_event(hit.position, 1);
        next_event(beyond, -1);
      } else {
        next_event(hit.position, 0);
      }
    }
    BsdfSample bs;
    if (!sample_bsdf(m, hit.normal, wo, s, bs)) break;
    beta *= bs.weight;
    if (!finite(beta) || beta.is_black()) break;
    if (m.kind == MaterialKind::dielectric && bs.transmitted)
      medium = front ? scene.medium_of(m, hit.material) : -1;
    if (!bs.straight) {
      // A straight pass (thin glass, invisible) is not a new vertex for MIS: next-event
      // estimation sees through it from the last real vertex, so a light found behind
      // it is weighted against that vertex's BSDF pdf.
      specular = bs.delta;
      scattered = scattered || !bs.delta;
      passed_back_face = false;
      prev_pdf = bs.pdf;
      prev_position = proxy && bs.transmitted ? beyond : hit.position;
      ++reflections;
      if (settings.max_reflections > 0 && reflections > settings.max_reflections) break;
      const float weight = beta.max_component();
      if (settings.min_weight > 0 && weight < settings.min_weight) {
        const float q = weight / settings.min_weight;
        if (s.next() >= q) break;
        beta = beta / q;
      }
    }
    ray = bs.straight ? pass_ray(scene, hit, bs.wi)
                      : spawn_ray(scene, proxy && bs.transmitted ? beyond : hit.position, hit.normal, bs.wi);
    ++counters.bounce;
  }
  return finite(radiance) ? radiance : Rgb{};
}

}  // namespace rod
