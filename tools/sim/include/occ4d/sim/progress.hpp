#pragma once
// A one-line progress bar on stderr for long batch jobs (generation, evaluation).
// On a terminal it redraws in place; otherwise it prints a line every 10%, so logs stay short.

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <mutex>
#include <string>

namespace occ4d::sim {

class ProgressBar {
 public:
  ProgressBar(std::string label, size_t total, bool enabled = true)
      : label_(std::move(label)),
        total_(total),
        enabled_(enabled),
        tty_(isatty(fileno(stderr)) != 0),
        start_(std::chrono::steady_clock::now()) {
    draw(0);
  }
  /// Thread-safe; `done` only grows.
  void update(size_t done) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (done <= shown_) return;
    shown_ = done;
    draw(done);
  }
  void finish() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (enabled_ && tty_) std::fputc('\n', stderr);
  }

 private:
  void draw(size_t done) {
    if (!enabled_) return;
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const double frac = total_ ? double(done) / double(total_) : 1.0;
    if (!tty_) {
      const int decile = int(frac * 10.0);
      if (done != 0 && done != total_ && decile == last_decile_) return;
      last_decile_ = decile;
    }
    constexpr int kWidth = 30;
    const int filled = int(frac * kWidth);
    std::string bar(size_t(filled), '#');
    bar.append(size_t(kWidth - filled), '.');
    const double eta = done ? secs / double(done) * double(total_ - done) : 0.0;
    std::fprintf(stderr, "%s%s [%s] %zu/%zu  %.1f s elapsed, ~%.0f s left%s", tty_ ? "\r" : "",
                 label_.c_str(), bar.c_str(), done, total_, secs, eta, tty_ ? "   " : "\n");
    std::fflush(stderr);
  }

  std::string label_;
  size_t total_;
  bool enabled_, tty_;
  std::chrono::steady_clock::time_point start_;
  std::mutex mutex_;
  size_t shown_ = 0;
  int last_decile_ = -1;
};

}  // namespace occ4d::sim
