#pragma once
/// `rod render`'s selective-rendering options (--importance, --task, --max-rpp, --tiles,
/// --maps, ...) and what they make of GuidanceSettings; the maps' files are written by
/// rod/guidance/guidance_map_files.h.
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "rod/guidance/guidance_map_files.h"
#include "rod/guidance/selective_render.h"

namespace rod::cli {

struct SelectiveOptions {
  std::string importance;  ///< empty: not given (uniform --spp)
  std::vector<std::string> tasks;
  double fovea_deg = 2, ppd = 0;
  float task_weight = 0.5f, saliency_weight = 0.5f;
  int max_rpp = 5, min_rpp = 1, tiles = 0, estimate_scale = 2;
  int adaptive_first = 1, adaptive_max = 0;
  double budget_rpp = 0;
  float adaptive_floor = 0;
  std::string tiling = "kd", maps_dir;
  std::string selective_aa;  ///< empty: not given (fallback where it applies)
};

void add_selective_options(CLI::App& app, SelectiveOptions& options);

/// True when the render goes through selective guidance (an --importance, --tiles or --maps).
bool selective(const SelectiveOptions& options);

/// The settings; without --importance every pixel gets `spp` rays. Errors: bad words,
/// --spp together with --importance.
[[nodiscard]] Expected<GuidanceSettings> guidance_settings(const SelectiveOptions& options, int spp,
                                                           bool spp_given);

/// The stats JSON's "guidance" block of one frame.
nlohmann::json guidance_json(const GuidanceMaps& maps, const GuidanceSettings& settings,
                             const SelectiveStats& stats);

}  // namespace rod::cli
