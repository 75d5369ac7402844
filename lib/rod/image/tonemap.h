#pragma once
/// From linear radiance to display values: exposure, global Reinhard, the sRGB transfer
/// function (IEC 61966-2-1) and 8-bit quantisation.
#include <cmath>
#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include "rod/image/image.h"
#include "rod/math/vec.h"

namespace rod {

/// How linear values above 1 reach the display.
enum class ToneMap {
  none,      ///< clip to [0, 1]
  reinhard,  ///< global Reinhard et al. 2002 on luminance (eq. 3, or eq. 4 with a white point)
};

/// "none" or "reinhard"; empty for anything else.
[[nodiscard]] std::optional<ToneMap> parse_tone_map(std::string_view name);

/// Exposure in stops to a multiplier: 2^stops.
[[nodiscard]] inline float stops_to_multiplier(float stops) { return std::exp2(stops); }

/// sRGB encoding of a linear value (IEC 61966-2-1): 12.92 v below 0.0031308, else
/// 1.055 v^(1/2.4) - 0.055. Input clamped to [0, 1]; NaN gives 0.
[[nodiscard]] float srgb_encode(float linear);
/// Inverse of srgb_encode: v / 12.92 up to 0.04045, else ((v + 0.055) / 1.055)^2.4.
/// Input clamped to [0, 1]; NaN gives 0.
[[nodiscard]] float srgb_decode(float encoded);

/// Global Reinhard operator on the luminance L = brightness(c) (Radiance's primaries):
/// L' = L / (1 + L), or L' = L (1 + L / white^2) / (1 + L) for a white point > 0 (the
/// luminance that maps to 1); the colour is scaled by L' / L. Black and negative
/// luminances give black.
[[nodiscard]] Rgb reinhard(Rgb c, float white_point = 0);

/// A display value in [0, 1] to 8 bits, rounded to nearest: round(255 v); clamped, NaN 0.
[[nodiscard]] std::uint8_t to_8bit(float display);

/// to_8bit(srgb_encode(linear)), the same code for every float, without the pow: a table
/// of the code at the start of each run of 2^15 floats, then one comparison with the
/// value where the code steps up.
[[nodiscard]] std::uint8_t srgb8(float linear);

/// Multiplies every value by `exposure`.
void apply_exposure(Image& image, float exposure);

/// Display-referred 8-bit sRGB of a linear image: value * exposure, tone map, sRGB
/// encoding, rounding. 3 bytes per pixel, row 0 at the top.
[[nodiscard]] std::vector<std::uint8_t> to_srgb8(const Image& image, float exposure,
                                                 ToneMap tonemap, float white_point = 0);

}  // namespace rod
