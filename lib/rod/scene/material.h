#pragma once
/// Materials as the renderer sees them: Radiance's material types with their argument
/// meanings and units (Radiance reference manual, "Materials").
#include <array>
#include <cmath>
#include <cstdint>
#include <string>

#include "rod/math/vec.h"
#include "rod/scene/klems_bsdf.h"
#include "rod/scene/scene_description.h"

namespace rod {

class PatternSet;
class Transform;

/// What m_brdf.c's functions see at a point of a `brdf_function` surface, in the frame of
/// the surface's placement (an instance's own coordinates).
struct BrdfPoint {
  Vec3f position, normal{0, 0, 1}, dir{0, 0, -1};  ///< the hit, its unperturbed front normal, the ray (unit)
  float t = 0;                                    ///< the ray's length to the hit
  Vec3f perturbed{0, 0, 1};  ///< NxP NyP NzP: the shading normal, turned to the ray's side
  float perturbed_dot = 1;   ///< RdotP: -dir . perturbed
  Rgb color{1.0f};           ///< CrP CgP CbP: the material's colour times its patterns'
};

/// A `brdf_function` material shaded at one point for one ray (Scene::shade()): its
/// lobes as m_brdf.c computes them.
struct BrdfShade {
  const PatternSet* functions = nullptr;  ///< nullptr: not shaded yet
  std::uint32_t entry = 0;                ///< the material's functions in `functions`
  BrdfPoint at;
  const Transform* to_local = nullptr;  ///< world to the placement's frame (nullptr: the world's)
  Rgb diffuse_reflect, diffuse_transmit;
  /// What the irradiance cache's value is multiplied by on the ray's side and from the
  /// other: m_brdf2()'s colour (1 - trans) and colour trans (the specular parts too, as
  /// diffuse), BRTDfunc's diffuse parts.
  Rgb ambient_reflect, ambient_transmit;
  /// BRTDfunc: the specular reflection (a mirror ray about the shading normal) and
  /// transmission (a ray on straight) coefficients.
  Rgb mirror, through;
  /// What the function's value is multiplied by for light on the side of the ray
  /// (`reflect`) and from the other side: rspec and tspec, times the colour for metfunc's
  /// reflection and transfunc's transmission.
  Rgb reflect_scale, transmit_scale;
  bool reflects() const { return !reflect_scale.is_black(); }
  bool transmits() const { return !transmit_scale.is_black(); }
  /// f (per steradian) for light from the unit world direction `wi` of solid angle
  /// `omega`, on the ray's side when `reflected`, scaled: black where the functions fail or
  /// their value's brightness is at most 1e-6 (m_brdf.c's dirbrdf()); a negative channel
  /// counts as 0.
  Rgb value(const Vec3f& wi, float omega, bool reflected) const;
};

enum class MaterialKind : std::uint8_t {
  plastic,     ///< diffuse colour + uncoloured specular (Ward isotropic Gaussian)
  metal,       ///< as plastic, specular coloured by the material colour
  trans,       ///< plastic that also transmits (diffuse and specular)
  mirror,      ///< perfect specular reflector
  glass,       ///< thin pane: Fresnel reflection, straight transmission, interreflection
  dielectric,  ///< refracting boundary of an absorbing medium
  light,       ///< emitter of constant radiance (W/sr/m^2), black otherwise
  glow,        ///< as light; Radiance's maximum radius only matters to its source sampling
  invisible,   ///< passes rays straight through (an `illum` with no alternate material)
  /// Radiance's antimatter: its closed surface cuts its modifiers' surfaces away inside
  /// it (Scene::intersect() handles it; no integrator sees one)
  antimatter,
  /// Radiance's mixfunc, mixdata, mixpict: `mix_fore` where its coefficient (the pattern
  /// chain `patterns`) is 1, `mix_back` where 0; Scene::shade() gives the one a point shows
  mixture,
  /// Radiance's prism1 and prism2: a ray goes on in the direction (dx, dy, dz) that its
  /// functions give, times their coefficient (prism2: one of two such); Scene::shade()
  /// computes them into `redirect`
  prism,
  /// Radiance's BSDF (thickness 0) and aBSDF with a Klems data file (m_bsdf.c): the
  /// file's matrices less their Lambertian parts (`klems`), those parts and the extra
  /// diffuse arguments as diffuse lobes; `color` holds the pattern's colour (1 without)
  bsdf_data,
  /// Radiance's plasfunc, metfunc, transfunc, plasdata, metdata, transdata and BRTDfunc
  /// (m_brdf.c): diffuse parts, a function of the light's direction that only direct
  /// light sees (`path` samples it too), and BRTDfunc's mirror and straight-through
  /// rays; Scene::shade() computes them into `brdf`
  brdf_function,
};

/// Which of m_brdf.c's materials a brdf_function is: its reflection coloured (metfunc,
/// metdata), its transmission (transfunc, transdata), neither (plasfunc, plasdata), or
/// BRTDfunc.
enum class BrdfType : std::uint8_t { plastic, metal, trans, brtd };

const char* to_string(MaterialKind kind);

struct Material {
  MaterialKind kind = MaterialKind::plastic;
  /// plastic/metal/trans: diffuse reflectance colour; mirror: reflectance;
  /// glass: transmissivity at normal incidence; dielectric: transmission per unit length
  /// (per metre in scene units); light/glow: radiance in W/sr/m^2.
  Rgb color{0.5f};
  float specularity = 0;      ///< plastic/metal/trans: specular reflectance fraction
  float roughness = 0;        ///< plastic/metal/trans: Ward's alpha (rms facet slope); anisotropic: along u
  /// plastic2, metal2, trans2 (Ward's anisotropic Gaussian, aniso.c; kind plastic, metal,
  /// trans): the roughness along v (-1 for the isotropic types), the pattern chain whose
  /// texture perturbation is the orientation vector (ux, uy, uz), and, shaded, the unit u
  /// and v in the plane of the shading normal (Scene::shade()).
  float roughness_v = -1;
  std::int32_t orientation = -1;
  Vec3f aniso_u{1, 0, 0}, aniso_v{0, 1, 0};
  /// ashik2 (Ashikhmin and Shirley 2000 as ashikhmin.c computes it; kind plastic): its
  /// specular colour; `roughness` and `roughness_v` hold its u and v powers.
  bool ashikhmin = false;
  Rgb specular_color{0.0f};
  /// Radiance's "nominally transparent" types (otspecial.h's istransp(): trans, trans2,
  /// dielectric, interface, mist, glass, aBSDF, and BRTDfunc and WGMDfunc with a
  /// transmission): an irradiance render (-i) passes them straight through.
  bool passes_for_irradiance = false;
  /// A type whose Radiance routine has no -bv test (BRTDfunc's m_brdf()): its back face
  /// is seen whatever -bv says.
  bool back_face_kept = false;
  /// glass, trans, BSDF and aBSDF (glass.c, normal.c, m_bsdf.c): with -bv- a shadow ray
  /// passes their back face whole.
  bool shadow_passes_back_face = false;
  float transmissivity = 0;   ///< trans: fraction of the non-specular light transmitted
  float transmitted_specular = 0;  ///< trans: fraction of the transmission that is specular
  float ior = 1.52f;          ///< glass/dielectric: index of refraction
  float glow_radius = 0;      ///< glow: Radiance's maximum radius (scene units)
  /// spotlight: the cosine of half its cone's full angle (Radiance's makespot(): any
  /// angle, so -1 and below let every direction out), the unit aim of its output and
  /// the aim vector's length, the focus behind the source centre (reference manual): its
  /// direct light at distance d falls as (d / (d + spot_focus))^2 (srcsupp.c). A light
  /// that is no spotlight has spot_cos -1 and spot_focus 0.
  float spot_cos = -1;
  Vec3f spot_aim{0, 0, 1};
  float spot_focus = 0;
  /// For the material that an `illum` (a secondary light source) renders as, its
  /// alternate material or `invisible`: the emitting material (kind `light`, the illum's
  /// radiance and patterns) that shadow rays aimed at it see; -1 for other materials.
  /// `ic` samples an illum as a light source, as rpict does; `path` finds that light by
  /// bounces through the alternate material instead, and does not sample it.
  std::int32_t illum = -1;
  /// mirror: its alternate material (m_mirror()'s string argument; an invisible one for
  /// void), -1 for none. `ic` shows it to every ray but one that relays a light to it
  /// and, from the front, an ambient or rough-specular one (for which the mirror reflects
  /// unless the alternate is transparent), as Radiance does to use a mirror's virtual
  /// sources on a surface that is no mirror; `path` renders the alternate alone.
  std::int32_t alternate = -1;
  /// mist (kind invisible): its entry in Scene::mists(); -1 for other materials. `color`
  /// holds its extinction, so that its patterns multiply it (m_mist.c's raytexture()).
  std::int32_t mist = -1;
  /// antimatter: its entry in the scene's antimatter list; -1 for other materials.
  std::int32_t antimatter = -1;
  /// mixture: the materials it mixes (an invisible one for void).
  std::uint32_t mix_fore = 0, mix_back = 0;
  /// prism: `patterns` computes the first redirection (its coefficient as a tint, its
  /// direction as a texture's perturbation), `prism_second` prism2's second (-1: none);
  /// shaded, `redirect` holds the unit directions and `redirect_coef` their coefficients.
  std::int32_t prism_second = -1;
  /// bsdf_data: the data (owned by the Scene), the diffuse reflectances that the real
  /// arguments add on the front and the back, and the diffuse transmittance they add.
  /// Its up vector is `orientation`'s, shaded into aniso_u (the local y; x = y x n).
  const KlemsBsdf* klems = nullptr;
  /// BRTDfunc (brdf_function): its front and back diffuse reflectances and diffuse
  /// transmittance.
  Rgb extra_front{0.0f}, extra_back{0.0f}, extra_transmit{0.0f};
  /// brdf_function: its entry in the scene's PatternSet, its type; plasfunc .. transdata
  /// keep their colour, specularity and (transfunc, transdata) trans and tspec in `color`,
  /// `specularity`, `transmissivity`, `transmitted_specular`. Shaded, `brdf` is filled in.
  std::int32_t brdf_entry = -1;
  BrdfType brdf_type = BrdfType::plastic;
  BrdfShade brdf;
  /// aBSDF: a strong "through" component is split off (m_bsdf.c's compute_through()):
  /// view rays go on straight with it, shadow rays pass with it.
  bool through = false;
  /// BSDF: a proxy's thickness (m_bsdf.c; 0: none). Positive, it stands for geometry
  /// behind its front; negative, in front of it (then seen from behind). View and shadow
  /// rays pass it, and so does any ray from the side it hides; the others scatter by its
  /// data, the transmitted ones from a point the thickness beyond it.
  float thickness = 0;
  std::array<Vec3f, 2> redirect{};
  std::array<float, 2> redirect_coef{0, 0};
  /// The chain of patterns (brightfunc, colorfunc) that multiply `color` point by point
  /// (Scene::shade); -1 for none.
  std::int32_t patterns = -1;
  std::uint32_t object = 0;  ///< index into SceneDescription::objects: its name and file:line

  bool emits() const { return kind == MaterialKind::light || kind == MaterialKind::glow; }
  /// A glow of negative radius "will never contribute to scene illumination" (reference
  /// manual): seen, but no light source, and black to every ray but a view's.
  bool lights_nothing() const { return kind == MaterialKind::glow && glow_radius < 0; }
  bool is_spot() const { return spot_cos > -1 || spot_focus > 0; }
  bool is_anisotropic() const { return roughness_v >= 0; }
  /// A BSDF proxy (m_bsdf.c): a BSDF with a thickness.
  bool is_proxy() const { return kind == MaterialKind::bsdf_data && thickness != 0; }
  /// A proxy is passed by a ray that has not `scattered` (a view: it sees the geometry the
  /// proxy stands for), and by any ray along `dir` from the side it hides (behind a
  /// positive thickness, in front of a negative one; `n` the geometric normal).
  bool proxy_passes(bool scattered, const Vec3f& dir, const Vec3f& n) const {
    return is_proxy() && (!scattered || (thickness > 0) != (dot(dir, n) < 0));
  }
  /// rpict -bv-: the kinds whose back face a ray passes through, as normal.c, aniso.c,
  /// ashikhmin.c, m_brdf.c's m_brdf2(), m_mirror.c, glass.c, m_bsdf.c and source.c's m_light() let
  /// it; not a dielectric, a prism, BRTDfunc (back_face_kept) or the kinds that pass every
  /// ray anyway.
  bool back_passes_when_hidden() const {
    return !back_face_kept &&
           (kind == MaterialKind::plastic || kind == MaterialKind::metal || kind == MaterialKind::trans ||
            kind == MaterialKind::mirror || kind == MaterialKind::glass || kind == MaterialKind::light ||
            kind == MaterialKind::glow || kind == MaterialKind::bsdf_data || kind == MaterialKind::brdf_function);
  }
  /// The reflector that an irradiance render (-i) puts in place of this material:
  /// raytrace.c's Lamb, a plastic of colour pi (white, 1 times pi), no specular.
  static Material lambertian_for_irradiance(std::uint32_t object) {
    Material m;
    m.kind = MaterialKind::plastic;
    m.color = Rgb(3.14159265358979f);
    m.object = object;
    return m;
  }
  /// Radiance's spotout(): a spotlight sends nothing back along a ray of unit direction
  /// `dir` (towards the source) from outside its cone.
  bool outside_spot(const Vec3f& dir) const { return dot(spot_aim, dir) > -spot_cos; }
  /// The spotlight's fall-off of direct light from `distance` away: 1 for other lights.
  float spot_focus_scale(float distance) const {
    if (!(spot_focus > 0)) return 1;
    const float r = distance / (distance + spot_focus);
    return std::isfinite(r) ? r * r : 1;
  }
  bool is_delta() const {
    return kind == MaterialKind::mirror || kind == MaterialKind::glass ||
           kind == MaterialKind::dielectric || kind == MaterialKind::invisible ||
           kind == MaterialKind::antimatter || kind == MaterialKind::prism;
  }
};

}  // namespace rod
