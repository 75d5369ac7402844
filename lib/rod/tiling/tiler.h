#pragma once
/// Tiles of equal predicted cost (Debattista et al. 2005, "Selective Parallel Rendering for
/// High-Fidelity Graphics", Sec. 4 and Fig. 3).
///
/// Selective rendering gives each pixel its own number of rays (the rays-per-pixel map), so
/// tiles of equal area are not equal work. The image is split into N tiles whose summed
/// cost (the sum of rays per pixel, or any other per-pixel cost) is as equal as the pixel
/// grid allows, so that every worker of the farm, and every thread of a local render, gets
/// the same work. The scheduler and the local renderer both use these tiles.
///
/// Two schemes:
/// - `strips`: full-width bands of rows, as in the paper. Cut i is the row where the prefix
///   sum of row costs is nearest i * total / N (each strip keeps >= 1 row). Rows are the
///   unit: a strip holds at least one row, so a single row costing more than total / N
///   bounds the balance (max strip >= that row), however the cuts are chosen.
/// - `kd`: recursive halving in both axes. A rectangle that must hold n > 1 tiles is cut
///   across its longer side (in pixels; a square is cut into left/right) into a part for
///   a = n / 2 tiles and one for n - a, at the line where the cost prefix is nearest a / n
///   of the rectangle's cost; each part keeps at least as many pixels as tiles it must hold.
///   Where no cut of the longer side leaves room for n / 2 and n - n / 2 tiles (a
///   rectangle with barely more pixels than tiles), the shorter side is tried, then the
///   split of n nearest to n / 2 that fits (3x3 for 9 tiles: 3 | 6, not 4 | 5).
///   Rows and columns of the rectangle are the unit, so a tile's cost is off by at most
///   about half a line's cost per level of the tree (tests/lib/tiler_test.cpp proves the
///   bound that is tested).
///
/// Ties (two cuts equally near the cost target, e.g. across lines of zero cost) go to the
/// cut nearest the equal-area position, then to the lower one: the result is deterministic.
/// A rectangle of zero cost, and the whole map when all of it costs zero, is split by area
/// (as if every pixel cost 1): its tiles cost nothing whatever their shape, and equal areas
/// keep them compact rather than one big tile beside slivers.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "rod/core/expected.h"
#include "rod/image/image.h"
#include "rod/image/pixel_rect.h"
#include "rod/image/scalar_map.h"

namespace rod {

enum class TileScheme : std::uint8_t {
  strips,  ///< full-width bands of rows, top to bottom (the paper's scheme)
  kd,      ///< recursive cuts across the longer side, depth-first, top/left child first
};

/// `count` tiles of (as near as possible) equal summed cost covering the whole map,
/// disjoint, every tile non-empty, in a deterministic order (strips: top to bottom; kd:
/// depth-first, first child = top/left). Time O(pixels + count * log(side)) (kd: more only
/// where a rectangle has barely more pixels than tiles, see above); kd also keeps a
/// summed-area table of 8 bytes per map pixel (plus one row and column) while it runs.
/// Errors (invalid_input): count < 1, count larger than the pixels available (strips: more
/// tiles than rows; kd: than pixels), an empty or inconsistent map, a negative or non-finite
/// cost (named with its pixel). limit_exceeded: the summed-area table cannot be allocated.
[[nodiscard]] Expected<std::vector<PixelRect>> split_tiles(const ScalarMap& cost, int count,
                                                           TileScheme scheme);

/// Parses "strips" | "kd" (the CLI's --tiling). Error (invalid_input) names the bad word.
[[nodiscard]] Expected<TileScheme> parse_tile_scheme(std::string_view text);
/// "strips" or "kd".
std::string_view to_string(TileScheme scheme);

/// How evenly cost is spread over tiles.
struct TileBalance {
  double max_cost = 0, mean_cost = 0, min_cost = 0;  ///< over tiles, in the map's units
  /// max / mean: 1 is perfect, 2 means the slowest tile takes twice the mean (and a farm of
  /// N workers, one tile each, reaches at most half its speed); 1 when the mean is 0.
  double imbalance() const { return mean_cost > 0 ? max_cost / mean_cost : 1.0; }
};

/// Summed cost of each tile (in double), in the order of `tiles`. A tile's part outside the
/// map counts 0.
std::vector<double> tile_costs(const ScalarMap& cost, const std::vector<PixelRect>& tiles);
/// Max, mean and min of `costs`; all 0 (imbalance 1) for no tiles.
TileBalance tile_balance(const std::vector<double>& costs);

/// A figure like the paper's Fig. 3 (right): the cost map in grey (brightest = most cost,
/// scaled to its max; negative and non-finite costs drawn black), each tile filled with a
/// faint tint that alternates with its index so neighbours can be told apart, and each
/// tile's one-pixel border in a saturated colour of its own (hues a golden angle apart).
/// Same size as the map; linear RGB in [0, 1]. Tiles are clipped to the map.
Image draw_tiles(const ScalarMap& cost, const std::vector<PixelRect>& tiles);

}  // namespace rod
