#include "farm/lease_maps.h"

#include <fmt/format.h>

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

}  // namespace rod::farm
