#pragma once
/// Wavefront OBJ/MTL (through tinyobjloader) as Radiance objects: one `polygon` per
/// triangle, MTL materials as Radiance materials defined before the polygons.
///
/// MTL to Radiance (reflectances clamped to [0, 1]):
///  - Ke > 0                        -> `light` with radiance Ke (W/sr/m^2, as written)
///  - d < 1 or illum 4, 6, 7        -> `dielectric` (Tf or white, Ni, Hartmann 0) when Ni > 1,
///                                     else `glass` (Tf or white; Radiance's n = 1.52)
///  - illum 3 or 5 with Ks > 0      -> `mirror` (Ks) when Kd is black, else `metal` with
///                                     colour Kd + Ks, specularity mean(Ks) / mean(Kd + Ks) and
///                                     roughness 0 (same mean diffuse and specular as Kd, Ks)
///  - otherwise                     -> `plastic`: colour Kd, specularity mean(Ks), roughness
///                                     sqrt(2 / (Ns + 2)) (the Phong exponent's equivalent
///                                     Beckmann/Ward slope, Walter et al. 2007), 0 when Ks = 0
///  - faces without a material      -> `plastic` 0.5 0.5 0.5 0 0 named "rod_obj_default"
/// Normals and texture coordinates are dropped (Radiance polygons are flat).
///
/// The text is checked before tinyobjloader sees it, so that bad input is an error with a
/// line number rather than a silently wrong mesh: `v`/`vn`/`vt` need finite numbers, faces
/// need >= 3 vertices with indices of already defined vertices (negative = relative), no NUL
/// bytes. A missing MTL file or an unknown `usemtl` is a warning (logged); the faces get the
/// default material. `mtllib` names must stay inside the OBJ's folder.
#include <cstddef>
#include <filesystem>
#include <string_view>

#include "rod/core/expected.h"
#include "rod/scene/scene_description.h"

namespace rod {

/// Largest OBJ file read, in bytes.
inline constexpr std::size_t kMaxObjBytes = std::size_t{512} << 20;
/// Largest MTL file read, in bytes.
inline constexpr std::size_t kMaxMtlBytes = std::size_t{64} << 20;
/// Most triangles an OBJ may yield (each becomes a RadObject of a few hundred bytes).
inline constexpr std::size_t kMaxObjTriangles = std::size_t{4} << 20;
/// Most vertices one face may have (tinyobjloader's ear clipping is cubic in it).
inline constexpr int kMaxObjFaceVertices = 256;

/// Loads an OBJ file and the MTL files it names (relative to its folder). Polygons carry
/// SourceLocation{obj_file, 0}. Errors name `file:line` where the line is known.
[[nodiscard]] Expected<SceneDescription> load_obj(const std::filesystem::path& obj_file);

/// Loads OBJ text. `mtl_dir` is the folder that `mtllib` names are resolved in; empty:
/// `mtllib` lines are ignored (every face gets the default material). `source_name` names
/// the text in messages and SourceLocations.
[[nodiscard]] Expected<SceneDescription> load_obj_text(std::string_view obj,
                                                       std::string_view mtl_dir,
                                                       std::string_view source_name = "<obj>");

}  // namespace rod
