#pragma once
/// The compiled scene: geometry built once into one Embree scene (triangles for
/// polygons, exact quadrics as user geometry), materials and light sources. Read-only
/// and safe to share between threads once built.
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "rod/core/expected.h"
#include "rod/math/vec.h"
#include "rod/scene/material.h"
#include "rod/scene/pattern.h"
#include "rod/scene/scene_description.h"

namespace rod {

class EmbreeScene;
struct RawHit;

/// A ray in world space; `dir` need not be unit length for intersection, but the
/// integrators keep it unit.
struct Ray {
  Vec3f org;
  Vec3f dir;
  float tnear = 0;
  float tfar = 1e30f;
};

/// What a ray hit.
struct SurfaceHit {
  float t = 0;
  Vec3f position;
  /// Unit geometric normal on the surface's front side (Radiance's orientation:
  /// polygon vertices counter-clockwise seen from the front, spheres/cones/cylinders
  /// outward, bubbles/cups/tubes inward, rings along their given normal).
  Vec3f normal;
  std::uint32_t material = 0;
  std::int32_t light = -1;     ///< index into Scene::lights(), -1 when not sampled as one
  std::uint32_t object = 0;    ///< index into the SceneDescription's objects (an instance's or mesh's own)
  /// The placement (instance or mesh) whose own coordinates the material's patterns use,
  /// as Radiance's ray transform (r->rox) gives them; -1: the world's.
  std::int32_t frame = -1;
  /// A mesh triangle with vertex normals: `smooth_normal` is their interpolation, which
  /// shade() makes the shading normal (o_mesh()'s perturbation).
  bool smoothed = false;
  Vec3f smooth_normal;
  /// A polygon's or a ring's (Radiance's isflat(); a mesh's triangles are not): a light's
  /// reflection in it keeps the light's size (the direct component widens its rough
  /// specular lobe by it).
  bool flat = false;
};

/// A polygon source with four corners that form a parallelogram is one parallelogram
/// (Radiance samples such a polygon as one source, srcsupp.c's fsetsrc()); other polygons
/// are their triangles.
/// A ring is a disc (or an annulus: Radiance refuses one as a source, RoD samples its area)
/// and a cylinder its outer side (srcsupp.c's rsetsrc(), cylsetsrc()).
enum class LightShape : std::uint8_t { triangle, parallelogram, sphere, distant, disc, cylinder };

/// A light source that next-event estimation samples.
struct Light {
  LightShape shape = LightShape::triangle;
  std::uint32_t material = 0;  ///< the emitting material (an illum's: its radiance, not its alternate)
  /// An `illum` surface: a source for `ic`'s direct light (Radiance's secondary source),
  /// never chosen by light_cdf() (`path` reaches its light through it by bounces).
  bool illum = false;
  /// Triangle: its vertices; parallelogram: a corner and its two neighbours (the fourth
  /// corner is p1 + p2 - p0); sphere, disc: p0 centre; cylinder: p0 and p1 its axis's ends.
  Vec3f p0, p1, p2;
  Vec3f normal;                ///< triangle, parallelogram, disc: unit front normal; cylinder: unit axis
  float area = 0;              ///< triangle, parallelogram, disc, cylinder: emitting area (m^2)
  float radius = 0;            ///< sphere, cylinder radius; disc: outer radius
  float inner_radius = 0;      ///< disc: the ring's inner radius (0 for a disc)
  std::uint32_t object = 0;    ///< index into SceneDescription::objects: the source's surface
  Vec3f direction;             ///< distant: unit direction towards the source
  float cos_half_angle = 1;    ///< distant: cosine of half the cone's apex angle
  float one_minus_cos = 0;     ///< distant: 1 - cos_half_angle, computed in double
  float select_probability = 0;
};

/// The distance over which a spotlight's focus fall-off counts, from `from` to the point
/// `on` of light l that a ray meets or aims at: to that point on a flat source, to the
/// centre of a sphere (source.c's srcvalue() takes it to the sample point, which for a
/// sphere lies on a disc through its centre).
inline float source_distance(const Light& l, const Vec3f& from, const Vec3f& on) {
  if (l.shape == LightShape::cylinder) {  // to the axis: Radiance's samples lie inside
    const Vec3f d = on - l.p0;
    return length(l.p0 + l.normal * dot(d, l.normal) - from);
  }
  return length((l.shape == LightShape::sphere ? l.p0 : on) - from);
}

/// A cylinder light's outward unit normal at its surface point `p`.
inline Vec3f cylinder_normal(const Light& l, const Vec3f& p) {
  const Vec3f d = p - l.p0;
  return normalize(d - l.normal * dot(d, l.normal));
}

/// The unit direction, square to a cylinder light's axis, from the axis towards `from`,
/// and the distance between them: the side of the cylinder that `from` can see lies
/// within 90 degrees of it.
inline Vec3f cylinder_facing(const Light& l, const Vec3f& from, float& distance) {
  const Vec3f d = from - l.p0;
  const Vec3f across = d - l.normal * dot(d, l.normal);
  distance = length(across);
  return distance > 0 ? across / distance : Vec3f{};
}

/// A planar mirror of the scene's own: a polygon or a ring whose material is `mirror`
/// (or `prism1`/`prism2`: `prism`), the surfaces of which Radiance makes virtual light
/// sources (virtuals.c's markvirtuals(): objects with a plane equation, not inside
/// instances).
struct FlatMirror {
  std::uint32_t object = 0;    ///< SurfaceHit::object of its surface (frame -1)
  std::uint32_t material = 0;  ///< its `mirror` (Scene::materials())
  Vec3f normal;                ///< unit, its front (the side that reflects)
  float offset = 0;            ///< the plane: dot(normal, p) = offset
  Vec3f centre;                ///< with `radius`, a disc in the plane that holds it
  float radius = 0;            ///< (getmaxdisk())
  bool prism = false;          ///< a prism1/prism2 pane: it redirects by its functions
};

/// A `mist` (m_mist.c): a closed surface whose inside adds `extinction` per unit length
/// to the medium (-me), may set its albedo (-ma) and eccentricity (-mg), and lets the
/// light of the `sources` it names scatter there. Its surfaces are invisible to every ray
/// (Material::mist points here); `ic` changes a ray's medium where it crosses one.
struct Mist {
  static constexpr std::size_t kMaxSources = 32;  // m_mist.c's MAXSLIST: more names are refused
  Rgb extinction;                      ///< its first three reals (0 without)
  bool sets_albedo = false;            ///< six reals or more
  Rgb albedo;
  bool sets_eccentricity = false;      ///< seven reals
  float eccentricity = 0;
  std::vector<std::uint32_t> sources;  ///< indices into Scene::scatter_sources()
};

/// A light source that a mist names: the lights (Scene::lights()) that its surface became,
/// `count` of them from `first` (a polygon's triangles).
struct ScatterSource {
  std::uint32_t first = 0, count = 0;
};

struct SceneStats {
  std::int64_t primitives = 0;  ///< surfaces that became geometry
  std::int64_t triangles = 0;
  std::int64_t quadrics = 0;
  std::int64_t instances = 0;   ///< instance and mesh objects placed
  std::int64_t prototypes = 0;  ///< octrees and meshes they place, each built once
  /// Triangles and quadrics in the prototypes (once each, however often they are placed).
  std::int64_t prototype_primitives = 0;
  std::int64_t lights = 0;      ///< light-source entries sampled by next-event estimation
  std::int64_t illum_sources = 0;  ///< of those, `illum` entries (sampled by `ic` only)
  std::int64_t distant_sources = 0;
  std::int64_t polygons = 0;
  std::int64_t degenerate_skipped = 0;  ///< zero-area polygons and the like, warned once
};

struct BuildOptions {
  /// When false, materials that RoD does not implement are an error; when true they
  /// fall back to grey plastic with one warning per type.
  bool lenient_materials = false;
};

class Scene {
 public:
  /// Builds the Embree scene once. Errors name the object's file:line.
  static Expected<std::unique_ptr<Scene>> build(const SceneDescription& description,
                                                const BuildOptions& options = {});
  ~Scene();
  Scene(const Scene&) = delete;
  Scene& operator=(const Scene&) = delete;

  /// Closest hit in (tnear, tfar); false when the ray escapes. With antimatter in the
  /// scene, as Radiance's m_clip() sees it: a ray inside an antimatter volume passes the
  /// surfaces of the modifiers it cuts, and meets the antimatter's surface itself, as its
  /// first modifier's material with the normal turned over, where it leaves the volume
  /// inside one of the cut objects.
  bool intersect(const Ray& ray, SurfaceHit& hit) const;
  /// Radiance's antimatter: what it cuts and shows, and where its surfaces are.
  struct Antimatter {
    std::vector<std::int32_t> cut;  ///< modifier objects (SceneDescription::objects), sorted
    std::int32_t shown = -1;        ///< the material of its first modifier; -1 for void
    Vec3f lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};  ///< its surfaces' bounds
  };
  static constexpr std::size_t kMaxAntimatter = 64;  ///< one bit each in a ray's state
  /// The closest hits of up to kPacketSize rays traced together (coherent rays such as
  /// neighbouring primary rays are faster so); found[k] and hits[k] as intersect() gives
  /// them for rays[k].
  static constexpr std::size_t kPacketSize = 16;
  void intersect_packet(std::span<const Ray> rays, std::span<SurfaceHit> hits, std::span<bool> found) const;
  /// True when anything blocks the segment (tnear, tfar).
  bool occluded(const Ray& ray) const;

  std::span<const Material> materials() const { return m_materials; }
  /// Material `m` as it is at `hit`, for a ray with unit direction `dir` (towards the point)
  /// that travelled `t`: `color` times its patterns' values there, and hit.normal moved by
  /// its textures and a mesh's vertex normals (then the shading normal, on the same side of
  /// the ray as the surface's, as Radiance's raynormal() keeps it); a spotlight met from
  /// outside its cone is black; a mixture the material it shows there; an anisotropic
  /// one's u and v in the shading normal's plane. Returns `m` itself when it has no
  /// patterns and is no spotlight, mixture or anisotropic material, else `scratch` filled
  /// in, its patterns applied (shading it again changes nothing).
  const Material& shade(const Material& m, SurfaceHit& hit, const Vec3f& dir, float t, Material& scratch) const {
    if (m.kind == MaterialKind::mixture) return shade_mixture(m, hit, dir, t, scratch);
    if (m.kind == MaterialKind::prism && m.patterns >= 0) return shade_prism(m, hit, dir, t, scratch);
    if (m.kind == MaterialKind::brdf_function && m.brdf.functions == nullptr) return shade_brdf(m, hit, dir, t, scratch);
    if (m.patterns < 0 && !hit.smoothed && !m.is_spot() && m.orientation < 0) return m;
    return shade_patterned(m, hit, dir, t, scratch);
  }
  /// Whether shade() fills in its scratch material for `m` at `hit` (else it returns `m`).
  bool shades(const Material& m, const SurfaceHit& hit) const {
    return m.kind == MaterialKind::mixture || m.patterns >= 0 || hit.smoothed || m.is_spot() || m.orientation >= 0 ||
           (m.kind == MaterialKind::brdf_function && m.brdf.functions == nullptr);
  }
  /// shade(), its scratch made only when needed: a Material is not small, and most hits need
  /// none.
  const Material& shade(const Material& m, SurfaceHit& hit, const Vec3f& dir, float t,
                        std::optional<Material>& scratch) const {
    return shades(m, hit) ? shade(m, hit, dir, t, scratch.emplace()) : m;
  }
  /// The material whose colour is the transmission per unit length inside the dielectric
  /// that shade() gave as `shaded` for a hit on `hit_material` (a mixture's side, or the
  /// material itself).
  std::int32_t medium_of(const Material& shaded, std::uint32_t hit_material) const;
  /// The radiance that light `l` sends along unit direction `dir` from its point `p`
  /// (where a ray from the receiver meets it after `t`; a distant source: p = the
  /// receiver): its colour times its patterns' values.
  Rgb emission(const Light& l, const Vec3f& p, const Vec3f& dir, float t) const;
  std::span<const Light> lights() const { return m_lights; }
  /// The planar mirrors (and prism panes) that can relay light sources (virtual
  /// sources, -dr).
  std::span<const FlatMirror> mirrors() const { return m_mirrors; }
  /// The scene's mists and the light sources they name (participating media, `ic`).
  std::span<const Mist> mists() const { return m_mists; }
  std::span<const ScatterSource> scatter_sources() const { return m_scatter_sources; }
  /// The scene's own mirrors that cannot (spheres, cones, cylinders: Radiance's
  /// "secondary sources not supported"), and the first of them as file:line: type "name".
  int unrelayed_mirrors() const { return m_unrelayed_mirrors; }
  const std::string& unrelayed_mirror() const { return m_unrelayed_mirror; }
  /// Cumulative select_probability over lights(), last entry 1: for choosing a light.
  /// `illum` entries have probability 0; empty when every light is one.
  std::span<const float> light_cdf() const { return m_light_cdf; }
  /// Distant sources (`source` with light/glow) by index; also in lights().
  std::span<const std::uint32_t> distant_lights() const { return m_distant; }
  const SceneStats& stats() const { return m_stats; }
  Vec3f bounds_min() const { return m_bounds_min; }
  Vec3f bounds_max() const { return m_bounds_max; }
  /// A length that scales ray offsets: the larger of 1 and the largest coordinate.
  float scale() const { return m_scale; }
  /// The uniform scale with which placement `frame` (SurfaceHit::frame) puts its
  /// prototype in the scene; 1 for the scene's own surfaces (frame -1).
  float frame_scale(std::int32_t frame) const;
  /// Where a proxy's transmission goes on from (m_bsdf.c): the thickness beyond the
  /// unshaded hit along its unperturbed normal, scaled as its placement scales it.
  Vec3f proxy_beyond(const SurfaceHit& geometric, const Material& proxy) const {
    return geometric.position - geometric.normal * (proxy.thickness * frame_scale(geometric.frame));
  }
  /// True when some surface passes light straight through (glass, pure specular trans):
  /// only then must a blocked shadow ray look at what blocks it.
  bool has_straight_transmitters() const { return m_straight_transmitters; }

  /// Pdf in solid angle with which next-event estimation would choose `direction`
  /// from `from` towards light `light_index` hit at `hit_position` (front side).
  /// The Embree scene underneath, for benchmarks against raw traversal.
  const EmbreeScene& accel() const;

  float light_pdf(std::uint32_t light_index, const Vec3f& from, const Vec3f& direction,
                  const Vec3f& hit_position) const;

 private:
  Scene();
  struct Impl;
  void to_surface_hit(const Ray& ray, const RawHit& raw, SurfaceHit& hit) const;
  bool intersect_first(const Ray& ray, SurfaceHit& hit) const;
  bool intersect_clipped(const Ray& ray, SurfaceHit& hit) const;
  /// The antimatter volume (one bit) that holds the ray's origin, and in `depth` whether
  /// the origin is inside one of its cut objects as well.
  std::uint64_t antimatter_at_origin(const Ray& ray, std::span<int> depth) const;
  /// Whether antimatter `antimatter` cuts the surface met at `hit` (its modifier is one it names).
  bool cut_by(std::size_t antimatter, const SurfaceHit& hit) const;
  const Material& shade_patterned(const Material& m, SurfaceHit& hit, const Vec3f& dir, float t,
                                  Material& scratch) const;
  const Material& shade_mixture(const Material& m, SurfaceHit& hit, const Vec3f& dir, float t,
                                Material& scratch) const;
  const Material& shade_prism(const Material& m, SurfaceHit& hit, const Vec3f& dir, float t,
                              Material& scratch) const;
  /// A brdf_function's lobes at `hit` (m_brdf.c's m_brdf() and m_brdf2()) into `scratch`.
  const Material& shade_brdf(const Material& m, SurfaceHit& hit, const Vec3f& dir, float t,
                             Material& scratch) const;
  /// Chain `chain`'s tint and texture perturbation at `hit`, in the frame its placement
  /// gives (a prototype's patterns see its own coordinates); true when it has a texture.
  bool apply_patterns(std::int32_t chain, const SurfaceHit& hit, const Vec3f& dir, float t, Rgb& tint,
                      Vec3f& perturbation) const;
  std::unique_ptr<Impl> m_impl;
  std::vector<Material> m_materials;
  std::vector<Light> m_lights;
  std::vector<FlatMirror> m_mirrors;
  std::vector<Mist> m_mists;
  std::vector<ScatterSource> m_scatter_sources;
  int m_unrelayed_mirrors = 0;
  std::string m_unrelayed_mirror;
  std::vector<float> m_light_cdf;
  std::vector<std::uint32_t> m_distant;
  SceneStats m_stats;
  Vec3f m_bounds_min, m_bounds_max;
  float m_scale = 1;
  bool m_straight_transmitters = false;
  PatternSet m_patterns;
  std::vector<Antimatter> m_antimatter;
  /// With antimatter: each description object's modifier (-1 void), to tell cut surfaces.
  std::vector<std::int32_t> m_surface_modifier;
  /// The BSDF data files that bsdf_data materials point into, by where they were found.
  std::map<std::string, std::shared_ptr<const KlemsBsdf>> m_bsdf_data;
  friend struct SceneBuilder;
};

}  // namespace rod
