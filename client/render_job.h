#pragma once
/// `rod render`'s options and what they make of a render: the settings, the views of
/// every frame and the output options. `rod submit` and `rod farm` take the same options
/// (the farm renders what `rod render` would), so they are declared here once.
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "rod/cache/record_io.h"
#include "rod/core/expected.h"
#include "rod/image/image_io.h"
#include "rod/render/renderer.h"
#include "rod/scene/scene_loader.h"
#include "rpict_options.h"
#include "selective_options.h"

namespace rod::cli {

/// Every option word of a render, as parsed.
struct RenderOptions {
  RpictOptions rp;
  SelectiveOptions selective;
  std::vector<std::string> scenes, outputs;
  std::string method = "path", stats_file, exposure_text = "1", tonemap = "none", filter_name = "box";
  std::string view_path, frames_text, guards_text = "behind,leak,gradient,near,occlusion", records_text = "hessian";
  int spp = 16, threads = 0;
  std::uint64_t seed = 0;
  std::uint32_t frame = 0;
  bool allow_commands = false, quiet = false, deterministic = false;
};

/// Declares the options on `app` (-o required when `output_required`).
void add_render_options(CLI::App& app, RenderOptions& options, bool output_required);

/// A render as the options describe it.
struct RenderJob {
  RenderSettings settings;   ///< no cache, no rays, no tiles yet
  GuidanceSettings guidance;
  bool selective = false;    ///< through selective guidance (--importance, --tiles, --maps)
  bool ic = false;
  std::vector<View> views;   ///< one per frame
  std::vector<int> frame_numbers;
  bool sequence = false;     ///< from --view-path
  WriteOptions write;        ///< exposure and tone map of 8-bit outputs
  std::string rays_label;    ///< "16 spp" or "combined 1-5 rpp", for progress bars
};

/// Checks the options and builds the render; warns about rpict options that do nothing.
/// `spp_given`: --spp was on the command line. Errors name the option.
[[nodiscard]] Expected<RenderJob> make_render_job(const RenderOptions& options, bool spp_given);

/// Refuses an output that could not be written after a long render: unknown extension,
/// or a folder that cannot be made.
[[nodiscard]] Expected<void> check_output_path(const std::filesystem::path& file);

/// The file an -o name gives for `frame`: the printf pattern filled in, or the name as it is.
[[nodiscard]] Expected<std::string> output_name(const std::string& pattern, int frame);

/// Checks every -o of a render before it starts: several frames need a frame number in
/// the name, and each file (of the first frame) must be writable (check_output_path).
[[nodiscard]] Expected<void> check_outputs(const std::vector<std::string>& outputs, const RenderJob& job);

/// The settings that change what a cache record holds, in one canonical order: a cache
/// file is reused only under the same ones (-af).
std::string ambient_settings_text(const IcSettings& ic);

/// The header an -af file must carry for this scene and these settings: the hash of every
/// file the scene read (`scene_files` when it read none) and of ambient_settings_text().
/// Errors: a file that cannot be read.
[[nodiscard]] Expected<CacheFileHeader> ambient_file_header(const SceneDescription& description,
                                                            const std::vector<std::filesystem::path>& scene_files,
                                                            const IcSettings& ic);

}  // namespace rod::cli
