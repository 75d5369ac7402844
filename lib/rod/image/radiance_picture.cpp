#include "rod/image/radiance_picture.h"

#include <cmath>
#include <cstdio>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <string>

#include <fmt/format.h>

#include "rod/image/image_io.h"

namespace rod {
namespace {

/// Pixels of one picture: a pattern keeps three tables of it (2048 x 2048: 150 MB).
constexpr std::size_t kMaxPicturePixels = std::size_t{1} << 22;

/// One scanline of `width` RGBE pixels from `bytes` at `at`: the new run-length encoding
/// (2 2 hi lo, then each component's runs) when it starts so, else flat pixels with the old
/// encoding's repeats (1 1 1 n: the last pixel again n << shift times).
bool read_scanline(std::string_view bytes, std::size_t& at, int width, std::uint8_t* out) {
  const auto byte = [&](std::size_t k) { return std::uint8_t(bytes[k]); };
  if (width >= 8 && width < 32768 && at + 4 <= bytes.size() && byte(at) == 2 && byte(at + 1) == 2 &&
      !(byte(at + 2) & 0x80)) {
    if (((int(byte(at + 2)) << 8) | byte(at + 3)) != width) return false;
    at += 4;
    for (int c = 0; c < 4; ++c) {
      for (int x = 0; x < width;) {
        if (at >= bytes.size()) return false;
        int count = byte(at++);
        if (count > 128) {  // a run of one value
          count -= 128;
          if (x + count > width || at >= bytes.size()) return false;
          const std::uint8_t v = byte(at++);
          for (int k = 0; k < count; ++k) out[4 * (x++) + c] = v;
        } else {  // count values as they are
          if (count == 0 || x + count > width || at + std::size_t(count) > bytes.size()) return false;
          for (int k = 0; k < count; ++k) out[4 * (x++) + c] = byte(at++);
        }
      }
    }
    return true;
  }
  int shift = 0;
  for (int x = 0; x < width;) {
    if (at + 4 > bytes.size()) return false;
    const std::uint8_t p[4] = {byte(at), byte(at + 1), byte(at + 2), byte(at + 3)};
    at += 4;
    if (p[0] == 1 && p[1] == 1 && p[2] == 1) {  // the old encoding's repeat
      if (x == 0 || shift > 24) return false;
      const long count = long(p[3]) << shift;
      if (x + count > width) return false;
      for (long k = 0; k < count; ++k, ++x)
        for (int c = 0; c < 4; ++c) out[4 * x + c] = out[4 * (x - 1) + c];
      shift += 8;
    } else {
      for (int c = 0; c < 4; ++c) out[4 * x + c] = p[c];
      ++x;
      shift = 0;
    }
  }
  return true;
}

}  // namespace

Expected<Image> decode_radiance_picture(std::string_view bytes, std::string_view name) {
  const auto bad = [&](const std::string& what) {
    return fail(ErrorCode::invalid_input, fmt::format("{}: not a Radiance picture: {}", name, what));
  };
  // The header: lines up to the first empty one.
  const std::size_t end = bytes.find("\n\n");
  if (end == std::string_view::npos) return bad("no end of header");
  const std::string_view header = bytes.substr(0, end);
  if (header.find("FORMAT=") != std::string_view::npos && header.find("FORMAT=32-bit_rle_rgbe") == std::string_view::npos)
    return bad("its FORMAT is not 32-bit_rle_rgbe");
  std::size_t at = end + 2;
  const std::size_t line_end = bytes.find('\n', at);
  if (line_end == std::string_view::npos) return bad("no resolution line");
  const std::string line(bytes.substr(at, line_end - at));
  at = line_end + 1;
  // "-Y 480 +X 640": the first axis runs over the scanlines; - means downwards for Y
  // (top row first) and leftwards for X.
  char s1 = 0, a1 = 0, s2 = 0, a2 = 0;
  int n1 = 0, n2 = 0;
  char tail = 0;
  if (std::sscanf(line.c_str(), "%c%c %d %c%c %d%c", &s1, &a1, &n1, &s2, &a2, &n2, &tail) != 6 ||
      (s1 != '-' && s1 != '+') || (s2 != '-' && s2 != '+') || !((a1 == 'Y' && a2 == 'X') || (a1 == 'X' && a2 == 'Y')))
    return bad(fmt::format("resolution line \"{}\"", line));
  if (n1 <= 0 || n2 <= 0 || n1 > kMaxImageDimension || n2 > kMaxImageDimension ||
      std::size_t(n1) * std::size_t(n2) > kMaxPicturePixels)
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: {} x {} pixels, over the {} a pattern's picture may have", name, n2, n1, kMaxPicturePixels));
  const int width = a1 == 'Y' ? n2 : n1, height = a1 == 'Y' ? n1 : n2;
  Image image(width, height);
  std::vector<std::uint8_t> scan(std::size_t(n2) * 4);
  for (int i = 0; i < n1; ++i) {
    if (!read_scanline(bytes, at, n2, scan.data())) return bad(fmt::format("scanline {} of {} is cut short or corrupt", i + 1, n1));
    for (int j = 0; j < n2; ++j) {
      // Where scanline i's j-th pixel goes in the image, row 0 at the top.
      const int along = s2 == '+' ? j : n2 - 1 - j;  // + runs right (X) or up (Y)
      const int across = i;
      int x = 0, y = 0;
      if (a1 == 'Y') {
        y = s1 == '-' ? across : height - 1 - across;
        x = along;
      } else {
        x = s1 == '+' ? across : width - 1 - across;
        y = s2 == '-' ? j : height - 1 - j;
      }
      const std::uint8_t* p = &scan[std::size_t(j) * 4];
      float* o = &image.rgb[3 * (std::size_t(y) * std::size_t(width) + std::size_t(x))];
      if (p[3] == 0) {
        o[0] = o[1] = o[2] = 0;
      } else {
        const float f = std::ldexp(1.0f, int(p[3]) - 136);
        for (int c = 0; c < 3; ++c) o[c] = (float(p[c]) + 0.5f) * f;
      }
    }
  }
  return image;
}

Expected<Image> read_radiance_picture(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return fail(ErrorCode::not_found, fmt::format("{}: cannot read picture", file.string()));
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return fail(ErrorCode::io, fmt::format("{}: cannot read picture", file.string()));
  return decode_radiance_picture(bytes, file.string());
}

}  // namespace rod
