#pragma once
/// Where the tests find their inputs on any checkout.
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace rod::test {

/// The project's source folder.
std::filesystem::path source_dir();
/// `../shared/scenes` beside the checkout, or $ROD_SHARED_SCENES; empty when absent.
std::filesystem::path shared_scenes_dir();
/// The `rod` binary built with the tests.
std::filesystem::path cli_path();
/// A fresh, empty temporary folder for one test. Removed after the process's last test
/// when all its tests passed; kept and named on stderr when one failed or when
/// ROD_KEEP_TEST_DIRS is set to anything but "" or "0".
std::filesystem::path temp_dir(const char* test_name);
/// All that `shell_command` writes to stdout (popen, read to the end, pclose); empty when
/// the shell cannot be started.
std::string command_output(const std::string& shell_command);
/// Radiance's direct irradiance at `points` (one "x y z nx ny nz" line each): oconv of
/// `scene` in `dir`, then `rtrace -h -I -ab 0 -dj 0 -ds .02 -dt 0 -dc 1` with Radiance's
/// binaries from `bin` and RAYPATH = .:bin/../lib (for rayinit.cal); its output text.
std::string rtrace_direct_irradiance(const std::filesystem::path& bin, const std::filesystem::path& dir,
                                     const std::string& scene, const std::string& points);
/// What rtrace gives for the rays in `rays` (one "x y z dx dy dz" line each): oconv of
/// `scene` in `dir`, then `rtrace -w -h -ov OPTIONS` with Radiance's binaries from `bin`
/// and RAYPATH = .:bin/../lib; its output text.
std::string rtrace_rays(const std::filesystem::path& bin, const std::filesystem::path& dir, const std::string& scene,
                        const std::string& rays, const std::string& options);
/// The folder holding Radiance's executable `tool`: $ROD_RADIANCE_BIN, else pyradiance's
/// bin folder as `import pyradiance` finds it in <source>/bench/.venv/bin/python3, else in
/// the system python3; empty when none holds `tool`.
std::filesystem::path radiance_bin_dir(const char* tool);

/// What a run of the `rod` binary gave: its exit status (-1 when it did not exit), and
/// all it wrote to stdout and stderr.
struct CliRun {
  int status = -1;
  std::string out;
  std::string err;
};

/// Runs `rod ARGS` (ARGS as shell words) in folder `dir`; its outputs go through files in
/// `dir` (stdout.txt, stderr.txt).
CliRun run_cli(const std::string& args, const std::filesystem::path& dir);

/// For each (flags, value) of `cases`: `rod render FLAGS ARGS --stats s.json` in `dir`
/// exits 0 without an "options not used" warning, and its stats hold `"key": value`
/// (an rpict switch such as -i, -dv, -bv).
void expect_switch_in_stats(const std::filesystem::path& dir, const std::string& args, const std::string& key,
                            const std::vector<std::pair<std::string, bool>>& cases);

/// Writes `text` to `file` as it is (no newline added).
void write_text(const std::filesystem::path& file, const std::string& text);

}  // namespace rod::test
