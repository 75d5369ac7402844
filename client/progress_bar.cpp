#include "progress_bar.h"

#include <cstdio>

#include <unistd.h>

namespace rod::cli {

ProgressBar::ProgressBar(std::string label)
    : m_label(std::move(label)), m_enabled(::isatty(STDERR_FILENO) == 1),
      m_start(std::chrono::steady_clock::now()) {}

ProgressBar::~ProgressBar() { finish(); }

void ProgressBar::update(std::int64_t done, std::int64_t total) {
  if (!m_enabled || total <= 0) return;
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                      std::chrono::steady_clock::now() - m_start).count();
  std::int64_t next = m_next_draw_ms.load(std::memory_order_relaxed);
  if (ms < next || !m_next_draw_ms.compare_exchange_strong(next, ms + 100)) return;
  const double f = double(done) / double(total);
  constexpr int width = 40;
  const int filled = int(f * width + 0.5);
  const double eta = f > 0 ? (double(ms) / 1000.0) * (1 - f) / f : 0;
  std::fprintf(stderr, "\r%s [%.*s%*s] %3d%%  %.1f s, %.0f s left ", m_label.c_str(), filled,
               "########################################", width - filled, "", int(f * 100 + 0.5),
               double(ms) / 1000.0, eta);
  std::fflush(stderr);
  m_drawn = true;
}

void ProgressBar::finish() {
  if (m_drawn.exchange(false)) {
    std::fprintf(stderr, "\r%*s\r", 100, "");
    std::fflush(stderr);
  }
}

}  // namespace rod::cli
