#pragma once
/// Where the tests find their inputs on any checkout.
#include <filesystem>

namespace rod::test {

/// The project's source folder.
std::filesystem::path source_dir();
/// `../shared/scenes` beside the checkout, or $ROD_SHARED_SCENES; empty when absent.
std::filesystem::path shared_scenes_dir();
/// The `rod` binary built with the tests.
std::filesystem::path cli_path();
/// A fresh, empty temporary folder for one test (removed at exit by the OS's tmp policy).
std::filesystem::path temp_dir(const char* test_name);

}  // namespace rod::test
