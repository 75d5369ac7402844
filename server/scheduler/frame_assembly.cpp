#include "scheduler/frame_assembly.h"

#include <unistd.h>

#include <atomic>
#include <cstring>
#include <span>

#include <fmt/format.h>
#include <tbb/task_group.h>

#include "farm/lease_maps.h"
#include "farm/sha256.h"
#include "rod/guidance/selective_render.h"
#include "rod/image/image_io.h"
#include "rod/image/tonemap.h"

namespace rod::server {

std::size_t stored_tile_bytes(const StoredFrame& frame, int tile_index) {
  const bool first_pass = frame.first_tiles > 0 && tile_index < frame.first_tiles;
  return std::size_t(frame.tiles[std::size_t(tile_index)].area()) * (first_pass ? 5 : 3) * sizeof(float);
}

Expected<void> paste_tiles(const std::string& job_id, const StoredFrame& frame, const std::vector<StoredTile>& tiles,
                           Image& image, Image* second, ScalarMap* variance, ScalarMap* cost) {
  for (const StoredTile& t : tiles) {
    const PixelRect& r = frame.tiles[std::size_t(t.tile_index)];
    const bool second_pass = frame.first_tiles > 0 && t.tile_index >= frame.first_tiles;
    const std::size_t bytes = stored_tile_bytes(frame, t.tile_index);
    // A first-pass tile stored by protocol 5 or older: variance but no cost.
    const bool without_cost = frame.first_tiles > 0 && !second_pass &&
                              t.rgb.size() == bytes - std::size_t(r.area()) * sizeof(float);
    if ((t.rgb.size() != bytes && !without_cost) || (second_pass && !second))
      return fail(ErrorCode::internal, fmt::format("job {} frame {} tile {}: {} bytes of pixels, expected {}{}", job_id,
                                                   frame.index, t.tile_index, t.rgb.size(), bytes,
                                                   second_pass && !second ? ", and no second pass yet" : ""));
    const std::span<const std::uint8_t> packed = t.rgb;
    const std::size_t map_bytes = std::size_t(r.area()) * sizeof(float);  // one float a pixel
    farm::paste_rect_floats(packed, r, frame.width, 3, (second_pass ? *second : image).rgb);
    if (frame.first_tiles > 0 && !second_pass) {
      if (variance) farm::paste_rect_floats(packed.subspan(3 * map_bytes), r, frame.width, 1, variance->values);
      if (cost && without_cost) *cost = ScalarMap{};
      if (cost && !cost->empty())
        farm::paste_rect_floats(packed.subspan(4 * map_bytes), r, frame.width, 1, cost->values);
    }
  }
  return {};
}

Expected<AssembledFrame> assemble_frame(JobStore& store, const std::string& job_id, const StoredFrame& frame,
                                        const PreviewSettings& preview, const std::filesystem::path& temp_dir) {
  auto tiles = store.tiles(job_id, frame.index, true);
  if (!tiles) return unexpected(tiles.error());
  if (tiles->size() != frame.tiles.size())
    return fail(ErrorCode::internal, fmt::format("job {} frame {}: {} of {} tiles stored", job_id, frame.index,
                                                 tiles->size(), frame.tiles.size()));
  // --importance adaptive: the first pass's tiles into `image`, the second's into
  // `second` (black where a pixel got no extra ray), then the two means weighted by their
  // rays, as render_selective does.
  const bool adaptive = frame.first_tiles > 0;
  Image image(frame.width, frame.height), second;
  if (adaptive) second = Image(frame.width, frame.height);
  if (auto ok = paste_tiles(job_id, frame, *tiles, image, adaptive ? &second : nullptr, nullptr); !ok)
    return unexpected(ok.error());
  if (adaptive && !frame.extra.empty()) merge_passes(image, second, frame.rays, frame.extra);
  WriteOptions options;
  options.view_line = preview.view_line;
  options.exposure = preview.exposure;
  options.tonemap = preview.reinhard ? ToneMap::reinhard : ToneMap::none;
  options.attributes.emplace_back("Software", std::string("RoD ") + ROD_VERSION);
  static std::atomic<int> counter{0};
  const std::string stem = fmt::format("frame-{}-{}-{}", ::getpid(), counter++, frame.index);
  // The EXR and the PNG are encoded at once: the frame's last tile has left the workers
  // idle, and encoding one after the other made half of a 500 x 500 frame's assembly time.
  struct Encoded {
    std::filesystem::path file;
    Expected<std::string> sha = std::string();
  };
  Encoded exr{temp_dir / (stem + ".exr")}, png{temp_dir / (stem + ".png")};
  const auto encode = [&](Encoded& e) {
    if (auto ok = write_image(image, e.file, options); !ok) e.sha = unexpected(ok.error());
    else e.sha = farm::sha256_file(e.file);
  };
  tbb::task_group encoders;
  encoders.run([&] { encode(png); });
  encode(exr);
  encoders.wait();
  AssembledFrame out;
  Expected<void> result;
  for (Encoded* e : {&exr, &png}) {
    if (result && !e->sha) result = unexpected(e->sha.error());
    if (result) {
      if (auto adopted = store.adopt_blob(*e->sha, e->file); !adopted) result = unexpected(adopted.error());
    }
    std::error_code ec;
    std::filesystem::remove(e->file, ec);  // left behind when the store had the blob already
  }
  if (!result) return unexpected(result.error());
  out.exr_sha = *exr.sha;
  out.png_sha = *png.sha;
  return out;
}

std::string preview_rgb8(const std::string& rgb_f32, const PreviewSettings& preview) {
  const std::size_t pixels = rgb_f32.size() / (3 * sizeof(float));
  Image tile(int(pixels), 1);
  std::memcpy(tile.rgb.data(), rgb_f32.data(), pixels * 3 * sizeof(float));
  const auto bytes = to_srgb8(tile, preview.exposure, preview.reinhard ? ToneMap::reinhard : ToneMap::none);
  return std::string(bytes.begin(), bytes.end());
}

}  // namespace rod::server
