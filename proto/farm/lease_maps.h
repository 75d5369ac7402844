#pragma once
/// The per-pixel maps of leases and results, cut to a tile's rect, row by row from the top:
/// - a lease's uint16 maps (TileLease.rays_per_pixel, .first_sample, .reach_counts),
///   little-endian; the scheduler packs them, the worker unpacks them;
/// - a result's float32 maps (TileResult.rgb with 3 channels, .variance and .cost with 1),
///   in the host's order (little-endian on every platform RoD builds for); the worker packs
///   them, the scheduler pastes them into the frame.
/// Both sides go through here, so both read the same layout.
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

/// The `channels` floats of each pixel of `map` (`width` pixels per row) over `rect`,
/// which must lie inside it.
std::string pack_rect_floats(std::span<const float> map, int width, int channels, const PixelRect& rect);

/// Writes the floats that pack_rect_floats made of `rect` into the frame-sized `map`
/// (`width` pixels per row). `packed` must hold rect.area() * channels floats and `rect`
/// lie inside `map`: the callers check their inputs, this checks it was done.
void paste_rect_floats(std::span<const std::uint8_t> packed, const PixelRect& rect, int width, int channels,
                       std::span<float> map);

}  // namespace rod::farm
