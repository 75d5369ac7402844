#pragma once
/// A farm job's settings as librod takes them, and their rod.v1 messages. The scheduler,
/// the workers and the client convert through here, so a job means the same everywhere.
/// Every field from outside is checked: an error names the field and its range, as in
/// `settings.spp: 0 not in [1, 65536]`.
#include <cstdint>
#include <string>
#include <string_view>

#include "rod/core/expected.h"
#include "rod/guidance/selective_render.h"
#include "rod/render/renderer.h"
#include "rod/view/view.h"
#include "rod/v1/render_service.pb.h"
#include "rod/v1/settings.pb.h"

namespace rod::farm {

/// What every frame of a job shares.
struct JobSettings {
  /// method, spp, seed, path (-lr -lw), ic, filter, pixel_jitter; threads, cache, tiles
  /// and rays are the worker's to fill in.
  RenderSettings render;
  /// Without importance (mode none) every pixel gets spp rays: min_rays = max_rays = spp.
  GuidanceSettings guidance;
  int x_max = 512, y_max = 512;  ///< rpict -x -y
  double pixel_aspect = 1;       ///< rpict -pa
  int tiles = 64;                ///< tiles per frame
  float exposure = 1;            ///< PNG preview
  bool reinhard = false;         ///< PNG preview tone mapping
  /// True when the rays per pixel come from a guidance pass (importance other than none).
  bool selective() const { return guidance.importance.mode != ImportanceMode::none; }
};

/// Limits on what one job may ask of the farm.
struct JobLimits {
  int max_frames = 100'000;
  std::int64_t max_pixels = 64ll << 20;  ///< per frame
  int max_bundle_files = 10'000;
  std::uint64_t max_bundle_bytes = 4ull << 30;
};

[[nodiscard]] Expected<JobSettings> settings_from_proto(const rod::v1::RenderSettings& message);
rod::v1::RenderSettings settings_to_proto(const JobSettings& settings);

/// Frame `index`'s view: its -vf line on top of Radiance's default view, set up.
/// Error names `frames[index].view`.
[[nodiscard]] Expected<View> frame_view(const rod::v1::JobSpec& spec, int index);

/// Checks a whole job (settings, frames, bundle paths and sizes, cache mode) before it is
/// stored. Errors: invalid_input / limit_exceeded naming the field.
[[nodiscard]] Expected<JobSettings> check_job_spec(const rod::v1::JobSpec& spec, const JobLimits& limits = {});

/// A bundle path is relative, '/'-separated, without empty, "." or ".." parts, without
/// '\\' or NUL, at most 1024 bytes: it cannot name anything outside the bundle.
[[nodiscard]] bool safe_bundle_path(std::string_view path);

/// The cache mode a job runs with (UNSPECIFIED: centralised for ic, none for path).
rod::v1::CacheMode effective_cache_mode(const rod::v1::JobSpec& spec);

/// The frame's pixel size from the settings and view, as rpict sizes it.
ImageSize frame_size(const JobSettings& settings, const View& view);

}  // namespace rod::farm
