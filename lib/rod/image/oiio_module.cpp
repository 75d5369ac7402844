// librod_oiio.so: OpenImageIO behind rod/image/oiio_module.h, loaded by image_io on demand.
#include "rod/image/oiio_module.h"

#include <algorithm>
#include <memory>
#include <string_view>

#include <OpenImageIO/imageio.h>

namespace {

using rod::oiio_module::RawImage;

std::string tidy(std::string e) {
  if (e.empty()) e = OIIO::geterror();
  std::replace(e.begin(), e.end(), '\n', ' ');
  while (!e.empty() && e.back() == ' ') e.pop_back();
  return e.empty() ? std::string("unknown OpenImageIO error") : e;
}

bool starts_like_radiance(const std::string& file) {
  char magic[2] = {};
  return rod::oiio_module::read_first_bytes(file, magic, 2) && magic[0] == '#' && magic[1] == '?';
}

bool read(const std::string& file, int max_side, std::uint64_t max_pixels, RawImage& out, bool& too_large,
          std::string& error) {
  too_large = false;
  // Radiance pictures are often named .pic, which OpenImageIO takes for Softimage's
  // format: a file that starts with Radiance's "#?" goes to its HDR reader whatever its
  // name.
  std::unique_ptr<OIIO::ImageInput> in;
  if (starts_like_radiance(file)) {
    in = OIIO::ImageInput::create("hdr");
    OIIO::ImageSpec opened;
    if (in && !in->open(file, opened)) {
      error = tidy(in->geterror());
      return false;
    }
  } else {
    in = OIIO::ImageInput::open(file);
  }
  if (!in) {
    error = tidy(std::string());
    return false;
  }
  const OIIO::ImageSpec spec = in->spec();
  out.width = spec.width;
  out.height = spec.height;
  out.channels = spec.nchannels;
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0) return true;  // image_io says empty
  const std::uint64_t pixels = std::uint64_t(spec.width) * std::uint64_t(spec.height);
  if (spec.width > max_side || spec.height > max_side || pixels > max_pixels || spec.depth > 1) {
    too_large = true;
    return false;
  }
  out.channels = std::min(spec.nchannels, 3);
  out.data.resize(pixels * std::uint64_t(out.channels));
  if (!in->read_image(0, 0, 0, out.channels, OIIO::TypeDesc::FLOAT, out.data.data())) {
    error = tidy(in->geterror());
    return false;
  }
  out.format_name = in->format_name();
  in->close();
  out.integer = spec.format.basetype != OIIO::TypeDesc::FLOAT && spec.format.basetype != OIIO::TypeDesc::HALF &&
                spec.format.basetype != OIIO::TypeDesc::DOUBLE;
  out.colorspace = spec.get_string_attribute("oiio:ColorSpace");
  out.gamma = spec.get_float_attribute("oiio:Gamma", 0.0f);
  return true;
}

bool write_rgb8(const std::string& file, const char* plugin, int width, int height, const std::uint8_t* rgb,
                const std::vector<std::pair<std::string, std::string>>& attributes, int quality, std::string& error) {
  auto out = OIIO::ImageOutput::create(plugin);
  if (!out) {
    error = std::string("no OpenImageIO writer for ") + plugin + ": " + tidy(std::string());
    return false;
  }
  OIIO::ImageSpec spec(width, height, 3, OIIO::TypeDesc::UINT8);
  for (const auto& [key, value] : attributes)
    if (!key.empty()) spec.attribute(key, value);
  spec.attribute("oiio:ColorSpace", "sRGB");
  spec.attribute("CompressionQuality", quality);
  if (!out->open(file, spec)) {
    error = "cannot create: " + tidy(out->geterror());
    return false;
  }
  const bool wrote = out->write_image(OIIO::TypeDesc::UINT8, rgb);
  const bool closed = out->close();
  if (!wrote || !closed) {
    error = "write failed: " + tidy(out->geterror());
    return false;
  }
  return true;
}

const rod::oiio_module::Ops kOps{rod::oiio_module::kVersion, &read, &write_rgb8};

}  // namespace

extern "C" const rod::oiio_module::Ops* rod_oiio_module_ops() { return &kOps; }
