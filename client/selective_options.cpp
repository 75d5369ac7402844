#include "selective_options.h"

#include <algorithm>


namespace rod::cli {

void add_selective_options(CLI::App& app, SelectiveOptions& o) {
  app.add_option("--importance", o.importance,
                 "selective rendering: none, saliency, task, combined or adaptive (rays per pixel from "
                 "--min-rpp to --max-rpp by importance; --spp is then not used)");
  app.add_option("--task", o.tasks, "task objects: a glob on object or modifier names, e.g. 'task_*'; repeatable")
      ->allow_extra_args(false);  // one glob per --task: the scenes that follow stay scenes
  app.add_option("--fovea-deg", o.fovea_deg, "task map: full weight within this visual angle")->default_val(2.0);
  app.add_option("--ppd", o.ppd, "task map: pixels per degree (default: from the view)");
  app.add_option("--task-weight", o.task_weight, "combined importance: weight of the task map")->default_val(0.5);
  app.add_option("--saliency-weight", o.saliency_weight, "combined importance: weight of the saliency map")
      ->default_val(0.5);
  app.add_option("--max-rpp", o.max_rpp, "rays for the most important pixels (the paper: 5)")->default_val(5);
  app.add_option("--min-rpp", o.min_rpp, "rays for the least important pixels")->default_val(1);
  app.add_option("--tiles", o.tiles, "split the image into N tiles of equal predicted cost (0: a 16-pixel grid)")
      ->default_val(0);
  app.add_option("--tiling", o.tiling, "tiles: strips (full rows) or kd (split in both axes)")->default_val("kd");
  app.add_option("--estimate-scale", o.estimate_scale, "rapid estimate at 1/N of the pixels per side")
      ->default_val(2);
  app.add_option("--budget-rpp", o.budget_rpp, "adaptive: mean rays per pixel of both passes (default: the rays its importance map asks for)");
  app.add_option("--adaptive-first", o.adaptive_first, "adaptive: rays per pixel of the first pass")->default_val(1);
  app.add_option("--adaptive-max", o.adaptive_max, "adaptive: most rays in one pixel (default 4 x --max-rpp)");
  app.add_option("--adaptive-floor", o.adaptive_floor,
                 "adaptive: how much the noise of an unimportant pixel counts against an important one's "
                 "(0: not at all, it keeps its first-pass rays; 1: alike)")
      ->default_val(0);
  app.add_option("--maps", o.maps_dir, "write the guidance maps (EXR + PNG) into this folder");
  app.add_option("--selective-aa", o.selective_aa,
                 "ic, task/saliency/combined: how a pixel given n of --max-rpp rays uses the cache. fallback "
                 "(the default; adaptive too): with -aa, and where no record serves, records (max/n)^(1/4) "
                 "times farther (hessian; ^(1/2) ward) before a new one is made; on: always that far (fewer "
                 "records, their cells visible in the periphery); off: -aa in every pixel");
}

bool selective(const SelectiveOptions& o) { return !o.importance.empty() || o.tiles > 0 || !o.maps_dir.empty(); }

Expected<GuidanceSettings> guidance_settings(const SelectiveOptions& o, int spp, bool spp_given) {
  GuidanceSettings g;
  if (!o.importance.empty()) {
    auto mode = parse_importance_mode(o.importance);
    if (!mode) return unexpected(mode.error());
    if (spp_given)
      return fail(ErrorCode::invalid_input,
                  "--spp and --importance: the rays per pixel come from --min-rpp and --max-rpp");
    g.importance.mode = *mode;
    g.min_rays = o.min_rpp;
    g.max_rays = o.max_rpp;
    if (*mode == ImportanceMode::none) g.min_rays = g.max_rays;
  } else {
    g.importance.mode = ImportanceMode::none;
    g.min_rays = g.max_rays = spp;
  }
  g.importance.task_weight = o.task_weight;
  g.importance.saliency_weight = o.saliency_weight;
  g.task_patterns = o.tasks;
  g.task.fovea_deg = o.fovea_deg;
  g.task.ppd = o.ppd;
  g.tiles = o.tiles;
  auto scheme = parse_tile_scheme(o.tiling);
  if (!scheme) return unexpected(scheme.error());
  g.scheme = *scheme;
  g.estimate.scale = o.estimate_scale;
  g.estimate_always = !o.maps_dir.empty();
  g.adaptive_first = o.adaptive_first;
  g.adaptive_budget = o.budget_rpp;
  g.adaptive_max = o.adaptive_max;
  g.adaptive_floor = o.adaptive_floor;
  if (!o.selective_aa.empty()) {
    auto mode = parse_selective_accuracy(o.selective_aa);
    if (!mode) return unexpected(mode.error());
    g.selective_aa = *mode;
  }
  return g;
}

nlohmann::json guidance_json(const GuidanceMaps& maps, const GuidanceSettings& settings,
                             const SelectiveStats& stats) {
  const RapidEstimate& e = maps.estimate;
  const double render_seconds = stats.render.seconds;
  nlohmann::json j = {
      {"importance", std::string(to_string(settings.importance.mode))},
      {"min_rpp", settings.min_rays},
      {"max_rpp", settings.max_rays},
      {"selective_aa", std::string(to_string(settings.selective_aa))},
      {"seconds", maps.seconds},
      {"seconds_estimate", e.seconds},
      {"seconds_saliency", maps.seconds_saliency},
      {"estimate_rays", e.rays.total()},
      {"estimate_size", {e.image.width, e.image.height}},
      // The bound: the rapid estimate costs at most 5 % of the render it guides;
      // guidance_fraction adds the maps and tiles.
      {"estimate_fraction", render_seconds > 0 ? e.seconds / render_seconds : 0.0},
      {"guidance_fraction", render_seconds > 0 ? maps.seconds / render_seconds : 0.0},
      {"task_patterns", settings.task_patterns},
      {"task_pixels", maps.task_pixels},
      {"ppd", maps.ppd},
      {"rays_planned", maps.rays.total() + maps.extra.total()},
      {"samples", stats.render.samples},
  };
  if (settings.importance.mode == ImportanceMode::adaptive)
    j["adaptive"] = {{"budget", maps.budget}, {"first_pass_rays", maps.rays.total()},
                     {"second_pass_rays", maps.extra.total()}, {"seconds_first", stats.seconds_first},
                     {"seconds_second", stats.seconds_second}};
  if (!maps.tiles.empty()) {
    const auto predicted = tile_costs(maps.rays.as_map(), maps.tiles);
    const TileBalance p = tile_balance(predicted);
    nlohmann::json tiles = {{"count", maps.tiles.size()}, {"scheme", std::string(to_string(settings.scheme))},
                            {"predicted_max_over_mean", p.imbalance()}};
    if (settings.importance.mode != ImportanceMode::adaptive && stats.render.tile_seconds.size() == maps.tiles.size()) {
      const TileBalance m = tile_balance(stats.render.tile_seconds);
      tiles["measured_max_over_mean"] = m.imbalance();
      tiles["seconds"] = stats.render.tile_seconds;
    }
    j["tiles"] = tiles;
  }
  return j;
}

}  // namespace rod::cli
