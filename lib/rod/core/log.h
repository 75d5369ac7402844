#pragma once
/// lib logs only through the "rod" logger (STYLE.md).
#include <memory>

#include <spdlog/spdlog.h>

namespace rod {

/// The library's logger, created on first use (stderr, colour when a terminal).
std::shared_ptr<spdlog::logger> logger();

}  // namespace rod
