#pragma once
/// Radiance's portable binary scene formats, read from memory: the frozen octree that
/// `oconv -f` writes (src/common/readoct.c), whose objects an `instance` places, and the
/// compiled triangle mesh that obj2mesh writes (readmesh.c), which a `mesh` places. Both
/// carry objects in sceneio.c's form: a table of type names, then per object a type index
/// (1 byte), its modifier's object number, its name and three argument lists, with
/// big-endian integers and portio.c's 5-byte reals. The octree itself is skipped: RoD
/// builds its own BVH. Every count and index is checked against the bytes that remain and
/// the objects read so far; errors name the file and the byte.
#include <string>
#include <string_view>
#include <vector>

#include "rod/core/expected.h"
#include "rod/scene/scene_description.h"

namespace rod {

/// The objects of a frozen octree file, in order, with modifier indexes into the same
/// list (-1 for void) and aliases copied as the text loader copies them. An octree made
/// without -f (it lists scene files instead of holding objects) is refused as unsupported.
/// `shown` names the file in messages.
[[nodiscard]] Expected<std::vector<RadObject>> read_octree_objects(std::string_view bytes,
                                                                   const std::string& shown);

/// A compiled mesh: its materials (`objects`) and its triangles.
struct MeshFile {
  std::vector<RadObject> objects;
  MeshGeometry geometry;
};
[[nodiscard]] Expected<MeshFile> read_mesh_file(std::string_view bytes, const std::string& shown);

/// Radiance's 4-byte direction code (src/common/dircode.c) as a unit vector; (0, 0, 0)
/// for the code 0, "no normal".
std::array<float, 3> decode_direction(std::int32_t code);

}  // namespace rod
