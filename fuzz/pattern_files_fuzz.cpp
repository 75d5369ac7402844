/// libFuzzer target: the files patterns read besides function files, Radiance data files
/// (DataGrid) and pictures (decode_radiance_picture): each input through both, and a
/// table that parses read at a few points, so that a file ends in an error or values.
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

#include "rod/image/radiance_picture.h"
#include "rod/scene/data_grid.h"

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
  return 0;
}
