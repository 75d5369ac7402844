#include "selective_options.h"

#include <algorithm>

#include "rod/image/image_io.h"

namespace rod::cli {

void add_selective_options(CLI::App& app, SelectiveOptions& o) {
  app.add_option("--importance", o.importance,
                 "selective rendering: none, saliency, task, combined or adaptive (rays per pixel from "
                 "--min-rpp to --max-rpp by importance; --spp is then not used)");
  app.add_option("--task", o.tasks, "task objects: a glob on object or modifier names, e.g. 'task_*'; repeatable");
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
  app.add_option("--budget-rpp", o.budget_rpp, "adaptive: mean rays per pixel of both passes (default: combined's)");
  app.add_option("--adaptive-first", o.adaptive_first, "adaptive: rays per pixel of the first pass")->default_val(2);
  app.add_option("--adaptive-max", o.adaptive_max, "adaptive: most rays in one pixel (default 4 x --max-rpp)");
  app.add_option("--maps", o.maps_dir, "write the guidance maps (EXR + PNG) into this folder");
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
  return g;
}

namespace {

/// A grey image of `map` scaled so that its maximum is 1 (for the PNG), or as it is.
Image grey(const ScalarMap& map, bool scaled) {
  float peak = 0;
  for (float v : map.values) peak = std::max(peak, v);
  const float k = scaled && peak > 0 ? 1.0f / peak : 1.0f;
  Image image(map.width, map.height);
  for (std::size_t i = 0; i < map.values.size(); ++i)
    image.rgb[3 * i] = image.rgb[3 * i + 1] = image.rgb[3 * i + 2] = map.values[i] * k;
  return image;
}

/// Each pixel's tile, numbered from 0 in the order the tiles are scheduled.
ScalarMap tile_index_map(int width, int height, const std::vector<PixelRect>& tiles) {
  ScalarMap map(width, height, -1.0f);
  for (std::size_t t = 0; t < tiles.size(); ++t)
    for (int j = std::max(0, tiles[t].y0); j < std::min(height, tiles[t].y1); ++j)
      for (int i = std::max(0, tiles[t].x0); i < std::min(width, tiles[t].x1); ++i) map.at(i, j) = float(t);
  return map;
}

Expected<void> write_map(const std::filesystem::path& dir, const std::string& name, const ScalarMap& map) {
  if (map.empty()) return {};
  if (auto ok = write_image(grey(map, false), dir / (name + ".exr"), {}); !ok) return ok;
  return write_image(grey(map, true), dir / (name + ".png"), {});
}

}  // namespace

Expected<void> write_guidance_maps(const std::filesystem::path& dir, const std::string& suffix,
                                   const GuidanceMaps& maps) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return fail(ErrorCode::io, "--maps " + dir.string() + ": cannot create folder: " + ec.message());
  if (!maps.estimate.image.empty()) {
    if (auto ok = write_image(maps.estimate.image, dir / ("estimate" + suffix + ".exr"), {}); !ok) return ok;
    WriteOptions png;
    png.tonemap = ToneMap::reinhard;
    if (auto ok = write_image(maps.estimate.image, dir / ("estimate" + suffix + ".png"), png); !ok) return ok;
  }
  for (const auto& [name, map] : {std::pair{"saliency", &maps.saliency}, std::pair{"task", &maps.task},
                                  std::pair{"importance", &maps.importance}})
    if (auto ok = write_map(dir, name + suffix, *map); !ok) return ok;
  const ScalarMap rays = maps.rays.as_map();
  if (auto ok = write_map(dir, "rpp" + suffix, rays); !ok) return ok;
  if (!maps.tiles.empty()) {
    if (auto ok = write_image(draw_tiles(rays, maps.tiles), dir / ("tiles" + suffix + ".png"), {}); !ok) return ok;
    if (auto ok = write_image(grey(tile_index_map(rays.width, rays.height, maps.tiles), false),
                              dir / ("tiles" + suffix + ".exr"), {});
        !ok)
      return ok;
  }
  if (!maps.extra.counts.empty()) {
    const ScalarMap extra = maps.extra.as_map();
    if (auto ok = write_map(dir, "rpp_extra" + suffix, extra); !ok) return ok;
    if (!maps.extra_tiles.empty())
      if (auto ok = write_image(draw_tiles(extra, maps.extra_tiles), dir / ("tiles_extra" + suffix + ".png"), {});
          !ok)
        return ok;
  }
  return {};
}

nlohmann::json guidance_json(const GuidanceMaps& maps, const GuidanceSettings& settings,
                             const SelectiveStats& stats) {
  const RapidEstimate& e = maps.estimate;
  const double render_seconds = stats.render.seconds;
  nlohmann::json j = {
      {"importance", std::string(to_string(settings.importance.mode))},
      {"min_rpp", settings.min_rays},
      {"max_rpp", settings.max_rays},
      {"seconds", maps.seconds},
      {"seconds_estimate", e.seconds},
      {"seconds_saliency", maps.seconds_saliency},
      {"estimate_rays", e.rays.camera + e.rays.shadow + e.rays.bounce},
      {"estimate_size", {e.image.width, e.image.height}},
      // The bound: guidance costs at most 5 % of the render it guides.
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
