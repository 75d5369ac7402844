#include "scheduler/frame_planner.h"

#include <unistd.h>

#include <algorithm>

#include <fmt/format.h>

#include "farm/sha256.h"
#include "rod/guidance/guidance_map_files.h"
#include "rod/guidance/selective_render.h"
#include "rod/tiling/tiler.h"

namespace rod::server {

FramePlanner::FramePlanner(JobStore& store, std::shared_ptr<const rod::v1::JobSpec> spec,
                           farm::JobSettings settings, const std::filesystem::path& work_dir)
    : m_store(store),
      m_spec(std::move(spec)),
      m_settings(std::move(settings)),
      m_unpack_root(work_dir / "bundles"),
      m_maps_root(work_dir / "maps") {}

Expected<StoredFrame> FramePlanner::plan(int index) {
  auto view = farm::frame_view(*m_spec, index);
  if (!view) return unexpected(view.error());
  const ImageSize size = farm::frame_size(m_settings, *view);
  StoredFrame frame;
  frame.index = index;
  frame.width = size.x;
  frame.height = size.y;
  const bool write_maps = m_settings.guidance.estimate_always;
  if (!m_settings.selective()) {
    auto tiles = split_tiles(ScalarMap(size.x, size.y, 1.0f), m_settings.tiles, m_settings.guidance.scheme);
    if (!tiles) return unexpected(tiles.error());
    frame.tiles = std::move(*tiles);
    if (!write_maps) return frame;
  }
  auto maps = guidance(index, *view, size);
  if (!maps) return unexpected(maps.error());
  if (!m_settings.selective()) maps->tiles = frame.tiles;  // the uniform split, as rendered
  const bool adaptive = m_settings.guidance.importance.mode == ImportanceMode::adaptive;
  if (write_maps) {
    // Adaptive's importance so far is the task map's part: its whole map (and the
    // saliency) is written with the second pass's, as rod render writes only that one.
    ScalarMap importance;
    if (adaptive) std::swap(importance, maps->importance);
    auto files = store_maps(*maps, index);
    if (adaptive) std::swap(importance, maps->importance);
    if (!files) return unexpected(files.error());
    frame.maps = std::move(*files);
  }
  if (m_settings.selective()) {
    frame.tiles = std::move(maps->tiles);
    frame.rays = std::move(maps->rays.counts);
  }
  if (adaptive) {
    frame.first_tiles = int(frame.tiles.size());
    frame.reach = maps->reach.counts;
    // The second pass needs the task map and the budget: kept for the first few frames
    // not yet second-planned (planning runs ahead in frame order, second passes come in
    // about the same order), made again for the others.
    if (m_first_pass.size() < kFirstPassesKept) {
      maps->estimate = {};
      m_first_pass[index] = std::move(*maps);
    }
  }
  return frame;
}

Expected<GuidanceMaps> FramePlanner::guidance(int index, const View& view, ImageSize size) {
  if (!m_scene) {
    auto dir = farm::unpack_bundle(m_spec->bundle(), m_unpack_root, [this](const std::string& sha)
                                   -> Expected<std::filesystem::path> { return m_store.blob_path(sha); });
    if (!dir) return unexpected(dir.error());
    auto loaded = farm::load_bundle_scene(m_spec->bundle(), *dir);
    if (!loaded) return unexpected(loaded.error());
    m_scene = std::make_unique<farm::LoadedScene>(std::move(*loaded));
  }
  RenderSettings render = m_settings.render;
  render.frame = std::uint32_t(std::max(0, m_spec->frames(index).number()));
  render.threads = 1;  // the scheduler's own core; the workers have the rest
  // The estimate never reads the cache (direct light only), so no cache is needed here.
  return plan_guidance(*m_scene->scene, m_scene->description, view, size, render, m_settings.guidance);
}

Expected<void> FramePlanner::plan_second_pass(StoredFrame& frame, const Image& first, const ScalarMap& variance,
                                              const ScalarMap& cost) {
  auto kept = m_first_pass.find(frame.index);
  if (kept == m_first_pass.end()) {  // planned by an earlier run, or long ago: the same maps again
    auto view = farm::frame_view(*m_spec, frame.index);
    if (!view) return unexpected(view.error());
    auto maps = guidance(frame.index, *view, ImageSize{frame.width, frame.height});
    if (!maps) return unexpected(maps.error());
    maps->estimate = {};
    kept = m_first_pass.emplace(frame.index, std::move(*maps)).first;
  }
  GuidanceMaps maps = std::move(kept->second);
  m_first_pass.erase(kept);
  maps.rays = RaysPerPixel{frame.width, frame.height, frame.rays};  // as the first pass rendered
  // As render_selective plans it: the saliency of the first pass, the whole importance,
  // the second pass's reach, rays and tiles.
  if (auto ok = plan_adaptive_pass(maps, first, variance, cost, m_settings.guidance); !ok) return ok;
  if (m_settings.guidance.estimate_always) {  // --maps: what rod render writes after its passes
    GuidanceMaps second;
    second.saliency = std::move(maps.saliency);
    second.importance = std::move(maps.importance);
    second.extra = maps.extra;
    second.extra_tiles = maps.extra_tiles;
    second.cost = cost;
    auto files = store_maps(second, frame.index);
    if (!files) return unexpected(files.error());
    frame.maps.insert(frame.maps.end(), files->begin(), files->end());
  }
  // No ray left to spend: no second-pass tiles (their pixels would all stay as they are).
  if (maps.extra.total() > 0) frame.tiles.insert(frame.tiles.end(), maps.extra_tiles.begin(), maps.extra_tiles.end());
  frame.extra = std::move(maps.extra.counts);
  frame.reach = std::move(maps.reach.counts);
  return {};
}

Expected<std::vector<StoredFile>> FramePlanner::store_maps(const GuidanceMaps& maps, int index) {
  namespace fs = std::filesystem;
  const fs::path dir = m_maps_root / fmt::format("{}-{}", ::getpid(), index);
  std::error_code ec;
  fs::remove_all(dir, ec);  // from an attempt that failed half-way (Scheduler::open clears the rest)
  struct Remove {
    fs::path dir;
    ~Remove() {
      std::error_code ignored;
      fs::remove_all(dir, ignored);
    }
  } remove{dir};
  if (auto ok = write_guidance_maps(dir, "", maps); !ok) return unexpected(ok.error());
  std::vector<StoredFile> files;
  for (const auto& entry : fs::directory_iterator(dir, ec)) files.push_back({entry.path().filename().string(), ""});
  if (ec) return fail(ErrorCode::io, dir.string() + ": " + ec.message());
  std::sort(files.begin(), files.end(), [](const StoredFile& a, const StoredFile& b) { return a.name < b.name; });
  for (StoredFile& f : files) {
    auto sha = farm::sha256_file(dir / f.name);
    if (!sha) return unexpected(sha.error());
    if (auto adopted = m_store.adopt_blob(*sha, dir / f.name); !adopted) return unexpected(adopted.error());
    f.sha256 = *sha;
  }
  return files;
}

}  // namespace rod::server
