#pragma once
/// The Radiance scene loader: reads scene files as oconv does (src/common/readobj.c,
/// fgetword.c, readfargs.c), expands inline commands (`!xform` and `!genbox` natively,
/// others through /bin/sh when allowed), resolves every modifier and alias, and checks
/// what RoD implements.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string_view>
#include <vector>

#include "rod/core/expected.h"
#include "rod/scene/scene_description.h"

namespace rod {

struct LoadOptions {
  /// Run inline commands other than xform and genbox through `/bin/sh -c`. Off: such a
  /// command is an error naming it (a scene file cannot run programs unless asked to).
  bool allow_commands = false;
  /// Where scene files named on the command line are found and where commands run, as
  /// oconv's working directory. Empty: the current directory.
  std::filesystem::path working_dir;
  /// Where `!xform` looks for a file it names that does not start with `/` or `.`
  /// (Radiance's RAYPATH; relative entries are taken from the directory xform runs in).
  /// Empty: "." only.
  std::vector<std::filesystem::path> xform_search_path;

  /// Files that patterns name must lie below working_dir (a farm job's bundle): an
  /// absolute name or one that climbs out is an error.
  bool confine_to_working_dir = false;

  std::uint64_t max_file_bytes = 256ull << 20;  ///< one scene file, pattern file or command's output
  std::uint64_t max_objects = 50'000'000;       ///< objects in the loaded scene
  std::uint64_t max_arguments = 1'000'000;      ///< words in one argument list
  int max_include_depth = 32;                   ///< nesting of !xform files and commands
  std::uint64_t max_xform_copies = 1'000'000;   ///< xform -a count, -i count, copies per command
  /// A command still running after this many seconds is killed (0: wait for ever).
  double command_timeout_s = 600.0;
};

/// Loads scene files in order, as `oconv file...` does. A "file" that starts with '!' is an
/// inline command, as oconv takes it from its command line. Objects come out in oconv's
/// order with every inline command expanded; `modifier` indexes resolved (most recent
/// earlier definition of that name among modifiers, -1 for void), aliases copied
/// (`mod alias new old`: old's type and arguments with modifier `mod`; `inherit alias new
/// old`: with old's modifier; alias_of = old). The octree and mesh files that `instance` and
/// `mesh` objects name are read once each into SceneDescription::prototypes (instances inside
/// an octree flattened); patterns, textures and mixtures are kept and warned about once per type.
/// Quadrics with a negative radius are flipped as Radiance does; degenerate ones (zero
/// radius, illegal ring radii, zero-length axis) are skipped with a warning, as Radiance
/// skips them.
/// Errors say `file:line: type "name": what, expected ...`.
[[nodiscard]] Expected<SceneDescription> load_radiance(std::span<const std::filesystem::path> files,
                                                       const LoadOptions& options);

/// Parses scene text as if read from a file named `file_name` in options.working_dir
/// (tests and fuzzing). Inline commands in it behave as in load_radiance.
[[nodiscard]] Expected<SceneDescription> parse_radiance_text(std::string_view text,
                                                             std::string_view file_name,
                                                             const LoadOptions& options);

}  // namespace rod
