#include "rod/guidance/selective_render.h"

#include <chrono>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "rod/core/log.h"

namespace rod {
namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// Tiles of equal predicted cost for `rays`, or none (the renderer's grid).
Expected<std::vector<PixelRect>> tiles_for(const RaysPerPixel& rays, const GuidanceSettings& settings) {
  if (settings.tiles <= 0) return std::vector<PixelRect>{};
  return split_tiles(rays.as_map(), settings.tiles, settings.scheme);
}

/// A map made on the estimate's grid, at the image's size. The estimate is smaller than
/// the image by an integer factor: nearest is exact on the estimate's own grid, and the
/// map is smooth (saliency: pyramid level 4) anyway.
ScalarMap to_image_size(const ScalarMap& small, ImageSize size) {
  ScalarMap map(size.x, size.y);
  for (int j = 0; j < size.y; ++j)
    for (int i = 0; i < size.x; ++i)
      map.at(i, j) = small.at(std::min(small.width - 1, i * small.width / size.x),
                              std::min(small.height - 1, j * small.height / size.y));
  return map;
}

Expected<void> check(const GuidanceSettings& s) {
  auto bad = [](const std::string& what) { return fail(ErrorCode::invalid_input, what); };
  if (s.min_rays < 0 || s.max_rays < 1 || s.min_rays > s.max_rays || s.max_rays > kMaxRaysPerPixel)
    return bad("--min-rpp/--max-rpp: " + std::to_string(s.min_rays) + "/" + std::to_string(s.max_rays) +
               ": need 0 <= min <= max, 1 <= max <= " + std::to_string(kMaxRaysPerPixel));
  if (!(s.importance.task_weight >= 0) || !(s.importance.saliency_weight >= 0) ||
      !std::isfinite(s.importance.task_weight) || !std::isfinite(s.importance.saliency_weight) ||
      s.importance.task_weight + s.importance.saliency_weight <= 0)
    return bad("--task-weight/--saliency-weight: need finite weights >= 0, not both 0");
  if (!(s.task.fovea_deg >= 0) || !std::isfinite(s.task.fovea_deg))
    return bad("--fovea-deg: " + std::to_string(s.task.fovea_deg) + ": need a finite angle >= 0");
  if (!(s.task.ppd >= 0) || !std::isfinite(s.task.ppd))
    return bad("--ppd: " + std::to_string(s.task.ppd) + ": need > 0 (or 0: from the view)");
  if (s.tiles < 0 || s.tiles > 1 << 20) return bad("--tiles: " + std::to_string(s.tiles) + " not in [0, 2^20]");
  if (s.importance.mode == ImportanceMode::task && s.task_patterns.empty())
    return bad("--importance task: no --task pattern names the task objects");
  if (s.importance.mode == ImportanceMode::adaptive) {
    if (s.adaptive_first < 1 || s.adaptive_first > kMaxRaysPerPixel)
      return bad("--adaptive-first: " + std::to_string(s.adaptive_first) + ": need 1 to " +
                 std::to_string(kMaxRaysPerPixel));
    if (!(s.adaptive_budget >= 0) || !std::isfinite(s.adaptive_budget) || s.adaptive_budget > kMaxRaysPerPixel)
      return bad("--budget-rpp: need a mean rays per pixel in [0, 65535]");
    if (s.adaptive_max < 0 || s.adaptive_max > kMaxRaysPerPixel) return bad("--adaptive-max: not in [0, 65535]");
    if (!(s.adaptive_floor >= 0 && s.adaptive_floor <= 1))
      return bad("--adaptive-floor: " + std::to_string(s.adaptive_floor) + ": need 0 to 1");
  }
  return {};
}

}  // namespace

Expected<GuidanceMaps> plan_guidance(const Scene& scene, const SceneDescription& description, const View& view,
                                     ImageSize size, const RenderSettings& render,
                                     const GuidanceSettings& settings) {
  if (auto ok = check(settings); !ok) return unexpected(ok.error());
  const auto start = std::chrono::steady_clock::now();
  GuidanceMaps maps;
  const ImportanceMode mode = settings.importance.mode;
  const bool has_task = !settings.task_patterns.empty();

  // Adaptive takes its saliency from its own first pass (plan_adaptive_pass), which has
  // every pixel and the indirect light: its estimate is shaded only for --maps.
  const bool saliency_from_estimate = uses_saliency(mode) && mode != ImportanceMode::adaptive;
  if (mode != ImportanceMode::none || has_task || settings.estimate_always) {
    EstimateSettings estimate = settings.estimate;
    estimate.ic = render.ic;
    estimate.threads = render.threads;
    estimate.shade = saliency_from_estimate || settings.estimate_always;
    estimate.objects = has_task;
    auto e = rapid_estimate(scene, view, size, estimate);
    if (!e) return unexpected(e.error());
    maps.estimate = std::move(*e);
  }

  if (saliency_from_estimate) {
    const auto s0 = std::chrono::steady_clock::now();
    maps.saliency = to_image_size(saliency_map(maps.estimate.image, settings.saliency), size);
    maps.seconds_saliency = seconds_since(s0);
  }
  if (has_task) {
    const std::vector<bool> is_task = task_objects(description, settings.task_patterns);
    TaskMapSettings task = settings.task;
    if (task.ppd <= 0) {
      auto ppd = pixels_per_degree(view, size);
      if (!ppd) return unexpected(ppd.error());
      task.ppd = *ppd;
    }
    maps.ppd = task.ppd;
    const auto mask = task_pixels(maps.estimate.object, maps.estimate.seen, is_task);
    for (std::uint8_t t : mask) maps.task_pixels += t;
    if (uses_task(mode, has_task)) maps.task = task_map(mask, size, task);
  }
  ImportanceSettings importance = settings.importance;
  if (mode == ImportanceMode::adaptive) importance.mode = has_task ? ImportanceMode::combined : ImportanceMode::saliency;
  // Adaptive, before its first pass: the task map's part only (no saliency yet).
  maps.importance = importance_map(size.x, size.y, maps.saliency, maps.task, importance);
  maps.rays = rays_per_pixel(maps.importance, settings.min_rays, settings.max_rays);
  if (mode == ImportanceMode::adaptive) {
    maps.budget = settings.adaptive_budget > 0
                      ? std::int64_t(std::llround(settings.adaptive_budget * double(size.x) * size.y))
                      : 0;  // the whole importance map's, once the saliency is known
    maps.reach = std::move(maps.rays);
    maps.rays = RaysPerPixel{size.x, size.y,
                             std::vector<std::uint16_t>(std::size_t(size.x) * size.y,
                                                        std::uint16_t(settings.adaptive_first))};
  }
  auto tiles = tiles_for(maps.rays, settings);
  if (!tiles) return unexpected(tiles.error());
  maps.tiles = std::move(*tiles);
  maps.seconds = seconds_since(start);
  return maps;
}

Expected<void> plan_adaptive_pass(GuidanceMaps& maps, const Image& first, const ScalarMap& variance,
                                  const ScalarMap& cost, const GuidanceSettings& settings) {
  const auto start = std::chrono::steady_clock::now();
  const ImageSize size{first.width, first.height};
  // The first pass at the estimate's size (the saliency's scales are set for it), each
  // pixel the mean of its block.
  const int scale = std::max(1, settings.estimate.scale);
  Image small((size.x + scale - 1) / scale, (size.y + scale - 1) / scale);
  const cv::Mat full(size.y, size.x, CV_32FC3, const_cast<float*>(first.rgb.data()));
  cv::Mat reduced(small.height, small.width, CV_32FC3, small.rgb.data());
  cv::resize(full, reduced, reduced.size(), 0, 0, cv::INTER_AREA);
  maps.saliency = to_image_size(saliency_map(small, settings.saliency), size);
  maps.seconds_saliency += seconds_since(start);

  ImportanceSettings importance = settings.importance;
  importance.mode = maps.task.empty() ? ImportanceMode::saliency : ImportanceMode::combined;
  maps.importance = importance_map(size.x, size.y, maps.saliency, maps.task, importance);
  // The second pass reaches by the whole importance; the first reached by the task's.
  maps.reach = rays_per_pixel(maps.importance, settings.min_rays, settings.max_rays);
  if (maps.budget <= 0) maps.budget = maps.reach.total();
  if (maps.budget <= maps.rays.total())
    logger()->warn("--importance adaptive: the budget ({:.3g} rays per pixel) is not above the "
                   "first pass (--adaptive-first {}): no second pass, no adaptive rays",
                   double(maps.budget) / (double(size.x) * size.y), settings.adaptive_first);
  AdaptiveSettings a;
  a.budget = maps.budget;
  a.max_rays = settings.adaptive_max > 0 ? settings.adaptive_max : 4 * settings.max_rays;
  a.importance_floor = settings.adaptive_floor;
  maps.extra = adaptive_extra_rays(first, variance, cost, maps.rays, maps.importance, a);
  const std::int64_t spent = maps.rays.total() + maps.extra.total(), pixels = std::int64_t(size.x) * size.y;
  if (maps.budget > maps.rays.total() && spent + pixels / 100 < maps.budget)
    logger()->warn("--importance adaptive: {:.3g} of the budget's {:.3g} rays per pixel spent: every pixel whose "
                   "importance and noise ask for more is at --adaptive-max ({}); a lower --budget-rpp, a higher "
                   "--adaptive-max or --adaptive-floor would spend the rest",
                   double(spent) / double(pixels), double(maps.budget) / double(pixels), a.max_rays);
  auto tiles = tiles_for(maps.extra, settings);
  if (!tiles) return unexpected(tiles.error());
  maps.extra_tiles = std::move(*tiles);
  maps.seconds += seconds_since(start);
  return {};
}

Expected<SelectiveAccuracy> parse_selective_accuracy(std::string_view text) {
  for (SelectiveAccuracy m : {SelectiveAccuracy::off, SelectiveAccuracy::fallback, SelectiveAccuracy::on})
    if (text == to_string(m)) return m;
  return fail(ErrorCode::invalid_input,
              "--selective-aa: \"" + std::string(text) + "\": expected off, fallback or on");
}

std::string_view to_string(SelectiveAccuracy mode) {
  switch (mode) {
    case SelectiveAccuracy::off: return "off";
    case SelectiveAccuracy::fallback: return "fallback";
    case SelectiveAccuracy::on: return "on";
  }
  return "off";
}

int reach_rays(const GuidanceSettings& settings) {
  if (settings.selective_aa == SelectiveAccuracy::off) return 0;
  switch (settings.importance.mode) {
    case ImportanceMode::task:
    case ImportanceMode::saliency:
    case ImportanceMode::combined: return settings.max_rays;
    case ImportanceMode::adaptive:
      return settings.selective_aa == SelectiveAccuracy::fallback ? settings.max_rays : 0;
    default: return 0;
  }
}

void set_selective_reach(RenderSettings& render, const GuidanceSettings& settings) {
  render.reach_rays = reach_rays(settings);
  render.reach_on_miss = settings.selective_aa == SelectiveAccuracy::fallback;
}

Expected<Image> render_selective(const Scene& scene, const View& view, ImageSize size,
                                 const RenderSettings& render, GuidanceMaps& maps,
                                 const GuidanceSettings& settings, SelectiveStats& stats,
                                 const ProgressCallback& progress) {
  RenderSettings first = render;
  first.rays_per_pixel = maps.rays.counts;
  set_selective_reach(first, settings);
  first.reach_counts = maps.reach.counts;
  first.tiles = maps.tiles;
  const bool adaptive = settings.importance.mode == ImportanceMode::adaptive;
  ScalarMap variance, cost;
  if (adaptive) {
    variance = ScalarMap(size.x, size.y);
    cost = ScalarMap(size.x, size.y);
    first.variance = &variance;
    first.cost = &cost;
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto image = render_image(scene, view, size, first, stats.render, progress);
  if (!image || !adaptive) return image;
  stats.seconds_first = seconds_since(t0);

  if (auto ok = plan_adaptive_pass(maps, *image, variance, cost, settings); !ok) return unexpected(ok.error());
  if (settings.estimate_always) maps.cost = std::move(cost);  // --maps
  RenderSettings second = render;
  second.rays_per_pixel = maps.extra.counts;
  second.first_sample = maps.rays.counts;
  set_selective_reach(second, settings);
  second.reach_counts = maps.reach.counts;
  second.tiles = maps.extra_tiles;
  const auto t1 = std::chrono::steady_clock::now();
  auto more = render_image(scene, view, size, second, stats.render, progress);
  if (!more) return unexpected(more.error());
  stats.seconds_second = seconds_since(t1);
  merge_passes(*image, *more, maps.rays.counts, maps.extra.counts);
  return image;
}

void merge_passes(Image& first, const Image& second, std::span<const std::uint16_t> first_rays,
                  std::span<const std::uint16_t> second_rays) {
  for (std::size_t p = 0; p < first.pixel_count(); ++p) {
    const float n1 = first_rays[p], n2 = second_rays[p];
    if (n1 + n2 <= 0) continue;
    for (int c = 0; c < 3; ++c)
      first.rgb[3 * p + c] = (first.rgb[3 * p + c] * n1 + second.rgb[3 * p + c] * n2) / (n1 + n2);
  }
}

}  // namespace rod
