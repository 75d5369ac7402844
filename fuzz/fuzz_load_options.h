#pragma once
/// The loader's options for fuzz targets that read Radiance text: inline commands refused
/// and small limits, so that every input ends quickly in objects or one error; logging off
/// (warnings about patterns and materials are expected).
#include <cstdint>

#include "rod/core/log.h"
#include "rod/scene/radiance_parser.h"

namespace rod::fuzz {

inline LoadOptions load_options(std::uint64_t max_objects) {
  LoadOptions o;
  o.allow_commands = false;
  o.working_dir = "/nonexistent/rod-fuzz";  // !xform finds no relative file
  o.max_file_bytes = 1 << 20;
  o.max_objects = max_objects;
  o.max_arguments = 10'000;
  o.max_include_depth = 8;
  o.max_xform_copies = 1'000;
  o.command_timeout_s = 1.0;
  logger()->set_level(spdlog::level::off);
  return o;
}

}  // namespace rod::fuzz
