#include "rod/render/ic_integrator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "rod/cache/record_io.h"
#include "rod/render/bsdf.h"

namespace rod {
namespace {

/// Radiance's ray kinds, as far as they change what a ray sees.
enum class RayKind : std::uint8_t {
  camera,    ///< sees light sources
  reflected, ///< mirror, glass, pure specular: sees light sources
  ambient,   ///< hemisphere sample: a direct source counts nothing (already counted)
  specular,  ///< rough specular sample: likewise (highlights come from direct_light)
};

constexpr float kAverageReflectance = 0.5f;  // Radiance's AVGREFL
/// The deepest rays within rays: -lr counts reflections only (child()), and each level
/// keeps a few Materials on the stack (some kB), so the recursion has a cap of its own.
constexpr int kMaxRecursion = 256;

bool finite(const Rgb& c) { return std::isfinite(c.r) && std::isfinite(c.g) && std::isfinite(c.b); }

class Tracer {
 public:
  Tracer(const IcContext& c, Sampler& s, RayCounters& rays, IcCounters& counters)
      : m_c(c), m_s(s), m_rays(rays), m_counters(counters),
        m_materials(c.scene.materials()), m_lights(c.scene.lights()), m_scene_medium(c.settings.medium),
        m_media(!m_scene_medium.absent() || !c.scene.mists().empty()) {
    m_scatter.jitter = c.settings.direct.jitter;
    m_scatter.back_faces_pass = !c.settings.limits.back_faces_visible;
  }

  /// What a ray sees how far away (ray.h's raydistance()): the hit's distance, or where
  /// the surface's own rays found what the ray shows: past a straight transmission that
  /// outweighs the surface's diffuse parts (rxt), or, when a pure reflection is more than
  /// half the ray's value, in a flat mirror (rmt). An ambient sample's distance is this:
  /// a record under a window or among BRTDfunc shells is sized by what lies beyond them,
  /// not by the pane or shell in front (Radiance's gymbal.rad: records on its shells had
  /// the least radius, 13 x as many as rpict's and 2,900 rays each).
  /// The callers ask a child for its distance (child()'s `seen`) only where it counts:
  /// a reflection's from a flat surface, a transmission's by the material's rule.
  struct Reach {
    explicit Reach(float hit) : at(hit), through(hit) {}
    float at;                                             ///< rot: the hit's distance
    float through;                                        ///< rxt
    float mirror = std::numeric_limits<float>::infinity();  ///< rmt
    Rgb mirrored;                                         ///< mcol: the pure reflection's value
    float distance(const Rgb& value) const {
      return brightness(mirrored) > 0.5f * brightness(value) ? mirror : through;
    }
    /// A pure reflection's value `got` and the distance `beyond` its ray saw (< 0: not
    /// asked for, or the ray not traced).
    void reflected(const Rgb& got, float beyond) {
      mirrored = got;
      mirror = at + std::max(beyond, 0.0f);
    }
    /// A straight or redirected ray's distance `beyond` (< 0: not asked for, or not traced).
    void passed(float beyond) {
      if (beyond >= 0) through = at + beyond;
    }
  };

  /// Radiance along `ray`; `first` (when given) gets the distance it sees (Reach) and, when
  /// that is its hit's, the hit's normal (infinity if none). `weight`: the ray's weight in
  /// the image; `level`: ambient bounces so far.
  /// The ray starts in the medium of the point it leaves (m_volume).
  Rgb trace(Ray ray, RayKind kind, float weight, int level, int reflections, std::int32_t medium,
            SampleHit* first) {
    float travelled = 0;
    // A participating medium (-me, mists): each stretch of the ray loses and gains light
    // there (rayparticipate()), and a mist's boundary changes the medium beyond it.
    // rayorigin(): a ray spawned past a stretch weighs less by what the medium took
    // there: the ray on through a boundary, and the rays of the hit (m_spawn), not the
    // hit's own shading.
    std::optional<Medium> here;
    if (m_media) here = *m_volume;
    Rgb gain(1.0f), gained;
    const auto stretch = [&](const Ray& r, float length) {
      if (!here) return;
      const Participation p = participate(m_c.scene, *here, r, length, m_c.settings.ambient_value, m_scatter, m_s, m_rays);
      gained += gain * p.gained;
      gain *= p.transmittance;
    };
    const auto result = [&](const Rgb& value) { return here ? gained + gain * value : value; };
    for (int guard = 0; guard < 64; ++guard) {  // invisible surfaces passed straight
      SurfaceHit hit;
      if (!m_c.scene.intersect(ray, hit)) {
        if (first) *first = SampleHit{};
        stretch(ray, std::numeric_limits<float>::infinity());
        return result(escaped(ray, kind));
      }
      travelled += hit.t;
      Rgb attenuation(1.0f);
      if (medium >= 0) {
        const Rgb& t = m_materials[std::size_t(medium)].color;
        attenuation = Rgb(std::pow(t.r, hit.t), std::pow(t.g, hit.t), std::pow(t.b, hit.t));
      }
      std::optional<Material> mixed;
      const Material& m = shown_material(hit, ray.dir, travelled, mixed);
      if (hides_sources(kind) && hit.light >= 0 && m_lights[std::size_t(hit.light)].illum &&
          dot(ray.dir, hit.normal) < 0) {
        // An illum met from its front by an ambient or rough-specular ray: its light is
        // direct_light()'s (source.c's badcomponent()); from behind, or by any other ray,
        // the illum is its alternate material (passillum()).
        if (first) *first = SampleHit{travelled, hit.normal};
        stretch(ray, hit.t);
        return result({});
      }
      if (passes(m, kind, ray.dir, hit.normal)) {
        if (here && m.mist >= 0) {  // m_mist.c: the medium changes here; it counted up to here first
          // Its ray on through the boundary is rayorigin()'s, weighed by the medium before
          // the change, and not traced at weight 0 or below -lw: then it sees nothing
          // beyond, and the medium is not mended either.
          weight *= here->weight_factor(hit.t);
          const float least = m_c.settings.limits.min_weight;
          if (!(weight > 0) || (least > 0 && weight < least)) {
            if (first) *first = SampleHit{travelled, hit.normal};
            stretch(ray, hit.t);
            return result({});
          }
          const Medium next = crossed_mist(*here, hit, m, ray.dir, travelled);
          stretch(ray, hit.t);
          *here = next;
        } else {
          if (here) weight *= here->weight_factor(hit.t);  // raytrans()'s ray is rayorigin()'s too
          stretch(ray, hit.t);
        }
        ray = pass_ray(m_c.scene, hit, ray.dir);
        continue;
      }
      if (first) *first = SampleHit{travelled, hit.normal};
      stretch(ray, hit.t);
      const Medium* outer = m_volume;
      const float outer_spawn = m_spawn;
      if (here) {  // the medium of this hit, and what it left of the weight, for the rays it spawns
        m_volume = &*here;
        m_spawn = here->weight_factor(hit.t);
      }
      Reach reach(travelled);
      const Rgb shaded = shade(ray, hit, m, kind, weight, level, reflections, medium, travelled, first ? &reach : nullptr);
      if (first) {
        const float seen = reach.distance(shaded);
        if (seen != travelled) *first = SampleHit{seen, {}};  // a point seen beyond the hit: its normal unknown
      }
      const Rgb value = attenuation * shaded;
      m_volume = outer;
      m_spawn = outer_spawn;
      return result(value);
    }
    return {};
  }

  /// The medium past mist `m`'s boundary at `hit`, met along `dir` by a ray in `here`: its
  /// extinction with the mist's patterns applied. Out of line, so that trace()'s frame,
  /// which every ray of every scene has, stays as small as it was without media.
  [[gnu::noinline]] Medium crossed_mist(Medium& here, const SurfaceHit& hit, const Material& m, const Vec3f& dir,
                                        float travelled) const {
    Material scratch;
    SurfaceHit at = hit;
    const Rgb extinction = m_c.scene.shade(m, at, dir, travelled, scratch).color;
    return here.crossed(m_c.scene.mists()[std::size_t(m.mist)], extinction, dot(dir, hit.normal) < 0);
  }

  /// trace() of a camera ray whose first intersection is known: `hit`, or none.
  Rgb trace_camera_from(const Ray& ray, const SurfaceHit* hit) {
    if (m_media) return trace(ray, RayKind::camera, 1.0f, 0, 0, -1, nullptr);  // the medium on the way to `hit`
    if (!hit) return escaped(ray, RayKind::camera);
    std::optional<Material> mixed;
    SurfaceHit shown = *hit;
    const Material& m = shown_material(shown, ray.dir, hit->t, mixed);
    if (passes(m, RayKind::camera, ray.dir, shown.normal))
      return trace(pass_ray(m_c.scene, shown, ray.dir), RayKind::camera, 1.0f, 0, 0, -1, nullptr);
    return shade(ray, shown, m, RayKind::camera, 1.0f, 0, 0, -1, hit->t);
  }

 private:
  /// The material at `hit` for a ray along `dir` that travelled `t`: a mixture becomes the
  /// side it shows there (shaded into `scratch`), any other stays itself.
  const Material& shown_material(SurfaceHit& hit, const Vec3f& dir, float t, std::optional<Material>& scratch) const {
    const Material& base = m_materials[hit.material];
    return base.kind == MaterialKind::mixture ? m_c.scene.shade(base, hit, dir, t, scratch.emplace()) : base;
  }
  /// Passed straight through by every ray: an invisible surface (a mixture's void side
  /// among them), or an antimatter met as a mixture's side or a cut face's material, as
  /// path passes it.
  static bool passes(const Material& m) {
    return m.kind == MaterialKind::invisible || m.kind == MaterialKind::antimatter;
  }
  /// Passed by a ray of `kind` along `dir` meeting a surface of geometric normal `n`: as
  /// above, and with -i what Radiance calls transparent (by a camera ray, or one that went
  /// on straight through from it), with -bv- a back face.
  bool passes(const Material& m, RayKind kind, const Vec3f& dir, const Vec3f& n) const {
    return passes(m) || (m.passes_for_irradiance && irradiance_ray(kind)) ||
           back_face_passed(m_c.settings.limits, m, dir, n) || void_alternate_passes(m, kind, dir, n) ||
           m.proxy_passes(hides_sources(kind), dir, n);  // scattered: descended from an ambient or rough-specular ray
  }
  /// A mirror whose alternate material is void, met by a ray that sees the alternate
  /// (m_mirror()'s passOK: from behind, or not an ambient or rough-specular ray).
  bool void_alternate_passes(const Material& m, RayKind kind, const Vec3f& dir, const Vec3f& n) const {
    return m.kind == MaterialKind::mirror && m.alternate >= 0 &&
           m_materials[std::size_t(m.alternate)].kind == MaterialKind::invisible &&
           (dot(dir, n) > 0 || !hides_sources(kind));
  }
  /// -i: a camera ray sees the first surface it does not pass as a Lambertian.
  bool irradiance_ray(RayKind kind) const { return m_c.settings.limits.irradiance && kind == RayKind::camera; }

  Rgb escaped(const Ray& ray, RayKind kind) const {
    Rgb sum;
    for (const std::uint32_t li : m_c.scene.distant_lights()) {
      const Light& l = m_lights[li];
      if (dot(ray.dir, l.direction) < l.cos_half_angle) continue;
      const Material& lm = m_materials[l.material];
      if (hides_sources(kind) && (is_direct_source(lm, std::numeric_limits<float>::infinity()) || lm.lights_nothing()))
        continue;
      if (source_hidden(m_c.settings.limits, lm, std::numeric_limits<float>::infinity())) continue;  // -dv-
      sum += m_c.scene.emission(l, ray.org, ray.dir, std::numeric_limits<float>::infinity());
    }
    return sum;
  }

  static bool hides_sources(RayKind k) { return k == RayKind::ambient || k == RayKind::specular; }
  /// The kind of a pure specular child (roughness-0 plastic or metal, glass's reflection, a
  /// dielectric): one that descends from an ambient or rough-specular ray still sees no
  /// direct source, however many such bounces lie between, as in Radiance (source.c's
  /// badcomponent: ray kinds accumulate). A `mirror` that makes no virtual sources keeps
  /// showing them (shade()).
  static RayKind pure_child(RayKind parent) { return hides_sources(parent) ? RayKind::specular : RayKind::reflected; }

  /// Whether a ray of weight `w` would surely not be traced (continue_ray() without its
  /// Russian roulette).
  bool cut_off(float w, int reflections) const {
    const auto& limits = m_c.settings.limits;
    if (m_depth >= kMaxRecursion) return true;
    if (limits.max_reflections > 0 && reflections > limits.max_reflections) return true;
    if (reflections > PathSettings::kMaxDepth) return true;
    return limits.min_weight > 0 && w < limits.min_weight && limits.max_reflections > 0;
  }

  /// Whether a new ray of weight `w` is traced (rpict's -lr/-lw); `w` may grow by
  /// Russian roulette, `scale` gets the factor to apply.
  bool continue_ray(float& w, int reflections, float& scale) {
    const auto& limits = m_c.settings.limits;
    scale = 1;
    if (limits.max_reflections > 0 && reflections > limits.max_reflections) return false;
    if (reflections > PathSettings::kMaxDepth) return false;
    if (limits.min_weight > 0 && w < limits.min_weight) {
      if (limits.max_reflections > 0) return false;
      const float q = w / limits.min_weight;
      if (m_s.next() >= q) return false;
      scale = 1 / q;
      w = limits.min_weight;
    }
    return true;
  }

  /// A reflected or transmitted ray; `straight`: through the surface along the parent's
  /// line (pass_ray()); `transmitted` (implied by `straight`): to the other side. As
  /// Radiance's rlvl, -lr counts reflections only (ray.h's RAYREFL: reflected, reflected
  /// ambient and specular rays), not rays that pass or refract through a surface: with
  /// each counted, camera rays through a dielectric cube and its bubble had made records
  /// whose own rays -lr cut short, too dark by 70 times, black patches on the floor of
  /// Radiance's mirror.rif. The depth of the recursion keeps its own cap.
  /// `seen` (when given): the distance the ray saw (Reach), left as it was when the ray is
  /// not traced.
  Rgb child(const SurfaceHit& hit, const Vec3f& dir, const Rgb& coef, RayKind kind, float weight,
            int level, int reflections, std::int32_t medium, bool straight = false, bool transmitted = false,
            float* seen = nullptr) {
    // rayorigin(): the coefficient's largest channel (sintens()), as Radiance weighs it.
    float w = weight * m_spawn * coef.max_component();
    float scale = 1;
    const int bounced = reflections + (straight || transmitted ? 0 : 1);
    if (!(w > 0) || m_depth >= kMaxRecursion || !continue_ray(w, bounced, scale)) return {};
    ++m_rays.bounce;
    const Ray r = straight ? pass_ray(m_c.scene, hit, dir) : spawn_ray(m_c.scene, hit.position, hit.normal, dir);
    ++m_depth;
    SampleHit beyond;
    const Rgb got = trace(r, kind, w, level, bounced, medium, seen ? &beyond : nullptr);
    --m_depth;
    if (seen) *seen = beyond.distance;
    return coef * scale * got;
  }

  /// `reach` (when given) gets what the ray sees how far away (Reach).
  Rgb shade(const Ray& ray, const SurfaceHit& geometric, const Material& base, RayKind kind, float weight,
            int level, int reflections, std::int32_t medium, float travelled, Reach* reach = nullptr) {
    SurfaceHit hit = geometric;  // its normal becomes the shading normal where a texture moves it
    std::optional<Material> scratch;
    std::optional<Material> lambertian;  // -i: made only then (a Material is not small)
    if (irradiance_ray(kind) && !base.emits()) lambertian = Material::lambertian_for_irradiance(base.object);
    const Material& m = m_c.scene.shade(lambertian ? *lambertian : base, hit, ray.dir, travelled, scratch);
    const Vec3f wo = -ray.dir;
    const bool front = dot(wo, hit.normal) > 0;
    switch (m.kind) {
      case MaterialKind::light:
      case MaterialKind::glow:
        // source.c, m_light: both emit from the front only (black behind, with -bv+).
        if (!front) return {};
        if (hides_sources(kind) && hit.light >= 0 && is_direct_source(m, travelled)) return {};
        if (hides_sources(kind) && m.lights_nothing()) return {};  // badcomponent(): distglow() fails
        if (source_hidden(m_c.settings.limits, m, travelled)) return {};  // -dv-
        return m.color;
      case MaterialKind::mirror: {
        if (m.alternate >= 0) {
          // m_mirror(): every ray but an ambient or rough-specular one from the front sees
          // the alternate material (a void one passes it: passes() above), and those too
          // when it is transparent; the others meet the mirror, and shadow rays relaying a
          // light (VirtualSources::transmittance()) the mirror always.
          const Material& alt = m_materials[std::size_t(m.alternate)];
          if (alt.kind != MaterialKind::invisible && (!front || !hides_sources(kind) || alt.passes_for_irradiance))
            return shade(ray, geometric, alt, kind, weight, level, reflections, medium, travelled, reach);
        }
        if (!front) return {};  // m_mirror(): its back is black (with -bv-, passed before here)
        // A mirror that relays lights (virtual sources, -dr) keeps an ambient ray's kind:
        // the lights it shows that ray are direct_light()'s (badcomponent()). Any other
        // shows them to every ray, RoD's stand-in for the virtual sources it lacks.
        const bool relays = m_c.virtual_sources != nullptr && m_c.virtual_sources->relays(hit);
        float beyond = -1;
        const Rgb got = child(hit, reflect(wo, hit.normal), m.color, relays ? pure_child(kind) : RayKind::reflected,
                              weight, level, reflections, medium, false, false, reach && hit.flat ? &beyond : nullptr);
        if (reach) reach->reflected(got, beyond);
        return got;
      }
      case MaterialKind::prism: {  // each redirection a child, as m_prism.c traces them
        Rgb sum;
        for (std::size_t b = 0; b < 2; ++b) {
          if (!(m.redirect_coef[b] > 0)) continue;
          float beyond = -1;  // m_direct.c: from a flat surface each redirection sets rxt, the last one kept
          sum += child(hit, m.redirect[b], Rgb(m.redirect_coef[b]), pure_child(kind), weight, level, reflections,
                       medium, false, true, reach && hit.flat ? &beyond : nullptr);  // redirect(): a TRANS ray
          if (reach) reach->passed(beyond);
        }
        return sum;
      }
      case MaterialKind::glass: {
        Rgb refl, trans;
        const Vec3f n = front ? hit.normal : -hit.normal;
        thin_glass(m.color, m.ior, std::fabs(dot(wo, n)), refl, trans);
        // The straight pass first, as glass.c traces them; it keeps the ray's kind: glass
        // does not deflect sources.
        float through = -1, mirror = -1;
        const Rgb passed = child(hit, -wo, trans, kind, weight, level, reflections, medium, true, false,
                                 reach ? &through : nullptr);
        const Rgb got = child(hit, reflect(wo, n), refl, pure_child(kind), weight, level, reflections, medium, false,
                              false, reach && hit.flat ? &mirror : nullptr);
        if (reach) {
          reach->passed(through);
          reach->reflected(got, mirror);
        }
        return got + passed;
      }
      case MaterialKind::dielectric: {
        const Vec3f n = front ? hit.normal : -hit.normal;
        const float eta = front ? m.ior : 1 / m.ior;
        float cos_t = 0;
        const float cos_o = std::fabs(dot(wo, n));
        const float f = fresnel_dielectric(cos_o, eta, cos_t);
        // dielectric.c: the distances beyond count from a flat surface only.
        float mirror = -1, through = -1;
        const Rgb got = child(hit, reflect(wo, n), Rgb(f), pure_child(kind), weight, level, reflections, medium,
                              false, false, reach && hit.flat ? &mirror : nullptr);
        Rgb sum = got;
        if (f < 1) {
          const Vec3f t = normalize(-wo / eta + n * (cos_o / eta - cos_t));
          sum += child(hit, t, Rgb(1 - f), pure_child(kind), weight, level, reflections,
                       front ? m_c.scene.medium_of(m, hit.material) : -1, false, true,
                       reach && hit.flat ? &through : nullptr);
        }
        if (reach) {
          reach->passed(through);
          reach->reflected(got, mirror);
        }
        return sum;
      }
      default: {
        if (m.is_proxy()) {
          // A BSDF proxy met by a ray that scatters: its transmission from beyond it.
          SurfaceHit beyond = hit;
          beyond.position = m_c.scene.proxy_beyond(geometric, m);
          return shade_normal(hit, m, wo, kind, weight, level, reflections, medium, travelled, &beyond, reach);
        }
        return shade_normal(hit, m, wo, kind, weight, level, reflections, medium, travelled, nullptr, reach);
      }
    }
  }

  static Vec3f reflect(const Vec3f& wo, const Vec3f& n) { return n * (2 * dot(wo, n)) - wo; }

  /// `travelled`: the ray's length to `hit` (a camera ray's sets the pixel's footprint).
  /// `beyond` (a BSDF proxy): where its transmission is computed from.
  /// `reach`: as shade()'s.
  Rgb shade_normal(const SurfaceHit& hit, const Material& m, const Vec3f& wo, RayKind kind, float weight,
                   int level, int reflections, std::int32_t medium, float travelled,
                   const SurfaceHit* beyond = nullptr, Reach* reach = nullptr) {
    const SurfaceHit& far = beyond != nullptr ? *beyond : hit;
    const Vec3f n = dot(wo, hit.normal) >= 0 ? hit.normal : -hit.normal;
    const NormalLobes l = lobes_at(m, hit.normal, wo, !hides_sources(kind));
    Rgb sum;
    // A function material's cache value is multiplied as m_brdf.c's multambient() calls are.
    Rgb ambient_front = l.function ? l.function->ambient_reflect : l.diffuse_reflect;
    Rgb ambient_back = l.function ? l.function->ambient_transmit : l.diffuse_transmit;
    const float st = m_c.settings.specular_threshold;
    // Specular reflection and transmission: a mirror-like ray when pure; one sampled ray
    // when rough and above -st, else the lobe joins that side's ambient (normal.c's
    // SP_RBLT and SP_TBLT).
    auto specular = [&](const Rgb& lobe, bool transmit, const Vec3f& pure_dir, Rgb& ambient_side) {
      if (lobe.max_component() <= 1e-6f) return;
      if (l.pure) {
        // normal.c and m_brdf.c: a straight ray that outweighs the diffuse parts (BRTDfunc's
        // stands at 1, its dummy) says how far the ray sees; a reflection from a flat surface too.
        const bool counts = transmit ? (l.function ? 1.0f : brightness(lobe)) >
                                           brightness(l.diffuse_transmit) + brightness(l.diffuse_reflect)
                                     : hit.flat;
        float seen = -1;
        const Rgb got = child(hit, pure_dir, lobe, pure_child(kind), weight, level, reflections, medium, transmit,
                              false, reach && counts ? &seen : nullptr);
        sum += got;
        if (reach && transmit) reach->passed(seen);
        if (reach && !transmit) reach->reflected(got, seen);
      } else if (brightness(lobe) > st) {
        Vec3f wi;
        Rgb w;
        if (sample_rough_specular(l, n, wo, transmit, m_s, wi, w))
          sum += child(transmit ? far : hit, wi, w, RayKind::specular, weight, level, reflections, medium, false,
                       transmit);
      } else {
        ambient_side += lobe;
      }
    };
    specular(l.specular_reflect, false, reflect(wo, n), ambient_front);
    specular(l.specular_transmit, true, -wo, ambient_back);
    // An aBSDF's through component, for a view ray (not one descended from an ambient or
    // rough-specular ray): on straight, keeping its kind (sample_sdf()'s view sample).
    if (l.through_apart) {  // m_bsdf.c: its distance beyond always counts
      float seen = -1;
      sum += child(hit, -wo, l.through.peak, kind, weight, level, reflections, medium, true, false,
                   reach ? &seen : nullptr);
      if (reach) reach->passed(seen);
    }
    if (!m_lights.empty()) {
      DirectSettings ds = m_c.settings.direct;
      ds.back_faces_pass = !m_c.settings.limits.back_faces_visible;  // -bv- (one setting, in limits)
      ds.virtual_sources = m_c.virtual_sources;
      if (m_media) ds.medium = m_volume;
      const bool seen = kind == RayKind::camera || kind == RayKind::reflected;
      if (beyond == nullptr) {
        // The lobes direct_light() would make again, unless an aBSDF's peak is traced
        // apart here (its direct light keeps the rest in the peak's patches, as Radiance).
        sum += direct_light(m_c.scene, m, hit, wo, weight, sum, ds, m_s, m_rays, seen, m_c.sources,
                            l.through_apart ? nullptr : &l);
      } else {  // a proxy: reflection at its surface, transmission from beyond it
        const NormalLobes reflected = one_side(l, true), transmitted = one_side(l, false);
        sum += direct_light(m_c.scene, m, hit, wo, weight, sum, ds, m_s, m_rays, seen, m_c.sources, &reflected);
        sum += direct_light(m_c.scene, m, far, wo, weight, sum, ds, m_s, m_rays, seen, m_c.sources, &transmitted);
      }
    }
    const float camera_distance = kind == RayKind::camera ? travelled : -1.0f;
    if (ambient_front.max_component() > 1e-6f)
      sum += ambient_front * ambient(hit, n, weight, level, reflections, camera_distance);
    if (ambient_back.max_component() > 1e-6f)
      sum += ambient_back * ambient(far, -n, weight, level, reflections, camera_distance, true);
    return sum;
  }

  /// The width of the camera ray's pixel at `distance` along it (IcContext::footprint_view).
  float footprint(float distance) const {
    if (!m_c.footprint_view) return 0;
    const PixelFootprint f = pixel_footprint(*m_c.footprint_view, m_c.footprint_size, m_c.footprint_x, m_c.footprint_y);
    return float(f.width) + distance * float(f.angle);
  }

  /// E/pi arriving on the side `n` of the hit: from the cache, a new record, or -av.
  /// `camera_distance`: a camera ray's length to `hit`, for its pixel's footprint there
  /// (negative for any other ray: no footprint).
  Rgb ambient(const SurfaceHit& hit, const Vec3f& n, float weight, int level,
              int reflections, float camera_distance, bool through = false) {
    const IcSettings& st = m_c.settings;
    if (level >= st.ambient_bounces || st.divisions <= 0) return ambient_value();
    const Vec3f p = hit.position;
    SegmentBlocked blocked;
    if (st.guards.leak)
      blocked = [this](const Vec3f& from, const Vec3f& to) {
        const Vec3f d = to - from;
        const float len = length(d);
        if (!(len > 0)) return false;
        ++m_rays.shadow;
        return m_c.scene.occluded(Ray{from, d / len, 0.0f, len});
      };
    // The full weight of a record of this level (ambient.c, makeambient: AVGREFL^level).
    // A ray's weight as the lookup compares it is at most that: RoD's weights carry Monte
    // Carlo factors that Radiance's (its coefficients' brightness) do not, such as a rough
    // specular sample's, which may exceed 1; uncapped, they refused full records (the
    // corridor's warm 500 x 500 frame made 2,140 records instead of 726).
    const float full_weight = std::pow(kAverageReflectance, float(level));
    if (st.accuracy > 0) {
      ++m_counters.lookups;
      Rgb value;
      const float scale = level == 0 ? m_c.reach_scale : 1.0f;
      const float ray_weight = std::min(weight, full_weight);
      const bool on_miss = m_c.reach_on_miss && scale > 1;
      if (m_c.cache.lookup(p, n, level, blocked, value, on_miss ? 1.0f : scale, ray_weight)) {
        ++m_counters.hits;
        return value;
      }
      // --selective-aa fallback: a pixel that gets few rays takes a record from a little
      // farther away rather than 700 rays for a new one. The second lookup repeats the
      // first's search with larger boxes; it runs only on a miss (1 lookup in 2,000 in the
      // corridor's warm frames), where a new record would cost hundreds of lookups.
      if (on_miss && m_c.cache.lookup(p, n, level, blocked, value, scale, ray_weight)) {
        ++m_counters.hits;
        ++m_counters.far_hits;
        return value;
      }
    }
    // Past -lr (or below -lw with a fixed -lr) every sample would be cut: Radiance uses
    // -av and makes no record (samp_hemi()'s "utter failure", multambient()'s dumbamb).
    // A record of those cut samples would be black with the largest reach, served to
    // every ray of its weight around it.
    if (cut_off(weight * m_spawn * kAverageReflectance, reflections + (through ? 0 : 1))) return ambient_value();
    // A new record, with Radiance's weight (ambient.c, makeambient): 0.5^level, less
    // for rays that matter little. Radiance's test takes the ray's weight, not times the
    // surface's reflectance: with the reflectance, more records were coarse, and the lookup's
    // weight test (IrradianceCache::lookup) made rays remake them (office, 64 x 43 -ab 8
    // -aa .3: 66k records in 14.9 s where 28k took 11.1 s, relMSE 0.0097 against 0.0060).
    float record_weight = full_weight;
    if (weight < 0.1f * record_weight) record_weight = 1.25f * weight;
    HemisphereSettings hs;
    hs.divisions = int(float(st.divisions) * record_weight);
    hs.super_samples = int(float(st.super_samples) * record_weight);
    hs.min_reach = camera_distance >= 0 ? footprint(camera_distance) : 0.0f;
    const float sample_weight = weight * m_spawn * kAverageReflectance;
    const Vec3f origin_normal = n;
    const int bounced = reflections + (through ? 0 : 1);  // a TAMBIENT ray is no reflection
    auto trace_sample = [&](const Vec3f& dir, SampleHit& first) {
      ++m_counters.ambient_rays;
      ++m_rays.bounce;
      const Ray r = spawn_ray(m_c.scene, p, origin_normal, dir);
      float w = sample_weight, scale = 1;
      if (m_depth >= kMaxRecursion || !continue_ray(w, bounced, scale)) {
        first = SampleHit{};
        return Rgb{};
      }
      ++m_depth;
      const Rgb got = trace(r, RayKind::ambient, w, level + 1, bounced, -1, &first) * scale;
      --m_depth;
      return got;
    };
    const std::int64_t rays_before = m_rays.total();
    const HemisphereResult made = sample_hemisphere(p, n, level, record_weight, hs,
                                                    m_c.cache.settings(), m_s, trace_sample);
    if (!made.ok) return ambient_value();
    ++m_counters.records_made;
    if (m_c.average) {
      const float b = brightness(made.record.value);
      if (b > 0) {
        m_c.average->log_sum.fetch_add(std::log(double(b)), std::memory_order_relaxed);
        m_c.average->count.fetch_add(1, std::memory_order_relaxed);
      }
    }
    // Only records that a cache file or a farm batch would accept (finite, unit normal).
    if (st.accuracy > 0 && check_record(made.record)) {
      m_c.cache.insert(made.record);
      // A record kept for later rays: its rays are not what another ray here would cost
      // (with -aa 0, or a record refused, they are paid again). Level 0 only: every deeper
      // record is made inside a level-0 record's hemisphere.
      if (level == 0) m_counters.record_rays += m_rays.total() - rays_before;
    }
    return made.record.value;
  }

  /// -av, blended by -aw with the geometric mean of the values computed so far.
  Rgb ambient_value() const {
    const IcSettings& st = m_c.settings;
    if (st.ambient_value_weight <= 0 || !m_c.average) return st.ambient_value;
    const std::int64_t n = m_c.average->count.load(std::memory_order_relaxed);
    if (n == 0) return st.ambient_value;
    const double sum = m_c.average->log_sum.load(std::memory_order_relaxed);
    const double aw = st.ambient_value_weight;
    const double log_refl = std::log(double(kAverageReflectance));
    const double l = brightness(st.ambient_value);
    if (l > 1e-9) {
      const double d = std::exp((std::log(l) * aw + sum + log_refl * double(n)) / (aw + double(n)));
      return st.ambient_value * float(d / l);
    }
    return Rgb(float(std::exp(sum / double(n) + log_refl)));
  }

  const IcContext& m_c;
  Sampler& m_s;
  RayCounters& m_rays;
  IcCounters& m_counters;
  int m_depth = 0;  ///< rays traced within rays: the recursion's depth (capped at kMaxRecursion)
  std::span<const Material> m_materials;
  std::span<const Light> m_lights;
  const Medium m_scene_medium;  ///< -me -ma -mg: where camera rays start
  const bool m_media;           ///< a medium anywhere (-me, or a mist): rays look at it
  /// The medium at the point being shaded, which the rays it spawns start in.
  const Medium* m_volume = &m_scene_medium;
  /// What the medium left of the weight of the rays spawned at the point being shaded
  /// (rayorigin(); 1 without a medium); the point's own shading keeps its ray's weight.
  float m_spawn = 1;
  DirectSettings m_scatter;     ///< the in-scattering samples' shadow rays (-dj, -bv)
};

}  // namespace

CacheSettings cache_settings_for(const Scene& scene, const IcSettings& settings) {
  CacheSettings c;
  c.accuracy = settings.accuracy;
  c.guards = settings.guards;
  c.model = settings.records;
  const Vec3f extent = scene.bounds_max() - scene.bounds_min();
  const float size = std::max({extent.x, extent.y, extent.z});
  set_radius_limits(c, size, settings.resolution);
  return c;
}

Rgb trace_ic(const IcContext& context, const Ray& camera_ray, Sampler& sampler, RayCounters& rays,
             IcCounters& counters) {
  ++rays.camera;
  Tracer t(context, sampler, rays, counters);
  const Rgb value = t.trace(camera_ray, RayKind::camera, 1.0f, 0, 0, -1, nullptr);
  return finite(value) ? value : Rgb{};
}

Rgb trace_ic_from(const IcContext& context, const Ray& camera_ray, const SurfaceHit* first_hit, Sampler& sampler,
                  RayCounters& rays, IcCounters& counters) {
  Tracer t(context, sampler, rays, counters);
  const Rgb value = t.trace_camera_from(camera_ray, first_hit);
  return finite(value) ? value : Rgb{};
}

}  // namespace rod
