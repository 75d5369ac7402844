#pragma once
/// A lease's per-pixel maps (TileLease.rays_per_pixel, .first_sample): a frame-sized
/// uint16 map cut to the tile's rect, little-endian, row by row. The scheduler packs
/// them, the worker unpacks them, through here, so both read the same layout.
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "rod/core/expected.h"
#include "rod/image/pixel_rect.h"

namespace rod::farm {

/// `map` (width values per row) cut to `rect`.
std::string pack_rect(std::span<const std::uint16_t> map, int width, const PixelRect& rect);

/// Writes `packed` into the `rect` of the frame-sized `map` (resized to width * height;
/// the values outside `rect` are left as they are). Errors: invalid_input, "12 bytes of
/// `what` for 8 pixels", when `packed` does not hold one value per pixel of `rect`.
[[nodiscard]] Expected<void> unpack_rect(std::string_view packed, const PixelRect& rect, int width, int height,
                                         std::vector<std::uint16_t>& map, std::string_view what);

}  // namespace rod::farm
