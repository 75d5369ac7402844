// `rod render`: load, build, render, write. rpict's options mean what they mean in rpict.
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "progress_bar.h"
#include "rod/core/log.h"
#include "rod/image/image_io.h"
#include "rod/render/renderer.h"
#include "rod/scene/scene.h"
#include "rod/scene/scene_loader.h"
#include "rpict_options.h"

namespace rod::cli {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

int report(const Error& e) {
  std::fprintf(stderr, "rod: error: %s\n", e.message.c_str());
  return exit_status(e);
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
  const auto tmp = file.parent_path() / (file.filename().string() + ".tmp-" + std::to_string(::getpid()));
  {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    if (!out.flush())
      return fail(ErrorCode::io, file.string() + ": cannot write");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    return fail(ErrorCode::io, file.string() + ": cannot write: " + ec.message());
  }
  return {};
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
  int spp = 16, threads = 0;
  std::uint64_t seed = 0;
  std::uint32_t frame = 0;
  bool allow_commands = false, quiet = false;
  app.add_option("scenes", scenes, "scene files, loaded in order as oconv reads them")->required();
  app.add_option("-o,--output", outputs,
                 "output image(s): .exr (linear), .hdr (Radiance RGBE), .png/.jpg (tone-mapped); repeatable")
      ->required();
  app.add_option("--method", method, "integrator: path (unbiased reference)")->default_val("path");
  app.add_option("--spp", spp, "samples per pixel, 1..65536")->default_val(16);
  app.add_option("--threads", threads, "render threads, 0 = all cores")->default_val(0);
  app.add_option("--seed", seed, "random seed")->default_val(0);
  app.add_option("--frame", frame, "frame number (part of every sample's random sequence)")->default_val(0);
  app.add_option("--stats", stats_file, "write render statistics as JSON");
  app.add_option("--exposure", exposure_text, "multiplier, or +N/-N stops, for .png/.jpg")->default_val("1");
  app.add_option("--tonemap", tonemap, "none or reinhard, for .png/.jpg")->default_val("none");
  app.add_option("--filter", filter_name, "pixel filter: box (1 px), gaussian, mitchell")->default_val("box");
  app.add_flag("--allow-commands", allow_commands,
               "run inline commands other than xform/genbox through /bin/sh, as oconv does");
  app.add_flag("-q,--quiet", quiet, "no warnings, no progress bar");
  try {
    std::vector<std::string> reversed(remaining->rbegin(), remaining->rend());
    app.parse(reversed);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  if (quiet) logger()->set_level(spdlog::level::err);

  if (method != "path")
    return report(Error{ErrorCode::invalid_input,
                        "--method: \"" + method + "\" is not available (available: path)"});
  auto filter = parse_pixel_filter(filter_name);
  if (!filter) return report(filter.error());
  auto exposure = parse_exposure(exposure_text);
  if (!exposure) return report(exposure.error());
  WriteOptions write_options;
  write_options.exposure = *exposure;
  if (tonemap == "reinhard") write_options.tonemap = ToneMap::reinhard;
  else if (tonemap != "none")
    return report(Error{ErrorCode::invalid_input, "--tonemap: \"" + tonemap + "\" is not one of none, reinhard"});
  for (const auto& o : outputs) {
    if (auto ok = check_output_path(o); !ok) return report(ok.error());
  }
  if (!rp.not_used_by_path.empty()) {
    std::string list;
    for (const auto& s : rp.not_used_by_path) list += (list.empty() ? "" : ", ") + s;
    logger()->warn("rpict options not used by --method path: {}", list);
  }

  auto view = setup_view(rp.view);
  if (!view) return report(Error{view.error().code, "view: " + view.error().message});
  const ImageSize size = image_size(*view, rp.x_max, rp.y_max, rp.pixel_aspect);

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
  settings.spp = spp;
  settings.seed = seed;
  settings.frame = frame;
  settings.threads = threads;
  settings.filter = *filter;
  settings.path.max_reflections = rp.lr;
  settings.path.min_weight = float(rp.lw);
  RenderStats stats;
  Expected<Image> image;
  {
    ProgressBar bar(fmt::format("rod: {}x{} {} spp", size.x, size.y, spp));
    ProgressCallback progress;
    if (!quiet) progress = [&bar](std::int64_t done, std::int64_t total) { bar.update(done, total); };
    image = render_image(**scene, *view, size, settings, stats, progress);
  }
  if (!image) return report(image.error());

  write_options.view_line = view_string(*view);
  write_options.attributes.emplace_back("Software", std::string("RoD ") + ROD_VERSION);
  for (const auto& o : outputs) {
    if (auto ok = write_image(*image, o, write_options); !ok) return report(ok.error());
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
    j["frame"] = frame;
    j["filter"] = to_string(*filter);
    j["seconds_total"] = seconds_since(t_start);
    j["seconds_load"] = seconds_load;
    j["seconds_build"] = seconds_build;
    j["seconds_render"] = stats.seconds;
    j["rays"] = {{"camera", stats.rays.camera}, {"shadow", stats.rays.shadow},
                 {"bounce", stats.rays.bounce},
                 {"total", stats.rays.camera + stats.rays.shadow + stats.rays.bounce}};
    j["rays_per_second"] = stats.seconds > 0
        ? double(stats.rays.camera + stats.rays.shadow + stats.rays.bounce) / stats.seconds : 0.0;
    j["samples"] = stats.samples;
    j["threads"] = stats.threads;
    j["scene"] = {{"objects", description->objects.size()}, {"primitives", ss.primitives},
                  {"triangles", ss.triangles}, {"quadrics", ss.quadrics}, {"lights", ss.lights},
                  {"distant_sources", ss.distant_sources}, {"degenerate_skipped", ss.degenerate_skipped}};
    j["view"] = view_string(*view);
    j["peak_rss_mb"] = peak_rss_mb();
    if (auto ok = write_text_atomically(stats_file, j.dump(2) + "\n"); !ok) return report(ok.error());
  }
  if (!quiet) {
    for (const auto& o : outputs) std::fprintf(stderr, "rod: wrote %s\n", o.c_str());
  }
  return 0;
}

}  // namespace rod::cli
