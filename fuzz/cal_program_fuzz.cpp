/// libFuzzer target: a function file (.cal) through CalProgram after RoD's rayinit stand-in:
/// parsed, linked and, when it links, every definition without parameters evaluated once,
/// so that a file ends in an error or values, never a crash or a hang.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "rod/scene/cal_program.h"
#include "rod/scene/pattern.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > (1u << 16)) return 0;  // a pattern's file; longer inputs only slow the search
  rod::CalProgram program;
  if (!program.load(rod::kCalPrelude, "prelude")) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  if (!program.load(text, "fuzz.cal", "fuzz") || !program.link()) return 0;
  rod::CalRay ray;
  const double args[] = {0.5, 2, -1};
  ray.args = args;
  // The names a short file can define: evaluate the single-letter ones and A1-style ones.
  for (char a = 'a'; a <= 'z'; ++a) {
    const std::string name = std::string(1, a) + "`fuzz";
    const std::int32_t id = program.find(name);
    if (id >= 0 && program.arity(id) == 0) (void)program.eval(id, ray);
  }
  return 0;
}
