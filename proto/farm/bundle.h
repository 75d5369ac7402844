#pragma once
/// Scene bundles on disk: a bundle's files unpacked under one folder named for the
/// bundle, from content-addressed blobs, and the scene loaded from there as oconv would
/// from that working directory (inline commands other than xform and genbox refused:
/// the farm never runs a program named by a scene).
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "rod/core/expected.h"
#include "rod/scene/scene.h"
#include "rod/scene/scene_description.h"
#include "rod/v1/render_service.pb.h"

namespace rod::farm {

/// SHA-256 of the bundle's manifest (paths, hashes and scene files, in order).
std::string bundle_hash(const rod::v1::Bundle& bundle);

/// Where blob `sha256` is as a complete local file (fetching it first if need be).
using BlobFile = std::function<Expected<std::filesystem::path>(const std::string& sha256)>;

/// Unpacks `bundle` into root/<bundle_hash> (once: an unpacked bundle is reused), each
/// file hard-linked from its blob, or copied where links fail. Paths are checked again
/// (safe_bundle_path). Returns the folder. Errors: a blob's, or the disk's.
[[nodiscard]] Expected<std::filesystem::path> unpack_bundle(const rod::v1::Bundle& bundle,
                                                            const std::filesystem::path& root,
                                                            const BlobFile& blob_file);

struct LoadedScene {
  SceneDescription description;
  std::unique_ptr<Scene> scene;
};

/// Loads the bundle's scene files from `dir` and builds the scene.
[[nodiscard]] Expected<LoadedScene> load_bundle_scene(const rod::v1::Bundle& bundle,
                                                      const std::filesystem::path& dir);

}  // namespace rod::farm
