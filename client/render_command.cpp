// `rod render`: load, build, render, write. rpict's options mean what they mean in rpict.
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli_support.h"
#include "commands.h"
#include "progress_bar.h"
#include "rod/core/atomic_file.h"
#include "rod/core/log.h"
#include "rod/cache/record_io.h"
#include "rod/image/image_io.h"
#include "rod/guidance/selective_render.h"
#include "rod/render/renderer.h"
#include "rod/scene/scene.h"
#include "rod/scene/scene_loader.h"
#include "rod/view/view_path.h"
#include "render_job.h"

namespace rod::cli {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) / 1024.0;  // Linux reports kilobytes
}

Expected<void> write_text_atomically(const std::filesystem::path& file, const std::string& text) {
  const auto* data = reinterpret_cast<const std::uint8_t*>(text.data());
  return write_bytes_atomically(file, file.string(), {data, text.size()});
}

}  // namespace

int run_render(const std::vector<std::string>& raw_args) {
  const auto t_start = Clock::now();
  RenderOptions o;
  auto remaining = take_rpict_options(raw_args, o.rp);
  if (!remaining) return report(remaining.error());
  CLI::App app{"Render Radiance (.rad and extension-less) or OBJ scenes.", "rod render"};
  add_render_options(app, o, true);
  if (const auto status = parse_options(app, *remaining)) return *status;
  if (o.quiet) logger()->set_level(spdlog::level::err);
  auto job = make_render_job(o, app.count("--spp") > 0);
  if (!job) return report(job.error());
  const RpictOptions& rp = o.rp;
  const bool selective_render = job->selective;
  const bool ic = job->ic;
  const bool quiet = o.quiet;
  const auto& views = job->views;
  const auto& frame_numbers = job->frame_numbers;
  const bool sequence = job->sequence;
  const auto& outputs = o.outputs;
  const auto& method = o.method;
  const auto& stats_file = o.stats_file;
  const bool deterministic = o.deterministic;
  WriteOptions write_options = job->write;
  auto* guidance = &job->guidance;
  if (auto ok = check_outputs(outputs, *job); !ok) return report(ok.error());

  const auto t_load = Clock::now();
  LoadOptions load_options;
  load_options.allow_commands = o.allow_commands;
  // Where xform's files and the patterns' function files are found, as Radiance does.
  load_options.xform_search_path = search_path_from(std::getenv("RAYPATH"));
  std::vector<std::filesystem::path> files(o.scenes.begin(), o.scenes.end());
  auto description = load_scene_files(files, load_options);
  if (!description) return report(description.error());
  const double seconds_load = seconds_since(t_load);

  const auto t_build = Clock::now();
  auto scene = Scene::build(*description);
  if (!scene) return report(scene.error());
  const double seconds_build = seconds_since(t_build);

  RenderSettings settings = job->settings;
  const IcSettings& is = settings.ic;
  const auto spp = o.spp;
  const auto seed = o.seed;
  const PixelFilter* filter = &settings.filter;

  // The irradiance cache lives across frames; -af loads it and saves it after each frame.
  std::unique_ptr<IrradianceCache> cache;
  CacheFileHeader cache_header;
  std::size_t loaded_records = 0;
  if (ic) {
    cache = std::make_unique<IrradianceCache>((*scene)->bounds_min(), (*scene)->bounds_max(),
                                              cache_settings_for(**scene, is));
    settings.cache = cache.get();
    if (!rp.af.empty()) {
      auto header = ambient_file_header(*description, files, is);
      if (!header) return report(header.error());
      cache_header = std::move(*header);
      auto records = load_cache_file(rp.af, cache_header);
      if (records) {
        loaded_records = cache->insert_batch(*records);
        logger()->info("{}: {} irradiance records loaded", rp.af, loaded_records);
      } else if (records.error().code != ErrorCode::not_found) {
        return report(records.error());
      }
    }
  } else if (!rp.af.empty()) {
    logger()->warn("-af {}: not used by --method path", rp.af);
  }

  const std::string& rays_label = job->rays_label;
  nlohmann::json frames_json = nlohmann::json::array();
  RenderStats total;
  ImageSize size{};
  for (std::size_t k = 0; k < views.size(); ++k) {
    const View& view = views[k];
    size = image_size(view, rp.x_max, rp.y_max, rp.pixel_aspect);
    settings.frame = std::uint32_t(std::max(0, frame_numbers[k]));
    RenderStats stats;
    Expected<Image> image;
    nlohmann::json guidance_frame;
    {
      const std::string label = sequence
          ? fmt::format("rod: frame {} ({}/{}) {}x{} {}", frame_numbers[k], k + 1, views.size(), size.x, size.y, rays_label)
          : fmt::format("rod: {}x{} {}", size.x, size.y, rays_label);
      ProgressBar bar(label);
      ProgressCallback progress;
      if (!quiet) progress = [&bar](std::int64_t done, std::int64_t all) { bar.update(done, all); };
      if (selective_render) {
        auto maps = plan_guidance(**scene, *description, view, size, settings, *guidance);
        if (!maps) return report(maps.error());
        SelectiveStats selective_stats;
        image = render_selective(**scene, view, size, settings, *maps, *guidance, selective_stats, progress);
        if (!image) return report(image.error());
        stats = selective_stats.render;
        guidance_frame = guidance_json(*maps, *guidance, selective_stats);
        if (!o.selective.maps_dir.empty()) {
          const std::string suffix = sequence ? fmt::format("_{:04d}", frame_numbers[k]) : "";
          if (auto ok = write_guidance_maps(o.selective.maps_dir, suffix, *maps); !ok) return report(ok.error());
        }
      } else {
        image = render_image(**scene, view, size, settings, stats, progress);
      }
    }
    if (!image) return report(image.error());
    write_options.view_line = view_string(view);
    write_options.attributes.clear();
    write_options.attributes.emplace_back("Software", std::string("RoD ") + ROD_VERSION);
    for (const auto& o : outputs) {
      auto name = output_name(o, frame_numbers[k]);
      if (!name) return report(name.error());
      if (auto ok = write_image(*image, *name, write_options); !ok) return report(ok.error());
      if (!quiet) std::fprintf(stderr, "rod: wrote %s\n", name->c_str());
    }
    if (ic && !rp.af.empty()) {
      const auto records = cache->records_since(0);
      if (auto ok = save_cache_file(rp.af, cache_header, records); !ok) return report(ok.error());
    }
    const std::int64_t rays = stats.rays.total();
    nlohmann::json f = {{"frame", frame_numbers[k]}, {"seconds", stats.seconds}, {"rays", rays},
                        {"view", view_string(view)}};
    if (ic) {
      f["records_created"] = stats.records_after - stats.records_before;
      f["records_total"] = stats.records_after;
      f["lookups"] = stats.ic.lookups;
      f["hit_rate"] = stats.ic.lookups > 0 ? double(stats.ic.hits) / double(stats.ic.lookups) : 0.0;
      f["far_hits"] = stats.ic.far_hits;
      f["ambient_rays"] = stats.ic.ambient_rays;
      f["seconds_overture"] = stats.seconds_overture;
    }
    if (selective_render) f["guidance"] = guidance_frame;
    frames_json.push_back(f);
    total.seconds += stats.seconds;
    total.rays += stats.rays;
    total.samples += stats.samples;
    total.threads = stats.threads;
    total.ic += stats.ic;
  }

  if (!stats_file.empty()) {
    const SceneStats& ss = (*scene)->stats();
    nlohmann::json j;
    j["version"] = ROD_VERSION;
    j["method"] = method;
    j["irradiance"] = settings.path.irradiance;  // -i: values are W/m^2
    j["sources_visible"] = settings.path.sources_visible;  // -dv
    j["back_faces_visible"] = settings.path.back_faces_visible;  // -bv
    j["width"] = size.x;
    j["height"] = size.y;
    j["spp"] = spp;
    j["seed"] = seed;
    j["frame"] = frame_numbers.front();
    j["filter"] = to_string(*filter);
    j["seconds_total"] = seconds_since(t_start);
    j["seconds_load"] = seconds_load;
    j["seconds_build"] = seconds_build;
    j["seconds_render"] = total.seconds;
    j["rays"] = {{"camera", total.rays.camera}, {"shadow", total.rays.shadow},
                 {"bounce", total.rays.bounce},
                 {"total", total.rays.total()}};
    j["rays_per_second"] = total.seconds > 0
        ? double(total.rays.total()) / total.seconds : 0.0;
    j["samples"] = total.samples;
    j["threads"] = total.threads;
    j["scene"] = {{"objects", description->objects.size()}, {"primitives", ss.primitives},
                  {"triangles", ss.triangles}, {"quadrics", ss.quadrics}, {"lights", ss.lights},
                  {"illum_sources", ss.illum_sources}, {"distant_sources", ss.distant_sources}, {"degenerate_skipped", ss.degenerate_skipped},
                  {"instances", ss.instances}, {"prototypes", ss.prototypes},
                  {"prototype_primitives", ss.prototype_primitives}};
    j["view"] = view_string(views.front());
    j["frames"] = frames_json;
    if (selective_render) j["guidance"] = frames_json.back()["guidance"];
    if (ic) {
      const CacheCounters c = cache->counters();
      j["ic"] = {{"settings", ambient_settings_text(is)}, {"deterministic", deterministic},
                 {"records", cache->size()}, {"records_loaded", loaded_records},
                 {"lookups", total.ic.lookups},
                 {"hit_rate", total.ic.lookups > 0 ? double(total.ic.hits) / double(total.ic.lookups) : 0.0},
                 {"far_hits", total.ic.far_hits},
                 {"records_made", total.ic.records_made}, {"ambient_rays", total.ic.ambient_rays},
                 {"leak_tests", c.leak_tests}, {"leaks_plugged", c.leaks_plugged},
                 {"lock_contended", c.contended}};
    }
    j["peak_rss_mb"] = peak_rss_mb();
    if (auto ok = write_text_atomically(stats_file, j.dump(2) + "\n"); !ok) return report(ok.error());
  }
  return 0;
}

}  // namespace rod::cli
