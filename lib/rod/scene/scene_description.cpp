#include "rod/scene/scene_description.h"

#include <fmt/format.h>

namespace rod {

std::string to_string(const SourceLocation& where) {
  // fmt rather than string concatenation: GCC 12 at -O3 raises a false -Wrestrict on the latter.
  return where.line > 0 ? fmt::format("{}:{}", where.file, where.line) : where.file;
}

}  // namespace rod
