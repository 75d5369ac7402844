/// libFuzzer target: Radiance scene text through the loader, with inline commands refused
/// and small limits, so that every input ends quickly in objects or one error.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "rod/core/log.h"
#include "rod/scene/radiance_parser.h"

namespace {

const rod::LoadOptions& fuzz_options() {
  static const rod::LoadOptions options = [] {
    rod::LoadOptions o;
    o.allow_commands = false;
    o.working_dir = "/nonexistent/rod-fuzz";  // !xform finds no relative file
    o.max_file_bytes = 1 << 20;
    o.max_objects = 100'000;
    o.max_arguments = 10'000;
    o.max_include_depth = 8;
    o.max_xform_copies = 1'000;
    o.command_timeout_s = 1.0;
    rod::logger()->set_level(spdlog::level::off);  // warnings about patterns are expected
    return o;
  }();
  return options;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto scene = rod::parse_radiance_text(text, "fuzz.rad", fuzz_options());
  if (scene) {
    // Every resolved modifier points at an earlier object.
    for (std::size_t i = 0; i < scene->objects.size(); ++i) {
      const auto m = scene->objects[i].modifier;
      if (m >= std::int32_t(i) || m < -1) __builtin_trap();
    }
  }
  return 0;
}
