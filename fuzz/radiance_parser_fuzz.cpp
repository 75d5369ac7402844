/// libFuzzer target: Radiance scene text through the loader, with inline commands refused
/// and small limits, so that every input ends quickly in objects or one error.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz_load_options.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const rod::LoadOptions options = rod::fuzz::load_options(100'000);
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto scene = rod::parse_radiance_text(text, "fuzz.rad", options);
  if (scene) {
    // Every resolved modifier points at an earlier object.
    for (std::size_t i = 0; i < scene->objects.size(); ++i) {
      const auto m = scene->objects[i].modifier;
      if (m >= std::int32_t(i) || m < -1) __builtin_trap();
    }
  }
  return 0;
}
