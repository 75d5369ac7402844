#include "farm/bundle.h"

#include <unistd.h>

#include <atomic>

#include "farm/job_settings.h"
#include "farm/sha256.h"
#include "rod/scene/scene_loader.h"

namespace rod::farm {

std::string bundle_hash(const rod::v1::Bundle& bundle) {
  std::string manifest;
  for (const auto& f : bundle.files()) manifest += f.path() + '\0' + f.sha256() + '\n';
  manifest += '\n';
  for (const auto& s : bundle.scene_files()) manifest += s + '\n';
  return sha256_hex({reinterpret_cast<const std::uint8_t*>(manifest.data()), manifest.size()});
}

Expected<std::filesystem::path> unpack_bundle(const rod::v1::Bundle& bundle, const std::filesystem::path& root,
                                              const BlobFile& blob_file) {
  namespace fs = std::filesystem;
  const fs::path dir = root / bundle_hash(bundle);
  std::error_code ec;
  if (fs::exists(dir / ".complete", ec)) return dir;
  // Unpack beside, then rename: a folder named for a bundle is always whole.
  static std::atomic<int> counter{0};
  const fs::path part = root / (".unpack-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  fs::create_directories(part, ec);
  if (ec) return fail(ErrorCode::io, part.string() + ": cannot create folder: " + ec.message());
  for (const auto& f : bundle.files()) {
    if (!safe_bundle_path(f.path()))
      return fail(ErrorCode::invalid_input, "bundle: \"" + f.path() + "\" is not a path inside the bundle");
    auto blob = blob_file(f.sha256());
    if (!blob) return unexpected(blob.error());
    const fs::path target = part / f.path();
    fs::create_directories(target.parent_path(), ec);
    if (ec) return fail(ErrorCode::io, target.parent_path().string() + ": cannot create folder: " + ec.message());
    fs::create_hard_link(*blob, target, ec);
    if (ec) {
      ec.clear();
      fs::copy_file(*blob, target, fs::copy_options::overwrite_existing, ec);
      if (ec) return fail(ErrorCode::io, target.string() + ": cannot copy from the blob store: " + ec.message());
    }
  }
  if (FILE* done = std::fopen((part / ".complete").c_str(), "w")) std::fclose(done);
  fs::rename(part, dir, ec);
  if (ec) {  // another thread or process unpacked the same bundle first
    fs::remove_all(part, ec);
    if (!fs::exists(dir / ".complete", ec)) return fail(ErrorCode::io, dir.string() + ": cannot unpack the bundle");
  }
  return dir;
}

Expected<LoadedScene> load_bundle_scene(const rod::v1::Bundle& bundle, const std::filesystem::path& dir) {
  LoadOptions options;
  options.allow_commands = false;
  options.working_dir = dir;
  options.confine_to_working_dir = true;  // the bundle's files only
  std::vector<std::filesystem::path> files(bundle.scene_files().begin(), bundle.scene_files().end());
  LoadedScene loaded;
  auto description = load_scene_files(files, options);
  if (!description) return unexpected(description.error());
  loaded.description = std::move(*description);
  auto scene = Scene::build(loaded.description);
  if (!scene) return unexpected(scene.error());
  loaded.scene = std::move(*scene);
  return loaded;
}

}  // namespace rod::farm
