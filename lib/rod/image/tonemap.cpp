#include "rod/image/tonemap.h"

#include <algorithm>
#include <cmath>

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

void apply_exposure(Image& image, float exposure) {
  for (float& v : image.rgb) v *= exposure;
}

std::vector<std::uint8_t> to_srgb8(const Image& image, float exposure, ToneMap tonemap,
                                   float white_point) {
  std::vector<std::uint8_t> out(image.rgb.size());
  for (std::size_t i = 0; i + 2 < image.rgb.size(); i += 3) {
    Rgb c{image.rgb[i] * exposure, image.rgb[i + 1] * exposure, image.rgb[i + 2] * exposure};
    if (tonemap == ToneMap::reinhard) c = reinhard(c, white_point);
    for (int k = 0; k < 3; ++k) out[i + static_cast<std::size_t>(k)] = to_8bit(srgb_encode(c[k]));
  }
  return out;
}

}  // namespace rod
