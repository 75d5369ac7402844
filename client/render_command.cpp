// `rod render`: load, build, render, write. rpict's options mean what they mean in rpict.
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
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
#include "rpict_options.h"
#include "selective_options.h"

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

/// pfilt's -e convention: "+N"/"-N" are stops, a plain number is a multiplier.
Expected<float> parse_exposure(const std::string& s) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !std::isfinite(v))
    return fail(ErrorCode::invalid_input, "--exposure: expected a multiplier or +/-stops, found \"" + s + "\"");
  if (s[0] == '+' || s[0] == '-') return float(std::exp2(v));
  if (v <= 0) return fail(ErrorCode::invalid_input, "--exposure: multiplier must be > 0");
  return float(v);
}

Expected<void> write_text_atomically(const std::filesystem::path& file, const std::string& text) {
  const auto* data = reinterpret_cast<const std::uint8_t*>(text.data());
  return write_bytes_atomically(file, file.string(), {data, text.size()});
}

/// Refuses an output that could not be written after a long render: unknown extension,
/// or a folder that cannot be made.
Expected<void> check_output_path(const std::filesystem::path& file) {
  if (!format_for_path(file))
    return fail(ErrorCode::invalid_input, "-o " + file.string() + ": unsupported extension (use " +
                                              supported_image_extensions() + ")");
  const auto dir = file.parent_path();
  std::error_code ec;
  if (!dir.empty() && !std::filesystem::exists(dir, ec)) {
    std::filesystem::create_directories(dir, ec);
    if (ec) return fail(ErrorCode::io, "-o " + file.string() + ": cannot create folder: " + ec.message());
  }
  return {};
}

/// The settings that change what a cache record holds, in one canonical order: a cache
/// file is reused only under the same ones (-af).
std::string ambient_settings_text(const IcSettings& ic) {
  return fmt::format(
      "ic -ab {} -aa {} -ar {} -ad {} -as {} -av {} {} {} -aw {} -dt {} -dc {} -dj {} -ds {} -st {} "
      "-lr {} -lw {} guards {}{}{}{} records {}",
      ic.ambient_bounces, ic.accuracy, ic.resolution, ic.divisions, ic.super_samples,
      ic.ambient_value.r, ic.ambient_value.g, ic.ambient_value.b, ic.ambient_value_weight,
      ic.direct.threshold, ic.direct.certainty, ic.direct.jitter, ic.direct.sampling,
      ic.specular_threshold, ic.limits.max_reflections, ic.limits.min_weight,
      ic.guards.behind ? "b" : "-", ic.guards.neighbour_clamp ? "n" : "-",
      ic.guards.gradient_limit ? "g" : "-", ic.guards.leak ? "l" : "-",
      ic.records == RecordModel::ward ? "ward" : "hessian");
}

/// --ic-guards: "all", "none" or a comma list of behind, neighbour, gradient, leak.
Expected<CacheGuards> parse_guards(const std::string& text) {
  CacheGuards g{false, false, false, false};
  if (text == "all") return CacheGuards{};
  if (text == "none") return g;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = std::min(text.find(',', start), text.size());
    const std::string word = text.substr(start, end - start);
    if (word == "behind") g.behind = true;
    else if (word == "neighbour" || word == "neighbor") g.neighbour_clamp = true;
    else if (word == "gradient") g.gradient_limit = true;
    else if (word == "leak") g.leak = true;
    else
      return fail(ErrorCode::invalid_input, "--ic-guards: \"" + word +
                                                "\" is not one of all, none, behind, neighbour, gradient, leak");
    start = end + 1;
  }
  return g;
}

}  // namespace

int run_render(const std::vector<std::string>& raw_args) {
  const auto t_start = Clock::now();
  RpictOptions rp;
  auto remaining = take_rpict_options(raw_args, rp);
  if (!remaining) return report(remaining.error());

  CLI::App app{"Render Radiance (.rad and extension-less) or OBJ scenes.", "rod render"};
  app.footer(rpict_options_help());
  std::vector<std::string> scenes, outputs;
  std::string method = "path", stats_file, exposure_text = "1", tonemap = "none", filter_name = "box";
  std::string view_path, frames_text, guards_text = "behind,leak,gradient", records_text = "hessian";
  int spp = 16, threads = 0;
  std::uint64_t seed = 0;
  std::uint32_t frame = 0;
  bool allow_commands = false, quiet = false, deterministic = false;
  app.add_option("scenes", scenes, "scene files, loaded in order as oconv reads them")->required();
  app.add_option("-o,--output", outputs,
                 "output image(s): .exr (linear), .hdr (Radiance RGBE), .png/.jpg (tone-mapped); "
                 "repeatable; with several frames a printf pattern such as out/frame_%04d.exr")
      ->required();
  app.add_option("--method", method,
                 "integrator: path (unbiased reference) or ic (Radiance's split with an irradiance cache)")
      ->default_val("path");
  app.add_option("--spp", spp, "samples (primary rays) per pixel, 1..65536")->default_val(16);
  app.add_option("--threads", threads, "render threads, 0 = all cores")->default_val(0);
  app.add_option("--seed", seed, "random seed")->default_val(0);
  app.add_option("--frame", frame, "frame number of a single view (part of every sample's random sequence)")
      ->default_val(0);
  app.add_option("--view-path", view_path,
                 "walk-through file: one view per line in -vf syntax, each on top of the one before");
  app.add_option("--frames", frames_text, "frames of the view path to render: A:B, A, A: or :B (from 1)");
  app.add_flag("--ic-deterministic", deterministic,
               "ic: the same image for any thread count (overture pass, tile-local records)");
  app.add_option("--ic-guards", guards_text,
                 "ic cache guards: all, none, or a list of behind,neighbour,gradient,leak")
      ->default_val("behind,leak,gradient");
  app.add_option("--ic-records", records_text,
                 "ic records: hessian (radius where the value's second-order change reaches -aa^2, "
                 "as Radiance 5) or ward (harmonic mean distance, Ward & Heckbert gradients)")
      ->default_val("hessian");
  app.add_option("--stats", stats_file, "write render statistics as JSON");
  app.add_option("--exposure", exposure_text, "multiplier, or +N/-N stops, for .png/.jpg")->default_val("1");
  app.add_option("--tonemap", tonemap, "none or reinhard, for .png/.jpg")->default_val("none");
  app.add_option("--filter", filter_name, "pixel filter: box (1 px), gaussian, mitchell")->default_val("box");
  app.add_flag("--allow-commands", allow_commands,
               "run inline commands other than xform/genbox through /bin/sh, as oconv does");
  app.add_flag("-q,--quiet", quiet, "no warnings, no progress bar");
  SelectiveOptions selective_options;
  add_selective_options(app, selective_options);
  if (const auto status = parse_options(app, *remaining)) return *status;
  const bool selective_render = selective(selective_options);
  auto guidance = guidance_settings(selective_options, spp, app.count("--spp") > 0);
  if (!guidance) return report(guidance.error());
  if (quiet) logger()->set_level(spdlog::level::err);

  if (method != "path" && method != "ic")
    return report(Error{ErrorCode::invalid_input,
                        "--method: \"" + method + "\" is not available (available: path, ic)"});
  const bool ic = method == "ic";
  auto guards = parse_guards(guards_text);
  if (!guards) return report(guards.error());
  if (records_text != "hessian" && records_text != "ward")
    return report(Error{ErrorCode::invalid_input,
                        "--ic-records: \"" + records_text + "\" is not one of hessian, ward"});
  auto filter = parse_pixel_filter(filter_name);
  if (!filter) return report(filter.error());
  auto exposure = parse_exposure(exposure_text);
  if (!exposure) return report(exposure.error());
  WriteOptions write_options;
  write_options.exposure = *exposure;
  if (tonemap == "reinhard") write_options.tonemap = ToneMap::reinhard;
  else if (tonemap != "none")
    return report(Error{ErrorCode::invalid_input, "--tonemap: \"" + tonemap + "\" is not one of none, reinhard"});
  if (!ic && !rp.ambient_given.empty()) {
    std::string list;
    for (const auto& s : rp.ambient_given) list += (list.empty() ? "" : ", ") + s;
    logger()->warn("rpict options not used by --method path: {}", list);
  }
  if (!rp.not_used.empty()) {
    std::string list;
    for (const auto& s : rp.not_used) list += (list.empty() ? "" : ", ") + s;
    logger()->warn("rpict options not used by RoD: {}", list);
  }

  // The views: one from the command line, or a walk-through file's frames.
  std::vector<View> views;
  std::vector<int> frame_numbers;
  if (!view_path.empty()) {
    auto path_views = read_view_path(view_path, rp.view);
    if (!path_views) return report(path_views.error());
    auto range = parse_frame_range(frames_text.empty() ? "1:" : frames_text, int(path_views->size()));
    if (!range) return report(range.error());
    for (int f = range->first; f <= range->last; ++f) {
      views.push_back((*path_views)[std::size_t(f - 1)]);
      frame_numbers.push_back(f);
    }
  } else {
    if (!frames_text.empty())
      return report(Error{ErrorCode::invalid_input, "--frames: needs --view-path"});
    auto view = setup_view(rp.view);
    if (!view) return report(Error{view.error().code, "view: " + view.error().message});
    views.push_back(*view);
    frame_numbers.push_back(int(frame));
  }
  const bool sequence = !view_path.empty();
  for (const auto& o : outputs) {
    if (sequence && !has_frame_number(o) && views.size() > 1)
      return report(Error{ErrorCode::invalid_input,
                          "-o " + o + ": several frames need a frame number in the name, e.g. out/frame_%04d.exr"});
    auto name = has_frame_number(o) ? frame_output_name(o, frame_numbers.front()) : Expected<std::string>(o);
    if (!name) return report(name.error());
    if (auto ok = check_output_path(*name); !ok) return report(ok.error());
  }

  const auto t_load = Clock::now();
  LoadOptions load_options;
  load_options.allow_commands = allow_commands;
  std::vector<std::filesystem::path> files(scenes.begin(), scenes.end());
  auto description = load_scene_files(files, load_options);
  if (!description) return report(description.error());
  const double seconds_load = seconds_since(t_load);

  const auto t_build = Clock::now();
  auto scene = Scene::build(*description);
  if (!scene) return report(scene.error());
  const double seconds_build = seconds_since(t_build);

  RenderSettings settings;
  settings.method = ic ? Method::ic : Method::path;
  settings.spp = spp;
  settings.seed = seed;
  settings.threads = threads;
  settings.filter = *filter;
  settings.pixel_jitter = float(rp.pj);
  settings.path.max_reflections = rp.lr;
  settings.path.min_weight = float(rp.lw);
  settings.deterministic = deterministic;
  IcSettings& is = settings.ic;
  is.ambient_bounces = rp.ab;
  is.accuracy = float(rp.aa);
  is.resolution = rp.ar;
  is.divisions = rp.ad;
  is.super_samples = rp.as;
  is.ambient_value = Rgb(float(rp.av[0]), float(rp.av[1]), float(rp.av[2]));
  is.ambient_value_weight = rp.aw;
  is.direct = DirectSettings{float(rp.dt), float(rp.dc), float(rp.dj), float(rp.ds)};
  is.specular_threshold = float(rp.st);
  is.limits = settings.path;
  is.guards = *guards;
  is.records = records_text == "ward" ? RecordModel::ward : RecordModel::hessian;

  // The irradiance cache lives across frames; -af loads it and saves it after each frame.
  std::unique_ptr<IrradianceCache> cache;
  CacheFileHeader cache_header;
  std::size_t loaded_records = 0;
  if (ic) {
    cache = std::make_unique<IrradianceCache>((*scene)->bounds_min(), (*scene)->bounds_max(),
                                              cache_settings_for(**scene, is));
    settings.cache = cache.get();
    if (!rp.af.empty()) {
      std::vector<std::filesystem::path> read(description->files_read.begin(), description->files_read.end());
      if (read.empty()) read = files;
      auto scene_hash = hash_scene_files(read);
      if (!scene_hash) return report(scene_hash.error());
      cache_header.scene_hash = *scene_hash;
      cache_header.description = ambient_settings_text(is);
      cache_header.settings_hash = hash_settings(cache_header.description);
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

  const std::string rays_label =
      !selective_options.importance.empty()
          ? fmt::format("{} {}-{} rpp", selective_options.importance, guidance->min_rays, guidance->max_rays)
          : fmt::format("{} spp", spp);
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
        if (!selective_options.maps_dir.empty()) {
          const std::string suffix = sequence ? fmt::format("_{:04d}", frame_numbers[k]) : "";
          if (auto ok = write_guidance_maps(selective_options.maps_dir, suffix, *maps); !ok) return report(ok.error());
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
      auto name = has_frame_number(o) ? frame_output_name(o, frame_numbers[k]) : Expected<std::string>(o);
      if (!name) return report(name.error());
      if (auto ok = write_image(*image, *name, write_options); !ok) return report(ok.error());
      if (!quiet) std::fprintf(stderr, "rod: wrote %s\n", name->c_str());
    }
    if (ic && !rp.af.empty()) {
      const auto records = cache->records_since(0);
      if (auto ok = save_cache_file(rp.af, cache_header, records); !ok) return report(ok.error());
    }
    const std::int64_t rays = stats.rays.camera + stats.rays.shadow + stats.rays.bounce;
    nlohmann::json f = {{"frame", frame_numbers[k]}, {"seconds", stats.seconds}, {"rays", rays},
                        {"view", view_string(view)}};
    if (ic) {
      f["records_created"] = stats.records_after - stats.records_before;
      f["records_total"] = stats.records_after;
      f["lookups"] = stats.ic.lookups;
      f["hit_rate"] = stats.ic.lookups > 0 ? double(stats.ic.hits) / double(stats.ic.lookups) : 0.0;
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
                 {"total", total.rays.camera + total.rays.shadow + total.rays.bounce}};
    j["rays_per_second"] = total.seconds > 0
        ? double(total.rays.camera + total.rays.shadow + total.rays.bounce) / total.seconds : 0.0;
    j["samples"] = total.samples;
    j["threads"] = total.threads;
    j["scene"] = {{"objects", description->objects.size()}, {"primitives", ss.primitives},
                  {"triangles", ss.triangles}, {"quadrics", ss.quadrics}, {"lights", ss.lights},
                  {"distant_sources", ss.distant_sources}, {"degenerate_skipped", ss.degenerate_skipped}};
    j["view"] = view_string(views.front());
    j["frames"] = frames_json;
    if (selective_render) j["guidance"] = frames_json.back()["guidance"];
    if (ic) {
      const CacheCounters c = cache->counters();
      j["ic"] = {{"settings", ambient_settings_text(is)}, {"deterministic", deterministic},
                 {"records", cache->size()}, {"records_loaded", loaded_records},
                 {"lookups", total.ic.lookups},
                 {"hit_rate", total.ic.lookups > 0 ? double(total.ic.hits) / double(total.ic.lookups) : 0.0},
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
