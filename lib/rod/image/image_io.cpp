#include "rod/image/image_io.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string_view>

#include <OpenImageIO/imageio.h>
#include <fmt/format.h>

#include "rod/core/atomic_file.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string oiio_error(const OIIO::ImageInput* in) {
  std::string e = in ? in->geterror() : std::string();
  if (e.empty()) e = OIIO::geterror();
  std::replace(e.begin(), e.end(), '\n', ' ');
  while (!e.empty() && e.back() == ' ') e.pop_back();
  return e.empty() ? std::string("unknown OpenImageIO error") : e;
}

std::string oiio_error(const OIIO::ImageOutput* out) {
  std::string e = out ? out->geterror() : std::string();
  if (e.empty()) e = OIIO::geterror();
  std::replace(e.begin(), e.end(), '\n', ' ');
  while (!e.empty() && e.back() == ' ') e.pop_back();
  return e.empty() ? std::string("unknown OpenImageIO error") : e;
}

// ---------------------------------------------------------------------------------------
// Reading

/// OIIO 2.4 decodes an RGBE mantissa m as m 2^k (Walter's rgbe.c); Radiance's colr_color
/// as (m + 0.5) 2^k, the centre of the quantisation step. Moves OIIO's values to Radiance's
/// so that means agree with Radiance's tools (the difference averages 0.26 %). A pixel
/// already on step centres (a reader that adds the half step itself) is left alone.
void centre_rgbe_steps(std::vector<float>& rgb) {
  for (std::size_t i = 0; i + 2 < rgb.size(); i += 3) {
    const float largest = std::max(rgb[i], std::max(rgb[i + 1], rgb[i + 2]));
    if (!(largest > 0.0f) || !std::isfinite(largest)) continue;
    int e = 0;
    std::frexp(largest, &e);  // largest = f 2^e with f in [0.5, 1): mantissa 128..255
    const float step = std::ldexp(1.0f, e - 8);
    const float q = largest / step;
    if (q != std::floor(q)) continue;
    for (int k = 0; k < 3; ++k) rgb[i + static_cast<std::size_t>(k)] += 0.5f * step;
  }
}

Expected<Image> read_with_oiio(const fs::path& file) {
  const std::string name = file.string();
  auto in = OIIO::ImageInput::open(name);
  if (!in) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: cannot read image: {}", name, oiio_error(in.get())));
  }
  const OIIO::ImageSpec spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: empty image ({}x{}, {} channels)", name, spec.width,
                            spec.height, spec.nchannels));
  }
  const std::size_t pixels =
      static_cast<std::size_t>(spec.width) * static_cast<std::size_t>(spec.height);
  if (spec.width > kMaxImageDimension || spec.height > kMaxImageDimension ||
      pixels > kMaxImagePixels || spec.depth > 1) {
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: {}x{} pixels, over the limit of {} per side and {} in all",
                            name, spec.width, spec.height, kMaxImageDimension,
                            kMaxImagePixels));
  }
  const int channels = std::min(spec.nchannels, 3);
  std::vector<float> data(pixels * static_cast<std::size_t>(channels));
  if (!in->read_image(0, 0, 0, channels, OIIO::TypeDesc::FLOAT, data.data())) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: cannot read pixels: {}", name, oiio_error(in.get())));
  }
  const bool rgbe = std::string_view(in->format_name()) == "hdr";
  in->close();
  if (rgbe && channels == 3) centre_rgbe_steps(data);

  // Integer files are display-referred: sRGB unless their metadata says otherwise.
  const bool integer = spec.format.basetype != OIIO::TypeDesc::FLOAT &&
                       spec.format.basetype != OIIO::TypeDesc::HALF &&
                       spec.format.basetype != OIIO::TypeDesc::DOUBLE;
  const std::string space = lower(spec.get_string_attribute("oiio:ColorSpace"));
  const float gamma = spec.get_float_attribute("oiio:Gamma", 0.0f);
  enum class Decode { none, srgb, gamma } decode = Decode::none;
  if (integer && space.find("linear") == std::string::npos) {
    decode = (space.rfind("gamma", 0) == 0 && gamma > 0.0f) ? Decode::gamma : Decode::srgb;
  }
  const auto linear = [&](float v) {
    switch (decode) {
      case Decode::srgb:
        return srgb_decode(v);
      case Decode::gamma:
        return std::pow(std::max(v, 0.0f), gamma);
      case Decode::none:
        break;
    }
    return v;
  };

  Image image(spec.width, spec.height);
  for (std::size_t p = 0; p < pixels; ++p) {
    const float* src = &data[p * static_cast<std::size_t>(channels)];
    for (int k = 0; k < 3; ++k)
      image.rgb[3 * p + static_cast<std::size_t>(k)] = linear(src[channels >= 3 ? k : 0]);
  }
  return image;
}

// ---------------------------------------------------------------------------------------
// Radiance RGBE. OIIO 2.4's HDR writer (hdroutput.cpp + rgbe.cpp) writes only the program
// type, gamma, exposure and orientation into the header, so VIEW= and SOFTWARE= lines are
// impossible through it: this writer produces the header and the run-length encoded
// scanlines of Radiance's own fwritecolrs format.

/// Radiance's setcolr: a shared exponent from frexp of the largest component, mantissas
/// truncated to 8 bits. Non-finite or negative values write as 0 and huge values clamp.
std::array<std::uint8_t, 4> to_rgbe(float r, float g, float b) {
  const auto clean = [](float v) {
    if (!(v > 0.0f)) return 0.0;  // negative, zero, NaN
    return std::min(static_cast<double>(v), 1e38);  // +inf too; keeps the exponent < 256
  };
  const double c[3] = {clean(r), clean(g), clean(b)};
  const double d = std::max(c[0], std::max(c[1], c[2]));
  if (d <= 1e-32) return {0, 0, 0, 0};
  int e = 0;
  const double scale = std::frexp(d, &e) * 256.0 / d;
  std::array<std::uint8_t, 4> out{};
  for (int k = 0; k < 3; ++k) out[static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(c[k] * scale);
  out[3] = static_cast<std::uint8_t>(e + 128);
  return out;
}

/// One component of a scanline, run-length encoded: runs of 4..127 equal bytes as
/// (128 + count, value), everything else as literals (count 1..128, bytes).
void encode_component(const std::vector<std::uint8_t>& scan, int width, int component,
                      std::vector<std::uint8_t>& out) {
  constexpr int kMinRun = 4, kMaxRun = 127, kMaxLiteral = 128;
  const auto at = [&](int i) { return scan[4 * static_cast<std::size_t>(i) + static_cast<std::size_t>(component)]; };
  int j = 0;
  while (j < width) {
    int beg = j, run = 0;
    for (; beg < width; beg += run) {
      run = 1;
      while (run < kMaxRun && beg + run < width && at(beg + run) == at(beg)) ++run;
      if (run >= kMinRun) break;
    }
    if (beg >= width) {
      beg = width;
      run = 0;
    }
    while (j < beg) {
      const int n = std::min(kMaxLiteral, beg - j);
      out.push_back(static_cast<std::uint8_t>(n));
      for (int k = 0; k < n; ++k) out.push_back(at(j + k));
      j += n;
    }
    if (run >= kMinRun) {
      out.push_back(static_cast<std::uint8_t>(128 + run));
      out.push_back(at(beg));
      j = beg + run;
    }
  }
}

bool reserved_header_key(const std::string& key) {
  static constexpr std::string_view kReserved[] = {
      "FORMAT", "EXPOSURE", "COLORCORR", "PIXASPECT", "PRIMARIES", "VIEW", "SOFTWARE"};
  std::string upper = key;
  for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return std::find(std::begin(kReserved), std::end(kReserved), upper) != std::end(kReserved);
}

std::string one_line(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  return s;
}

Expected<void> write_hdr(const Image& image, const std::string& temp, const std::string& name,
                         const WriteOptions& options) {
  std::string header = "#?RADIANCE\n";
  for (const auto& [key, value] : options.attributes) {
    const std::string k = one_line(key);
    if (k.empty() || k.find('=') != std::string::npos || reserved_header_key(k)) continue;
    header += k + "=" + one_line(value) + "\n";
  }
  header += "SOFTWARE=RoD " ROD_VERSION "\n";
  if (!options.view_line.empty()) header += "VIEW= " + one_line(options.view_line) + "\n";
  header += "EXPOSURE=1\n";
  if (options.pixel_aspect > 0 && options.pixel_aspect != 1.0)
    header += fmt::format("PIXASPECT={}\n", options.pixel_aspect);
  header += "FORMAT=32-bit_rle_rgbe\n\n";
  header += fmt::format("-Y {} +X {}\n", image.height, image.width);

  std::FILE* f = std::fopen(temp.c_str(), "wb");
  if (!f) return fail(ErrorCode::io, fmt::format("{}: cannot create: {}", name, std::strerror(errno)));
  bool ok = std::fwrite(header.data(), 1, header.size(), f) == header.size();

  const int w = image.width;
  const bool rle = w >= 8 && w <= 0x7fff;  // Radiance's MINELEN..MAXELEN
  std::vector<std::uint8_t> scan(4 * static_cast<std::size_t>(w));
  std::vector<std::uint8_t> out;
  for (int y = 0; y < image.height && ok; ++y) {
    for (int x = 0; x < w; ++x) {
      const Rgb c = image.at(x, y);
      const auto e = to_rgbe(c.r, c.g, c.b);
      std::copy(e.begin(), e.end(), scan.begin() + 4 * x);
    }
    out.clear();
    if (rle) {
      out.insert(out.end(), {2, 2, static_cast<std::uint8_t>(w >> 8),
                             static_cast<std::uint8_t>(w & 0xff)});
      for (int k = 0; k < 4; ++k) encode_component(scan, w, k, out);
    } else {
      out = scan;
    }
    ok = std::fwrite(out.data(), 1, out.size(), f) == out.size();
  }
  ok = ok && std::fflush(f) == 0 && ::fsync(::fileno(f)) == 0;
  const int saved = errno;
  ok = (std::fclose(f) == 0) && ok;
  if (!ok) {
    return fail(ErrorCode::io,
                fmt::format("{}: write failed: {}", name, std::strerror(saved ? saved : errno)));
  }
  return {};
}

// ---------------------------------------------------------------------------------------
// OIIO writers (EXR, PNG, JPEG), the format chosen by name, not by the temporary file's
// extension.

Expected<void> write_with_oiio(const Image& image, const std::string& temp,
                               const std::string& name, ImageFormat format,
                               const WriteOptions& options) {
  const char* plugin = format == ImageFormat::exr ? "openexr"
                       : format == ImageFormat::png ? "png"
                                                     : "jpeg";
  auto out = OIIO::ImageOutput::create(plugin);
  if (!out) {
    return fail(ErrorCode::internal, fmt::format("{}: no OpenImageIO writer for {}: {}", name,
                                                 plugin, oiio_error(out.get())));
  }
  const bool linear = format == ImageFormat::exr;
  OIIO::ImageSpec spec(image.width, image.height, 3,
                       linear ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8);
  spec.attribute("Software", "RoD " ROD_VERSION);
  for (const auto& [key, value] : options.attributes)
    if (!key.empty()) spec.attribute(key, value);
  if (options.pixel_aspect > 0 && options.pixel_aspect != 1.0)
    spec.attribute("PixelAspectRatio", static_cast<float>(1.0 / options.pixel_aspect));
  std::vector<std::uint8_t> bytes;
  const void* pixels = image.rgb.data();
  if (linear) {
    // Uncompressed: the float mantissas of a rendered image are noise to zlib. On 500 x 500
    // frames (a 5-rpp corridor render, its 128-rpp reference) and the 480 x 360 demo, ZIP
    // saved 3.6-5 % of the file in 27-50 ms; no compression took 5-8 ms. The farm's
    // scheduler writes one per frame on the cores its workers render on.
    spec.attribute("compression", "none");
    spec.attribute("oiio:ColorSpace", "Linear");
    if (!options.view_line.empty()) spec.attribute("rod:view", options.view_line);
  } else {
    spec.attribute("oiio:ColorSpace", "sRGB");
    if (format == ImageFormat::jpeg)
      spec.attribute("CompressionQuality", std::clamp(options.jpeg_quality, 1, 100));
    // zlib level 1, not OIIO's 6: on 500 x 500 renders (AMD EPYC guest, best of 3) a
    // noisy path frame took 21 ms against 52 (level 4: 31) and came out 4 % smaller; a
    // smooth ic frame 11 ms against 29 (level 4: 18), 25 % larger. Rendered noise is what
    // zlib cannot shrink, and the farm's scheduler writes one per frame.
    if (format == ImageFormat::png) spec.attribute("png:compressionLevel", 1);
    bytes = to_srgb8(image, options.exposure, options.tonemap, options.white_point);
    pixels = bytes.data();
  }
  if (!out->open(temp, spec)) {
    return fail(ErrorCode::io, fmt::format("{}: cannot create: {}", name, oiio_error(out.get())));
  }
  const bool wrote = out->write_image(linear ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8,
                                      pixels);
  const bool closed = out->close();
  if (!wrote || !closed) {
    return fail(ErrorCode::io, fmt::format("{}: write failed: {}", name, oiio_error(out.get())));
  }
  // Flush the data to the disk before the rename makes the file visible.
  const int fd = ::open(temp.c_str(), O_RDONLY);
  if (fd < 0 || ::fsync(fd) != 0) {
    const int saved = errno;
    if (fd >= 0) ::close(fd);
    return fail(ErrorCode::io, fmt::format("{}: cannot sync: {}", name, std::strerror(saved)));
  }
  ::close(fd);
  return {};
}


}  // namespace

std::optional<ImageFormat> format_for_path(const fs::path& file) {
  const std::string ext = lower(file.extension().string());
  if (ext == ".exr") return ImageFormat::exr;
  if (ext == ".hdr" || ext == ".pic") return ImageFormat::hdr;
  if (ext == ".png") return ImageFormat::png;
  if (ext == ".jpg" || ext == ".jpeg") return ImageFormat::jpeg;
  return std::nullopt;
}

const char* supported_image_extensions() { return "exr, hdr, pic, png, jpg, jpeg"; }

Expected<Image> read_image(const fs::path& file) {
  const std::string name = file.string();
  std::error_code ec;
  if (!fs::exists(file, ec))
    return fail(ErrorCode::not_found, fmt::format("{}: no such image file", name));
  if (fs::is_directory(file, ec))
    return fail(ErrorCode::invalid_input, fmt::format("{}: is a folder, not an image", name));
  try {
    return read_with_oiio(file);
  } catch (const std::exception& e) {
    return fail(ErrorCode::invalid_input, fmt::format("{}: cannot read image: {}", name, e.what()));
  } catch (...) {
    return fail(ErrorCode::internal, fmt::format("{}: cannot read image", name));
  }
}

Expected<void> write_image(const Image& image, const fs::path& file, const WriteOptions& options) {
  const std::string name = file.string();
  const auto format = format_for_path(file);
  if (!format) {
    return fail(ErrorCode::unsupported,
                fmt::format("{}: unsupported image extension \"{}\", expected one of {}", name,
                            file.extension().string(), supported_image_extensions()));
  }
  if (!image.consistent() || image.empty()) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: cannot write a {}x{} image with {} values", name, image.width,
                            image.height, image.rgb.size()));
  }
  if (image.width > kMaxImageDimension || image.height > kMaxImageDimension ||
      image.pixel_count() > kMaxImagePixels) {
    return fail(ErrorCode::limit_exceeded,
                fmt::format("{}: {}x{} pixels, over the limit of {} per side and {} in all",
                            name, image.width, image.height, kMaxImageDimension,
                            kMaxImagePixels));
  }
  return write_file_atomically(file, name, [&](const fs::path& temp) -> Expected<void> {
    try {
      return *format == ImageFormat::hdr ? write_hdr(image, temp.string(), name, options)
                                         : write_with_oiio(image, temp.string(), name, *format, options);
    } catch (const std::exception& e) {
      return fail(ErrorCode::internal, fmt::format("{}: write failed: {}", name, e.what()));
    } catch (...) {
      return fail(ErrorCode::internal, fmt::format("{}: write failed", name));
    }
  });
}

}  // namespace rod
