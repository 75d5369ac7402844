#pragma once
/// Radiance's genbox(1) without a process (src/gen/genbox.c): a box, optionally with
/// bevelled (-b) or rounded (-r) edges, written as the same objects, names and vertex
/// order as genbox writes them.
#include <span>
#include <string>
#include <vector>

#include "rod/core/expected.h"
#include "rod/scene/scene_description.h"

namespace rod {

/// True when run_genbox reproduces genbox for these arguments (the words after
/// "genbox"). Radiance's genbox writes a tessellated mesh instead for `-o`, and for `-r`
/// with more than two segments per edge (`-n 3` and up, or `-i` without `-n 2`): those
/// are left to the real program. Bad arguments count as native (run_genbox reports them).
bool genbox_is_native(std::span<const std::string> args);

/// `genbox material name xsize ysize zsize [-i] [-b bevel | -r round]`: 6 polygons
/// `name.1540` ...; with -b 26 polygons (6 faces, 12 bevels, 8 corner triangles); with -r
/// 6 polygons, 12 cylinders and 8 spheres. -i turns the normals inward. Coordinates are
/// rounded to the 12 digits genbox prints. Objects have modifier_name = material and no
/// location. Errors are one line without a location, e.g.
/// `size "0" for zsize, expected a number > 0`.
Expected<std::vector<RadObject>> run_genbox(std::span<const std::string> args);

}  // namespace rod
