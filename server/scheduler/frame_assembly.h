#pragma once
/// A finished frame: its tiles' pixels put together into one image, written as EXR
/// (linear) and PNG (preview) into the blob store.
#include <cstddef>
#include <string>
#include <vector>

#include "rod/image/image.h"
#include "rod/image/scalar_map.h"
#include "store/job_store.h"

namespace rod::server {

struct AssembledFrame {
  std::string exr_sha, png_sha;
};

struct PreviewSettings {
  float exposure = 1;
  bool reinhard = false;
  std::string view_line;  ///< written into the files (rod:view)
};

/// Bytes a stored tile holds: float RGB per pixel of its rect, followed, for an adaptive
/// frame's first-pass tile, by one float of variance and one of cost per pixel (a store
/// of farm protocol 5 or older holds no cost; paste_tiles reads both).
std::size_t stored_tile_bytes(const StoredFrame& frame, int tile_index);

/// Pastes stored tiles into frame-sized images: the RGB of a first-pass (or a one-pass
/// frame's) tile into `image`, of an adaptive second-pass tile into `second`, and a
/// first-pass tile's variance and cost into `variance` and `cost` when given (`cost`
/// emptied when a tile stored before protocol 6 has none: every ray then costs the
/// same). Errors (internal): a tile of neither size, a second-pass tile without `second`.
[[nodiscard]] Expected<void> paste_tiles(const std::string& job_id, const StoredFrame& frame,
                                         const std::vector<StoredTile>& tiles, Image& image, Image* second,
                                         ScalarMap* variance, ScalarMap* cost = nullptr);

/// Reads the frame's tiles from `store` (all must be done), writes both files to
/// `temp_dir` and moves them into the store. Errors: a missing or short tile (internal),
/// the disk (io).
[[nodiscard]] Expected<AssembledFrame> assemble_frame(JobStore& store, const std::string& job_id,
                                                      const StoredFrame& frame, const PreviewSettings& preview,
                                                      const std::filesystem::path& temp_dir);

/// A tile's float RGB as 8-bit sRGB for the watch preview (same exposure and tone map).
std::string preview_rgb8(const std::string& rgb_f32, const PreviewSettings& preview);

}  // namespace rod::server
