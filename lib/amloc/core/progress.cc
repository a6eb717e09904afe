#include "amloc/core/progress.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>

namespace amloc {

bool ProgressBar::Enabled() {
  if (std::getenv("AMLOC_NO_PROGRESS") != nullptr) return false;
  return isatty(STDOUT_FILENO) && isatty(STDERR_FILENO);
}

ProgressBar::ProgressBar(std::string label, size_t total)
    : label_(std::move(label)), total_(total), enabled_(Enabled()) {
  start_ = last_draw_ = std::chrono::steady_clock::now();
}

ProgressBar::~ProgressBar() { Finish(); }

void ProgressBar::Advance(size_t n) {
  const size_t done = done_.fetch_add(n) + n;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock() || finished_) return;
  if (now - last_draw_ < std::chrono::milliseconds(100) && done < total_) return;
  last_draw_ = now;
  Draw(done);
}

void ProgressBar::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (!enabled_) return;
  Draw(done_.load());
  std::fputc('\n', stderr);
  std::fflush(stderr);
}

void ProgressBar::Draw(size_t done) {
  constexpr int kWidth = 30;
  const double frac = total_ > 0 ? std::min(1.0, double(done) / double(total_)) : 1.0;
  const int filled = static_cast<int>(frac * kWidth);
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double eta = frac > 0 ? elapsed * (1.0 - frac) / frac : 0.0;
  std::string bar(filled, '#');
  bar.resize(kWidth, '.');
  std::fprintf(stderr, "\r%s [%s] %zu/%zu %5.1f%% %.1fs eta %.1fs ", label_.c_str(),
               bar.c_str(), done, total_, 100.0 * frac, elapsed, eta);
  std::fflush(stderr);
}

}  // namespace amloc
