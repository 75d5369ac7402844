#include "test_paths.h"

#include <cstdlib>
#include <string>

#include <unistd.h>

namespace rod::test {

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
  return dir;
}

}  // namespace rod::test
