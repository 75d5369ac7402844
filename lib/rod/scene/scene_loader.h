#pragma once
/// Loads the scene files a user names, whatever their format: `.obj` through the OBJ
/// loader, everything else (`.rad`, `.mat`, extension-less files, `!commands`) as Radiance
/// scene text, in the order given.
#include <filesystem>
#include <span>
#include <string_view>
#include <vector>

#include "rod/core/expected.h"
#include "rod/scene/radiance_parser.h"
#include "rod/scene/scene_description.h"

namespace rod {

/// Consecutive Radiance files are read as one oconv run (later files may use the
/// modifiers of earlier ones); each OBJ file stands alone.
[[nodiscard]] Expected<SceneDescription> load_scene_files(
    std::span<const std::filesystem::path> files, const LoadOptions& options);

/// Radiance's search path from `raypath` (RAYPATH's value: colon-separated folders;
/// nullptr or empty: Radiance's default, "." and /usr/local/lib/ray).
std::vector<std::filesystem::path> search_path_from(const char* raypath);

}  // namespace rod
