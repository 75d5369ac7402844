#pragma once
/// The scheduler's guidance pass: each frame's rays per pixel and its tiles of equal
/// predicted cost, made once per frame here rather than by the first worker, because the
/// tiles must exist before the first lease can be cut, and a plan made in one place is
/// stored with the job, so a restart or a late worker sees the same tiles (DESIGN.md: a
/// tile's pixels are a pure function of its inputs). Uniform jobs need no scene: their
/// cost is the pixel count. Selective jobs load the bundle's scene once per job and run
/// librod's plan_guidance (rapid estimate, saliency/task maps, rays per pixel, tiles); so
/// does a job that asked for the maps (--maps), uniform or not.
#include <filesystem>
#include <map>
#include <memory>

#include "farm/bundle.h"
#include "farm/job_settings.h"
#include "rod/guidance/selective_render.h"
#include "store/job_store.h"

namespace rod::server {

class FramePlanner {
 public:
  /// `work_dir`: its bundles/ is where a selective job's bundle is unpacked from the
  /// store's blobs; its maps/ holds guidance maps on their way into the store.
  FramePlanner(JobStore& store, std::shared_ptr<const rod::v1::JobSpec> spec, farm::JobSettings settings,
               const std::filesystem::path& work_dir);
  /// Plans frame `index`, and with --maps stores its guidance maps as blobs. Errors: the
  /// scene (selective), the view, the tiler, the disk.
  [[nodiscard]] Expected<StoredFrame> plan(int index);
  /// --importance adaptive, once the first pass is done: plan_adaptive_pass on the first
  /// pass's image, variance and cost, as render_selective plans it: the second pass's rays
  /// (frame.extra), its reach counts (frame.reach, replacing the first pass's) and its
  /// tiles, appended to frame.tiles (none when no ray is left to spend); with --maps the
  /// saliency, the importance, rpp_extra, tiles_extra and the first pass's cost are stored too.
  [[nodiscard]] Expected<void> plan_second_pass(StoredFrame& frame, const Image& first, const ScalarMap& variance,
                                                const ScalarMap& cost);

 private:
  /// Writes the maps and moves them into the store's blobs: (file name, hash), by name.
  [[nodiscard]] Expected<std::vector<StoredFile>> store_maps(const GuidanceMaps& maps, int index);
  /// The guidance pass of frame `index` (loads the scene on first use).
  [[nodiscard]] Expected<GuidanceMaps> guidance(int index, const View& view, ImageSize size);

  /// What an adaptive frame's second pass needs of its first pass's plan (the task map,
  /// the budget; the estimate is dropped), by frame index.
  static constexpr std::size_t kFirstPassesKept = 4;
  std::map<int, GuidanceMaps> m_first_pass;

  JobStore& m_store;
  std::shared_ptr<const rod::v1::JobSpec> m_spec;
  farm::JobSettings m_settings;
  std::filesystem::path m_unpack_root, m_maps_root;
  std::unique_ptr<farm::LoadedScene> m_scene;  ///< selective jobs, loaded on first use
};

}  // namespace rod::server
