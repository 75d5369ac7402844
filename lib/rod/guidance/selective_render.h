#pragma once
/// Selective rendering (Debattista et al. 2005): selective guidance — the rapid
/// estimate, the saliency and task maps, their importance map and the rays-per-pixel
/// map — then the render, each pixel with its own rays, over tiles of equal predicted
/// cost. `adaptive` adds a second pass that spends the rest of a budget by noise.
#include <string>
#include <string_view>
#include <vector>

#include "rod/guidance/adaptive_sampling.h"
#include "rod/guidance/importance.h"
#include "rod/guidance/rapid_estimate.h"
#include "rod/guidance/rays_per_pixel.h"
#include "rod/guidance/saliency.h"
#include "rod/guidance/task_map.h"
#include "rod/render/renderer.h"
#include "rod/scene/scene_description.h"
#include "rod/tiling/tiler.h"

namespace rod {

/// --selective-aa: how an ic pixel given n of max_rays rays (n < max_rays) looks up the
/// cache (RenderSettings::reach_rays, reach_on_miss; docs/selective_rendering.md).
enum class SelectiveAccuracy {
  off,       ///< with -aa, as a pixel given every ray does
  /// The default: with -aa; a lookup that finds no record there accepts records
  /// (max_rays/n)^(1/4) times farther before it makes a new one.
  fallback,
  on,        ///< every lookup accepts records that much farther
};

[[nodiscard]] Expected<SelectiveAccuracy> parse_selective_accuracy(std::string_view text);
std::string_view to_string(SelectiveAccuracy mode);

struct GuidanceSettings {
  ImportanceSettings importance;
  std::vector<std::string> task_patterns;  ///< --task (globs)
  TaskMapSettings task;                    ///< ppd 0: from the view
  SaliencySettings saliency;
  EstimateSettings estimate;               ///< its ic settings come from the render's
  int min_rays = 1;                        ///< --min-rpp
  int max_rays = 5;                        ///< --max-rpp (the paper: 5)
  int tiles = 0;                           ///< --tiles; 0: the renderer's grid
  /// Make the estimate even when the mode needs none (for --maps).
  bool estimate_always = false;
  TileScheme scheme = TileScheme::kd;      ///< --tiling
  /// adaptive: rays of the first pass per pixel (>= 1; a pixel of one ray takes its
  /// noise from its neighbours), the total budget in mean rays per pixel (0: the mean
  /// of the rays its importance map, made after the first pass, asks for) and the cap
  /// per pixel (0: 4 x max_rays).
  int adaptive_first = 1;
  double adaptive_budget = 0;
  int adaptive_max = 0;
  /// adaptive: how much the noise of a pixel of importance 0 counts, as a fraction of an
  /// important pixel's (AdaptiveSettings::importance_floor; --adaptive-floor, 0..1).
  float adaptive_floor = 0;
  /// --selective-aa: how ic pixels given fewer than max_rays rays use the cache.
  SelectiveAccuracy selective_aa = SelectiveAccuracy::fallback;
};

/// RenderSettings::reach_rays for these settings: max_rays for the task, saliency and
/// combined modes unless selective_aa is off, and for adaptive with fallback (each pass
/// looks up with the rays its pixels have so far); else 0. `on` is not for adaptive: its
/// first pass gives every pixel the same few rays, so every lookup would reach farther.
int reach_rays(const GuidanceSettings& settings);

/// Sets `render`'s reach_rays and reach_on_miss as these settings ask: what
/// render_selective and a farm worker's tiles render with.
void set_selective_reach(RenderSettings& render, const GuidanceSettings& settings);

struct GuidanceMaps {
  RapidEstimate estimate;
  /// Empty when the mode does not use it. adaptive: made from its first pass by
  /// plan_adaptive_pass (empty until then), not from the estimate.
  ScalarMap saliency;
  ScalarMap task;        ///< empty when the mode does not use it
  /// adaptive: the task map's part until plan_adaptive_pass, then task and saliency.
  ScalarMap importance;
  RaysPerPixel rays;     ///< the render's (adaptive: the first pass's)
  /// adaptive: the importance map's rays (min + (max - min) x importance), by which the
  /// passes' cache reach goes (RenderSettings::reach_counts): the first pass's from the
  /// task part, the second's from the whole map; empty otherwise
  RaysPerPixel reach;
  std::vector<PixelRect> tiles;
  RaysPerPixel extra;    ///< adaptive: the second pass's rays (after plan_adaptive_pass)
  std::vector<PixelRect> extra_tiles;  ///< adaptive: the second pass's tiles
  /// adaptive with --maps (estimate_always): the first pass's rays per sample
  /// (RenderSettings::cost) that weighed its noise; empty otherwise
  ScalarMap cost;
  /// adaptive: rays of both passes together (0 until plan_adaptive_pass when
  /// --budget-rpp is not given: then the whole importance map's rays)
  std::int64_t budget = 0;
  double seconds = 0;    ///< guidance: estimate, maps, tiles (adaptive: plan_adaptive_pass too)
  double seconds_saliency = 0;
  int task_pixels = 0;   ///< pixels that show a task object
  double ppd = 0;        ///< the task map's pixels per degree
};

/// Selective guidance for one frame. Errors: bad settings (rays, weights, tiles), a
/// view without a visual angle for the task map, no task patterns for `task`.
[[nodiscard]] Expected<GuidanceMaps> plan_guidance(const Scene& scene, const SceneDescription& description,
                                                   const View& view, ImageSize size,
                                                   const RenderSettings& render,
                                                   const GuidanceSettings& settings);

struct SelectiveStats {
  RenderStats render;          ///< both passes
  double seconds_first = 0;    ///< adaptive: the first pass
  double seconds_second = 0;   ///< adaptive: the second pass
};

/// adaptive, after the first pass (`first`, with its `variance` and `cost`, the rays per
/// sample of RenderSettings::cost; empty: every ray costs the same): the saliency of the
/// first pass (averaged to the estimate's size), the whole importance, the reach and
/// budget from it, and the second pass's rays (adaptive_extra_rays) and tiles. rod
/// render's passes and the farm's planner both plan the second pass with it.
[[nodiscard]] Expected<void> plan_adaptive_pass(GuidanceMaps& maps, const Image& first, const ScalarMap& variance,
                                                const ScalarMap& cost, const GuidanceSettings& settings);

/// Renders with the maps' rays and tiles (`render`'s spp, rays and tiles are replaced).
/// adaptive: a first pass at maps.rays, then plan_adaptive_pass and maps.extra, each
/// pixel's samples continuing its random sequence, the two means weighted by their rays.
[[nodiscard]] Expected<Image> render_selective(const Scene& scene, const View& view, ImageSize size,
                                               const RenderSettings& render, GuidanceMaps& maps,
                                               const GuidanceSettings& settings, SelectiveStats& stats,
                                               const ProgressCallback& progress = {});

/// adaptive: the mean of all of a pixel's rays, the two passes' means weighted by their
/// rays (a pixel with none stays as `first` has it). All spans are image-sized.
void merge_passes(Image& first, const Image& second, std::span<const std::uint16_t> first_rays,
                  std::span<const std::uint16_t> second_rays);

}  // namespace rod
