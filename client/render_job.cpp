#include "render_job.h"

#include <cmath>

#include <fmt/format.h>

#include "rod/core/log.h"
#include "rod/view/view_path.h"

namespace rod::cli {
namespace {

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

/// A medium's options as an -af file records them: none when there is none, as before
/// RoD had media. The albedo, eccentricity and sampling matter only with an extinction
/// or a mist, but a mist is the scene's, not the settings'.
std::string medium_text(const MediumSettings& m) {
  if (m.extinction.is_black() && m.albedo.is_black() && m.eccentricity == 0 && m.sample_distance == 0) return "";
  return fmt::format(" -me {} {} {} -ma {} {} {} -mg {} -ms {}", m.extinction.r, m.extinction.g, m.extinction.b,
                     m.albedo.r, m.albedo.g, m.albedo.b, m.eccentricity, m.sample_distance);
}

std::string ambient_settings_text_impl(const IcSettings& ic) {
  return fmt::format(
      "ic -ab {} -aa {} -ar {} -ad {} -as {} -av {} {} {} -aw {} -dt {} -dc {} -dj {} -ds {} -dr {} -dp {} -st {} "
      "-lr {} -lw {}{}{}{} guards {}{}{}{}{}{} records {}",
      ic.ambient_bounces, ic.accuracy, ic.resolution, ic.divisions, ic.super_samples,
      ic.ambient_value.r, ic.ambient_value.g, ic.ambient_value.b, ic.ambient_value_weight,
      // -dr always: a file made before RoD made virtual sources had ambient rays that saw
      // lights in mirrors, which are direct light now.
      ic.direct.threshold, ic.direct.certainty, ic.direct.jitter, ic.direct.sampling, ic.relays, ic.pretest,
      ic.specular_threshold, ic.limits.max_reflections, ic.limits.min_weight,
      // What ambient rays see: written only when not rpict's default, so that the files
      // made before they were read keep their settings.
      ic.limits.sources_visible ? "" : " -dv-", ic.limits.back_faces_visible ? "" : " -bv-", medium_text(ic.medium),
      ic.guards.behind ? "b" : "-", ic.guards.neighbour_clamp ? "n" : "-",
      ic.guards.gradient_limit ? "g" : "-", ic.guards.leak ? "l" : "-", ic.guards.near_occluder ? "o" : "",
      ic.guards.occlusion_gradient ? "e0" : "",  // "c", "c0": earlier rules of the guard
      ic.records == RecordModel::ward ? "ward" : "hessian");
}

/// --ic-guards: "all", "none" or a comma list of behind, neighbour, gradient, leak, near,
/// occlusion.
Expected<CacheGuards> parse_guards(const std::string& text) {
  CacheGuards g{false, false, false, false, false, false};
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
    else if (word == "near") g.near_occluder = true;
    else if (word == "occlusion") g.occlusion_gradient = true;
    else
      return fail(ErrorCode::invalid_input,
                  "--ic-guards: \"" + word +
                      "\" is not one of all, none, behind, neighbour, gradient, leak, near, occlusion");
    start = end + 1;
  }
  return g;
}

}  // namespace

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


Expected<std::string> output_name(const std::string& pattern, int frame) {
  return has_frame_number(pattern) ? frame_output_name(pattern, frame) : Expected<std::string>(pattern);
}

Expected<void> check_outputs(const std::vector<std::string>& outputs, const RenderJob& job) {
  for (const auto& o : outputs) {
    if (job.views.size() > 1 && !has_frame_number(o))
      return fail(ErrorCode::invalid_input,
                  "-o " + o + ": several frames need a frame number in the name, e.g. out/frame_%04d.exr");
    auto name = output_name(o, job.frame_numbers.front());
    if (!name) return unexpected(name.error());
    if (auto ok = check_output_path(*name); !ok) return ok;
  }
  return {};
}

std::string ambient_settings_text(const IcSettings& ic) { return ambient_settings_text_impl(ic); }

Expected<CacheFileHeader> ambient_file_header(const SceneDescription& description,
                                              const std::vector<std::filesystem::path>& scene_files,
                                              const IcSettings& ic) {
  std::vector<std::filesystem::path> read(description.files_read.begin(), description.files_read.end());
  if (read.empty()) read = scene_files;
  auto scene_hash = hash_scene_files(read);
  if (!scene_hash) return unexpected(scene_hash.error());
  CacheFileHeader header;
  header.scene_hash = *scene_hash;
  header.description = ambient_settings_text(ic);
  header.settings_hash = hash_settings(header.description);
  return header;
}

void add_render_options(CLI::App& app, RenderOptions& o, bool output_required) {
  app.footer(rpict_options_help());
  app.add_option("scenes", o.scenes, "scene files, loaded in order as oconv reads them")->required();
  auto* out = app.add_option("-o,--output", o.outputs,
                 "output image(s): .exr (linear), .hdr (Radiance RGBE), .png/.jpg (tone-mapped); "
                 "repeatable; with several frames a printf pattern such as out/frame_%04d.exr");
  // One file per -o, so that `-o out.exr scene.rad` leaves the scene a scene.
  out->allow_extra_args(false);
  if (output_required) out->required();
  app.add_option("--method", o.method,
                 "integrator: path (unbiased reference) or ic (Radiance's split with an irradiance cache)")
      ->default_val("path");
  app.add_option("--spp", o.spp, "samples (primary rays) per pixel, 1..65536")->default_val(16);
  app.add_option("--threads", o.threads, "render threads, 0 = all cores")->default_val(0);
  app.add_option("--seed", o.seed, "random seed")->default_val(0);
  app.add_option("--frame", o.frame, "frame number of a single view (part of every sample's random sequence)")
      ->default_val(0);
  app.add_option("--view-path", o.view_path,
                 "walk-through file: one view per line in -vf syntax, each on top of the one before");
  app.add_option("--frames", o.frames_text, "frames of the view path to render: A:B, A, A: or :B (from 1)");
  app.add_flag("--ic-deterministic", o.deterministic,
               "ic: the same image for any thread count (overture pass, tile-local records)");
  app.add_option("--ic-guards", o.guards_text,
                 "ic cache guards: all, none, or a list of behind,neighbour,gradient,leak,near,occlusion")
      ->default_val("behind,leak,gradient,near,occlusion");
  app.add_option("--ic-records", o.records_text,
                 "ic records: hessian (radius where the value's second-order change reaches -aa^2, "
                 "as Radiance 5) or ward (harmonic mean distance, Ward & Heckbert gradients)")
      ->default_val("hessian");
  app.add_option("--stats", o.stats_file, "write render statistics as JSON");
  app.add_option("--exposure", o.exposure_text, "multiplier, or +N/-N stops, for .png/.jpg")->default_val("1");
  app.add_option("--tonemap", o.tonemap, "none or reinhard, for .png/.jpg")->default_val("none");
  app.add_option("--filter", o.filter_name, "pixel filter: box (1 px), gaussian, mitchell")->default_val("box");
  app.add_flag("--allow-commands", o.allow_commands,
               "run inline commands other than xform/genbox through /bin/sh, as oconv does");
  app.add_flag("-q,--quiet", o.quiet, "no warnings, no progress bar");
  add_selective_options(app, o.selective);
}

Expected<RenderJob> make_render_job(const RenderOptions& o, bool spp_given) {
  RenderJob job;
  const RpictOptions& rp = o.rp;
  job.selective = selective(o.selective);
  auto guidance = guidance_settings(o.selective, o.spp, spp_given);
  if (!guidance) return unexpected(guidance.error());
  job.guidance = *guidance;
  if (o.method != "path" && o.method != "ic")
    return fail(ErrorCode::invalid_input, "--method: \"" + o.method + "\" is not available (available: path, ic)");
  job.ic = o.method == "ic";
  if (!job.ic || reach_rays(job.guidance) == 0) {
    if (!o.selective.selective_aa.empty() && job.guidance.selective_aa != SelectiveAccuracy::off)
      logger()->warn("--selective-aa {}: no effect (it needs --method ic and --importance task, saliency or "
                     "combined; fallback also adaptive)",
                     o.selective.selective_aa);
    job.guidance.selective_aa = SelectiveAccuracy::off;  // as rendered: the stats say so too
  }
  auto guards = parse_guards(o.guards_text);
  if (!guards) return unexpected(guards.error());
  if (o.records_text != "hessian" && o.records_text != "ward")
    return fail(ErrorCode::invalid_input, "--ic-records: \"" + o.records_text + "\" is not one of hessian, ward");
  auto filter = parse_pixel_filter(o.filter_name);
  if (!filter) return unexpected(filter.error());
  auto exposure = parse_exposure(o.exposure_text);
  if (!exposure) return unexpected(exposure.error());
  job.write.exposure = *exposure;
  if (o.tonemap == "reinhard") job.write.tonemap = ToneMap::reinhard;
  else if (o.tonemap != "none")
    return fail(ErrorCode::invalid_input, "--tonemap: \"" + o.tonemap + "\" is not one of none, reinhard");
  if (!job.ic && !rp.ambient_given.empty()) {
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
  if (!o.view_path.empty()) {
    auto path_views = read_view_path(o.view_path, rp.view);
    if (!path_views) return unexpected(path_views.error());
    auto range = parse_frame_range(o.frames_text.empty() ? "1:" : o.frames_text, int(path_views->size()));
    if (!range) return unexpected(range.error());
    for (int f = range->first; f <= range->last; ++f) {
      job.views.push_back((*path_views)[std::size_t(f - 1)]);
      job.frame_numbers.push_back(f);
    }
  } else {
    if (!o.frames_text.empty()) return fail(ErrorCode::invalid_input, "--frames: needs --view-path");
    auto view = setup_view(rp.view);
    if (!view) return fail(view.error().code, "view: " + view.error().message);
    job.views.push_back(*view);
    job.frame_numbers.push_back(int(o.frame));
  }
  job.sequence = !o.view_path.empty();

  RenderSettings& settings = job.settings;
  settings.method = job.ic ? Method::ic : Method::path;
  settings.spp = o.spp;
  settings.seed = o.seed;
  settings.threads = o.threads;
  settings.filter = *filter;
  settings.pixel_jitter = float(rp.pj);
  settings.path.max_reflections = rp.lr;
  settings.path.min_weight = float(rp.lw);
  settings.path.irradiance = rp.irradiance;
  settings.path.sources_visible = rp.sources_visible;
  settings.path.back_faces_visible = rp.back_faces_visible;
  settings.deterministic = o.deterministic;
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
  is.relays = rp.dr;
  is.pretest = rp.dp;
  is.medium.extinction = Rgb(float(rp.me[0]), float(rp.me[1]), float(rp.me[2]));
  is.medium.albedo = Rgb(float(rp.ma[0]), float(rp.ma[1]), float(rp.ma[2]));
  is.medium.eccentricity = float(rp.mg);
  is.medium.sample_distance = float(rp.ms);
  is.limits = settings.path;
  is.guards = *guards;
  is.records = o.records_text == "ward" ? RecordModel::ward : RecordModel::hessian;
  job.rays_label = !o.selective.importance.empty()
      ? fmt::format("{} {}-{} rpp", o.selective.importance, job.guidance.min_rays, job.guidance.max_rays)
      : fmt::format("{} spp", o.spp);
  return job;
}

}  // namespace rod::cli
