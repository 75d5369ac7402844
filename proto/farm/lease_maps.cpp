#include "farm/lease_maps.h"

#include <cstring>

#include <fmt/format.h>

#include "rod/core/check.h"

namespace rod::farm {

std::string pack_rect(std::span<const std::uint16_t> map, int width, const PixelRect& rect) {
  std::string bytes(std::size_t(rect.area()) * 2, '\0');
  std::size_t k = 0;
  for (int y = rect.y0; y < rect.y1; ++y)
    for (int x = rect.x0; x < rect.x1; ++x) {
      const std::uint16_t v = map[std::size_t(y) * std::size_t(width) + std::size_t(x)];
      bytes[k++] = char(v & 0xff);
      bytes[k++] = char(v >> 8);
    }
  return bytes;
}

Expected<void> unpack_rect(std::string_view packed, const PixelRect& rect, int width, int height,
                           std::vector<std::uint16_t>& map, std::string_view what) {
  if (packed.size() != std::size_t(rect.area()) * 2)
    return fail(ErrorCode::invalid_input, fmt::format("{} bytes of {} for {} pixels", packed.size(), what, rect.area()));
  map.resize(std::size_t(width) * std::size_t(height));
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(packed.data());
  std::size_t k = 0;
  for (int y = rect.y0; y < rect.y1; ++y)
    for (int x = rect.x0; x < rect.x1; ++x, k += 2)
      map[std::size_t(y) * std::size_t(width) + std::size_t(x)] = std::uint16_t(bytes[k] | (bytes[k + 1] << 8));
  return {};
}

namespace {

/// `rect` of a map of `width` pixels a row and `channels` floats a pixel fits in `floats`.
bool rect_fits(const PixelRect& rect, int width, int channels, std::size_t floats) {
  return rect.x0 >= 0 && rect.y0 >= 0 && rect.x0 <= rect.x1 && rect.y0 <= rect.y1 && rect.x1 <= width &&
         std::size_t(rect.y1) * std::size_t(width) * std::size_t(channels) <= floats;
}

}  // namespace

std::string pack_rect_floats(std::span<const float> map, int width, int channels, const PixelRect& rect) {
  ROD_CHECK(rect_fits(rect, width, channels, map.size()));
  const std::size_t row = std::size_t(rect.width()) * std::size_t(channels);
  std::string bytes(row * std::size_t(rect.height()) * sizeof(float), '\0');
  for (int y = rect.y0; y < rect.y1; ++y)
    std::memcpy(bytes.data() + std::size_t(y - rect.y0) * row * sizeof(float),
                &map[(std::size_t(y) * std::size_t(width) + std::size_t(rect.x0)) * std::size_t(channels)],
                row * sizeof(float));
  return bytes;
}

void paste_rect_floats(std::span<const std::uint8_t> packed, const PixelRect& rect, int width, int channels,
                       std::span<float> map) {
  ROD_CHECK(rect_fits(rect, width, channels, map.size()));
  const std::size_t row = std::size_t(rect.width()) * std::size_t(channels);
  ROD_CHECK(packed.size() >= row * std::size_t(rect.height()) * sizeof(float));
  for (int y = rect.y0; y < rect.y1; ++y)
    std::memcpy(&map[(std::size_t(y) * std::size_t(width) + std::size_t(rect.x0)) * std::size_t(channels)],
                packed.data() + std::size_t(y - rect.y0) * row * sizeof(float), row * sizeof(float));
}

}  // namespace rod::farm
