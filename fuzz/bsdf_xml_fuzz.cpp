/// libFuzzer target: BSDF data files (LBNL WINDOW XML with Klems matrices, KlemsBsdf):
/// each input parsed, and a file that parses looked up, its albedos read and sampled in
/// all four parts at directions across both hemispheres, so that a file ends in an
/// error or in values. Seeds: Radiance's test/renders/sawtooth.xml, tests/lib's files.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "rod/scene/klems_bsdf.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > (1u << 20)) return 0;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  auto bsdf = rod::KlemsBsdf::parse(bytes, "fuzz.xml");
  if (!bsdf) return 0;
  const rod::KlemsBsdf& b = **bsdf;
  for (const rod::KlemsPart p : {rod::KlemsPart::rf, rod::KlemsPart::rb, rod::KlemsPart::tf, rod::KlemsPart::tb})
    for (float t = 0; t < 3.2f; t += 0.41f)
      for (float a = 0; a < 6.3f; a += 0.77f) {
        const rod::Vec3f in{std::sin(t) * std::cos(a), std::sin(t) * std::sin(a), std::cos(t)};
        const rod::Vec3f out{-in.y, in.z, -in.x};
        (void)b.value(p, in, out);
        (void)b.smoothed_value(p, in, out);
        (void)b.albedo(p, in);
        (void)b.pdf(p, in, out);
        rod::Vec3f drawn;
        float pdf = 0;
        (void)b.sample(p, in, t / 3.2f, a / 6.3f, 0.999f, drawn, pdf);
      }
  return 0;
}
