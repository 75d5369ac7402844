#pragma once
/// Radiance's object types (src/common/otypes.h): what each type word is, the argument
/// counts of the types RoD implements (Radiance reference manual), and the checks Radiance
/// makes on them when it loads a scene.
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "rod/core/expected.h"
#include "rod/scene/scene_description.h"

namespace rod {

/// What a type word makes an object. Surfaces are the geometry (including `instance` and
/// `mesh`, which Radiance calls volumes); every other class is a modifier and lives in
/// Radiance's modifier namespace.
enum class ObjectClass : std::uint8_t { surface, material, pattern, texture, mixture, alias };

/// One Radiance type and the flags of otypes.h that loaders and xform need.
struct ObjectType {
  std::string_view name;
  ObjectClass cls = ObjectClass::surface;
  bool function = false;  ///< T_F: string arguments name a function file; xform appends transforms
  bool data = false;      ///< T_D: reads a data file
  bool picture = false;   ///< T_I: reads a picture
  bool text = false;      ///< T_E: text (anchor point and two vectors in the reals)
  bool light = false;     ///< T_L: light source material (light, glow, illum, spotlight)
  bool volume = false;    ///< T_V: instance and mesh (surfaces that load another file)
};

/// The type of a Radiance type word, or nullptr when Radiance has no such type.
const ObjectType* find_object_type(std::string_view word);

/// The class of a type word; unknown words are an error naming the word.
Expected<ObjectClass> classify_object_type(std::string_view word);

/// True for every class except surfaces: the object can be named as a modifier.
constexpr bool is_modifier(ObjectClass cls) { return cls != ObjectClass::surface; }

/// True for the patterns and textures RoD computes (PatternSet): brightfunc, colorfunc,
/// brightdata, colordata, colorpict, brighttext, colortext, texfunc, texdata.
constexpr bool is_evaluated_pattern(std::string_view type) {
  return type == "brightfunc" || type == "colorfunc" || type == "texfunc" || type == "brightdata" ||
         type == "colorpict" || type == "colordata" || type == "texdata" || type == "brighttext" ||
         type == "colortext";
}

/// True for the mixtures whose coefficient RoD computes as a pattern's value (PatternSet):
/// mixfunc, mixdata, mixpict, mixtext.
constexpr bool is_evaluated_mixture(std::string_view type) {
  return type == "mixfunc" || type == "mixdata" || type == "mixpict" || type == "mixtext";
}

/// True for prism1 and prism2, whose redirections RoD computes as patterns.
constexpr bool is_evaluated_prism(std::string_view type) { return type == "prism1" || type == "prism2"; }

/// True for plastic2, metal2, trans2 and ashik2, whose orientation vector RoD computes as
/// a texture's (their function file after the three functions).
constexpr bool is_oriented_material(std::string_view type) {
  return type == "plastic2" || type == "metal2" || type == "trans2" || type == "ashik2";
}

/// True for BSDF and aBSDF, whose data file RoD reads and whose up vector it computes as a
/// texture's (their function file after the three functions).
constexpr bool is_bsdf_material(std::string_view type) { return type == "BSDF" || type == "aBSDF"; }

/// True for the materials whose scattering towards the light sources function files give
/// (m_brdf.c): plasfunc, metfunc, transfunc, their data forms plasdata, metdata and
/// transdata, and BRTDfunc.
constexpr bool is_brdf_function_material(std::string_view type) {
  return type == "plasfunc" || type == "metfunc" || type == "transfunc" || type == "plasdata" ||
         type == "metdata" || type == "transdata" || type == "BRTDfunc";
}
/// plasdata, metdata, transdata: a data file read where functions of the light's
/// direction say.
constexpr bool is_brdf_data_material(std::string_view type) {
  return type == "plasdata" || type == "metdata" || type == "transdata";
}

/// Where an evaluated pattern's string arguments name files: its function file after its
/// one (brightfunc) or three functions; brightdata's data file and colorpict's picture
/// just before it (`data`, npos for the others). The text types: the font file (`data`)
/// and the text file (`function`; "." when words follow).
struct PatternFileSlots {
  std::size_t data;
  std::size_t function;
  std::size_t data_count = 1;  ///< colordata, texdata: three data files from `data`
};
PatternFileSlots pattern_file_slots(std::string_view type);

/// The files an evaluated pattern names (pattern_file_slots), as written; fewer when its
/// strings are cut short.
std::vector<std::string> pattern_file_names(const RadObject& o);

/// Calls `visit` for every pattern (and evaluated mixture, prism, and material with a
/// function file) RoD evaluates in `desc`: the scene's objects in order, then each
/// prototype's (octrees and meshes). Stops at the first error it returns.
Expected<void> for_each_evaluated_pattern(const SceneDescription& desc,
                                          const std::function<Expected<void>(const RadObject&)>& visit);

/// "surface", "material", "pattern", "texture", "mixture" or "alias".
std::string_view to_string(ObjectClass cls);

/// Argument counts a type must have; the integer list is always empty (Radiance is built
/// without integer arguments and refuses any).
struct ArgumentCounts {
  int min_strings = 0;
  int max_strings = 0;      ///< -1: any number
  int min_reals = 0;
  int max_reals = 0;        ///< -1: any number
  int real_multiple = 1;    ///< the number of reals is a multiple of this (polygon: 3)
};

/// The counts of the types RoD implements, and of the types whose reals xform rewrites
/// (spotlight, interface, mist, the text patterns), or nullptr when RoD does not check them.
const ArgumentCounts* expected_arguments(std::string_view type);

/// "file:line: type \"name\"", the prefix of every message about one object.
std::string describe(const RadObject& obj);

/// An invalid_input error "file:line: type \"name\": what" plus, for objects written by a
/// command or read by `!xform`, " (in the output of ...)".
tl::unexpected<Error> object_error(const RadObject& obj, std::string_view what,
                                   ErrorCode code = ErrorCode::invalid_input);

/// Checks the argument counts (see expected_arguments) and what Radiance refuses outright
/// when it loads the object: a `source` with a zero direction or a zero angle.
/// Message: `file:line: polygon "floor": 7 real arguments, expected a multiple of 3, at least 9`.
Expected<void> check_arguments(const RadObject& obj);

/// What check_geometry decided about a surface.
enum class GeometryVerdict : std::uint8_t { keep, drop };

/// Radiance's load-time fix-ups of quadrics (src/common/cone.c, src/ot/sphere.c): a
/// negative radius flips sphere<->bubble, cone<->cup, cylinder<->tube and is made positive;
/// a ring's radii are put in increasing order. A zero radius, illegal ring radii (negative
/// or equal) and a zero-length axis or normal make Radiance warn and skip the object:
/// the verdict is `drop` and `warning` says why. `warning` is also set for a flip.
/// The argument counts must already be checked.
GeometryVerdict check_geometry(RadObject& obj, std::string& warning);

}  // namespace rod
