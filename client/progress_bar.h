#pragma once
/// A progress bar on stderr for long renders: shown only when stderr is a terminal and
/// the work has run for more than a second; redrawn at most ten times a second.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

namespace rod::cli {

class ProgressBar {
 public:
  explicit ProgressBar(std::string label);
  ~ProgressBar();
  /// Thread-safe; cheap when nothing needs drawing.
  void update(std::int64_t done, std::int64_t total);
  void finish();

 private:
  std::string m_label;
  bool m_enabled = false;
  std::chrono::steady_clock::time_point m_start;
  std::atomic<std::int64_t> m_next_draw_ms{1000};
  std::atomic<bool> m_drawn{false};
};

}  // namespace rod::cli
