#include "rod/scene/scene.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <unordered_map>

#include <fmt/format.h>

#include "rod/accel/embree_scene.h"
#include "rod/core/check.h"
#include "rod/core/log.h"
#include "rod/scene/object_types.h"
#include "rod/scene/polygon_triangulation.h"
#include "rod/scene/xform_command.h"

namespace rod {

const char* to_string(MaterialKind kind) {
  switch (kind) {
    case MaterialKind::plastic: return "plastic";
    case MaterialKind::metal: return "metal";
    case MaterialKind::trans: return "trans";
    case MaterialKind::mirror: return "mirror";
    case MaterialKind::glass: return "glass";
    case MaterialKind::dielectric: return "dielectric";
    case MaterialKind::light: return "light";
    case MaterialKind::glow: return "glow";
    case MaterialKind::invisible: return "invisible";
    case MaterialKind::antimatter: return "antimatter";
    case MaterialKind::mixture: return "mixture";
    case MaterialKind::prism: return "prism";
    case MaterialKind::bsdf_data: return "bsdf_data";
    case MaterialKind::brdf_function: return "brdf_function";
  }
  return "?";
}

struct Scene::Impl {
  struct TriangleData {
    Vec3f normal;
    std::uint32_t material;  ///< in a prototype: kVoid when its modifier is void
    std::int32_t light;
    std::uint32_t object;
  };
  /// Primitives in one coordinate frame: the scene's, or a prototype's own.
  struct Geometry {
    std::vector<Vec3f> vertices;
    std::vector<Vec3f> vertex_normals;  ///< meshes: one per vertex, zero where none; else empty
    std::vector<std::array<std::uint32_t, 3>> triangles;
    std::vector<TriangleData> triangle_data;
    std::vector<Quadric> quadrics;
    bool mesh = false;  ///< a mesh file's triangles (not flat as polygons are)
    GeometryView view() const { return {vertices, triangles, quadrics}; }
  };
  /// One instance or mesh object: where it places its prototype and with what material.
  struct Placement {
    std::uint32_t prototype = 0;
    Transform to_world, to_local;
    float scale = 1;               ///< to_world's uniform scale
    std::uint32_t material = 0;    ///< the object's modifier; an invisible one when void
    bool replaces = false;         ///< that modifier is not void: it replaces the prototype's own
    std::uint32_t object = 0;
    /// A world point, and a world direction (made unit), in the placement's own frame:
    /// what its prototype's patterns and functions see.
    Vec3f point_in(const Vec3f& p) const { return Vec3f(to_local.point(Vec3d(p))); }
    Vec3f direction_in(const Vec3f& d) const { return Vec3f(normalize(to_local.vector(Vec3d(d)))); }
  };
  /// A prototype surface with modifier void: it has a material only where placed by an
  /// object with one.
  static constexpr std::uint32_t kVoid = 0xffffffffu;
  Geometry world;
  std::vector<Geometry> prototypes;
  std::vector<Placement> placements;
  std::unique_ptr<EmbreeScene> embree;
};

Scene::Scene() : m_impl(std::make_unique<Impl>()) {}
Scene::~Scene() = default;

namespace {

/// Patterns and textures modify the material below them; RoD skips them (the loader warned).
bool is_pattern_like(const std::string& type) {
  const auto c = classify_object_type(type);
  return c && (*c == ObjectClass::pattern || *c == ObjectClass::texture);
}

bool is_mixture(const std::string& type) {
  const auto c = classify_object_type(type);
  return c && *c == ObjectClass::mixture;
}

/// A string argument that is a plain finite number; nullopt for an expression (a
/// function file's variable), which RoD does not evaluate at build time.
std::optional<double> plain_number(const std::string& s) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end == nullptr || *end != '\0' || end == s.c_str() || !std::isfinite(v)) return std::nullopt;
  return v;
}

Error object_error(const RadObject& o, ErrorCode code, const std::string& what) {
  return Error{code, describe(o) + ": " + what};
}

}  // namespace

/// Turns a resolved object list (the scene's, or a prototype's) into geometry, materials and,
/// for the scene's, lights.
struct SceneBuilder {
  using Geometry = Scene::Impl::Geometry;
  SceneBuilder(const std::vector<RadObject>& objects, const SceneDescription& desc, const BuildOptions& options,
               Scene& scene, Geometry& geo, bool world)
      : objects(objects), desc(desc), options(options), scene(scene), geo(geo), world(world) {}
  const std::vector<RadObject>& objects;
  const SceneDescription& desc;  ///< pattern files, prototypes
  const BuildOptions& options;
  Scene& scene;
  Geometry& geo;
  /// The scene's own objects: lights are sampled and instances placed. A prototype's
  /// surfaces may have modifier void (kVoid), and its light sources are not sampled:
  /// Radiance's marksources() sees only the scene's own objects.
  bool world = true;
  std::unordered_map<std::int32_t, std::uint32_t> prototype_built;  ///< desc index -> impl index
  std::unordered_map<std::int32_t, std::uint32_t> material_of_object;
  std::unordered_map<std::int32_t, std::uint32_t> pattern_of_object;
  std::map<std::vector<std::uint32_t>, std::int32_t> chain_of_patterns;
  std::unordered_map<std::string, std::vector<std::int32_t>> objects_by_name;
  /// Each mist's (Scene::mists()) object and the source names it lists, looked up once the
  /// lights are made.
  struct MistNames {
    std::int32_t mist;
    std::size_t object;
    std::vector<std::string> names;
  };
  std::vector<MistNames> mist_names;
  std::set<std::string> warned_types;

  void warn_once(const std::string& type, const std::string& message) {
    if (warned_types.insert(type).second) logger()->warn("{}", message);
  }

  /// The most recent object named `name` defined before `before`, or -1.
  std::int32_t find_named(const std::string& name, std::int32_t before) const {
    const auto it = objects_by_name.find(name);
    if (it == objects_by_name.end()) return -1;
    const auto& list = it->second;
    auto pos = std::lower_bound(list.begin(), list.end(), before);
    if (pos == list.begin()) return -1;
    return *(pos - 1);
  }

  Expected<std::uint32_t> add_material(Material m) {
    scene.m_materials.push_back(std::move(m));
    return std::uint32_t(scene.m_materials.size() - 1);
  }

  /// The pattern of object `at` (an evaluated pattern), compiled once.
  Expected<std::uint32_t> pattern_of(std::int32_t at) {
    auto known = pattern_of_object.find(at);
    if (known == pattern_of_object.end()) {
      auto added = scene.m_patterns.add(objects[std::size_t(at)], desc.pattern_files);
      if (!added) return unexpected(added.error());
      known = pattern_of_object.emplace(at, *added).first;
    }
    return known->second;
  }

  /// The patterns that modify material `o` (its modifier, that one's modifier, ...) and
  /// that RoD evaluates, after `chain` (the patterns between a surface and the material),
  /// as a chain of scene.m_patterns; -1 when there are none. Other patterns and textures in
  /// the chain are passed over (the loader warned).
  Expected<std::int32_t> pattern_chain(const RadObject& o, std::vector<std::uint32_t> chain) {
    int depth = 0;
    for (std::int32_t at = o.modifier; at >= 0; at = objects[std::size_t(at)].modifier) {
      if (++depth > 64) return fail(ErrorCode::invalid_input, describe(o) + ": modifier chain too long");
      if (!is_evaluated_pattern(objects[std::size_t(at)].type)) continue;
      auto k = pattern_of(at);
      if (!k) return unexpected(k.error());
      chain.push_back(*k);
    }
    if (chain.empty()) return -1;
    auto same = chain_of_patterns.find(chain);
    if (same != chain_of_patterns.end()) return same->second;
    const std::int32_t id = scene.m_patterns.add_chain(chain);
    chain_of_patterns.emplace(std::move(chain), id);
    return id;
  }

  /// The material an illum's or a mirror's first string argument names, resolved; none
  /// for no argument or "void".
  Expected<std::optional<std::uint32_t>> alternate_material(const RadObject& o, std::int32_t index, int depth,
                                                            const std::vector<std::uint32_t>& above) {
    if (o.strings.empty() || o.strings[0] == "void") return std::optional<std::uint32_t>{};
    const std::int32_t alt = find_named(o.strings[0], index);
    if (alt < 0)
      return unexpected(object_error(o, ErrorCode::invalid_input, "unknown alternate material \"" + o.strings[0] + "\""));
    auto resolved = resolve_material_chain(alt, depth + 1, above);
    if (!resolved) return unexpected(resolved.error());
    return std::optional<std::uint32_t>{*resolved};
  }

  Expected<Material> convert_material(std::int32_t index, int depth, const std::vector<std::uint32_t>& above) {
    const RadObject& o = objects[std::size_t(index)];
    const auto& r = o.reals;
    Material m;
    m.object = std::uint32_t(index);
    auto chain = pattern_chain(o, above);
    if (!chain) return unexpected(chain.error());
    m.patterns = *chain;
    auto need = [&](std::size_t count) -> Expected<void> {
      if (r.size() != count)
        return unexpected(object_error(o, ErrorCode::invalid_input,
                                       fmt::format("{} real arguments, expected {}", r.size(), count)));
      return {};
    };
    auto rgb = [&]() { return Rgb(float(r[0]), float(r[1]), float(r[2])); };
    auto finite = [&](const Material& x) -> Expected<void> {
      for (float v : {x.color.r, x.color.g, x.color.b, x.specularity, x.roughness})
        if (!std::isfinite(v)) return unexpected(object_error(o, ErrorCode::invalid_input, "non-finite argument"));
      return {};
    };
    const std::string& t = o.type;
    if (t == "plastic" || t == "metal") {
      if (auto ok = need(5); !ok) return unexpected(ok.error());
      m.kind = t == "plastic" ? MaterialKind::plastic : MaterialKind::metal;
      m.color = rgb();
      m.specularity = float(r[3]);
      m.roughness = float(r[4]);
    } else if (t == "trans") {
      if (auto ok = need(7); !ok) return unexpected(ok.error());
      m.kind = MaterialKind::trans;
      m.color = rgb();
      m.specularity = float(r[3]);
      m.roughness = float(r[4]);
      m.transmissivity = float(r[5]);
      m.transmitted_specular = float(r[6]);
    } else if (t == "mirror") {
      if (auto ok = need(3); !ok) return unexpected(ok.error());
      m.kind = MaterialKind::mirror;
      m.color = rgb();
      if (!o.strings.empty()) {
        auto alt = alternate_material(o, index, depth, above);
        if (!alt) return unexpected(alt.error());
        m.alternate = std::int32_t(*alt ? **alt : invisible_material());
        // Shadow rays see the alternate: a void or transparent one lets them through.
        const Material& a = scene.m_materials[std::size_t(m.alternate)];
        if (a.kind == MaterialKind::invisible || a.passes_for_irradiance) scene.m_straight_transmitters = true;
      }
    } else if (t == "glass") {
      if (r.size() != 3 && r.size() != 4)
        return unexpected(object_error(o, ErrorCode::invalid_input,
                                       fmt::format("{} real arguments, expected 3 or 4", r.size())));
      m.kind = MaterialKind::glass;
      m.color = rgb();
      if (r.size() == 4) m.ior = float(r[3]);
    } else if (t == "dielectric") {
      if (auto ok = need(5); !ok) return unexpected(ok.error());
      m.kind = MaterialKind::dielectric;
      m.color = rgb();
      m.ior = float(r[3]);
      if (r[4] != 0)
        warn_once("dielectric-hartmann",
                  describe(o) + ": Hartmann dispersion constant ignored (no dispersion)");
    } else if (t == "light") {
      if (auto ok = need(3); !ok) return unexpected(ok.error());
      m.kind = MaterialKind::light;
      m.color = rgb();
    } else if (t == "spotlight") {
      // red green blue angle xdir ydir zdir, as srcsupp.c's makespot() reads them.
      if (auto ok = need(7); !ok) return unexpected(ok.error());
      m.kind = MaterialKind::light;
      m.color = rgb();
      if (!(r[3] > 1e-6) || !std::isfinite(r[3]))
        return unexpected(object_error(o, ErrorCode::invalid_input, "spotlight angle must be > 0 degrees"));
      const Vec3d aim{r[4], r[5], r[6]};
      const double focus = length(aim);
      if (!(focus > 0) || !std::isfinite(focus))
        return unexpected(object_error(o, ErrorCode::invalid_input, "spotlight direction must be non-zero"));
      m.spot_cos = float(std::cos(r[3] * kPiD / 360.0));
      m.spot_aim = Vec3f(aim / focus);
      m.spot_focus = float(focus);
    } else if (t == "glow") {
      if (auto ok = need(4); !ok) return unexpected(ok.error());
      m.kind = MaterialKind::glow;
      m.color = rgb();
      m.glow_radius = float(r[3]);
    } else if (t == "illum") {
      if (auto ok = need(3); !ok) return unexpected(ok.error());
      // Two materials, as source.c's m_light() tells an illum's rays apart: the emitter
      // (its radiance and patterns) that shadow rays aimed at it see, and the alternate
      // material (or none: invisible) that every other ray sees, so that the light
      // reaching through it is not counted twice.
      m.kind = MaterialKind::light;
      m.color = rgb();
      if (auto ok = finite(m); !ok) return unexpected(ok.error());
      Material seen;
      seen.kind = MaterialKind::invisible;
      seen.object = std::uint32_t(index);
      auto alt = alternate_material(o, index, depth, above);
      if (!alt) return unexpected(alt.error());
      if (*alt) {
        seen = scene.m_materials[**alt];
        seen.object = std::uint32_t(index);
      }
      auto emitter = add_material(std::move(m));
      if (!emitter) return unexpected(emitter.error());
      seen.illum = std::int32_t(*emitter);
      return seen;
    } else if (t == "antimatter") {
      if (auto ok = make_antimatter(o, index, depth, m); !ok) return unexpected(ok.error());
    } else if (is_evaluated_prism(t)) {
      if (auto ok = make_prism(o, m); !ok) return unexpected(ok.error());
    } else if (is_oriented_material(t)) {
      if (auto ok = make_anisotropic(o, m); !ok) return unexpected(ok.error());
    } else if (is_bsdf_material(t)) {
      if (auto ok = make_bsdf(o, m); !ok) return unexpected(ok.error());
    } else if (is_brdf_function_material(t)) {
      if (auto ok = make_brdf_function(o, m); !ok) return unexpected(ok.error());
    } else if (auto approximated = approximate_material(o, m); !approximated) {
      return unexpected(approximated.error());
    } else if (!*approximated) {
      if (!options.lenient_materials)
        return unexpected(object_error(o, ErrorCode::unsupported,
                                       "material type not supported by RoD yet"));
      warn_once(t, describe(o) + ": material type not supported; rendered as grey plastic");
      m.kind = MaterialKind::plastic;
      m.color = Rgb(0.5f);
    }
    if (auto ok = finite(m); !ok) return unexpected(ok.error());
    // otspecial.h's istransp(): BRTDfunc with a transmission string, WGMDfunc with one.
    const auto given = [&](std::size_t k) { return k < o.strings.size() && o.strings[k] != "0"; };
    m.passes_for_irradiance = t == "trans" || t == "trans2" || t == "dielectric" || t == "interface" ||
                              t == "mist" || t == "glass" || t == "aBSDF" ||
                              (t == "BRTDfunc" && o.strings.size() > 5 && (given(3) || given(4) || given(5))) ||
                              (t == "WGMDfunc" && o.strings.size() > 5 && given(5));
    m.back_face_kept = t == "BRTDfunc";
    m.shadow_passes_back_face = t == "glass" || t == "trans" || t == "BSDF" || t == "aBSDF";
    return m;
  }

  /// `mod antimatter id N mod1 .. modN 0 0`, as m_clip.c reads it: the modifiers it cuts
  /// (the most recent definitions of those names before it; unknown ones warned and left
  /// out), and mod1's material to show where a ray leaves the antimatter inside a cut
  /// object. In a prototype it is invisible, with a warning.
  Expected<void> make_antimatter(const RadObject& o, std::int32_t index, int depth, Material& m) {
    if (o.strings.empty())
      return fail(ErrorCode::invalid_input, describe(o) + ": antimatter names no modifier to cut");
    if (!world) {
      warn_once("antimatter-prototype", describe(o) + ": antimatter inside an instanced octree is not "
                                                      "implemented; invisible there");
      m.kind = MaterialKind::invisible;
      return {};
    }
    if (auto known = antimatter_of_object.find(index); known != antimatter_of_object.end()) {
      // Reached again (through a pattern): the same volume, one entry.
      m.kind = MaterialKind::antimatter;
      m.antimatter = known->second;
      return {};
    }
    Scene::Antimatter a;
    for (const std::string& name : o.strings) {
      if (name == "void") continue;
      const std::int32_t mod = find_named(name, index);
      if (mod < 0) {
        warn_once("antimatter-unknown-" + name, describe(o) + ": unknown modifier \"" + name + "\" (ignored)");
        continue;
      }
      const std::string& cut_type = objects[std::size_t(mod)].type;
      if (cut_type == "light" || cut_type == "glow" || cut_type == "spotlight" || cut_type == "illum")
        warn_once("antimatter-light-" + name,
                  describe(o) + ": it cuts the light source material \"" + name +
                      "\": the cut part is not seen, but its light is still sampled");
      a.cut.push_back(mod);
    }
    std::sort(a.cut.begin(), a.cut.end());
    a.cut.erase(std::unique(a.cut.begin(), a.cut.end()), a.cut.end());
    if (o.strings[0] != "void") {
      const std::int32_t first = find_named(o.strings[0], index);
      if (first >= 0) {
        auto shown = resolve_material_chain(first, depth + 1);
        if (!shown) return unexpected(shown.error());
        a.shown = std::int32_t(*shown);
      }
    }
    if (scene.m_antimatter.size() >= Scene::kMaxAntimatter)
      return fail(ErrorCode::unsupported, describe(o) + fmt::format(": more than {} antimatter materials",
                                                                    Scene::kMaxAntimatter));
    m.kind = MaterialKind::antimatter;
    m.antimatter = std::int32_t(scene.m_antimatter.size());
    antimatter_of_object.emplace(index, m.antimatter);
    scene.m_antimatter.push_back(std::move(a));
    return {};
  }
  std::unordered_map<std::int32_t, std::int32_t> antimatter_of_object;

  /// The pattern `stand_in` (a brightfunc or texfunc made from material `o`'s arguments),
  /// its errors naming `o` as it is written.
  Expected<std::uint32_t> add_pattern_for(const RadObject& stand_in, const RadObject& o) {
    auto k = scene.m_patterns.add(stand_in, desc.pattern_files);
    if (k) return k;
    Error e = k.error();
    const std::string as_written = describe(stand_in);
    if (const auto at = e.message.find(as_written); at != std::string::npos)
      e.message.replace(at, as_written.size(), describe(o));
    return unexpected(std::move(e));
  }

  /// `plastic2`, `metal2` (`ux uy uz funcfile transform`; red green blue spec urough
  /// vrough) and `trans2` (the same and trans tspec), as aniso.c reads them: a plastic,
  /// metal or trans whose specular lobes are Ward's anisotropic Gaussian; `ashik2` (the
  /// same strings; diffuse and specular colours, u and v powers), as ashikhmin.c reads it:
  /// a plastic whose lobes are Ashikhmin and Shirley's. Each is oriented by the vector
  /// its three functions give (a texfunc's perturbation: the functions see the ray and
  /// the transform as Radiance's do). One difference: in an instance the vector turns
  /// with the instance, as a texture's does; aniso.c leaves it in the octree's frame.
  Expected<void> make_anisotropic(const RadObject& o, Material& m) {
    const bool trans = o.type == "trans2", ashikhmin = o.type == "ashik2";
    const auto& r = o.reals;
    const std::size_t count = trans || ashikhmin ? 8 : 6;
    if (r.size() != count)
      return unexpected(object_error(o, ErrorCode::invalid_input,
                                     fmt::format("{} real arguments, expected {}", r.size(), count)));
    if (o.strings.size() < 4)
      return fail(ErrorCode::invalid_input,
                  describe(o) + fmt::format(": {} string arguments, expected at least 4 (ux uy uz funcfile)",
                                            o.strings.size()));
    if (ashikhmin) {
      m.kind = MaterialKind::plastic;
      m.ashikhmin = true;
      m.color = Rgb(float(r[0]), float(r[1]), float(r[2]));
      m.specular_color = Rgb(float(r[3]), float(r[4]), float(r[5]));
      if (!(r[6] >= 0) || !(r[7] >= 0) || !(r[6] <= 1e6) || !(r[7] <= 1e6))
        return unexpected(object_error(o, ErrorCode::invalid_input,
                                       fmt::format("powers {} {} out of range (0 to 1e6)", r[6], r[7])));
      m.roughness = float(r[6]);  // the u and v powers
      m.roughness_v = float(r[7]);
    } else {
      if (!(r[4] > 1e-6) || !(r[5] > 1e-6))  // aniso.c: FTINY
        return unexpected(object_error(o, ErrorCode::invalid_input,
                                       fmt::format("roughness {} {} too small (both must be over 1e-6)", r[4], r[5])));
      m.kind = trans ? MaterialKind::trans : o.type == "plastic2" ? MaterialKind::plastic : MaterialKind::metal;
      m.color = Rgb(float(r[0]), float(r[1]), float(r[2]));
      m.specularity = float(r[3]);
      m.roughness = float(r[4]);
      m.roughness_v = float(r[5]);
      if (trans) {
        m.transmissivity = float(r[6]);
        m.transmitted_specular = float(r[7]);
      }
    }
    RadObject orientation = o;
    orientation.type = "texfunc";
    auto k = add_pattern_for(orientation, o);
    if (!k) return unexpected(k.error());
    m.orientation = scene.m_patterns.add_chain({*k});
    return {};
  }

  /// `BSDF` (thickness xmlfile ux uy uz funcfile transform) and `aBSDF` (the same without
  /// the thickness), real arguments 0, 3, 6 or 9 (diffuse front and back reflectance and
  /// diffuse transmittance, added to the file's), as m_bsdf.c reads them. The data file is
  /// read once per scene however many materials name it. A BSDF with a thickness is a
  /// proxy for the geometry behind it, which is in the scene (Material::thickness). aBSDF
  /// splits off a strong "through" component (Material::through).
  Expected<void> make_bsdf(const RadObject& o, Material& m) {
    const bool thick = o.type == "BSDF";
    const std::size_t file_at = thick ? 1 : 0;
    if (o.strings.size() < file_at + 5)
      return fail(ErrorCode::invalid_input,
                  describe(o) + fmt::format(": {} string arguments, expected at least {} ({}xmlfile ux uy uz funcfile)",
                                            o.strings.size(), file_at + 5, thick ? "thickness " : ""));
    const auto& r = o.reals;
    if (r.size() > 9 || r.size() % 3 != 0)
      return unexpected(object_error(o, ErrorCode::invalid_input,
                                     fmt::format("{} real arguments, expected 0, 3, 6 or 9", r.size())));
    if (thick) {
      const auto t = plain_number(o.strings[0]);
      if (!t) {
        logger()->warn("{}: a thickness given by a function (\"{}\") is not evaluated: taken as 0, no proxy",
                       describe(o), o.strings[0]);
      } else if (std::fabs(*t) > 1e-6) {  // m_bsdf.c: FTINY
        m.thickness = float(*t);
      }
    } else {
      m.through = true;
    }
    auto path = found_file(desc.pattern_files, o, o.strings[file_at], "BSDF file");
    if (!path) return unexpected(path.error());
    auto& data = scene.m_bsdf_data[*path];
    if (!data) {
      auto bytes = read_whole(*path, "BSDF");
      if (!bytes) return unexpected(bytes.error());
      auto parsed = KlemsBsdf::parse(*bytes, *path);
      if (!parsed) {
        scene.m_bsdf_data.erase(*path);
        return unexpected(parsed.error());
      }
      data = std::move(*parsed);
      // loadbsdf.c's checkDF(): a warning, the data kept as they are.
      const std::pair<KlemsPart, const char*> parts[] = {{KlemsPart::rf, "front reflection"},
                                                         {KlemsPart::rb, "rear reflection"},
                                                         {KlemsPart::tf, "front transmission"},
                                                         {KlemsPart::tb, "back transmission"}};
      for (const auto& [part, name] : parts)
        if (const float most = data->max_scattering(part); most > 1.01f)
          logger()->warn("{}: BSDF file {} has {:.1f}% {}", describe(o), *path, most * 100, name);
    }
    m.kind = MaterialKind::bsdf_data;
    m.klems = data.get();
    m.color = Rgb(1.0f);
    const auto rgb = [&](std::size_t k) { return Rgb(float(r[k]), float(r[k + 1]), float(r[k + 2])); };
    if (r.size() >= 3) m.extra_front = rgb(0);
    if (r.size() >= 6) m.extra_back = rgb(3);
    if (r.size() >= 9) m.extra_transmit = rgb(6);
    RadObject up = o;
    up.type = "texfunc";
    up.strings.assign(o.strings.begin() + std::ptrdiff_t(file_at) + 1, o.strings.end());
    auto k = add_pattern_for(up, o);
    if (!k) return unexpected(k.error());
    m.orientation = scene.m_patterns.add_chain({*k});
    // m_bsdf.c: the thickness grows with the function file's transform (and, where the
    // surface is placed by an instance, with its scale: Scene::frame_scale()).
    m.thickness *= float(scene.m_patterns.transform_scale(*k));
    return {};
  }

  /// Radiance's materials whose scattering towards the light sources function files give,
  /// as m_brdf.c reads them: plasfunc, metfunc (red green blue spec A5 ..), transfunc (red
  /// green blue rspec trans tspec A7 ..), their data forms, and BRTDfunc (front diffuse,
  /// back diffuse, diffuse transmittance A10 ..; its six coefficient expressions and three
  /// functions). The functions are compiled with the patterns (PatternSet::add_brdf()).
  Expected<void> make_brdf_function(const RadObject& o, Material& m) {
    const std::string& t = o.type;
    const auto& r = o.reals;
    const bool brtd = t == "BRTDfunc", transmits = t == "transfunc" || t == "transdata";
    const std::size_t least = brtd ? 9 : transmits ? 6 : 4;
    if (r.size() < least)
      return unexpected(object_error(o, ErrorCode::invalid_input,
                                     fmt::format("{} real arguments, expected at least {}", r.size(), least)));
    const auto rgb = [&](std::size_t k) { return Rgb(float(r[k]), float(r[k + 1]), float(r[k + 2])); };
    m.kind = MaterialKind::brdf_function;
    if (brtd) {
      m.brdf_type = BrdfType::brtd;
      m.color = Rgb(1.0f);
      m.extra_front = rgb(0);
      m.extra_back = rgb(3);
      m.extra_transmit = rgb(6);
    } else {
      m.brdf_type = t == "metfunc" || t == "metdata" ? BrdfType::metal : transmits ? BrdfType::trans : BrdfType::plastic;
      m.color = rgb(0);
      m.specularity = float(r[3]);
      if (transmits) {
        m.transmissivity = float(r[4]);
        m.transmitted_specular = float(r[5]);
      }
    }
    auto k = scene.m_patterns.add_brdf(o, desc.pattern_files);
    if (!k) return unexpected(k.error());
    m.brdf_entry = std::int32_t(*k);
    return {};
  }

  /// `prism1` (coef dx dy dz funcfile transform) and `prism2` (two of those, one function
  /// file): each redirection as a chain of two patterns, a brightfunc for the coefficient
  /// and a texfunc for the direction, so that they see the ray and the transform as
  /// Radiance's functions do. Shadow rays do not pass a prism: a distant light reaches
  /// through it as a virtual source (virtual_sources.h), a local one by the rays that meet
  /// it (warned).
  Expected<void> make_prism(const RadObject& o, Material& m) {
    const bool two = o.type == "prism2";
    const std::size_t file_at = two ? 8 : 4;
    if (o.strings.size() <= file_at)
      return fail(ErrorCode::invalid_input,
                  describe(o) + fmt::format(": {} string arguments, expected at least {} (coefficient and direction "
                                            "{}, function file)", o.strings.size(), file_at + 1, two ? "twice" : ""));
    const std::vector<std::string> words(o.strings.begin() + std::ptrdiff_t(file_at) + 1, o.strings.end());
    for (std::size_t branch = 0; branch < (two ? 2u : 1u); ++branch) {
      const std::size_t at = 4 * branch;
      RadObject coefficient = o, direction = o;
      coefficient.type = "brightfunc";
      coefficient.strings = {o.strings[at], o.strings[file_at]};
      direction.type = "texfunc";
      direction.strings = {o.strings[at + 1], o.strings[at + 2], o.strings[at + 3], o.strings[file_at]};
      coefficient.strings.insert(coefficient.strings.end(), words.begin(), words.end());
      direction.strings.insert(direction.strings.end(), words.begin(), words.end());
      auto c = add_pattern_for(coefficient, o);
      if (!c) return unexpected(c.error());
      auto d = add_pattern_for(direction, o);
      if (!d) return unexpected(d.error());
      (branch == 0 ? m.patterns : m.prism_second) = scene.m_patterns.add_chain({*c, *d});
    }
    m.kind = MaterialKind::prism;
    warn_once("prism-virtual", describe(o) + ": RoD makes a prism's virtual sources for distant lights only (on "
                                             "a polygon or ring, with -dr > 0); a local light it redirects reaches "
                                             "only the rays that meet it, not direct light");
    return {};
  }

  /// Radiance's material types that RoD renders as the nearest type it has, each with one
  /// warning that says what is lost (docs/rendering.md, "Materials"): so that a scene
  /// written for rpict renders, rather than being refused for one of its surfaces. Fills
  /// in `m` and returns true for those types; false for any other.
  Expected<bool> approximate_material(const RadObject& o, Material& m) {
    const std::string& t = o.type;
    const auto& r = o.reals;
    const auto counted = [&](std::size_t count, bool or_more) -> Expected<void> {
      if (or_more ? r.size() >= count : r.size() == count) return {};
      return unexpected(object_error(o, ErrorCode::invalid_input,
                                     fmt::format("{} real arguments, expected {}{}", r.size(),
                                                 or_more ? "at least " : "", count)));
    };
    const auto at_least = [&](std::size_t count) { return counted(count, true); };
    const auto exactly = [&](std::size_t count) { return counted(count, false); };
    const auto rgb = [&](std::size_t from) { return Rgb(float(r[from]), float(r[from + 1]), float(r[from + 2])); };
    const auto warn = [&](const std::string& how) { warn_once("approximated-" + t, describe(o) + ": " + how); };
    // Ward's roughness of an anisotropic pair: the geometric mean keeps the lobe's solid angle.
    const auto mean_roughness = [](double u, double v) { return float(std::sqrt(std::fabs(u * v))); };
    // A string argument that is a plain number (WGMDfunc's coefficients often are);
    // `fallback` when it is an expression, which RoD does not evaluate here.
    const auto number = [&](std::size_t k, double fallback) {
      return k < o.strings.size() ? plain_number(o.strings[k]).value_or(fallback) : fallback;
    };
    // A diffuse reflectance `refl` and diffuse transmittance `trans` as Radiance's trans
    // (colour c, transmissivity t): reflection c (1 - t), transmission c t.
    const auto diffuse_trans = [&](const Rgb& refl, const Rgb& trans) {
      m.kind = MaterialKind::trans;
      m.color = refl + trans;
      const float sum = m.color.average();
      m.transmissivity = sum > 0 ? trans.average() / sum : 0;
      m.transmitted_specular = 0;
    };
    // To the diffuse reflectance (reals 0..2) and transmittance (reals 6..8) of
    // diffuse_trans(): a specular reflection `mirror` (its fraction of the incident light)
    // and a specular transmission `through`, straight through (trans's tspec).
    const auto add_specular = [&](float mirror, float through) {
      m.specularity = std::clamp(mirror, 0.0f, 0.999f);
      m.color = (rgb(0) + rgb(6) + Rgb(through)) * (1 / std::max(1 - m.specularity, 1e-3f));
      const float passes = rgb(6).average() + through;
      m.transmissivity = m.color.average() > 0 ? passes / ((1 - m.specularity) * m.color.average()) : 0;
      m.transmitted_specular = passes > 0 ? through / passes : 0;
    };
    if (t == "WGMDfunc") {
      // Strings: rs_mod rs rs_urough rs_vrough ts_mod ts ts_urough ts_vrough td_mod ...
      if (auto ok = at_least(9); !ok) return unexpected(ok.error());
      diffuse_trans(rgb(0), rgb(6));
      const float rs = float(number(1, 0)), ts = float(number(5, 0));
      if (rs > 0 || ts > 0) {
        add_specular(rs, ts);
        m.roughness = mean_roughness(number(2, 0), number(3, 0));
      }
      warn("rendered as trans from its diffuse arguments and its numeric specular values; "
           "anisotropy, its modifiers and its back side's diffuse are not evaluated");
    } else if (t == "interface") {
      // Inside: transmission per unit length and index; outside the same.
      if (auto ok = exactly(8); !ok) return unexpected(ok.error());
      if (!(r[3] > 0) || !(r[7] > 0))
        return unexpected(object_error(o, ErrorCode::invalid_input, "refractive indices must be > 0"));
      m.kind = MaterialKind::dielectric;
      m.color = rgb(0);
      m.ior = float(r[3] / r[7]);
      warn("rendered as a dielectric of index n1 / n2 and the inside's absorption; the outside "
           "medium's absorption is not applied");
    } else if (t == "mist") {
      // m_mist.c: [extinction rgb [albedo rgb [eccentricity]]], the sources by name.
      if (o.strings.size() > Mist::kMaxSources)
        return unexpected(object_error(o, ErrorCode::invalid_input,
                                       fmt::format("too many sources in list: at most {}", Mist::kMaxSources)));
      Mist mist;
      if (r.size() > 2) mist.extinction = rgb(0);
      if (r.size() > 5) {
        mist.sets_albedo = true;
        mist.albedo = rgb(3);
      }
      if (r.size() > 6) {
        mist.sets_eccentricity = true;
        mist.eccentricity = float(r[6]);
      }
      for (const double v : r)
        if (!std::isfinite(v)) return unexpected(object_error(o, ErrorCode::invalid_input, "non-finite argument"));
      if (mist.extinction.min_component() < 0 || mist.albedo.min_component() < 0)
        return unexpected(object_error(o, ErrorCode::invalid_input, "extinction and albedo must be >= 0"));
      if (!(std::fabs(mist.eccentricity) <= 1))
        return unexpected(object_error(o, ErrorCode::invalid_input, "eccentricity must lie in [-1, 1]"));
      m.kind = MaterialKind::invisible;
      m.color = mist.extinction;
      m.mist = std::int32_t(scene.m_mists.size());
      scene.m_mists.push_back(std::move(mist));
      if (world) mist_names.push_back({m.mist, std::size_t(&o - objects.data()), o.strings});
      else if (!o.strings.empty())
        warn_once("mist-in-prototype", describe(o) + ": a mist inside an instanced octree scatters no source's "
                                                     "light in RoD (its extinction counts)");
    } else {
      return false;
    }
    return true;
  }

  /// Follows a modifier chain from object `index` to the material it ends in. Patterns
  /// that RoD evaluates met on the way (between a surface and its material, which Radiance
  /// applies before the material's own) go into `above` and so into the material's chain;
  /// other patterns and textures are skipped (not implemented; the parser has warned).
  /// Materials are kept per object for the chains that start there (`above` empty): one
  /// reached through a pattern is a material of its own.
  Expected<std::uint32_t> resolve_material_chain(std::int32_t index, int depth,
                                                 std::vector<std::uint32_t> above = {}) {
    if (depth > 64)
      return fail(ErrorCode::invalid_input,
                  describe(objects[std::size_t(index)]) + ": modifier chain too long");
    const bool cached = above.empty();
    if (auto it = material_of_object.find(index); cached && it != material_of_object.end())
      return it->second;
    const RadObject& o = objects[std::size_t(index)];
    Expected<std::uint32_t> id;
    if (is_pattern_like(o.type)) {
      if (o.modifier < 0)
        return fail(ErrorCode::invalid_input, describe(o) + ": pattern modifies nothing");
      if (is_evaluated_pattern(o.type)) {
        auto k = pattern_of(index);
        if (!k) return unexpected(k.error());
        above.push_back(*k);
      }
      id = resolve_material_chain(o.modifier, depth + 1, std::move(above));
    } else if (is_evaluated_mixture(o.type) && o.modifier < 0) {
      id = mixture_material(o, index, depth, above);
    } else if (is_mixture(o.type)) {
      // A mixture of patterns (it modifies a material): its foreground stands, the
      // background where that is void (Radiance's transparent part); invisible when both are.
      warn_once(o.type, describe(o) + ": mixtures of patterns are not implemented; its foreground is used (the "
                                      "background where that is void)");
      if (o.strings.size() < 2) return fail(ErrorCode::invalid_input, describe(o) + ": cannot resolve mixture");
      const std::string& chosen = o.strings[0];
      const std::string& other = o.strings[1];
      id = mixture_side(o, chosen != "void" ? chosen : other, index, depth, above);
    } else {
      auto m = convert_material(index, depth, above);
      if (!m) return unexpected(m.error());
      id = add_material(std::move(*m));
    }
    if (id && cached) material_of_object[index] = *id;
    return id;
  }

  /// The material a mixture's modifier `name` stands for: an invisible one for void, else
  /// its most recent definition's, with the patterns `above` (between the surface and the
  /// mixture: raymixture() shades each side with the ray's pattern colour).
  Expected<std::uint32_t> mixture_side(const RadObject& o, const std::string& name, std::int32_t index, int depth,
                                       const std::vector<std::uint32_t>& above) {
    if (name == "void") return invisible_material();
    const std::int32_t at = find_named(name, index);
    if (at < 0)
      return fail(ErrorCode::invalid_input, describe(o) + ": unknown modifier \"" + name + "\" in the mixture");
    return resolve_material_chain(at, depth + 1, above);
  }

  /// A mixfunc, mixdata or mixpict of two materials (or void: invisible there): a
  /// mixture material whose pattern chain computes the coefficient (Scene::shade_mixture()).
  Expected<std::uint32_t> mixture_material(const RadObject& o, std::int32_t index, int depth,
                                           const std::vector<std::uint32_t>& above) {
    if (o.strings.size() < 2)
      return fail(ErrorCode::invalid_input, describe(o) + ": a mixture names two modifiers");
    Material mix;
    mix.kind = MaterialKind::mixture;
    mix.object = std::uint32_t(index);
    for (int side = 0; side < 2; ++side) {
      auto id = mixture_side(o, o.strings[std::size_t(side)], index, depth, above);
      if (!id) return unexpected(id.error());
      (side == 0 ? mix.mix_fore : mix.mix_back) = *id;
    }
    auto coefficient = pattern_of(index);
    if (!coefficient) return unexpected(coefficient.error());
    mix.patterns = scene.m_patterns.add_chain({*coefficient});
    scene.m_straight_transmitters = true;  // a void side lets shadow rays through
    return add_material(std::move(mix));
  }

  Expected<std::uint32_t> surface_material(const RadObject& o) {
    if (o.modifier < 0 && !world) return Scene::Impl::kVoid;
    if (o.modifier < 0)
      return fail(ErrorCode::invalid_input, describe(o) + ": surface has modifier void (no material)");
    return resolve_material_chain(o.modifier, 0);
  }

  /// m_mist.c's source lists: each name is a light source's surface (the last one of that
  /// name, as Radiance takes the last source found). A name RoD finds no source for is
  /// warned of and left out, as Radiance does; so is a relayed source ("mirror>name"),
  /// which RoD does not scatter.
  void resolve_mist_sources() {
    if (mist_names.empty()) return;
    // In one pass over the lights: the last source surface of each name, and the lights
    // each surface became (made together, so a run of them).
    std::unordered_map<std::string_view, std::uint32_t> last_by_name;
    std::unordered_map<std::uint32_t, ScatterSource> lights_of;
    for (std::size_t i = 0; i < scene.m_lights.size(); ++i) {
      const std::uint32_t object = scene.m_lights[i].object;
      auto [named, fresh] = last_by_name.try_emplace(objects[object].name, object);
      if (!fresh) named->second = std::max(named->second, object);
      auto [run, first] = lights_of.try_emplace(object, ScatterSource{std::uint32_t(i), 0});
      run->second.count = std::uint32_t(i + 1) - run->second.first;
    }
    std::unordered_map<std::uint32_t, std::uint32_t> by_object;  // source object -> scatter source
    for (const auto& [mist, object, names] : mist_names) {
      const RadObject& o = objects[object];
      for (const std::string& name : names) {
        if (name.find('>') != std::string::npos) {
          warn_once("mist-relay", describe(o) + ": relayed source \"" + name +
                                      "\" is not scattered by RoD (a virtual source's light); left out");
          continue;
        }
        const auto named = last_by_name.find(name);
        if (named == last_by_name.end()) {
          logger()->warn("{}: unknown source \"{}\"", describe(o), name);
          continue;
        }
        const std::uint32_t last = named->second;
        auto [it, added] = by_object.try_emplace(last, std::uint32_t(scene.m_scatter_sources.size()));
        if (added) scene.m_scatter_sources.push_back(lights_of.at(last));
        auto& list = scene.m_mists[std::size_t(mist)].sources;
        if (std::find(list.begin(), list.end(), it->second) != list.end()) {
          logger()->warn("{}: duplicate source \"{}\"", describe(o), name);
          continue;
        }
        list.push_back(it->second);
      }
    }
  }

  std::int32_t add_light(const Light& light) {
    scene.m_lights.push_back(light);
    return std::int32_t(scene.m_lights.size() - 1);
  }

  /// Four corners whose diagonals bisect each other (within 1e-6 of the longer one): a
  /// planar parallelogram.
  static bool is_parallelogram(const std::vector<Vec3d>& v) {
    if (v.size() != 4) return false;
    const double diagonal = std::max(length(v[2] - v[0]), length(v[3] - v[1]));
    return diagonal > 0 && length(v[0] + v[2] - v[1] - v[3]) <= 1e-6 * diagonal;
  }

  Expected<void> add_polygon(const RadObject& o, std::uint32_t object, std::uint32_t material) {
    const auto& r = o.reals;
    if (r.size() < 9 || r.size() % 3 != 0)
      return fail(ErrorCode::invalid_input,
                  describe(o) + fmt::format(": {} numbers, expected a multiple of 3 (at least 9)", r.size()));
    std::vector<Vec3d> verts(r.size() / 3);
    for (std::size_t i = 0; i < verts.size(); ++i) verts[i] = {r[3 * i], r[3 * i + 1], r[3 * i + 2]};
    const PolygonTriangles tris = triangulate_polygon(verts);
    if (tris.triangles.empty()) {
      ++scene.m_stats.degenerate_skipped;
      warn_once("degenerate-polygon", describe(o) + ": degenerate polygon (zero area) skipped");
      return {};
    }
    ++scene.m_stats.polygons;
    const auto base = std::uint32_t(geo.vertices.size());
    for (const auto& v : verts) geo.vertices.push_back(Vec3f(v));
    const Vec3f normal(tris.normal);
    const auto emitter = flat_source(o, material, normal);
    std::int32_t parallelogram = -1;  // the light both triangles of a parallelogram stand for
    if (emitter && is_parallelogram(verts)) {
      Light l = make_light(LightShape::parallelogram, *emitter, material, object);
      l.p0 = Vec3f(verts[0]);
      l.p1 = Vec3f(verts[1]);
      l.p2 = Vec3f(verts[3]);
      l.normal = normal;
      l.area = float(length(cross(verts[1] - verts[0], verts[3] - verts[0])));
      parallelogram = add_light(l);
    }
    const MaterialKind kind = scene.m_materials[material].kind;
    if (world && (kind == MaterialKind::mirror || kind == MaterialKind::prism)) {
      FlatMirror mirror{object, material, normal, 0, {}, 0, kind == MaterialKind::prism};
      Vec3d centre;
      for (const auto& v : verts) centre = centre + v;
      centre = centre / double(verts.size());
      double radius = 0;
      for (const auto& v : verts) radius = std::max(radius, length(v - centre));
      mirror.centre = Vec3f(centre);
      mirror.radius = float(radius);
      mirror.offset = float(dot(tris.normal, centre));
      scene.m_mirrors.push_back(mirror);
    }
    for (const auto& t : tris.triangles) {
      std::int32_t light = parallelogram;
      if (emitter && parallelogram < 0) {
        Light l = make_light(LightShape::triangle, *emitter, material, object);
        l.p0 = Vec3f(verts[t[0]]);
        l.p1 = Vec3f(verts[t[1]]);
        l.p2 = Vec3f(verts[t[2]]);
        l.normal = normal;
        l.area = 0.5f * length(cross(l.p1 - l.p0, l.p2 - l.p0));
        if (l.area > 0) light = add_light(l);
      }
      geo.triangles.push_back({base + t[0], base + t[1], base + t[2]});
      geo.triangle_data.push_back({normal, material, light, object});
    }
    return {};
  }

  Expected<void> add_quadric(const RadObject& o, std::uint32_t object, std::uint32_t material) {
    const auto& r = o.reals;
    const std::string& t = o.type;
    auto count = [&](std::size_t n) -> Expected<void> {
      if (r.size() != n)
        return fail(ErrorCode::invalid_input,
                    describe(o) + fmt::format(": {} real arguments, expected {}", r.size(), n));
      return {};
    };
    Quadric q;
    if (t == "sphere" || t == "bubble") {
      if (auto ok = count(4); !ok) return ok;
      if (!(r[3] > 0)) return fail(ErrorCode::invalid_input, describe(o) + ": radius must be > 0");
      q = make_sphere({r[0], r[1], r[2]}, r[3], t == "bubble");
    } else if (t == "cone" || t == "cup" || t == "cylinder" || t == "tube") {
      const bool cyl = t == "cylinder" || t == "tube";
      if (auto ok = count(cyl ? 7 : 8); !ok) return ok;
      const Vec3d p0{r[0], r[1], r[2]}, p1{r[3], r[4], r[5]};
      const double r0 = r[6], r1 = cyl ? r[6] : r[7];
      if (!(length(p1 - p0) > 0))
        return fail(ErrorCode::invalid_input, describe(o) + ": zero length");
      if (r0 < 0 || r1 < 0 || (r0 == 0 && r1 == 0))
        return fail(ErrorCode::invalid_input, describe(o) + ": illegal radii");
      q = make_cone(p0, p1, r0, r1, t == "cup" || t == "tube");
    } else if (t == "ring") {
      if (auto ok = count(8); !ok) return ok;
      const Vec3d n{r[3], r[4], r[5]};
      if (!(length(n) > 0)) return fail(ErrorCode::invalid_input, describe(o) + ": zero normal");
      const double ri = std::min(r[6], r[7]), ro = std::max(r[6], r[7]);
      if (ri < 0 || ro <= ri) return fail(ErrorCode::invalid_input, describe(o) + ": illegal radii");
      q = make_ring({r[0], r[1], r[2]}, n, ri, ro);
    }
    q.material = material;
    q.object = object;
    if (world && scene.m_materials[material].kind == MaterialKind::mirror) {
      if (q.kind == Quadric::Kind::ring) {
        const Vec3f n(q.axis);
        scene.m_mirrors.push_back(FlatMirror{object, material, n, dot(n, Vec3f(q.p0)), Vec3f(q.p0), float(q.r1)});
      } else if (scene.m_unrelayed_mirrors++ == 0) {
        scene.m_unrelayed_mirror = describe(o);  // warned by an ic render that makes virtual sources
      }
    } else if (world && scene.m_materials[material].kind == MaterialKind::prism && q.kind == Quadric::Kind::ring) {
      const Vec3f n(q.axis);
      scene.m_mirrors.push_back(FlatMirror{object, material, n, dot(n, Vec3f(q.p0)), Vec3f(q.p0), float(q.r1), true});
    }
    const bool cylinder = q.kind == Quadric::Kind::cone && !q.inward && q.r0 == q.r1;
    const auto emitter = q.kind == Quadric::Kind::ring ? flat_source(o, material, Vec3f(q.axis))
                                                       : source_material(o, material);
    if (emitter && q.kind == Quadric::Kind::sphere && !q.inward) {
      Light l = make_light(LightShape::sphere, *emitter, material, object);
      l.p0 = Vec3f(q.p0);
      l.radius = float(q.r0);
      q.light = add_light(l);
    } else if (emitter && q.kind == Quadric::Kind::ring) {
      Light l = make_light(LightShape::disc, *emitter, material, object);
      l.p0 = Vec3f(q.p0);
      l.normal = Vec3f(q.axis);
      l.radius = float(q.r1);
      l.inner_radius = float(q.r0);
      l.area = float(kPiD * (q.r1 * q.r1 - q.r0 * q.r0));
      q.light = add_light(l);
    } else if (emitter && cylinder) {
      Light l = make_light(LightShape::cylinder, *emitter, material, object);
      l.p0 = Vec3f(q.p0);
      l.p1 = Vec3f(q.p1);
      l.normal = Vec3f(q.axis);
      l.radius = float(q.r0);
      l.area = float(2 * kPiD * q.r0 * q.length);
      q.light = add_light(l);
    } else if (emitter) {
      // Emitting cones, cups, tubes and bubbles are found by BSDF sampling only (Radiance
      // refuses them as sources: "illegal material").
      warn_once("emitting-" + t, describe(o) + ": emitting " + t +
                                     " is not sampled as a light source (found by bounces only)");
    }
    geo.quadrics.push_back(q);
    return {};
  }

  /// The emitting material of the light source that a surface of `material` is (its
  /// own, or an illum's emitter), when it is sampled as one: the scene's own surfaces
  /// only. Warns once about sources in prototypes, which only bounces find.
  std::optional<std::uint32_t> source_material(const RadObject& o, std::uint32_t material) {
    if (material == Scene::Impl::kVoid) return std::nullopt;
    const Material& m = scene.m_materials[material];
    if (!m.emits() && m.illum < 0) return std::nullopt;
    if (m.lights_nothing()) return std::nullopt;
    if (world) return m.illum >= 0 ? std::uint32_t(m.illum) : material;
    warn_once("emitter-in-prototype", describe(o) + ": a light source inside an instanced octree or a mesh is "
                                                    "not sampled as a light (nor is it by Radiance); found by bounces only");
    return std::nullopt;
  }

  /// source_material() for a polygon or a ring of unit front normal `n`, but none for a
  /// spotlight whose whole cone lies behind the front, where it emits nothing:
  /// srcsupp.c's checkspot() as geometry says it (Radiance warns and skips that source too).
  std::optional<std::uint32_t> flat_source(const RadObject& o, std::uint32_t material, const Vec3f& n) {
    const auto emitter = source_material(o, material);
    if (!emitter) return std::nullopt;
    const Material& m = scene.m_materials[*emitter];
    if (m.is_spot() && m.spot_cos > 0 &&
        dot(m.spot_aim, n) <= -std::sqrt(std::max(0.0f, 1 - m.spot_cos * m.spot_cos))) {
      warn_once("spotlight-behind", describe(o) + ": the spotlight's cone lies behind the surface's front, so it "
                                                  "lights nothing (Radiance: invalid spotlight direction)");
      return std::nullopt;
    }
    return emitter;
  }

  /// A light of `shape` whose emitter is `emitter`, for a surface of `material`.
  Light make_light(LightShape shape, std::uint32_t emitter, std::uint32_t material, std::uint32_t object) const {
    Light l;
    l.shape = shape;
    l.object = object;
    l.material = emitter;
    l.illum = emitter != material;
    return l;
  }

  std::uint32_t invisible_material() {
    if (invisible < 0) {
      Material m;
      m.kind = MaterialKind::invisible;
      scene.m_materials.push_back(m);
      invisible = std::int32_t(scene.m_materials.size() - 1);
    }
    return std::uint32_t(invisible);
  }
  std::int32_t invisible = -1;

  /// A mesh file's triangles, in the prototype's frame; degenerate ones skipped.
  Expected<void> add_mesh(const MeshGeometry& mesh) {
    geo.mesh = true;
    for (const auto& v : mesh.vertices) geo.vertices.push_back(Vec3f(Vec3d{v[0], v[1], v[2]}));
    for (const auto& n : mesh.normals) geo.vertex_normals.push_back(Vec3f{n[0], n[1], n[2]});
    for (std::size_t k = 0; k < mesh.triangles.size(); ++k) {
      const auto& t = mesh.triangles[k];
      const Vec3d a{mesh.vertices[t[0]][0], mesh.vertices[t[0]][1], mesh.vertices[t[0]][2]};
      const Vec3d b{mesh.vertices[t[1]][0], mesh.vertices[t[1]][1], mesh.vertices[t[1]][2]};
      const Vec3d c{mesh.vertices[t[2]][0], mesh.vertices[t[2]][1], mesh.vertices[t[2]][2]};
      const Vec3d n = cross(b - a, c - a);
      const double len = length(n);
      if (!(len > 0)) {
        ++scene.m_stats.degenerate_skipped;
        continue;
      }
      std::uint32_t material = Scene::Impl::kVoid;
      if (mesh.materials[k] >= 0) {
        auto m = resolve_material_chain(mesh.materials[k], 0);
        if (!m) return unexpected(m.error());
        material = *m;
      }
      geo.triangles.push_back(t);
      geo.triangle_data.push_back({Vec3f(n / len), material, -1, 0});
    }
    return {};
  }

  /// An instance or mesh object: its prototype, built the first time, and its transform.
  Expected<void> add_placement(const RadObject& o, std::uint32_t object) {
    auto& impl = *scene.m_impl;
    if (o.prototype < 0 || std::size_t(o.prototype) >= desc.prototypes.size())
      return fail(ErrorCode::internal, describe(o) + ": its file was not loaded");
    auto built = prototype_built.find(o.prototype);
    if (built == prototype_built.end()) {
      const Prototype& p = desc.prototypes[std::size_t(o.prototype)];
      impl.prototypes.emplace_back();
      SceneBuilder sub(p.objects, desc, options, scene, impl.prototypes.back(), false);
      for (std::size_t i = 0; i < p.objects.size(); ++i)
        sub.objects_by_name[p.objects[i].name].push_back(std::int32_t(i));
      auto ok = p.is_mesh ? sub.add_mesh(p.mesh) : sub.add_objects();
      if (!ok) return ok;
      const Geometry& g = impl.prototypes.back();
      scene.m_stats.prototype_primitives += std::int64_t(g.triangles.size() + g.quadrics.size());
      built = prototype_built.emplace(o.prototype, std::uint32_t(impl.prototypes.size() - 1)).first;
    }
    XfTransform xf;
    const std::span<const std::string> words(o.strings.begin() + 1, o.strings.end());
    if (auto used = parse_xf(words, xf); !used || *used != words.size())
      return fail(ErrorCode::invalid_input, describe(o) + ": bad transform");
    Scene::Impl::Placement pl;
    pl.prototype = built->second;
    pl.to_world = xf.xfm;
    pl.to_local = xf.xfm.inverse();
    pl.scale = float(xf.scale);
    pl.object = object;
    if (o.modifier >= 0) {
      // o_instance(), o_mesh(): a modifier other than void replaces the prototype's materials.
      auto m = resolve_material_chain(o.modifier, 0);
      if (!m) return unexpected(m.error());
      pl.material = *m;
      pl.replaces = true;
    } else {
      pl.material = invisible_material();
    }
    impl.placements.push_back(pl);
    ++scene.m_stats.instances;
    return {};
  }

  Expected<void> add_source(const RadObject& o, std::uint32_t object, std::uint32_t material) {
    if (!world) {
      warn_once("source-in-prototype", describe(o) + ": a source inside an instanced octree is ignored, as Radiance "
                                                     "ignores it");
      return {};
    }
    const auto& r = o.reals;
    if (r.size() != 4)
      return fail(ErrorCode::invalid_input,
                  describe(o) + fmt::format(": {} real arguments, expected 4", r.size()));
    const Vec3d dir{r[0], r[1], r[2]};
    if (!(length(dir) > 0) || !(r[3] > 0) || r[3] > 360)
      return fail(ErrorCode::invalid_input, describe(o) + ": direction must be non-zero and angle in (0, 360]");
    const Material& m = scene.m_materials[material];
    if (m.illum >= 0) {
      warn_once("source-illum", describe(o) + ": an illum on a distant source is not sampled (RoD samples illum "
                                              "polygons and spheres); ignored");
      return {};
    }
    if (!m.emits()) {
      warn_once("source-" + std::string(to_string(m.kind)),
                describe(o) + ": a source with a non-emitting material is invisible; ignored");
      return {};
    }
    if (m.is_spot())
      warn_once("distant-spotlight", describe(o) + ": a distant source is a spotlight (as Radiance, a warning); "
                                                   "its cone and focus are ignored");
    Light l;
    l.shape = LightShape::distant;
    l.material = material;
    l.object = object;
    l.direction = Vec3f(normalize(dir));
    const double half = 0.5 * r[3] * kPiD / 180.0;
    l.cos_half_angle = float(std::cos(half));
    l.one_minus_cos = float(2 * std::sin(0.5 * half) * std::sin(0.5 * half));
    const auto index = add_light(l);
    scene.m_distant.push_back(std::uint32_t(index));
    ++scene.m_stats.distant_sources;
    return {};
  }

  /// Every surface of `objects` into `geo`; in the scene's, instances and meshes placed.
  Expected<void> add_objects() {
    for (std::size_t i = 0; i < objects.size(); ++i) {
      const RadObject& o = objects[i];
      const std::string& t = o.type;
      const bool polygon = t == "polygon";
      const bool quadric = t == "sphere" || t == "bubble" || t == "cone" || t == "cup" ||
                           t == "cylinder" || t == "tube" || t == "ring";
      const bool source = t == "source";
      if (t == "instance" || t == "mesh") {
        if (!world)  // the loader flattened them
          return fail(ErrorCode::internal, describe(o) + ": an instance inside a prototype");
        if (auto ok = add_placement(o, std::uint32_t(i)); !ok) return ok;
        continue;
      }
      if (!polygon && !quadric && !source) continue;
      for (double v : o.reals)
        if (!std::isfinite(v)) {
          return fail(ErrorCode::invalid_input, describe(o) + ": non-finite number");
        } else if (std::fabs(v) > kMaxCoordinate) {
          // Past this, Embree refuses the rays (and RoD's floats lose the geometry).
          return fail(ErrorCode::invalid_input,
                      describe(o) + fmt::format(": number {:g} out of range (at most {:g} in size)", v, kMaxCoordinate));
        }
      auto material = surface_material(o);
      if (!material) return unexpected(material.error());
      // A prototype keeps its invisible surfaces: a placement's own material may replace
      // it; the scene keeps those of an illum, a light source, and a mist's boundaries.
      const Material& m = scene.m_materials[*material];
      if (world && m.kind == MaterialKind::invisible && m.illum < 0 && m.mist < 0) continue;
      if (world) ++scene.m_stats.primitives;
      Expected<void> ok;
      if (polygon) ok = add_polygon(o, std::uint32_t(i), *material);
      else if (quadric) ok = add_quadric(o, std::uint32_t(i), *material);
      else ok = add_source(o, std::uint32_t(i), *material);
      if (!ok) return ok;
    }
    return {};
  }

  Expected<void> run() {
    for (std::size_t i = 0; i < objects.size(); ++i)
      objects_by_name[objects[i].name].push_back(std::int32_t(i));
    auto& impl = *scene.m_impl;
    // Sub-builders append to impl.prototypes while it is referenced: no reallocation.
    impl.prototypes.reserve(desc.prototypes.size());
    if (auto ok = add_objects(); !ok) return ok;
    resolve_mist_sources();
    scene.m_stats.triangles = std::int64_t(impl.world.triangles.size());
    scene.m_stats.quadrics = std::int64_t(impl.world.quadrics.size());
    scene.m_stats.prototypes = std::int64_t(impl.prototypes.size());
    compute_bounds();
    if (!scene.m_antimatter.empty()) locate_antimatter();
    assign_light_probabilities();
    // Shadow rays look through these (an invisible surface is kept only for an illum or a
    // mist).
    for (const Material& m : scene.m_materials)
      if (m.kind == MaterialKind::glass || (m.kind == MaterialKind::invisible && (m.illum >= 0 || m.mist >= 0)) ||
          m.through ||
          m.is_proxy() ||
          (m.kind == MaterialKind::brdf_function && m.brdf_type == BrdfType::brtd && m.passes_for_irradiance) ||
          (m.kind == MaterialKind::trans && m.roughness * m.roughness <= 1e-6f &&
           m.transmissivity > 0 && m.transmitted_specular > 0))
        scene.m_straight_transmitters = true;
    scene.m_stats.lights = std::int64_t(scene.m_lights.size());
    scene.m_stats.illum_sources =
        std::count_if(scene.m_lights.begin(), scene.m_lights.end(), [](const Light& l) { return l.illum; });
    std::vector<GeometryView> prototypes;
    for (const Geometry& g : impl.prototypes) prototypes.push_back(g.view());
    std::vector<InstanceView> instances;
    for (const auto& pl : impl.placements) {
      InstanceView v;
      v.prototype = pl.prototype;
      for (std::size_t r = 0; r < 3; ++r)
        for (std::size_t c = 0; c < 4; ++c) v.to_world[4 * r + c] = float(pl.to_world.m[r][c]);
      instances.push_back(v);
    }
    auto embree = EmbreeScene::build(impl.world.view(), prototypes, instances);
    if (!embree) return unexpected(embree.error());
    impl.embree = std::move(*embree);
    return {};
  }

  static void bounds_of(const Geometry& g, Vec3f& lo, Vec3f& hi) {
    for (const auto& v : g.vertices) {
      lo = min(lo, v);
      hi = max(hi, v);
    }
    for (const auto& q : g.quadrics) {
      Vec3d l, h;
      quadric_bounds(q, l, h);
      lo = min(lo, Vec3f(l));
      hi = max(hi, Vec3f(h));
    }
  }

  void compute_bounds() {
    const auto& impl = *scene.m_impl;
    Vec3f lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
    bounds_of(impl.world, lo, hi);
    std::vector<std::pair<Vec3f, Vec3f>> local(impl.prototypes.size(),
                                               {Vec3f{1e30f, 1e30f, 1e30f}, Vec3f{-1e30f, -1e30f, -1e30f}});
    for (std::size_t p = 0; p < impl.prototypes.size(); ++p) bounds_of(impl.prototypes[p], local[p].first, local[p].second);
    for (const auto& pl : impl.placements) {
      const auto& [l, h] = local[pl.prototype];
      if (l.x > h.x) continue;
      for (int corner = 0; corner < 8; ++corner) {
        const Vec3d c{corner & 1 ? h.x : l.x, corner & 2 ? h.y : l.y, corner & 4 ? h.z : l.z};
        const Vec3f w(pl.to_world.point(c));
        lo = min(lo, w);
        hi = max(hi, w);
      }
    }
    if (lo.x > hi.x) lo = hi = Vec3f{};
    scene.m_bounds_min = lo;
    scene.m_bounds_max = hi;
    float s = 1;
    for (int k = 0; k < 3; ++k) s = std::max({s, std::fabs(lo[k]), std::fabs(hi[k])});
    scene.m_scale = s;
  }

  /// Each antimatter's surfaces' bounds (a little larger, for the origins of rays that
  /// leave them), and every object's modifier, for Scene::intersect_clipped().
  void locate_antimatter() {
    auto& world_geo = scene.m_impl->world;
    auto grow = [&](std::uint32_t material, const Vec3f& lo, const Vec3f& hi) {
      const Material& m = scene.m_materials[material];
      if (m.kind != MaterialKind::antimatter) return;
      auto& a = scene.m_antimatter[std::size_t(m.antimatter)];
      a.lo = Vec3f{std::min(a.lo.x, lo.x), std::min(a.lo.y, lo.y), std::min(a.lo.z, lo.z)};
      a.hi = Vec3f{std::max(a.hi.x, hi.x), std::max(a.hi.y, hi.y), std::max(a.hi.z, hi.z)};
    };
    for (std::size_t i = 0; i < world_geo.triangles.size(); ++i) {
      const auto& t = world_geo.triangles[i];
      const Vec3f& a = world_geo.vertices[t[0]], & b = world_geo.vertices[t[1]], & c = world_geo.vertices[t[2]];
      grow(world_geo.triangle_data[i].material,
           Vec3f{std::min({a.x, b.x, c.x}), std::min({a.y, b.y, c.y}), std::min({a.z, b.z, c.z})},
           Vec3f{std::max({a.x, b.x, c.x}), std::max({a.y, b.y, c.y}), std::max({a.z, b.z, c.z})});
    }
    for (const Quadric& q : world_geo.quadrics) {
      Vec3d lo, hi;
      quadric_bounds(q, lo, hi);
      grow(q.material, Vec3f(lo), Vec3f(hi));
    }
    const float margin = 1e-4f * scene.m_scale;
    for (auto& a : scene.m_antimatter) {
      a.lo = a.lo - Vec3f{margin, margin, margin};
      a.hi = a.hi + Vec3f{margin, margin, margin};
    }
    scene.m_surface_modifier.resize(objects.size());
    for (std::size_t i = 0; i < objects.size(); ++i) scene.m_surface_modifier[i] = objects[i].modifier;
  }

  /// A surface's numbers, in size: Embree takes rays whose origins are within 1.8e18
  /// (FLT_LARGE) and asserts otherwise; 1e15 leaves room for the offsets off a surface.
  static constexpr double kMaxCoordinate = 1e15;

  /// Lights are chosen in proportion to an estimate of their power: brightness x area
  /// x pi for surfaces; for distant sources brightness x solid angle x the area of the
  /// scene's bounding disc (the power they deliver to a scene of that size). Illums are
  /// never chosen: the light they stand for is found through them by bounces.
  void assign_light_probabilities() {
    auto& lights = scene.m_lights;
    const Vec3f extent = scene.m_bounds_max - scene.m_bounds_min;
    const float scene_radius = std::max(0.5f * length(extent), 1e-3f);
    double total = 0;
    std::vector<double> power(lights.size());
    std::size_t last = 0;  // one past the last light that may be chosen
    for (std::size_t i = 0; i < lights.size(); ++i) {
      const Light& l = lights[i];
      if (l.illum) continue;
      const Material& m = scene.m_materials[l.material];
      if (m.lights_nothing()) continue;  // a distant glow of negative radius is never chosen either
      double b = std::max(1e-9f, brightness(m.color));
      // A spotlight sends out only its cone's share: for a flat source aimed along its
      // normal, sin^2 of the half angle of its cosine-weighted hemisphere. An estimate
      // for any other aim and shape, as the whole power is.
      if (m.is_spot() && l.shape != LightShape::distant && m.spot_cos > 0)
        b *= std::max(1e-3, 1.0 - double(m.spot_cos) * double(m.spot_cos));
      switch (l.shape) {
        case LightShape::triangle:
        case LightShape::parallelogram:
        case LightShape::disc:
        case LightShape::cylinder: power[i] = b * l.area * kPiD; break;
        case LightShape::sphere: power[i] = b * 4 * kPiD * kPiD * l.radius * l.radius; break;
        case LightShape::distant:
          power[i] = b * 2 * kPiD * l.one_minus_cos * kPiD * scene_radius * scene_radius;
          break;
      }
      total += power[i];
      last = i + 1;
    }
    scene.m_light_cdf.clear();
    if (last == 0) return;
    double running = 0;
    scene.m_light_cdf.resize(lights.size());
    for (std::size_t i = 0; i < lights.size(); ++i) {
      lights[i].select_probability = float(power[i] / total);
      running += power[i];
      // From the last that may be chosen on, 1: upper_bound() never passes it.
      scene.m_light_cdf[i] = i + 1 >= last ? 1.0f : float(running / total);
    }
  }
};

Expected<std::unique_ptr<Scene>> Scene::build(const SceneDescription& description,
                                              const BuildOptions& options) {
  std::unique_ptr<Scene> scene(new Scene());
  SceneBuilder builder(description.objects, description, options, *scene, scene->m_impl->world, true);
  if (auto ok = builder.run(); !ok) return unexpected(ok.error());
  if (auto ok = scene->m_patterns.link(); !ok) return unexpected(ok.error());
  return scene;
}

void Scene::to_surface_hit(const Ray& ray, const RawHit& raw, SurfaceHit& hit) const {
  const Impl& impl = *m_impl;
  hit.t = raw.t;
  hit.frame = -1;
  hit.smoothed = false;
  if (raw.instance < 0) {
    const Impl::Geometry& g = impl.world;
    if (raw.is_quadric) {
      const Quadric& q = g.quadrics[raw.prim];
      const Vec3d p = Vec3d(ray.org) + Vec3d(ray.dir) * double(raw.t);
      hit.position = Vec3f(p);
      hit.normal = Vec3f(quadric_normal(q, p));
      hit.material = q.material;
      hit.light = q.light;
      hit.object = q.object;
      hit.flat = q.kind == Quadric::Kind::ring;
    } else {
      const auto& d = g.triangle_data[raw.prim];
      // Barycentric position is more accurate than org + t dir far from the origin.
      const auto& tri = g.triangles[raw.prim];
      const auto& v = g.vertices;
      hit.position = v[tri[0]] * (1 - raw.u - raw.v) + v[tri[1]] * raw.u + v[tri[2]] * raw.v;
      hit.normal = d.normal;
      hit.material = d.material;
      hit.light = d.light;
      hit.object = d.object;
      hit.flat = true;
    }
    return;
  }
  // A placed prototype: the hit found in its own frame, carried back as o_instance() does.
  const Impl::Placement& pl = impl.placements[std::size_t(raw.instance)];
  const Impl::Geometry& g = impl.prototypes[pl.prototype];
  std::uint32_t own = Impl::kVoid;
  if (raw.is_quadric) {
    const Quadric& q = g.quadrics[raw.prim];
    const Vec3d p = Vec3d(ray.org) + Vec3d(ray.dir) * double(raw.t);
    hit.position = Vec3f(p);
    hit.normal = Vec3f(normalize(pl.to_world.vector(quadric_normal(q, pl.to_local.point(p)))));
    own = q.material;
    hit.flat = q.kind == Quadric::Kind::ring;
  } else {
    const auto& d = g.triangle_data[raw.prim];
    const auto& tri = g.triangles[raw.prim];
    const auto& v = g.vertices;
    const float w0 = 1 - raw.u - raw.v;
    const Vec3f local = v[tri[0]] * w0 + v[tri[1]] * raw.u + v[tri[2]] * raw.v;
    hit.position = Vec3f(pl.to_world.point(Vec3d(local)));
    hit.normal = Vec3f(normalize(pl.to_world.vector(Vec3d(d.normal))));
    own = d.material;
    hit.flat = !g.mesh;
    if (!g.vertex_normals.empty()) {
      const auto& n = g.vertex_normals;
      const bool all = length_squared(n[tri[0]]) > 0 && length_squared(n[tri[1]]) > 0 && length_squared(n[tri[2]]) > 0;
      const Vec3f smooth = n[tri[0]] * w0 + n[tri[1]] * raw.u + n[tri[2]] * raw.v;
      if (all && length_squared(smooth) > 0) {
        hit.smoothed = true;
        hit.smooth_normal = Vec3f(normalize(pl.to_world.vector(Vec3d(smooth))));
      }
    }
  }
  hit.light = -1;
  hit.object = pl.object;
  if (!pl.replaces && own != Impl::kVoid) {
    hit.material = own;
    hit.frame = raw.instance;
  } else {
    hit.material = pl.material;
  }
}

bool Scene::intersect_first(const Ray& ray, SurfaceHit& hit) const {
  RawHit raw;
  if (!m_impl->embree->intersect(ray.org, ray.dir, ray.tnear, ray.tfar, raw)) return false;
  to_surface_hit(ray, raw, hit);
  return true;
}

bool Scene::intersect(const Ray& ray, SurfaceHit& hit) const {
  if (m_antimatter.empty()) return intersect_first(ray, hit);
  return intersect_clipped(ray, hit);
}

namespace {

/// The ray on past a surface it met at `hit`, along the same line (as pass_ray() moves
/// off a surface).
Ray past(const Ray& ray, const SurfaceHit& hit, float scale) {
  Ray next = ray;
  next.tnear = hit.t + 1e-5f * scale / std::max(std::fabs(dot(ray.dir, hit.normal)), 0.01f);
  return next;
}

constexpr int kMaxPasses = 256;  // surfaces a ray may pass through antimatter

}  // namespace

bool Scene::cut_by(std::size_t antimatter, const SurfaceHit& hit) const {
  // Prototypes' surfaces are never cut (antimatter inside them is invisible).
  if (hit.frame >= 0 || hit.object >= m_surface_modifier.size()) return false;
  const auto& list = m_antimatter[antimatter].cut;
  return std::binary_search(list.begin(), list.end(), m_surface_modifier[hit.object]);
}

std::uint64_t Scene::antimatter_at_origin(const Ray& ray, std::span<int> depth) const {
  // Only near an antimatter's surfaces can the origin be inside it; there the first of its
  // surfaces along the ray's line, met from behind, says so (its volumes are closed and
  // disjoint, as Radiance asks). The ray's own end does not matter here.
  bool near = false;
  for (const Antimatter& a : m_antimatter)
    near = near || (ray.org.x >= a.lo.x && ray.org.y >= a.lo.y && ray.org.z >= a.lo.z && ray.org.x <= a.hi.x &&
                    ray.org.y <= a.hi.y && ray.org.z <= a.hi.z);
  if (!near) return 0;
  Ray r = ray;
  r.tfar = std::numeric_limits<float>::infinity();
  std::int32_t inside = -1;
  for (int pass = 0; pass < kMaxPasses; ++pass) {
    SurfaceHit h;
    if (!intersect_first(r, h)) return inside < 0 ? 0 : std::uint64_t(1) << inside;
    const Material& m = m_materials[h.material];
    const bool behind = dot(r.dir, h.normal) > 0;
    if (inside < 0) {
      if (m.kind == MaterialKind::antimatter) {
        if (!behind) return 0;
        inside = m.antimatter;  // inside it: now, is the origin inside a cut object too?
      }
    } else if (m.kind != MaterialKind::antimatter && cut_by(std::size_t(inside), h)) {
      // Past the antimatter, the first cut surface met from behind: the origin lies in
      // that object, as m_clip()'s count up the ray tree would say.
      depth[std::size_t(inside)] = behind ? 1 : 0;
      return std::uint64_t(1) << inside;
    }
    r = past(r, h, m_scale);
  }
  return inside < 0 ? 0 : std::uint64_t(1) << inside;
}

bool Scene::intersect_clipped(const Ray& ray, SurfaceHit& hit) const {
  // Per antimatter: the cut surfaces passed from the front less those from behind, as
  // m_clip() counts them up the ray tree: above 0, the ray is inside a cut object.
  std::array<int, kMaxAntimatter> depth{};
  std::uint64_t inside = antimatter_at_origin(ray, depth);
  Ray r = ray;
  for (int pass = 0; pass < kMaxPasses; ++pass) {
    if (!intersect_first(r, hit)) return false;
    const Material& m = m_materials[hit.material];
    const bool front = dot(r.dir, hit.normal) < 0;
    if (m.kind == MaterialKind::antimatter) {
      const auto k = std::size_t(m.antimatter);
      const Antimatter& a = m_antimatter[k];
      if (depth[k] > 0 && a.shown >= 0) {  // the cut face of an object: shown as mod1
        hit.material = std::uint32_t(a.shown);
        hit.normal = -hit.normal;
        hit.light = -1;
        return true;
      }
      if (front) {
        inside |= std::uint64_t(1) << k;
      } else {
        inside &= ~(std::uint64_t(1) << k);
        depth[k] = 0;
      }
    } else {
      bool cut = false;
      for (std::size_t k = 0; inside != 0 && k < m_antimatter.size(); ++k) {
        if (!(inside >> k & 1) || !cut_by(k, hit)) continue;
        cut = true;
        depth[k] += front ? 1 : -1;
      }
      if (!cut) return true;
    }
    r = past(r, hit, m_scale);
    if (r.tnear >= r.tfar) return false;
  }
  return false;
}

void Scene::intersect_packet(std::span<const Ray> rays, std::span<SurfaceHit> hits, std::span<bool> found) const {
  static_assert(kPacketSize == EmbreeScene::kPacketSize);
  ROD_CHECK(rays.size() <= kPacketSize && hits.size() == rays.size() && found.size() == rays.size());
  if (!m_antimatter.empty()) {  // each ray passes antimatter on its own
    for (std::size_t k = 0; k < rays.size(); ++k) found[k] = intersect_clipped(rays[k], hits[k]);
    return;
  }
  std::array<RawRay, kPacketSize> raw_rays;
  std::array<RawHit, kPacketSize> raw;
  for (std::size_t k = 0; k < rays.size(); ++k) raw_rays[k] = {rays[k].org, rays[k].dir, rays[k].tnear, rays[k].tfar};
  m_impl->embree->intersect_packet(std::span(raw_rays).first(rays.size()), std::span(raw).first(rays.size()), found);
  for (std::size_t k = 0; k < rays.size(); ++k)
    if (found[k]) to_surface_hit(rays[k], raw[k], hits[k]);
}

const EmbreeScene& Scene::accel() const { return *m_impl->embree; }

bool Scene::apply_patterns(std::int32_t chain, const SurfaceHit& hit, const Vec3f& dir, float t, Rgb& tint,
                           Vec3f& perturbation) const {
  if (hit.frame < 0) return m_patterns.apply(chain, hit.position, hit.normal, dir, t, tint, perturbation);
  // Patterns of a prototype's own materials see its coordinates (Radiance's r->rox).
  const Impl::Placement& pl = m_impl->placements[std::size_t(hit.frame)];
  const bool textured = m_patterns.apply(chain, pl.point_in(hit.position), pl.direction_in(hit.normal),
                                         pl.direction_in(dir), t / pl.scale, tint, perturbation);
  if (textured) perturbation = Vec3f(pl.to_world.vector(Vec3d(perturbation))) / pl.scale;
  return textured;
}

const Material& Scene::shade_prism(const Material& m, SurfaceHit& hit, const Vec3f& dir, float t,
                                   Material& scratch) const {
  scratch = m;
  for (std::size_t branch = 0; branch < 2; ++branch) {
    const std::int32_t chain = branch == 0 ? m.patterns : m.prism_second;
    scratch.redirect_coef[branch] = 0;
    if (chain < 0) continue;
    Rgb coefficient(1.0f);
    Vec3f direction;
    apply_patterns(chain, hit, dir, t, coefficient, direction);
    const float len = length(direction);
    if (!(len > 0) || !std::isfinite(len) || !std::isfinite(coefficient.r)) continue;
    scratch.redirect[branch] = direction / len;
    scratch.redirect_coef[branch] = std::max(0.0f, coefficient.r);
  }
  scratch.patterns = -1;
  scratch.prism_second = -1;
  return scratch;
}

namespace {

/// aniso.c's getacoords(): the orientation `u` in the plane of the unit normal `n`
/// (v = n x u, then u = v x n, both unit) into `out_u`, `out_v`; false, and any
/// perpendicular pair, where u is along n, zero or not finite.
bool anisotropy_axes(const Vec3f& n, const Vec3f& u, Vec3f& out_u, Vec3f& out_v) {
  const Vec3f v = cross(n, u);
  const float len = length(v);
  if (len > 1e-6f * length(u) && std::isfinite(len)) {
    out_v = v / len;
    out_u = cross(out_v, n);
    return true;
  }
  out_u = Frame::from_normal(n).s;
  out_v = cross(n, out_u);
  return false;
}

}  // namespace

const Material& Scene::shade_brdf(const Material& m, SurfaceHit& hit, const Vec3f& dir, float t,
                                 Material& scratch) const {
  const Vec3f normal = hit.normal;  // Radiance's Nx..: unperturbed
  const Material& patterned = shade_patterned(m, hit, dir, t, scratch);  // CrP..: the colour times the patterns
  if (&patterned != &scratch) scratch = m;
  scratch.patterns = -1;
  BrdfShade& b = scratch.brdf;
  const Rgb color = scratch.color;
  const bool front = dot(dir, normal) < 0;
  // The perturbed normal turned to the ray's side (m_brdf.c orients it so: one surface
  // can stand for an infinitely thin object).
  const Vec3f pn = dot(dir, hit.normal) > 0 ? -hit.normal : hit.normal;
  BrdfPoint at;
  // m_brdf2() flips a back face before its functions see it (Nx.., Rdot); m_brdf() does not.
  at.position = hit.position, at.normal = m.brdf_type == BrdfType::brtd || front ? normal : -normal, at.dir = dir;
  at.t = t;
  at.perturbed = pn;
  at.perturbed_dot = -dot(dir, pn);
  at.color = color;
  if (hit.frame >= 0) {  // a prototype's functions see its own coordinates (r->rox)
    const Impl::Placement& pl = m_impl->placements[std::size_t(hit.frame)];
    at.position = pl.point_in(hit.position);
    at.normal = pl.direction_in(at.normal);
    at.dir = pl.direction_in(dir);
    at.perturbed = pl.direction_in(pn);
    at.t = t / pl.scale;
    b.to_local = &pl.to_local;
  }
  b.functions = &m_patterns;
  b.entry = std::uint32_t(m.brdf_entry);
  b.at = at;
  if (m.brdf_type == BrdfType::brtd) {
    // m_brdf(): the diffuse parts (the front's or the back's reflection) times the
    // patterns' colour; the coefficients of the mirror and the straight ray as their
    // expressions give them; the functions as they are.
    b.diffuse_reflect = (front ? m.extra_front : m.extra_back) * color;
    b.diffuse_transmit = m.extra_transmit * color;
    b.ambient_reflect = b.diffuse_reflect;
    b.ambient_transmit = b.diffuse_transmit;
    m_patterns.brdf_specular(b.entry, at, b.mirror, b.through);
    // m_brdf() computes direct light only with a diffuse part or a red function: without
    // them the green and blue ones see no light either.
    const bool direct = b.diffuse_reflect.max_component() > 1e-6f || b.diffuse_transmit.max_component() > 1e-6f ||
                        m_patterns.brdf_has_red_function(b.entry);  // sintens() > FTINY, as hasrefl, hastrans
    b.reflect_scale = b.transmit_scale = Rgb(direct && m_patterns.brdf_has_function(b.entry) ? 1.0f : 0.0f);
  } else {
    // m_brdf2(): rspec, trans = A5 (1 - rspec), tspec = trans A6; the diffuse parts and
    // metfunc's reflection, transfunc's transmission coloured.
    const float rspec = m.specularity;
    const float trans = m.brdf_type == BrdfType::trans ? m.transmissivity * (1 - rspec) : 0.0f;
    const float tspec = trans * m.transmitted_specular;
    b.diffuse_reflect = color * std::max(0.0f, 1 - trans - rspec);
    b.diffuse_transmit = color * std::max(0.0f, trans - tspec);
    b.ambient_reflect = color * (1 - trans);
    b.ambient_transmit = color * trans;
    b.mirror = b.through = Rgb{};
    b.reflect_scale = m.brdf_type == BrdfType::metal ? color * rspec : Rgb(rspec);
    b.transmit_scale = m.brdf_type == BrdfType::trans ? color * tspec : Rgb(tspec);
  }
  return scratch;
}

const Material& Scene::shade_mixture(const Material& m, SurfaceHit& hit, const Vec3f& dir, float t,
                                     Material& scratch) const {
  Rgb value(1.0f);
  Vec3f unused;
  if (m.patterns >= 0) apply_patterns(m.patterns, hit, dir, t, value, unused);
  // raymixture(): the foreground alone at 1 and above, the background at 0 and below.
  const float coef = std::isfinite(value.r) ? std::clamp(value.r, 0.0f, 1.0f) : 1.0f;
  const Material& fore = m_materials[m.mix_fore];
  const Material& back = m_materials[m.mix_back];
  if (coef >= 1) return shade(fore, hit, dir, t, scratch);
  if (coef <= 0) return shade(back, hit, dir, t, scratch);
  // Radiance shades both and sums them by the coefficient. Two of plastic, metal or trans
  // are mixed parameter by parameter instead: exact for their diffuse parts where both
  // have the same specularity and transmissivity, near otherwise and for the specular. Other pairs: the larger share stands for both
  // (most mixtures are masks of 0 and 1, where that is exact).
  const auto layered = [](const Material& x) {
    return !x.ashikhmin &&
           (x.kind == MaterialKind::plastic || x.kind == MaterialKind::metal || x.kind == MaterialKind::trans);
  };
  const bool same_family = fore.kind == back.kind || (fore.kind != MaterialKind::metal &&
                                                      back.kind != MaterialKind::metal);
  if (!layered(fore) || !layered(back) || !same_family)
    return shade(coef >= 0.5f ? fore : back, hit, dir, t, scratch);
  Material fore_scratch, back_scratch;
  SurfaceHit back_hit = hit;
  const Material& a = shade(fore, hit, dir, t, fore_scratch);
  const Material& b = shade(back, back_hit, dir, t, back_scratch);
  const float u = 1 - coef;
  scratch = a;
  if (a.kind != b.kind) scratch.kind = MaterialKind::trans;  // plastic with trans: a trans
  scratch.color = a.color * coef + b.color * u;
  scratch.specularity = a.specularity * coef + b.specularity * u;
  scratch.roughness = a.roughness * coef + b.roughness * u;
  if (a.is_anisotropic() || b.is_anisotropic()) {  // the other side's roughness along both
    scratch.roughness_v = (a.is_anisotropic() ? a.roughness_v : a.roughness) * coef +
                          (b.is_anisotropic() ? b.roughness_v : b.roughness) * u;
    if (!a.is_anisotropic()) scratch.aniso_u = b.aniso_u, scratch.aniso_v = b.aniso_v;
    // The background was shaded on a copy of the hit, whose normal a texture may have
    // moved otherwise: u and v again in the plane of the normal the mixture is used with.
    const Vec3f u = scratch.aniso_u;
    anisotropy_axes(hit.normal, u, scratch.aniso_u, scratch.aniso_v);
  }
  scratch.transmissivity = a.transmissivity * coef + b.transmissivity * u;
  scratch.transmitted_specular = a.transmitted_specular * coef + b.transmitted_specular * u;
  scratch.patterns = -1;
  return scratch;
}

std::int32_t Scene::medium_of(const Material& shaded, std::uint32_t hit_material) const {
  if (&shaded >= m_materials.data() && &shaded < m_materials.data() + m_materials.size())
    return std::int32_t(&shaded - m_materials.data());
  const Material& base = m_materials[hit_material];
  if (base.kind == MaterialKind::mixture) {  // its dielectric side, shaded into a copy
    for (const std::uint32_t side : {base.mix_fore, base.mix_back})
      if (m_materials[side].kind == MaterialKind::dielectric) return std::int32_t(side);
  }
  return std::int32_t(hit_material);
}

const Material& Scene::shade_patterned(const Material& m, SurfaceHit& hit, const Vec3f& dir, float t,
                                       Material& scratch) const {
  Vec3f perturbation = hit.smoothed ? hit.smooth_normal - hit.normal : Vec3f{};
  hit.smoothed = false;  // applied: shading again must not undo a texture's perturbation
  Rgb tint(1.0f);
  if (m.patterns >= 0) {
    Vec3f pattern_perturbation;
    if (apply_patterns(m.patterns, hit, dir, t, tint, pattern_perturbation)) perturbation += pattern_perturbation;
  }
  if (length_squared(perturbation) > 0) {
    // raynormal(): the normal plus the perturbation, kept on the ray's side of the surface.
    const Vec3f moved = hit.normal + perturbation;
    const float len = length(moved);
    if (len > 0 && std::isfinite(len)) {
      Vec3f n = moved / len;
      const float before = -dot(hit.normal, dir), after = -dot(n, dir);
      if ((before > 0) != (after > 0)) n = normalize(n + dir * (2 * after));
      hit.normal = n;
    }
  }
  if (m.is_spot()) {
    // A ray from outside a spotlight's cone sees it black (source.c's m_light()); in a
    // prototype the cone turns with its placement.
    const Vec3f d = hit.frame < 0 ? dir : m_impl->placements[std::size_t(hit.frame)].direction_in(dir);
    if (m.outside_spot(d)) tint = Rgb(0.0f);
  } else if (m.patterns < 0 && m.orientation < 0) {
    return m;
  }
  scratch = m;
  scratch.color = m.color * tint;
  scratch.patterns = -1;  // applied: shading the result again changes nothing
  if (m.orientation >= 0) {
    // Where the functions fail or give a vector along the normal: any perpendicular u
    // and, for both, the two roughnesses' root mean square (aniso.c).
    Rgb unused(1.0f);
    Vec3f u;
    apply_patterns(m.orientation, hit, dir, t, unused, u);
    if (!anisotropy_axes(hit.normal, u, scratch.aniso_u, scratch.aniso_v)) {
      // ashikhmin.c: the powers' harmonic mean.
      scratch.roughness = scratch.roughness_v =
          m.ashikhmin ? 2 / (1 / (m.roughness + 1e-5f) + 1 / (m.roughness_v + 1e-5f))
                      : std::sqrt(0.5f * (m.roughness * m.roughness + m.roughness_v * m.roughness_v));
    }
    scratch.orientation = -1;
  }
  return scratch;
}

Rgb Scene::emission(const Light& l, const Vec3f& p, const Vec3f& dir, float t) const {
  const Material& m = m_materials[l.material];
  float spot = 1;
  if (m.is_spot() && l.shape != LightShape::distant) {  // a distant one was warned of: no cone
    if (m.outside_spot(dir)) return {};
    spot = m.spot_focus_scale(source_distance(l, p - dir * t, p));
  }
  if (m.patterns < 0) return m.color * spot;
  Vec3f n = -dir;  // a distant source faces the ray
  if (l.shape == LightShape::triangle || l.shape == LightShape::parallelogram || l.shape == LightShape::disc)
    n = l.normal;
  else if (l.shape == LightShape::sphere) n = normalize(p - l.p0);
  else if (l.shape == LightShape::cylinder) n = cylinder_normal(l, p);
  return m.color * (spot * m_patterns.tint(m.patterns, p, n, dir, t));
}

float Scene::frame_scale(std::int32_t frame) const {
  return frame < 0 ? 1.0f : m_impl->placements[std::size_t(frame)].scale;
}

bool Scene::occluded(const Ray& ray) const {
  if (!m_antimatter.empty()) {
    SurfaceHit hit;
    return intersect_clipped(ray, hit);
  }
  return m_impl->embree->occluded(ray.org, ray.dir, ray.tnear, ray.tfar);
}

float Scene::light_pdf(std::uint32_t light_index, const Vec3f& from, const Vec3f& direction,
                       const Vec3f& hit_position) const {
  const Light& l = m_lights[light_index];
  switch (l.shape) {
    case LightShape::triangle:
    case LightShape::parallelogram:
    case LightShape::disc:
    case LightShape::cylinder: {
      // sample_light()'s density: uniform over `sampled` m^2 (a cylinder's half that faces
      // `from`), as a solid angle.
      Vec3f normal = l.normal;
      float sampled = l.area;
      if (l.shape == LightShape::cylinder) {
        float across = 0;
        cylinder_facing(l, from, across);
        if (!(across > l.radius)) return 0;
        normal = cylinder_normal(l, hit_position);
        sampled = 0.5f * l.area;
      }
      const float cos_l = -dot(direction, normal);
      if (cos_l <= 0) return 0;
      const float d2 = length_squared(hit_position - from);
      return l.select_probability * d2 / (sampled * cos_l);
    }
    case LightShape::sphere: {
      const float d2 = length_squared(l.p0 - from);
      const float r2 = l.radius * l.radius;
      if (d2 <= r2) return 0;
      const float cos_max = std::sqrt(std::max(0.0f, 1 - r2 / d2));
      // 1 - cos_max without cancellation for small, distant spheres.
      return l.select_probability / (2 * kPi * (r2 / d2) / (1 + cos_max));
    }
    case LightShape::distant:
      if (dot(direction, l.direction) < l.cos_half_angle) return 0;
      return l.select_probability / (2 * kPi * l.one_minus_cos);
  }
  return 0;
}

}  // namespace rod
