#pragma once
/// A finished frame: its tiles' pixels put together into one image, written as EXR
/// (linear) and PNG (preview) into the blob store.
#include <string>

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

/// Reads the frame's tiles from `store` (all must be done), writes both files to
/// `temp_dir` and moves them into the store. Errors: a missing or short tile (internal),
/// the disk (io).
[[nodiscard]] Expected<AssembledFrame> assemble_frame(JobStore& store, const std::string& job_id,
                                                      const StoredFrame& frame, const PreviewSettings& preview,
                                                      const std::filesystem::path& temp_dir);

/// A tile's float RGB as 8-bit sRGB for the watch preview (same exposure and tone map).
std::string preview_rgb8(const std::string& rgb_f32, const PreviewSettings& preview);

}  // namespace rod::server
