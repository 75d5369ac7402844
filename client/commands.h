#pragma once
/// The subcommands of `rod`.
#include <string>
#include <vector>

namespace rod::cli {

/// `rod render SCENE... -o OUT [rpict options] [--method path --spp N ...]`.
int run_render(const std::vector<std::string>& args);
/// `rod diff TEST REFERENCE [--mask M]`: prints metrics as JSON.
int run_diff(const std::vector<std::string>& args);
/// `rod flicker PATTERN [--frames A:B] [--json]`: temporal stability of a frame sequence.
int run_flicker(const std::vector<std::string>& args);

/// The farm (farm_commands.cpp): submit a render, follow it, list, cancel, fetch; and
/// `rod farm`, an embedded scheduler with local workers.
int run_submit(const std::vector<std::string>& args);
int run_watch(const std::vector<std::string>& args);
int run_jobs(const std::vector<std::string>& args);
int run_cancel(const std::vector<std::string>& args);
int run_fetch(const std::vector<std::string>& args);
int run_farm(const std::vector<std::string>& args);

}  // namespace rod::cli
