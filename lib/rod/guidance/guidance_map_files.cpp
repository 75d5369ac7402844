#include "rod/guidance/guidance_map_files.h"

#include <algorithm>

#include "rod/image/image_io.h"
#include "rod/tiling/tiler.h"

namespace rod {

namespace {

/// A grey image of `map` scaled so that its maximum is 1 (for the PNG), or as it is.
Image grey(const ScalarMap& map, bool scaled) {
  float peak = 0;
  for (float v : map.values) peak = std::max(peak, v);
  const float k = scaled && peak > 0 ? 1.0f / peak : 1.0f;
  Image image(map.width, map.height);
  for (std::size_t i = 0; i < map.values.size(); ++i)
    image.rgb[3 * i] = image.rgb[3 * i + 1] = image.rgb[3 * i + 2] = map.values[i] * k;
  return image;
}

/// Each pixel's tile, numbered from 0 in the order the tiles are scheduled.
ScalarMap tile_index_map(int width, int height, const std::vector<PixelRect>& tiles) {
  ScalarMap map(width, height, -1.0f);
  for (std::size_t t = 0; t < tiles.size(); ++t)
    for (int j = std::max(0, tiles[t].y0); j < std::min(height, tiles[t].y1); ++j)
      for (int i = std::max(0, tiles[t].x0); i < std::min(width, tiles[t].x1); ++i) map.at(i, j) = float(t);
  return map;
}

Expected<void> write_map(const std::filesystem::path& dir, const std::string& name, const ScalarMap& map) {
  if (map.empty()) return {};
  if (auto ok = write_image(grey(map, false), dir / (name + ".exr"), {}); !ok) return ok;
  return write_image(grey(map, true), dir / (name + ".png"), {});
}

}  // namespace

Expected<void> write_guidance_maps(const std::filesystem::path& dir, const std::string& suffix,
                                   const GuidanceMaps& maps) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return fail(ErrorCode::io, "--maps " + dir.string() + ": cannot create folder: " + ec.message());
  if (!maps.estimate.image.empty()) {
    if (auto ok = write_image(maps.estimate.image, dir / ("estimate" + suffix + ".exr"), {}); !ok) return ok;
    WriteOptions png;
    png.tonemap = ToneMap::reinhard;
    if (auto ok = write_image(maps.estimate.image, dir / ("estimate" + suffix + ".png"), png); !ok) return ok;
  }
  for (const auto& [name, map] : {std::pair{"saliency", &maps.saliency}, std::pair{"task", &maps.task},
                                  std::pair{"importance", &maps.importance}, std::pair{"cost", &maps.cost}})
    if (auto ok = write_map(dir, name + suffix, *map); !ok) return ok;
  const ScalarMap rays = maps.rays.as_map();
  if (auto ok = write_map(dir, "rpp" + suffix, rays); !ok) return ok;
  if (!maps.tiles.empty()) {
    if (auto ok = write_image(draw_tiles(rays, maps.tiles), dir / ("tiles" + suffix + ".png"), {}); !ok) return ok;
    if (auto ok = write_image(grey(tile_index_map(rays.width, rays.height, maps.tiles), false),
                              dir / ("tiles" + suffix + ".exr"), {});
        !ok)
      return ok;
  }
  if (!maps.extra.counts.empty()) {
    const ScalarMap extra = maps.extra.as_map();
    if (auto ok = write_map(dir, "rpp_extra" + suffix, extra); !ok) return ok;
    if (!maps.extra_tiles.empty())
      if (auto ok = write_image(draw_tiles(extra, maps.extra_tiles), dir / ("tiles_extra" + suffix + ".png"), {});
          !ok)
        return ok;
  }
  return {};
}

}  // namespace rod
