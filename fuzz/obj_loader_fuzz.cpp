// libFuzzer target: any bytes as OBJ text must give a scene or an error, never a crash,
// a hang or an out-of-bounds read. MTL files are not read (empty mtl folder).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "rod/scene/obj_loader.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto scene = rod::load_obj_text(text, {}, "fuzz.obj");
  if (scene) {
    for (const auto& object : scene->objects) {
      // Every polygon refers to a material defined before it.
      if (object.type == "polygon" &&
          (object.modifier < 0 ||
           static_cast<std::size_t>(object.modifier) >= scene->objects.size()))
        __builtin_trap();
    }
  }
  return 0;
}
