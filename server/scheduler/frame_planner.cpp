#include "scheduler/frame_planner.h"

#include "rod/guidance/selective_render.h"
#include "rod/tiling/tiler.h"

namespace rod::server {

FramePlanner::FramePlanner(JobStore& store, std::shared_ptr<const rod::v1::JobSpec> spec,
                           farm::JobSettings settings, std::filesystem::path unpack_root)
    : m_store(store), m_spec(std::move(spec)), m_settings(std::move(settings)), m_unpack_root(std::move(unpack_root)) {}

Expected<StoredFrame> FramePlanner::plan(int index) {
  auto view = farm::frame_view(*m_spec, index);
  if (!view) return unexpected(view.error());
  const ImageSize size = farm::frame_size(m_settings, *view);
  StoredFrame frame;
  frame.index = index;
  frame.width = size.x;
  frame.height = size.y;
  if (!m_settings.selective()) {
    auto tiles = split_tiles(ScalarMap(size.x, size.y, 1.0f), m_settings.tiles, m_settings.guidance.scheme);
    if (!tiles) return unexpected(tiles.error());
    frame.tiles = std::move(*tiles);
    return frame;
  }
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
  auto maps = plan_guidance(*m_scene->scene, m_scene->description, *view, size, render, m_settings.guidance);
  if (!maps) return unexpected(maps.error());
  frame.tiles = std::move(maps->tiles);
  frame.rays = std::move(maps->rays.counts);
  return frame;
}

}  // namespace rod::server
