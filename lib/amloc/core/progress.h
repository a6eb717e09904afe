// A progress bar for long loops. It draws on stderr only when both stdout and
// stderr are terminals (so piped or redirected runs stay quiet), at most ~10
// times per second. Thread-safe: Advance() may be called from TBB workers.
#pragma once

#include <atomic>
#include <chrono>
#include <cstddef>
#include <mutex>
#include <string>

namespace amloc {

class ProgressBar {
 public:
  ProgressBar(std::string label, size_t total);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  void Advance(size_t n = 1);
  // Draws the final state and a newline (called by the destructor too).
  void Finish();
  // Whether this process draws progress at all (both stdout and stderr are
  // terminals, and AMLOC_NO_PROGRESS is unset).
  static bool Enabled();

 private:
  void Draw(size_t done);

  std::string label_;
  size_t total_;
  std::atomic<size_t> done_{0};
  bool enabled_;
  bool finished_ = false;
  std::mutex mutex_;
  std::chrono::steady_clock::time_point last_draw_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace amloc
