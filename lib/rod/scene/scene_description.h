#pragma once
/// What the scene loaders produce: Radiance's objects in the order oconv would store
/// them, every inline command already expanded, every modifier reference resolved.
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace rod {

/// Where an object was written: the file and the line of its first word.
struct SourceLocation {
  std::string file;  ///< as the user or the including file named it
  int line = 0;      ///< 1-based; 0 when the object came from a program's output
  /// For objects written by an inline command: the command and where it was written.
  std::string via;
};

/// "file:line" (or "file" when the line is unknown), the prefix of every message.
std::string to_string(const SourceLocation& where);

/// One Radiance object: `modifier type identifier`, then its three argument lists.
struct RadObject {
  std::string modifier_name;  ///< as written ("void" for none)
  std::string type;           ///< "polygon", "plastic", "alias", ...
  std::string name;           ///< identifier
  std::vector<std::string> strings;
  std::vector<std::string> integers;  ///< kept as written; no Radiance primitive uses them
  std::vector<double> reals;
  SourceLocation where;
  /// Index into SceneDescription::objects of the modifier this object's modifier_name
  /// names (the most recent definition before this object), or -1 for `void`.
  std::int32_t modifier = -1;
  /// For an object made by `alias`: index of the object it copies (its arguments are
  /// already copied into this one); otherwise -1.
  std::int32_t alias_of = -1;
  /// For `instance` and `mesh`: index into SceneDescription::prototypes of the file it
  /// names; otherwise -1.
  std::int32_t prototype = -1;
};

/// A Radiance triangle mesh (obj2mesh's `.rtm`): vertices in the mesh's own coordinates.
struct MeshGeometry {
  std::vector<std::array<double, 3>> vertices;
  /// One unit normal per vertex, or (0, 0, 0) where the file gives none; empty when no
  /// vertex has one.
  std::vector<std::array<float, 3>> normals;
  std::vector<std::array<std::uint32_t, 3>> triangles;
  /// Per triangle: index into the prototype's objects of its material, or -1 (`void`:
  /// the mesh object's own modifier applies).
  std::vector<std::int32_t> materials;
};

/// What an `instance` (a frozen octree) or a `mesh` names, read once however many objects
/// place it. Its objects' modifier indices refer to `objects`.
struct Prototype {
  std::string file;  ///< as the first object that names it wrote it
  std::string path;  ///< where the search path found it
  bool is_mesh = false;
  /// Octree: its objects, instances inside it already flattened into them (transformed
  /// as xform would). Mesh: its materials.
  std::vector<RadObject> objects;
  MeshGeometry mesh;  ///< meshes only
};

struct SceneDescription {
  std::vector<RadObject> objects;
  /// The files read, with their SHA-256 left to later issues; for stats and caching.
  std::vector<std::string> files_read;
  /// The files that patterns name (function files, data files), as written, and where
  /// the search path found each (also in files_read); "rayinit.cal" too when the search
  /// path has it.
  std::map<std::string, std::string> pattern_files;
  /// The octrees and meshes that `instance` and `mesh` objects name (their files are in
  /// files_read too).
  std::vector<Prototype> prototypes;
};

}  // namespace rod
