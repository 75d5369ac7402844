#pragma once
/// Image files: EXR read and written with OpenEXR, PNG written with libpng, Radiance HDR
/// written by our own writer (so that the header carries VIEW= as rpict's does), and
/// every other format read, and JPEG written, with OpenImageIO, which is loaded as a
/// module at the first such file (oiio_module.h says why). Every write is atomic: a
/// temporary file in the same folder, renamed into place only when complete.
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "rod/core/expected.h"
#include "rod/image/image.h"
#include "rod/image/tonemap.h"

namespace rod {

/// Largest width or height read_image accepts, in pixels.
inline constexpr int kMaxImageDimension = 32768;
/// Largest pixel count read_image accepts (2^26 pixels: 768 MiB of float RGB).
inline constexpr std::size_t kMaxImagePixels = std::size_t{1} << 26;

enum class ImageFormat {
  exr,   ///< .exr: linear float RGB, uncompressed
  hdr,   ///< .hdr, .pic: Radiance RGBE, run-length encoded
  png,   ///< .png: tone-mapped 8-bit sRGB
  jpeg,  ///< .jpg, .jpeg: tone-mapped 8-bit sRGB
};

/// The format written for a file name's extension (case-insensitive), or empty.
[[nodiscard]] std::optional<ImageFormat> format_for_path(const std::filesystem::path& file);
/// "exr, hdr, pic, png, jpg, jpeg", for error messages.
[[nodiscard]] const char* supported_image_extensions();

struct WriteOptions {
  /// view_string() of the rendered view; written as `VIEW= <view_line>` into HDR headers
  /// (as rpict does) and as the EXR string attribute "rod:view". Empty: none.
  std::string view_line;
  /// Multiplier on the linear values before tone mapping. Applies to 8-bit outputs only:
  /// EXR and HDR always hold the scene's radiance, and HDR says EXPOSURE=1.
  float exposure = 1.0f;
  /// Tone mapping for 8-bit outputs.
  ToneMap tonemap = ToneMap::none;
  /// Reinhard white point (luminance mapped to 1), <= 0 for none.
  float white_point = 0.0f;
  /// Pixel aspect (height over width); written as PIXASPECT= (HDR) and pixelAspectRatio
  /// (EXR) when not 1.
  double pixel_aspect = 1.0;
  /// Key/value strings: EXR and PNG metadata; HDR header lines `key=value` (keys that
  /// Radiance reserves, e.g. FORMAT or EXPOSURE, are left out).
  std::vector<std::pair<std::string, std::string>> attributes;
  /// JPEG quality 1..100.
  int jpeg_quality = 95;
};

/// Reads an image as linear float RGB, row 0 at the top. EXR and HDR values are taken as
/// linear; 8- and 16-bit integer files (PNG, JPEG, TIFF, ...) are taken as sRGB and
/// linearised, unless their metadata says linear. One channel is replicated to grey; of
/// more than three, the first three are read. Errors name the file: missing (not_found),
/// unreadable or corrupt (invalid_input), over kMaxImageDimension/kMaxImagePixels
/// (limit_exceeded).
[[nodiscard]] Expected<Image> read_image(const std::filesystem::path& file);

/// Writes `image` in the format its extension names (see ImageFormat); an unknown
/// extension is an error listing the supported ones. The file appears complete or not at
/// all: it is written under a temporary name in the same folder and renamed.
[[nodiscard]] Expected<void> write_image(const Image& image, const std::filesystem::path& file,
                                         const WriteOptions& options = {});

}  // namespace rod
