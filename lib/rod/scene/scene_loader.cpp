#include "rod/scene/scene_loader.h"

#include <algorithm>
#include <cctype>
#include <vector>

#include "rod/scene/obj_loader.h"

namespace rod {
namespace {

bool is_obj(const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext == ".obj" && file.string().rfind('!', 0) != 0;
}

/// Appends `part` to `all`, shifting its object references.
void append(SceneDescription& all, SceneDescription&& part) {
  const auto offset = std::int32_t(all.objects.size());
  for (auto& o : part.objects) {
    if (o.modifier >= 0) o.modifier += offset;
    if (o.alias_of >= 0) o.alias_of += offset;
    all.objects.push_back(std::move(o));
  }
  all.files_read.insert(all.files_read.end(), part.files_read.begin(), part.files_read.end());
  all.pattern_files.insert(part.pattern_files.begin(), part.pattern_files.end());
}

}  // namespace

Expected<SceneDescription> load_scene_files(std::span<const std::filesystem::path> files,
                                            const LoadOptions& options) {
  if (files.empty()) return fail(ErrorCode::invalid_input, "no scene files given");
  SceneDescription all;
  std::size_t i = 0;
  while (i < files.size()) {
    if (is_obj(files[i])) {
      auto obj = load_obj(options.working_dir.empty() || files[i].is_absolute()
                              ? files[i] : options.working_dir / files[i]);
      if (!obj) return unexpected(obj.error());
      append(all, std::move(*obj));
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j < files.size() && !is_obj(files[j])) ++j;
    auto rad = load_radiance(files.subspan(i, j - i), options);
    if (!rad) return unexpected(rad.error());
    if (all.objects.empty()) all = std::move(*rad);
    else append(all, std::move(*rad));
    i = j;
  }
  return all;
}

std::vector<std::filesystem::path> search_path_from(const char* raypath) {
  if (raypath == nullptr || *raypath == '\0') return {".", "/usr/local/lib/ray"};
  std::vector<std::filesystem::path> out;
  std::string_view rest(raypath);
  while (!rest.empty()) {
    const auto colon = rest.find(':');
    const std::string_view entry = rest.substr(0, colon);
    if (!entry.empty()) out.emplace_back(entry);
    if (colon == std::string_view::npos) break;
    rest.remove_prefix(colon + 1);
  }
  if (out.empty()) out.emplace_back(".");
  return out;
}

}  // namespace rod
