#include "rod/core/log.h"

#include <spdlog/sinks/stdout_color_sinks.h>

namespace rod {

std::shared_ptr<spdlog::logger> logger() {
  static const std::shared_ptr<spdlog::logger> instance = [] {
    auto existing = spdlog::get("rod");
    if (existing) return existing;
    auto created = spdlog::stderr_color_mt("rod");
    created->set_pattern("rod: %^%l%$: %v");
    return created;
  }();
  return instance;
}

}  // namespace rod
