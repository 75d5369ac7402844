#pragma once
/// Pixel reconstruction filters by filter importance sampling (Ernst et al. 2006): each
/// sample's offset is drawn from the filter itself, so a pixel depends on its own samples
/// only (tile-independent) and box filtering is exactly Mitsuba's `box`.
#include <array>
#include <string_view>

#include "rod/core/expected.h"

namespace rod {

enum class PixelFilter { box, gaussian, mitchell };

[[nodiscard]] Expected<PixelFilter> parse_pixel_filter(std::string_view name);
const char* to_string(PixelFilter filter);

/// Draws 1-D offsets from a separable filter's |f|, with the sign of f as weight.
class FilterSampler {
 public:
  explicit FilterSampler(PixelFilter filter);
  /// Offset from the pixel centre in pixels for u in [0,1); `weight` is +-norm so that the
  /// mean of weight * value estimates the filtered value.
  float sample(float u, float& weight) const;
  float radius() const { return m_radius; }

 private:
  static constexpr int kTable = 512;
  PixelFilter m_filter;
  float m_radius = 0.5f;
  float m_norm = 1;  ///< integral |f| / integral f
  std::array<float, kTable + 1> m_cdf{};
  std::array<float, kTable> m_sign{};
};

}  // namespace rod
