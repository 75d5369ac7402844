#pragma once
/// The OpenImageIO side of image_io, built as a module of its own (librod_oiio.so) and
/// loaded only when a file needs it: Debian's libOpenImageIO loads 260 shared libraries
/// (ffmpeg, GDAL, DCMTK, ...), 0.25-0.3 s of symbol lookups, and most runs read and write
/// only EXR and PNG, which image_io does with OpenEXR and libpng. Plain types only: the
/// module does not link librod.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

namespace rod::oiio_module {

/// The first `n` bytes of `file` into `out` (a format's magic number); false when the file
/// cannot be read or is shorter. Inline: both image_io and the module use it.
inline bool read_first_bytes(const std::string& file, char* out, std::size_t n) {
  std::FILE* f = std::fopen(file.c_str(), "rb");
  if (!f) return false;
  const bool got = std::fread(out, 1, n, f) == n;
  std::fclose(f);
  return got;
}

/// What read() found: the first min(channels, 3) channels as floats, row 0 at the top,
/// and what image_io needs to linearise them.
struct RawImage {
  int width = 0, height = 0, channels = 0;
  std::vector<float> data;
  std::string format_name;  ///< OIIO's, e.g. "hdr", "png"
  bool integer = false;     ///< stored as integers (display-referred unless said linear)
  std::string colorspace;   ///< oiio:ColorSpace
  float gamma = 0;          ///< oiio:Gamma
};

/// The module's entry points (rod_oiio_module_ops()). Each returns false with `error`
/// (OpenImageIO's words) on failure; read() checks the size against the limits before it
/// reads a pixel (then `too_large` is set).
struct Ops {
  int version;  ///< kVersion of the module's build
  bool (*read)(const std::string& file, int max_side, std::uint64_t max_pixels, RawImage& out, bool& too_large,
               std::string& error);
  /// 8-bit RGB through OpenImageIO's `plugin` (e.g. "jpeg"), sRGB tagged.
  bool (*write_rgb8)(const std::string& file, const char* plugin, int width, int height, const std::uint8_t* rgb,
                     const std::vector<std::pair<std::string, std::string>>& attributes, int quality,
                     std::string& error);
};

inline constexpr int kVersion = 1;

}  // namespace rod::oiio_module

extern "C" const rod::oiio_module::Ops* rod_oiio_module_ops();
