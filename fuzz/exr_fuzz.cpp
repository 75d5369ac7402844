/// libFuzzer target: bytes as an EXR file through read_image, which reads EXR with
/// OpenEXR (rod/image/image_io.cpp). The first four bytes are set to OpenEXR's magic so
/// that every input takes that path (others go to the OpenImageIO module, not ours to
/// fuzz). Properties beyond "no crash": an error names the file, and an image read has
/// 3 floats per pixel within the size limits.
///
/// Seeds: any EXR files, e.g. `rod render ... -o seed.exr` at a few small sizes.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include "rod/image/image_io.h"

namespace {

void require(bool ok) {
  if (!ok) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 4) return 0;
  static const std::string file = "/tmp/rod_exr_fuzz_" + std::to_string(::getpid()) + ".exr";
  std::FILE* f = std::fopen(file.c_str(), "wb");
  if (!f) return 0;
  const unsigned char magic[4] = {0x76, 0x2f, 0x31, 0x01};
  const bool wrote = std::fwrite(magic, 1, 4, f) == 4 && std::fwrite(data + 4, 1, size - 4, f) == size - 4;
  std::fclose(f);
  if (!wrote) return 0;
  auto image = rod::read_image(file);
  if (image) {
    require(image->width > 0 && image->height > 0);
    require(image->width <= rod::kMaxImageDimension && image->height <= rod::kMaxImageDimension);
    require(image->rgb.size() == std::size_t(image->width) * std::size_t(image->height) * 3);
  } else {
    require(image.error().message.find(file) != std::string::npos);
  }
  return 0;
}
