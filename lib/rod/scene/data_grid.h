#pragma once
/// DataGrid: Radiance's data files (reference manual, "Data Files"; src/common/data.c), the
/// N-dimensional tables that brightdata (a luminaire's measured distribution from ies2rad,
/// say) interpolates: N, then per dimension `begin end m` (m points, evenly spaced) or
/// `0 0 m x1 .. xm` (begin = end: the m points listed), then the values with the last
/// dimension varying fastest; `#` comments to the end of a line.
#include <cstddef>
#include <span>
#include <string_view>
#include <vector>

#include "rod/core/expected.h"

namespace rod {

class DataGrid {
 public:
  /// Parses a data file's text (`file_name` for messages). Errors: invalid_input,
  /// `file:line: what`.
  [[nodiscard]] static Expected<DataGrid> parse(std::string_view text, std::string_view file_name);

  /// A table of evenly spaced points from 0 to each axis's `extent` (`counts` points),
  /// `values` with the last axis varying fastest: a picture's channel.
  static DataGrid regular(std::span<const double> extents, std::span<const int> counts, std::vector<double> values);

  std::size_t dimensions() const { return m_axes.size(); }
  /// The table's value at `point` (one coordinate per dimension): multilinear between the
  /// points; beyond the ends linear for up to one division, then falling off as 1 / the
  /// distance in divisions, as Radiance's data.c computes it (below the first point by
  /// 1 / |t|, above the last by 1 / (t + 1): not continuous there, but rpict's).
  double value(std::span<const double> point) const;

 private:
  struct Axis {
    double origin = 0, size = 0;  ///< regular: begin, end - begin
    int count = 0;
    std::vector<double> points;   ///< irregular: the listed points (empty: regular)
    std::size_t stride = 1;       ///< values between consecutive points of this axis
  };
  double interpolate(std::size_t axis, std::size_t offset, std::span<const double> point, double weight) const;
  std::vector<Axis> m_axes;
  std::vector<double> m_values;
};

}  // namespace rod
