#pragma once
/// The guidance maps of one frame as files (rod render --maps, and the farm's scheduler,
/// which plans the frames): EXR with the values, PNG to look at.
#include <filesystem>
#include <string>

#include "rod/core/expected.h"
#include "rod/guidance/selective_render.h"

namespace rod {

/// Writes the maps of one frame into `dir` as EXR and PNG (grey, brightest = most
/// important): estimate, saliency, task, importance, rpp, tiles (PNG: drawn over the rays
/// per pixel; EXR: each pixel's tile index), + rpp_extra, tiles_extra and cost
/// (its first pass's rays per sample) for adaptive.
/// `suffix` tells frames apart ("" or "_0001").
[[nodiscard]] Expected<void> write_guidance_maps(const std::filesystem::path& dir, const std::string& suffix,
                                                 const GuidanceMaps& maps);

}  // namespace rod
