#pragma once
/// Radiance pictures as colorpict patterns read them (Radiance's color.c and header.c):
/// text header lines up to an empty one, a resolution line (`-Y rows +X columns` and the
/// other seven orientations), then RGBE scanlines, run-length encoded the new way or the
/// old. Written by hand: OpenImageIO's HDR reader needs the `#?RADIANCE` line and the
/// FORMAT= one, which pictures made by older Radiance (the shared office's pine.pic) lack.
#include <filesystem>
#include <string_view>

#include "rod/core/expected.h"
#include "rod/image/image.h"

namespace rod {

/// Decodes a picture's bytes (`name` for messages) as linear RGB, row 0 at the top, each
/// pixel (m + 0.5) 2^(e - 136) as Radiance decodes it; EXPOSURE is not divided out.
/// Errors: invalid_input (`name: what`), limit_exceeded over 2^22 pixels.
[[nodiscard]] Expected<Image> decode_radiance_picture(std::string_view bytes, std::string_view name);
/// decode_radiance_picture() of a file (not_found when it cannot be read).
[[nodiscard]] Expected<Image> read_radiance_picture(const std::filesystem::path& file);

}  // namespace rod
