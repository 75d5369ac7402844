#include "farm/job_settings.h"

#include <algorithm>
#include <cmath>
#include <string_view>
#include <unordered_set>

#include <fmt/format.h>

#include "farm/sha256.h"

namespace rod::farm {
namespace {

namespace v1 = rod::v1;

/// `name: value not in [lo, hi]` unless lo <= value <= hi (NaN is never in range).
template <typename T>
Expected<void> in_range(std::string_view name, T value, T lo, T hi) {
  if (value >= lo && value <= hi) return {};
  return fail(ErrorCode::invalid_input, fmt::format("{}: {} not in [{}, {}]", name, value, lo, hi));
}

#define ROD_TRY(expr)                                  \
  do {                                                 \
    if (auto ok_ = (expr); !ok_) return unexpected(ok_.error()); \
  } while (0)

}  // namespace

Expected<JobSettings> settings_from_proto(const v1::RenderSettings& m) {
  JobSettings s;
  RenderSettings& r = s.render;
  switch (m.method()) {
    case v1::METHOD_PATH: r.method = Method::path; break;
    case v1::METHOD_IC: r.method = Method::ic; break;
    default:
      return fail(ErrorCode::invalid_input,
                  fmt::format("settings.method: {} is not METHOD_PATH or METHOD_IC", int(m.method())));
  }
  ROD_TRY(in_range("settings.spp", m.spp(), 1u, 65536u));
  r.spp = int(m.spp());
  r.seed = m.seed();
  ROD_TRY(in_range("settings.x_max", m.x_max(), 1u, 16384u));
  ROD_TRY(in_range("settings.y_max", m.y_max(), 1u, 16384u));
  s.x_max = int(m.x_max());
  s.y_max = int(m.y_max());
  ROD_TRY(in_range("settings.pixel_aspect", m.pixel_aspect(), 0.0, 1e3));
  s.pixel_aspect = m.pixel_aspect();
  ROD_TRY(in_range("settings.max_reflections", m.max_reflections(), -1000, 1000));
  r.path.max_reflections = m.has_max_reflections() ? m.max_reflections() : 7;
  ROD_TRY(in_range("settings.min_weight", m.min_weight(), 0.0f, 1.0f));
  r.path.min_weight = m.min_weight();
  r.path.irradiance = m.irradiance();
  r.path.sources_visible = !m.sources_hidden();
  r.path.back_faces_visible = !m.back_faces_hidden();
  ROD_TRY(in_range("settings.pixel_jitter", m.pixel_jitter(), 0.0f, 1.0f));
  r.pixel_jitter = m.has_pixel_jitter() ? m.pixel_jitter() : 1.0f;
  switch (m.filter()) {
    case v1::PIXEL_FILTER_UNSPECIFIED:
    case v1::PIXEL_FILTER_BOX: r.filter = PixelFilter::box; break;
    case v1::PIXEL_FILTER_GAUSSIAN: r.filter = PixelFilter::gaussian; break;
    case v1::PIXEL_FILTER_MITCHELL: r.filter = PixelFilter::mitchell; break;
    default: return fail(ErrorCode::invalid_input, fmt::format("settings.filter: {} is not a filter", int(m.filter())));
  }

  const v1::IcSettings& a = m.ic();
  IcSettings& ic = r.ic;
  ROD_TRY(in_range("settings.ic.ambient_bounces", a.ambient_bounces(), 0u, 64u));
  ROD_TRY(in_range("settings.ic.accuracy", a.accuracy(), 0.0f, 1.0f));
  ROD_TRY(in_range("settings.ic.resolution", a.resolution(), 0u, 1'000'000u));
  ROD_TRY(in_range("settings.ic.divisions", a.divisions(), 1u, 1'000'000u));
  ROD_TRY(in_range("settings.ic.super_samples", a.super_samples(), 0u, 1'000'000u));
  ROD_TRY(in_range("settings.ic.ambient_value_weight", a.ambient_value_weight(), 0u, 1'000'000u));
  ROD_TRY(in_range("settings.ic.direct_threshold", a.direct_threshold(), 0.0f, 1.0f));
  ROD_TRY(in_range("settings.ic.direct_certainty", a.direct_certainty(), 0.0f, 1.0f));
  ROD_TRY(in_range("settings.ic.direct_jitter", a.direct_jitter(), 0.0f, 1.0f));
  ROD_TRY(in_range("settings.ic.direct_sampling", a.direct_sampling(), 0.0f, 1e6f));
  ROD_TRY(in_range("settings.ic.specular_threshold", a.specular_threshold(), 0.0f, 1.0f));
  ROD_TRY(in_range("settings.ic.direct_relays", a.direct_relays(), 0u, std::uint32_t(kMaxRelays)));
  ROD_TRY(in_range("settings.ic.direct_pretest", a.direct_pretest(), 0u, 1u << 20));
  // A colour: none (black) or exactly 3 values in [0, hi].
  const auto colour = [](const char* name, const auto& values, float hi, Rgb& out) -> Expected<void> {
    if (values.size() != 0 && values.size() != 3)
      return fail(ErrorCode::invalid_input,
                  fmt::format("settings.ic.{}: {} values, expected none or 3", name, values.size()));
    for (int k = 0; k < values.size(); ++k)
      ROD_TRY(in_range(fmt::format("settings.ic.{}[{}]", name, k), values.Get(k), 0.0f, hi));
    if (values.size() == 3) out = Rgb(values.Get(0), values.Get(1), values.Get(2));
    return {};
  };
  ROD_TRY(colour("ambient_value", a.ambient_value(), 1e9f, ic.ambient_value));
  ROD_TRY(colour("medium_extinction", a.medium_extinction(), 1e30f, ic.medium.extinction));
  ROD_TRY(colour("medium_albedo", a.medium_albedo(), 1.0f, ic.medium.albedo));
  ROD_TRY(in_range("settings.ic.medium_eccentricity", a.medium_eccentricity(), -1.0f, 1.0f));
  ROD_TRY(in_range("settings.ic.medium_sample_distance", a.medium_sample_distance(), 0.0f, 1e30f));
  ic.medium.eccentricity = a.medium_eccentricity();
  ic.medium.sample_distance = a.medium_sample_distance();
  ic.ambient_bounces = int(a.ambient_bounces());
  ic.accuracy = a.accuracy();
  ic.resolution = int(a.resolution());
  ic.divisions = int(a.divisions());
  ic.super_samples = int(a.super_samples());
  ic.ambient_value_weight = int(a.ambient_value_weight());
  ic.direct = DirectSettings{a.direct_threshold(), a.direct_certainty(), a.direct_jitter(), a.direct_sampling()};
  ic.specular_threshold = a.specular_threshold();
  ic.relays = a.has_direct_relays() ? int(a.direct_relays()) : 1;
  ic.pretest = a.has_direct_pretest() ? int(a.direct_pretest()) : 512;
  ic.limits = r.path;
  ic.guards = CacheGuards{a.guard_behind(), a.guard_neighbour(), a.guard_gradient(), a.guard_leak(), a.guard_near(),
                          a.guard_occlusion()};
  ic.records = a.ward_records() ? RecordModel::ward : RecordModel::hessian;

  const v1::GuidanceSettings& g = m.guidance();
  GuidanceSettings& gs = s.guidance;
  switch (g.importance()) {
    case v1::IMPORTANCE_UNSPECIFIED:
    case v1::IMPORTANCE_NONE: gs.importance.mode = ImportanceMode::none; break;
    case v1::IMPORTANCE_SALIENCY: gs.importance.mode = ImportanceMode::saliency; break;
    case v1::IMPORTANCE_TASK: gs.importance.mode = ImportanceMode::task; break;
    case v1::IMPORTANCE_COMBINED: gs.importance.mode = ImportanceMode::combined; break;
    case v1::IMPORTANCE_ADAPTIVE: gs.importance.mode = ImportanceMode::adaptive; break;
    default:
      return fail(ErrorCode::invalid_input,
                  fmt::format("settings.guidance.importance: {} is not an importance mode", int(g.importance())));
  }
  gs.estimate_always = g.write_maps();
  if (s.selective() || gs.estimate_always) {
    ROD_TRY(in_range("settings.guidance.fovea_deg", g.fovea_deg(), 1e-6, 180.0));
    ROD_TRY(in_range("settings.guidance.pixels_per_degree", g.pixels_per_degree(), 0.0, 1e6));
    ROD_TRY(in_range("settings.guidance.task_weight", g.task_weight(), 0.0f, 1e6f));
    ROD_TRY(in_range("settings.guidance.saliency_weight", g.saliency_weight(), 0.0f, 1e6f));
    ROD_TRY(in_range("settings.guidance.estimate_scale", g.estimate_scale(), 1u, 16u));
    if (g.task_patterns_size() > 1000)
      return fail(ErrorCode::limit_exceeded, "settings.guidance.task_patterns: more than 1000 patterns");
    for (int k = 0; k < g.task_patterns_size(); ++k)
      if (g.task_patterns(k).empty() || g.task_patterns(k).size() > 256)
        return fail(ErrorCode::invalid_input,
                    fmt::format("settings.guidance.task_patterns[{}]: empty or longer than 256 bytes", k));
    gs.task.fovea_deg = g.fovea_deg();
    gs.task.ppd = g.pixels_per_degree();
    gs.importance.task_weight = g.task_weight();
    gs.importance.saliency_weight = g.saliency_weight();
    gs.estimate.scale = int(g.estimate_scale());
    gs.task_patterns.assign(g.task_patterns().begin(), g.task_patterns().end());
  }
  if (s.selective()) {
    ROD_TRY(in_range("settings.guidance.min_rays", g.min_rays(), 1u, unsigned(kMaxRaysPerPixel)));
    ROD_TRY(in_range("settings.guidance.max_rays", g.max_rays(), g.min_rays(), unsigned(kMaxRaysPerPixel)));
    gs.min_rays = int(g.min_rays());
    gs.max_rays = int(g.max_rays());
    switch (g.selective_accuracy()) {
      case v1::SELECTIVE_ACCURACY_UNSPECIFIED:  // as protocol 3 read it: a job stored then resumes as it began
        gs.selective_aa = g.selective_accuracy_on() ? SelectiveAccuracy::on : SelectiveAccuracy::off;
        break;
      case v1::SELECTIVE_ACCURACY_FALLBACK: gs.selective_aa = SelectiveAccuracy::fallback; break;
      case v1::SELECTIVE_ACCURACY_ON: gs.selective_aa = SelectiveAccuracy::on; break;
      case v1::SELECTIVE_ACCURACY_OFF: gs.selective_aa = SelectiveAccuracy::off; break;
      default:
        return fail(ErrorCode::invalid_input,
                    fmt::format("settings.guidance.selective_accuracy: {} is not a --selective-aa mode",
                                int(g.selective_accuracy())));
    }
    if (gs.importance.mode == ImportanceMode::adaptive) {
      ROD_TRY(in_range("settings.guidance.adaptive_first_rays", g.adaptive_first_rays(), 1u,
                       unsigned(kMaxRaysPerPixel)));
      ROD_TRY(in_range("settings.guidance.adaptive_budget", g.adaptive_budget(), 0.0, double(kMaxRaysPerPixel)));
      ROD_TRY(in_range("settings.guidance.adaptive_max_rays", g.adaptive_max_rays(), 0u, unsigned(kMaxRaysPerPixel)));
      ROD_TRY(in_range("settings.guidance.adaptive_floor", g.adaptive_floor(), 0.0f, 1.0f));
      gs.adaptive_first = int(g.adaptive_first_rays());
      gs.adaptive_budget = g.adaptive_budget();
      gs.adaptive_max = int(g.adaptive_max_rays());
      gs.adaptive_floor = g.adaptive_floor();
    }
  } else {
    if (r.spp > kMaxRaysPerPixel)
      return fail(ErrorCode::invalid_input, fmt::format("settings.spp: {} not in [1, {}] on the farm",
                                                        r.spp, kMaxRaysPerPixel));
    gs.min_rays = gs.max_rays = r.spp;
  }
  ROD_TRY(in_range("settings.tiles", m.tiles(), 0u, 65536u));
  s.tiles = m.tiles() == 0 ? 64 : int(m.tiles());
  switch (m.tiling()) {
    case v1::TILE_SCHEME_UNSPECIFIED:
    case v1::TILE_SCHEME_KD: gs.scheme = TileScheme::kd; break;
    case v1::TILE_SCHEME_STRIPS: gs.scheme = TileScheme::strips; break;
    default: return fail(ErrorCode::invalid_input, fmt::format("settings.tiling: {} is not a scheme", int(m.tiling())));
  }
  gs.tiles = s.tiles;
  ROD_TRY(in_range("settings.exposure", m.exposure(), 0.0f, 1e9f));
  s.exposure = m.exposure() == 0 ? 1.0f : m.exposure();
  s.reinhard = m.reinhard();
  return s;
}

v1::RenderSettings settings_to_proto(const JobSettings& s) {
  v1::RenderSettings m;
  const RenderSettings& r = s.render;
  m.set_method(r.method == Method::ic ? v1::METHOD_IC : v1::METHOD_PATH);
  m.set_spp(std::uint32_t(r.spp));
  m.set_seed(r.seed);
  m.set_x_max(std::uint32_t(s.x_max));
  m.set_y_max(std::uint32_t(s.y_max));
  m.set_pixel_aspect(s.pixel_aspect);
  m.set_max_reflections(std::clamp(r.path.max_reflections, -1000, 1000));
  m.set_min_weight(r.path.min_weight);
  m.set_irradiance(r.path.irradiance);
  m.set_sources_hidden(!r.path.sources_visible);
  m.set_back_faces_hidden(!r.path.back_faces_visible);
  m.set_pixel_jitter(r.pixel_jitter);
  m.set_filter(r.filter == PixelFilter::gaussian   ? v1::PIXEL_FILTER_GAUSSIAN
               : r.filter == PixelFilter::mitchell ? v1::PIXEL_FILTER_MITCHELL
                                                   : v1::PIXEL_FILTER_BOX);
  const IcSettings& ic = r.ic;
  v1::IcSettings* a = m.mutable_ic();
  a->set_ambient_bounces(std::uint32_t(ic.ambient_bounces));
  a->set_accuracy(ic.accuracy);
  a->set_resolution(std::uint32_t(ic.resolution));
  a->set_divisions(std::uint32_t(ic.divisions));
  a->set_super_samples(std::uint32_t(ic.super_samples));
  const auto colour = [](const Rgb& c, auto* values) {
    if (c.is_black()) return;
    for (const float v : {c.r, c.g, c.b}) values->Add(v);
  };
  colour(ic.ambient_value, a->mutable_ambient_value());
  colour(ic.medium.extinction, a->mutable_medium_extinction());
  colour(ic.medium.albedo, a->mutable_medium_albedo());
  a->set_medium_eccentricity(ic.medium.eccentricity);
  a->set_medium_sample_distance(ic.medium.sample_distance);
  a->set_ambient_value_weight(std::uint32_t(ic.ambient_value_weight));
  a->set_direct_threshold(ic.direct.threshold);
  a->set_direct_certainty(ic.direct.certainty);
  a->set_direct_jitter(ic.direct.jitter);
  a->set_direct_sampling(ic.direct.sampling);
  a->set_direct_relays(std::uint32_t(std::clamp(ic.relays, 0, kMaxRelays)));
  a->set_direct_pretest(std::uint32_t(std::clamp(ic.pretest, 0, 1 << 20)));
  a->set_specular_threshold(ic.specular_threshold);
  a->set_guard_behind(ic.guards.behind);
  a->set_guard_neighbour(ic.guards.neighbour_clamp);
  a->set_guard_gradient(ic.guards.gradient_limit);
  a->set_guard_leak(ic.guards.leak);
  a->set_guard_near(ic.guards.near_occluder);
  a->set_guard_occlusion(ic.guards.occlusion_gradient);
  a->set_ward_records(ic.records == RecordModel::ward);
  const GuidanceSettings& gs = s.guidance;
  v1::GuidanceSettings* g = m.mutable_guidance();
  switch (gs.importance.mode) {
    case ImportanceMode::saliency: g->set_importance(v1::IMPORTANCE_SALIENCY); break;
    case ImportanceMode::task: g->set_importance(v1::IMPORTANCE_TASK); break;
    case ImportanceMode::combined: g->set_importance(v1::IMPORTANCE_COMBINED); break;
    case ImportanceMode::adaptive: g->set_importance(v1::IMPORTANCE_ADAPTIVE); break;
    default: g->set_importance(v1::IMPORTANCE_NONE); break;
  }
  for (const auto& p : gs.task_patterns) g->add_task_patterns(p);
  g->set_fovea_deg(gs.task.fovea_deg);
  g->set_pixels_per_degree(gs.task.ppd);
  g->set_task_weight(gs.importance.task_weight);
  g->set_saliency_weight(gs.importance.saliency_weight);
  g->set_min_rays(std::uint32_t(gs.min_rays));
  g->set_max_rays(std::uint32_t(gs.max_rays));
  g->set_estimate_scale(std::uint32_t(gs.estimate.scale));
  g->set_write_maps(gs.estimate_always);
  g->set_adaptive_first_rays(std::uint32_t(gs.adaptive_first));
  g->set_adaptive_budget(gs.adaptive_budget);
  g->set_adaptive_max_rays(std::uint32_t(gs.adaptive_max));
  g->set_adaptive_floor(gs.adaptive_floor);
  switch (gs.selective_aa) {
    case SelectiveAccuracy::off: g->set_selective_accuracy(v1::SELECTIVE_ACCURACY_OFF); break;
    case SelectiveAccuracy::fallback: g->set_selective_accuracy(v1::SELECTIVE_ACCURACY_FALLBACK); break;
    case SelectiveAccuracy::on: g->set_selective_accuracy(v1::SELECTIVE_ACCURACY_ON); break;
  }
  m.set_tiles(std::uint32_t(s.tiles));
  m.set_tiling(gs.scheme == TileScheme::strips ? v1::TILE_SCHEME_STRIPS : v1::TILE_SCHEME_KD);
  m.set_exposure(s.exposure);
  m.set_reinhard(s.reinhard);
  return m;
}

Expected<View> frame_view(const v1::JobSpec& spec, int index) {
  const std::string name = fmt::format("frames[{}].view", index);
  if (index < 0 || index >= spec.frames_size()) return fail(ErrorCode::invalid_input, name + ": no such frame");
  const std::string& line = spec.frames(index).view();
  if (line.size() > 4096) return fail(ErrorCode::limit_exceeded, name + ": longer than 4096 bytes");
  View view;
  if (auto ok = apply_view_line(line, view); !ok) return fail(ok.error().code, name + ": " + ok.error().message);
  auto set = setup_view(view);
  if (!set) return fail(set.error().code, name + ": " + set.error().message);
  return set;
}

bool safe_bundle_path(std::string_view path) {
  if (path.empty() || path.size() > 1024 || path.front() == '/') return false;
  std::size_t start = 0;
  while (start <= path.size()) {
    const std::size_t end = std::min(path.find('/', start), path.size());
    const std::string_view part = path.substr(start, end - start);
    if (part.empty() || part == "." || part == "..") return false;
    start = end + 1;
  }
  for (char c : path)
    if (c == '\\' || c == '\0') return false;
  return true;
}

v1::CacheMode effective_cache_mode(const v1::JobSpec& spec) {
  if (spec.cache_mode() != v1::CACHE_MODE_UNSPECIFIED) return spec.cache_mode();
  return spec.settings().method() == v1::METHOD_IC ? v1::CACHE_MODE_CENTRALISED : v1::CACHE_MODE_NONE;
}

ImageSize frame_size(const JobSettings& s, const View& view) {
  return image_size(view, s.x_max, s.y_max, s.pixel_aspect);
}

Expected<JobSettings> check_job_spec(const v1::JobSpec& spec, const JobLimits& limits) {
  if (spec.name().size() > 200) return fail(ErrorCode::invalid_input, "name: longer than 200 bytes");
  auto settings = settings_from_proto(spec.settings());
  if (!settings) return settings;
  const auto& files = spec.bundle().files();
  if (files.empty()) return fail(ErrorCode::invalid_input, "bundle.files: empty (a job needs its scene files)");
  if (files.size() > limits.max_bundle_files)
    return fail(ErrorCode::limit_exceeded,
                fmt::format("bundle.files: {} files, the limit is {}", files.size(), limits.max_bundle_files));
  std::uint64_t bytes = 0;
  std::unordered_set<std::string_view> paths;  // a set: 10,000 paths, not 50 million compares
  for (int k = 0; k < files.size(); ++k) {
    const auto& f = files[k];
    if (!safe_bundle_path(f.path()))
      return fail(ErrorCode::invalid_input,
                  fmt::format("bundle.files[{}].path: \"{}\" is not a relative path inside the bundle", k, f.path()));
    if (!valid_sha256(f.sha256()))
      return fail(ErrorCode::invalid_input, fmt::format("bundle.files[{}].sha256: not 64 lower-case hex digits", k));
    bytes += f.size();
    if (!paths.insert(f.path()).second)
      return fail(ErrorCode::invalid_input, fmt::format("bundle.files[{}].path: \"{}\" appears twice", k, f.path()));
  }
  if (bytes > limits.max_bundle_bytes)
    return fail(ErrorCode::limit_exceeded,
                fmt::format("bundle.files: {} bytes, the limit is {}", bytes, limits.max_bundle_bytes));
  if (spec.bundle().scene_files().empty())
    return fail(ErrorCode::invalid_input, "bundle.scene_files: empty (which files are the scene?)");
  if (spec.bundle().scene_files_size() > limits.max_bundle_files)
    return fail(ErrorCode::limit_exceeded, fmt::format("bundle.scene_files: {} files, the limit is {}",
                                                       spec.bundle().scene_files_size(), limits.max_bundle_files));
  for (int k = 0; k < spec.bundle().scene_files_size(); ++k) {
    const std::string& s = spec.bundle().scene_files(k);
    if (!paths.count(s))
      return fail(ErrorCode::invalid_input,
                  fmt::format("bundle.scene_files[{}]: \"{}\" is not one of bundle.files", k, s));
  }
  if (spec.frames().empty()) return fail(ErrorCode::invalid_input, "frames: empty (a job renders at least one frame)");
  if (spec.frames_size() > limits.max_frames)
    return fail(ErrorCode::limit_exceeded,
                fmt::format("frames: {} frames, the limit is {}", spec.frames_size(), limits.max_frames));
  for (int k = 0; k < spec.frames_size(); ++k) {
    if (spec.frames(k).number() < 0)
      return fail(ErrorCode::invalid_input, fmt::format("frames[{}].number: {} < 0", k, spec.frames(k).number()));
    auto view = frame_view(spec, k);
    if (!view) return unexpected(view.error());
    const ImageSize size = frame_size(*settings, *view);
    if (std::int64_t(size.x) * size.y > limits.max_pixels)
      return fail(ErrorCode::limit_exceeded,
                  fmt::format("frames[{}]: {}x{} pixels, the limit is {}", k, size.x, size.y, limits.max_pixels));
    if (settings->tiles > std::int64_t(size.x) * size.y)
      return fail(ErrorCode::invalid_input,
                  fmt::format("settings.tiles: {} tiles for {}x{} pixels", settings->tiles, size.x, size.y));
  }
  switch (spec.cache_mode()) {
    case v1::CACHE_MODE_UNSPECIFIED:
    case v1::CACHE_MODE_NONE:
    case v1::CACHE_MODE_CENTRALISED:
    case v1::CACHE_MODE_DISTRIBUTED: break;
    default: return fail(ErrorCode::invalid_input, fmt::format("cache_mode: {} is not a mode", int(spec.cache_mode())));
  }
  if (spec.ic_buffer() > 65536)
    return fail(ErrorCode::invalid_input, fmt::format("ic_buffer: {} not in [0, 65536]", spec.ic_buffer()));
  if (spec.has_cache_seed()) {
    const v1::BundleFile& seed = spec.cache_seed();
    if (settings->render.method != Method::ic)
      return fail(ErrorCode::invalid_input, "cache_seed: a cache file is for --method ic only");
    if (!valid_sha256(seed.sha256()))
      return fail(ErrorCode::invalid_input, "cache_seed.sha256: not 64 lower-case hex digits");
    if (seed.path().size() > 1024) return fail(ErrorCode::invalid_input, "cache_seed.path: longer than 1024 bytes");
  }
  return settings;
}

}  // namespace rod::farm
