#include "rod/image/tonemap.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace rod {
namespace {

float clamp01(float v) { return std::isnan(v) ? 0.0f : std::clamp(v, 0.0f, 1.0f); }

}  // namespace

std::optional<ToneMap> parse_tone_map(std::string_view name) {
  if (name == "none") return ToneMap::none;
  if (name == "reinhard") return ToneMap::reinhard;
  return std::nullopt;
}

float srgb_encode(float linear) {
  const float v = clamp01(linear);
  if (v <= 0.0031308f) return 12.92f * v;
  return 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

float srgb_decode(float encoded) {
  const float v = clamp01(encoded);
  if (v <= 0.04045f) return v / 12.92f;
  return std::pow((v + 0.055f) / 1.055f, 2.4f);
}

Rgb reinhard(Rgb c, float white_point) {
  const float l = brightness(c);
  if (!(l > 0.0f)) return Rgb{};
  if (std::isinf(l)) return Rgb(1.0f);
  float mapped = l / (1.0f + l);
  if (white_point > 0.0f && std::isfinite(white_point))
    mapped *= 1.0f + l / (white_point * white_point);
  return c * (mapped / l);
}

std::uint8_t to_8bit(float display) {
  return static_cast<std::uint8_t>(std::lround(clamp01(display) * 255.0f));
}

namespace {

/// The 8-bit sRGB codes without a pow per value. Written by hand because no library offers
/// it: a pow per channel made a 500 x 500 preview's conversion 10 ms, a sixth of the
/// farm's frame assembly.
struct Srgb8Table {
  /// A bucket is 2^15 consecutive floats of [0, 1] by bit pattern (for non-negative floats
  /// their order is the values' order). Across one the code rises by at most one: the
  /// slope of 255 x srgb_encode times a bucket's width (2^-8 of its value) stays below
  /// 0.44 on the power segment and 0.041 on the linear one.
  static constexpr int kShift = 15;
  std::array<float, 256> steps{};  ///< steps[k]: the smallest float of code k + 1 (k < 255)
  std::vector<std::uint8_t> first;  ///< the code of each bucket's first float

  Srgb8Table() {
    const auto code = [](std::uint32_t bits) { return to_8bit(srgb_encode(std::bit_cast<float>(bits))); };
    const std::uint32_t one = std::bit_cast<std::uint32_t>(1.0f);
    for (int k = 1; k <= 255; ++k) {  // bisection over the bit patterns: code(lo) < k <= code(hi)
      std::uint32_t lo = 0, hi = one;
      while (hi - lo > 1) {
        const std::uint32_t mid = lo + (hi - lo) / 2;
        (code(mid) >= k ? hi : lo) = mid;
      }
      steps[std::size_t(k - 1)] = std::bit_cast<float>(hi);
    }
    steps[255] = std::numeric_limits<float>::infinity();
    first.resize((one >> kShift) + 1);
    for (std::uint32_t b = 0; b < first.size(); ++b) first[b] = code(b << kShift);
  }
};

}  // namespace

std::uint8_t srgb8(float linear) {
  static const Srgb8Table table;
  if (!(linear > 0)) return 0;  // zero, negative or NaN
  if (linear >= 1) return 255;
  std::uint8_t code = table.first[std::bit_cast<std::uint32_t>(linear) >> Srgb8Table::kShift];
  if (linear >= table.steps[code]) ++code;
  return code;
}

void apply_exposure(Image& image, float exposure) {
  for (float& v : image.rgb) v *= exposure;
}

std::vector<std::uint8_t> to_srgb8(const Image& image, float exposure, ToneMap tonemap,
                                   float white_point) {
  std::vector<std::uint8_t> out(image.rgb.size());
  for (std::size_t i = 0; i + 2 < image.rgb.size(); i += 3) {
    Rgb c{image.rgb[i] * exposure, image.rgb[i + 1] * exposure, image.rgb[i + 2] * exposure};
    if (tonemap == ToneMap::reinhard) c = reinhard(c, white_point);
    for (int k = 0; k < 3; ++k) out[i + static_cast<std::size_t>(k)] = srgb8(c[k]);
  }
  return out;
}

}  // namespace rod
