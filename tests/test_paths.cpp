#include "test_paths.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

namespace rod::test {

namespace {

/// The folders that temp_dir made in this process. After the last test they are removed
/// if every test passed; kept, and named on stderr, if one failed (or with
/// ROD_KEEP_TEST_DIRS set), so that what a failed test wrote can be looked at.
class TempDirs : public ::testing::Environment {
 public:
  void add(const std::filesystem::path& dir) {
    std::lock_guard lock(m_mutex);
    m_dirs.push_back(dir);
  }
  void TearDown() override {
    std::lock_guard lock(m_mutex);
    const char* asked = std::getenv("ROD_KEEP_TEST_DIRS");
    const bool keep = (asked && *asked && std::string_view(asked) != "0") ||
                      !::testing::UnitTest::GetInstance()->Passed();
    for (const auto& dir : m_dirs) {
      std::error_code ignored;  // a folder already gone, or one a child process still fills
      if (keep)
        std::fprintf(stderr, "test folder kept: %s\n", dir.c_str());
      else
        std::filesystem::remove_all(dir, ignored);
    }
    m_dirs.clear();
  }

 private:
  std::mutex m_mutex;
  std::vector<std::filesystem::path> m_dirs;
};

// GoogleTest owns the environment; registering it during static initialisation is the
// documented way when main() is gtest_main's.
TempDirs* const g_temp_dirs =
    static_cast<TempDirs*>(::testing::AddGlobalTestEnvironment(new TempDirs));

}  // namespace

std::filesystem::path source_dir() { return ROD_SOURCE_DIR; }

std::filesystem::path shared_scenes_dir() {
  if (const char* env = std::getenv("ROD_SHARED_SCENES")) return env;
  const auto dir = source_dir().parent_path() / "shared" / "scenes";
  return std::filesystem::exists(dir) ? dir : std::filesystem::path{};
}

std::filesystem::path cli_path() { return ROD_CLI_PATH; }

std::filesystem::path temp_dir(const char* test_name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("rod-test-" + std::to_string(::getpid()) + "-" + test_name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  g_temp_dirs->add(dir);
  return dir;
}

std::string command_output(const std::string& shell_command) {
  std::string out;
  if (FILE* p = ::popen(shell_command.c_str(), "r")) {
    char buf[4096];
    std::size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
    ::pclose(p);
  }
  return out;
}

std::string rtrace_direct_irradiance(const std::filesystem::path& bin, const std::filesystem::path& dir,
                                     const std::string& scene, const std::string& points) {
  write_text(dir / "points.txt", points);
  const std::string b = bin.string(), lib = (bin.parent_path() / "lib").string();
  return command_output("cd " + dir.string() + " && export RAYPATH=.:" + lib + " && " + b + "/oconv " + scene +
                        " > scene.oct && " + b + "/rtrace -h -I -ab 0 -dj 0 -ds .02 -dt 0 -dc 1 scene.oct < points.txt");
}

std::string rtrace_rays(const std::filesystem::path& bin, const std::filesystem::path& dir, const std::string& scene,
                        const std::string& rays, const std::string& options) {
  write_text(dir / "rays.txt", rays);
  const std::string b = bin.string(), lib = (bin.parent_path() / "lib").string();
  return command_output("cd " + dir.string() + " && export RAYPATH=.:" + lib + " && " + b + "/oconv " + scene +
                        " > scene.oct && " + b + "/rtrace -w -h -ov " + options + " scene.oct < rays.txt");
}

namespace {

/// The folder of the pyradiance package that `python` imports; empty when it imports none.
std::filesystem::path pyradiance_dir(const std::string& python) {
  std::string dir = command_output(
      python + " -c 'import pyradiance,os;print(os.path.dirname(pyradiance.__file__))'"
               " 2>/dev/null");
  while (!dir.empty() && (dir.back() == '\n' || dir.back() == '\r')) dir.pop_back();
  return dir;
}

bool holds(const std::filesystem::path& dir, const char* tool) {
  return !dir.empty() && std::filesystem::exists(dir / tool);
}

}  // namespace

std::filesystem::path radiance_bin_dir(const char* tool) {
  if (const char* env = std::getenv("ROD_RADIANCE_BIN"); env && holds(env, tool)) return env;
  // Each lookup spawns python: done once per process, the system's only when needed.
  static const std::filesystem::path venv =
      pyradiance_dir((source_dir() / "bench/.venv/bin/python3").string());
  if (!venv.empty() && holds(venv / "bin", tool)) return venv / "bin";
  static const std::filesystem::path system = pyradiance_dir("python3");
  if (!system.empty() && holds(system / "bin", tool)) return system / "bin";
  return {};
}

CliRun run_cli(const std::string& args, const std::filesystem::path& dir) {
  const std::filesystem::path out_file = dir / "stdout.txt", err_file = dir / "stderr.txt";
  const std::string cmd = "cd '" + dir.string() + "' && '" + cli_path().string() + "' " + args +
                          " > '" + out_file.string() + "' 2> '" + err_file.string() + "'";
  const int raw = std::system(cmd.c_str());
  CliRun r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  const auto slurp = [](const std::filesystem::path& f) {
    std::ifstream in(f);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  r.out = slurp(out_file);
  r.err = slurp(err_file);
  return r;
}

void expect_switch_in_stats(const std::filesystem::path& dir, const std::string& args, const std::string& key,
                            const std::vector<std::pair<std::string, bool>>& cases) {
  for (const auto& [flags, value] : cases) {
    SCOPED_TRACE(flags);
    const CliRun run = run_cli("render " + flags + " " + args + " --stats s.json", dir);
    ASSERT_EQ(run.status, 0) << run.err;
    EXPECT_EQ(run.err.find("not used"), std::string::npos) << run.err;
    const std::string stats = command_output("cat " + (dir / "s.json").string());
    const std::string expected = "\"" + key + "\": " + (value ? "true" : "false");
    EXPECT_NE(stats.find(expected), std::string::npos) << stats;
  }
}

void write_text(const std::filesystem::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary);
  out << text;
}

}  // namespace rod::test
