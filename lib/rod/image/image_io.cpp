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
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string_view>

#include <dlfcn.h>
#include <png.h>
#include <zlib.h>  // Z_RLE

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfVersion.h>
#include <fmt/format.h>

#include "rod/core/atomic_file.h"
#include "rod/image/oiio_module.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

/// True when a w x h image is over kMaxImageDimension per side or kMaxImagePixels in all.
bool over_limits(long long width, long long height) {
  return width > kMaxImageDimension || height > kMaxImageDimension ||
         std::size_t(width) * std::size_t(height) > kMaxImagePixels;
}

/// The error for an image over the limits (over_limits), naming the file.
tl::unexpected<Error> over_limits_error(const std::string& name, long long width, long long height) {
  return fail(ErrorCode::limit_exceeded, fmt::format("{}: {}x{} pixels, over the limit of {} per side and {} in all",
                                                     name, width, height, kMaxImageDimension, kMaxImagePixels));
}

/// The OpenImageIO module (oiio_module.h), loaded at the first file that needs it: from
/// $ROD_OIIO_MODULE, else where the build put it, else by name (LD_LIBRARY_PATH).
Expected<const oiio_module::Ops*> oiio() {
  static const Expected<const oiio_module::Ops*> loaded = []() -> Expected<const oiio_module::Ops*> {
    std::vector<std::string> tried;
    if (const char* env = std::getenv("ROD_OIIO_MODULE"); env && *env) tried.emplace_back(env);
#ifdef ROD_OIIO_MODULE
    tried.emplace_back(ROD_OIIO_MODULE);
#endif
    tried.emplace_back("librod_oiio.so");
    std::string errors;
    for (const std::string& path : tried) {
      void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (!handle) {
        const char* e = ::dlerror();
        errors += fmt::format("{}{}", errors.empty() ? "" : "; ", e ? e : path);
        continue;
      }
      using Entry = const oiio_module::Ops* (*)();
      const auto entry = reinterpret_cast<Entry>(::dlsym(handle, "rod_oiio_module_ops"));
      const oiio_module::Ops* ops = entry ? entry() : nullptr;
      if (ops && ops->version == oiio_module::kVersion) return ops;
      errors += fmt::format("{}{}: not RoD's OpenImageIO module of this version", errors.empty() ? "" : "; ", path);
    }
    return fail(ErrorCode::unsupported, "OpenImageIO module not found: " + errors);
  }();
  return loaded;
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
  auto ops = oiio();
  if (!ops) return fail(ops.error().code, fmt::format("{}: cannot read image: {}", name, ops.error().message));
  oiio_module::RawImage raw;
  bool too_large = false;
  std::string error;
  if (!(*ops)->read(name, kMaxImageDimension, kMaxImagePixels, raw, too_large, error)) {
    if (too_large) return over_limits_error(name, raw.width, raw.height);
    return fail(ErrorCode::invalid_input, fmt::format("{}: cannot read image: {}", name, error));
  }
  if (raw.width <= 0 || raw.height <= 0 || raw.channels <= 0) {
    return fail(ErrorCode::invalid_input,
                fmt::format("{}: empty image ({}x{}, {} channels)", name, raw.width, raw.height, raw.channels));
  }
  const std::size_t pixels = static_cast<std::size_t>(raw.width) * static_cast<std::size_t>(raw.height);
  const int channels = raw.channels;
  std::vector<float>& data = raw.data;
  if (raw.format_name == "hdr" && channels == 3) centre_rgbe_steps(data);

  // Integer files are display-referred: sRGB unless their metadata says otherwise.
  const bool integer = raw.integer;
  const std::string space = lower(raw.colorspace);
  const float gamma = raw.gamma;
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

  Image image(raw.width, raw.height);
  for (std::size_t p = 0; p < pixels; ++p) {
    const float* src = &data[p * static_cast<std::size_t>(channels)];
    for (int k = 0; k < 3; ++k)
      image.rgb[3 * p + static_cast<std::size_t>(k)] = linear(src[channels >= 3 ? k : 0]);
  }
  return image;
}

/// True when the file starts with OpenEXR's magic number.
bool is_exr(const fs::path& file) {
  char magic[4] = {};
  return oiio_module::read_first_bytes(file.string(), magic, 4) && Imf::isImfMagic(magic);
}

/// An EXR through OpenEXR: R, G and B when it has them, else Y (or its first channel) as
/// grey, any pixel type read as float, the data window's pixels.
Expected<Image> read_exr(const fs::path& file) {
  const std::string name = file.string();
  Imf::InputFile in(name.c_str());
  const Imath::Box2i dw = in.header().dataWindow();
  const long long w = static_cast<long long>(dw.max.x) - dw.min.x + 1, h = static_cast<long long>(dw.max.y) - dw.min.y + 1;
  const Imf::ChannelList& list = in.header().channels();
  if (w <= 0 || h <= 0 || list.begin() == list.end())
    return fail(ErrorCode::invalid_input, fmt::format("{}: empty image ({}x{})", name, w, h));
  if (over_limits(w, h)) return over_limits_error(name, w, h);
  std::vector<std::string> channels;
  if (list.findChannel("R") && list.findChannel("G") && list.findChannel("B")) channels = {"R", "G", "B"};
  else if (list.findChannel("Y")) channels = {"Y"};
  else channels = {list.begin().name()};
  Image image(static_cast<int>(w), static_cast<int>(h));
  constexpr std::size_t kPixel = 3 * sizeof(float);
  Imf::FrameBuffer frame;
  for (std::size_t k = 0; k < channels.size(); ++k)
    frame.insert(channels[k], Imf::Slice::Make(Imf::FLOAT, &image.rgb[k], dw, kPixel, kPixel * std::size_t(w)));
  in.setFrameBuffer(frame);
  in.readPixels(dw.min.y, dw.max.y);
  if (channels.size() == 1)
    for (std::size_t p = 0; p < image.rgb.size(); p += 3) image.rgb[p + 1] = image.rgb[p + 2] = image.rgb[p];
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
// EXR (OpenEXR), PNG (libpng), JPEG (OpenImageIO's module): the format chosen by name, not
// by the temporary file's extension.

/// Flushes `temp` to the disk, so that the rename makes a complete file visible.
Expected<void> sync_file(const std::string& temp, const std::string& name) {
  const int fd = ::open(temp.c_str(), O_RDONLY);
  if (fd < 0 || ::fsync(fd) != 0) {
    const int saved = errno;
    if (fd >= 0) ::close(fd);
    return fail(ErrorCode::io, fmt::format("{}: cannot sync: {}", name, std::strerror(saved)));
  }
  ::close(fd);
  return {};
}

Expected<void> write_exr(const Image& image, const std::string& temp, const std::string& name,
                         const WriteOptions& options) {
  const float aspect = options.pixel_aspect > 0 && options.pixel_aspect != 1.0
                           ? static_cast<float>(1.0 / options.pixel_aspect) : 1.0f;
  Imf::Header header(image.width, image.height, aspect);
  // Uncompressed: the float mantissas of a rendered image are noise to zlib. On 500 x 500
  // frames (a 5-rpp corridor render, its 128-rpp reference) and the 480 x 360 demo, ZIP
  // saved 3.6-5 % of the file in 27-50 ms; no compression took 5-8 ms. The farm's
  // scheduler writes one per frame on the cores its workers render on.
  header.compression() = Imf::NO_COMPRESSION;
  header.insert("Software", Imf::StringAttribute("RoD " ROD_VERSION));  // the caller's may replace it
  for (const auto& [key, value] : options.attributes)
    if (!key.empty()) header.insert(key, Imf::StringAttribute(value));
  if (!options.view_line.empty()) header.insert("rod:view", Imf::StringAttribute(options.view_line));
  for (const char* c : {"R", "G", "B"}) header.channels().insert(c, Imf::Channel(Imf::FLOAT));
  Imf::FrameBuffer frame;
  constexpr std::size_t kPixel = 3 * sizeof(float);
  auto* base = reinterpret_cast<char*>(const_cast<float*>(image.rgb.data()));
  for (std::size_t k = 0; k < 3; ++k)
    frame.insert(k == 0 ? "R" : k == 1 ? "G" : "B",
                 Imf::Slice(Imf::FLOAT, base + k * sizeof(float), kPixel, kPixel * std::size_t(image.width)));
  {
    Imf::OutputFile out(temp.c_str(), header);
    out.setFrameBuffer(frame);
    out.writePixels(image.height);
  }
  return sync_file(temp, name);
}

/// libpng reports errors by longjmp: the callback keeps the message, and write_png_rows
/// creates no C++ object between its setjmp and libpng's calls.
void png_error_message(png_structp png, png_const_charp message) {
  auto* error = static_cast<std::string*>(png_get_error_ptr(png));
  if (error) *error = message ? message : "libpng error";
  png_longjmp(png, 1);
}
void png_ignore_warning(png_structp, png_const_charp) {}

bool write_png_rows(std::FILE* f, int width, int height, const std::uint8_t* rgb, png_text* text, int texts,
                    std::string& error) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, png_error_message, png_ignore_warning);
  if (!png) {
    error = "libpng: out of memory";
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, info ? &info : nullptr);
    if (error.empty()) error = "libpng: out of memory";
    return false;
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_sRGB_gAMA_and_cHRM(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
  png_set_text(png, info, text, texts);
  // The "up" row filter and zlib's run-length strategy. Rendered noise is what zlib cannot
  // shrink, and the farm's scheduler writes one per frame while its workers wait. On
  // 500 x 500 renders (AMD EPYC guest, zlib alone, best of 3), against level 1 with no
  // filter (what this wrote before, itself 2.5 x faster than zlib's default):
  // - a noisy 1-5 rpp path frame: 7 ms against 16, 720 kB against 550;
  // - a smooth ic frame: 6 ms against 6, 183 kB against 230;
  // - the colonnade, mostly flat: 27 kB against 30 in 1.4 ms.
  // The whole write of the path frame's preview at the farm's assembly (sRGB, zlib, file,
  // sync): 18.5 ms against 27, medians of 4 frames.
  png_set_compression_level(png, 1);
  png_set_compression_strategy(png, Z_RLE);
  png_set_filter(png, 0, PNG_FILTER_UP);
  png_write_info(png, info);
  for (int y = 0; y < height; ++y)
    png_write_row(png, rgb + std::size_t(y) * std::size_t(width) * 3);
  png_write_end(png, info);
  png_destroy_write_struct(&png, &info);
  return true;
}

Expected<void> write_8bit(const Image& image, const std::string& temp, const std::string& name, ImageFormat format,
                          const WriteOptions& options) {
  const std::vector<std::uint8_t> bytes = to_srgb8(image, options.exposure, options.tonemap, options.white_point);
  std::vector<std::pair<std::string, std::string>> attributes = options.attributes;
  if (std::none_of(attributes.begin(), attributes.end(), [](const auto& a) { return a.first == "Software"; }))
    attributes.emplace_back("Software", "RoD " ROD_VERSION);
  std::string error;
  if (format == ImageFormat::jpeg) {
    auto ops = oiio();
    if (!ops) return fail(ops.error().code, fmt::format("{}: cannot write: {}", name, ops.error().message));
    if (!(*ops)->write_rgb8(temp, "jpeg", image.width, image.height, bytes.data(), attributes,
                            std::clamp(options.jpeg_quality, 1, 100), error))
      return fail(ErrorCode::io, fmt::format("{}: {}", name, error));
    return sync_file(temp, name);
  }
  std::vector<png_text> text;
  for (auto& [key, value] : attributes) {
    if (key.empty() || key.size() > 79) continue;  // PNG's keyword limit
    png_text t{};
    t.compression = PNG_TEXT_COMPRESSION_NONE;
    t.key = key.data();
    t.text = value.data();
    t.text_length = value.size();
    text.push_back(t);
  }
  std::FILE* f = std::fopen(temp.c_str(), "wb");
  if (!f) return fail(ErrorCode::io, fmt::format("{}: cannot create: {}", name, std::strerror(errno)));
  bool ok = write_png_rows(f, image.width, image.height, bytes.data(), text.data(), int(text.size()), error);
  if (std::fclose(f) != 0 && ok) error = std::strerror(errno), ok = false;
  if (!ok) return fail(ErrorCode::io, fmt::format("{}: write failed: {}", name, error));
  return sync_file(temp, name);  // as the EXR and JPEG writers, which close their files themselves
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
    return is_exr(file) ? read_exr(file) : read_with_oiio(file);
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
  if (over_limits(image.width, image.height)) return over_limits_error(name, image.width, image.height);
  return write_file_atomically(file, name, [&](const fs::path& temp) -> Expected<void> {
    try {
      switch (*format) {
        case ImageFormat::hdr: return write_hdr(image, temp.string(), name, options);
        case ImageFormat::exr: return write_exr(image, temp.string(), name, options);
        case ImageFormat::png:
        case ImageFormat::jpeg: break;
      }
      return write_8bit(image, temp.string(), name, *format, options);
    } catch (const std::exception& e) {
      return fail(ErrorCode::internal, fmt::format("{}: write failed: {}", name, e.what()));
    } catch (...) {
      return fail(ErrorCode::internal, fmt::format("{}: write failed", name));
    }
  });
}

}  // namespace rod
