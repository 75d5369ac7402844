#include "rod/render/pixel_filter.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace rod {
namespace {

/// Gaussian of standard deviation 0.5 px truncated at 1.5 px and shifted to zero there
/// (pbrt's form); Mitchell–Netravali with B = C = 1/3 over 2 px.
double filter_value(PixelFilter f, double x) {
  x = std::fabs(x);
  switch (f) {
    case PixelFilter::box: return x <= 0.5 ? 1 : 0;
    case PixelFilter::gaussian: {
      constexpr double sigma = 0.5, radius = 1.5;
      if (x >= radius) return 0;
      return std::exp(-x * x / (2 * sigma * sigma)) - std::exp(-radius * radius / (2 * sigma * sigma));
    }
    case PixelFilter::mitchell: {
      constexpr double b = 1.0 / 3, c = 1.0 / 3;
      if (x >= 2) return 0;
      if (x < 1)
        return ((12 - 9 * b - 6 * c) * x * x * x + (-18 + 12 * b + 6 * c) * x * x + (6 - 2 * b)) / 6;
      return ((-b - 6 * c) * x * x * x + (6 * b + 30 * c) * x * x + (-12 * b - 48 * c) * x +
              (8 * b + 24 * c)) / 6;
    }
  }
  return 0;
}

}  // namespace

Expected<PixelFilter> parse_pixel_filter(std::string_view name) {
  if (name == "box") return PixelFilter::box;
  if (name == "gaussian") return PixelFilter::gaussian;
  if (name == "mitchell") return PixelFilter::mitchell;
  return fail(ErrorCode::invalid_input,
              "--filter: \"" + std::string(name) + "\" is not one of box, gaussian, mitchell");
}

const char* to_string(PixelFilter filter) {
  switch (filter) {
    case PixelFilter::box: return "box";
    case PixelFilter::gaussian: return "gaussian";
    case PixelFilter::mitchell: return "mitchell";
  }
  return "?";
}

FilterSampler::FilterSampler(PixelFilter filter) : m_filter(filter) {
  m_radius = filter == PixelFilter::box ? 0.5f : (filter == PixelFilter::gaussian ? 1.5f : 2.0f);
  if (filter == PixelFilter::box) return;
  double abs_sum = 0, sum = 0;
  m_cdf[0] = 0;
  for (int i = 0; i < kTable; ++i) {
    const double x = -m_radius + (i + 0.5) * (2.0 * m_radius / kTable);
    const double v = filter_value(filter, x);
    abs_sum += std::fabs(v);
    sum += v;
    m_cdf[std::size_t(i) + 1] = float(abs_sum);
    m_sign[std::size_t(i)] = v < 0 ? -1.0f : 1.0f;
  }
  for (auto& c : m_cdf) c = float(c / abs_sum);
  m_norm = float(abs_sum / sum);
}

float FilterSampler::sample(float u, float& weight) const {
  if (m_filter == PixelFilter::box) {
    weight = 1;
    return u - 0.5f;
  }
  const auto it = std::upper_bound(m_cdf.begin() + 1, m_cdf.end(), u);
  const int bin = std::clamp(int(it - m_cdf.begin()) - 1, 0, kTable - 1);
  const float lo = m_cdf[std::size_t(bin)], hi = m_cdf[std::size_t(bin) + 1];
  const float t = hi > lo ? (u - lo) / (hi - lo) : 0.5f;
  weight = m_sign[std::size_t(bin)] * m_norm;
  return -m_radius + (float(bin) + t) * (2 * m_radius / kTable);
}

}  // namespace rod
