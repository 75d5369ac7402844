/// libFuzzer target: the files patterns read besides function files, Radiance data files
/// (DataGrid), pictures (decode_radiance_picture) and polygon fonts (PolygonFont): each
/// input through all three, a table that parses read at a few points, and a font that
/// parses used to lay the input itself out as text (text_file_lines) in each spacing
/// rule and tested at points across it, so that a file ends in an error or values.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include "rod/image/radiance_picture.h"
#include "rod/scene/data_grid.h"
#include "rod/scene/polygon_text.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > (1u << 20)) return 0;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  (void)rod::decode_radiance_picture(bytes, "fuzz.pic");
  auto grid = rod::DataGrid::parse(bytes, "fuzz.dat");
  if (grid) {
    std::vector<double> at(grid->dimensions());
    for (const double x : {-1e6, -0.5, 0.0, 0.3, 7.0, 1e9}) {
      for (double& a : at) a = x;
      (void)grid->value(at);
    }
  }
  auto font = rod::PolygonFont::parse(bytes, "fuzz.fnt");
  if (font) {
    const auto shared = std::make_shared<const rod::PolygonFont>(std::move(*font));
    for (const std::optional<double> spacing : {std::optional<double>(), std::optional<double>(0.0),
                                                std::optional<double>(0.2), std::optional<double>(-0.3)}) {
      auto text = rod::TextBlock::make(shared, rod::text_file_lines(bytes), {0, 0, 0}, {1, 0, 0}, {0, -1, 0}, spacing);
      if (!text) continue;
      for (double across = -1; across < 80; across += 0.37)
        for (double below = -0.5; below < 12; below += 0.29) (void)text->covers(across, below);
    }
  }
  return 0;
}
