#include "progress.hpp"

#include <cmath>
#include <cstdio>
#include <iostream>

namespace cavla::cli {

std::string format_duration(double seconds) {
  const long s = std::lround(std::max(0.0, seconds));
  char buf[32];
  if (s >= 3600) {
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", s / 3600, (s % 3600) / 60);
  } else if (s >= 60) {
    std::snprintf(buf, sizeof buf, "%ldm%02lds", s / 60, s % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%lds", s);
  }
  return buf;
}

ProgressBar::ProgressBar(std::string label, int total)
    : label_(std::move(label)), total_(std::max(1, total)), start_(std::chrono::steady_clock::now()) {}

void ProgressBar::update(int done, const std::string& note) {
  const auto now = std::chrono::steady_clock::now();
  if (drawn_ && done < total_ && now - last_draw_ < std::chrono::milliseconds(250)) return;
  last_draw_ = now;
  drawn_ = true;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const int width = 24, filled = static_cast<int>(width * static_cast<double>(done) / total_);
  std::string bar(static_cast<size_t>(filled), '#');
  bar += std::string(static_cast<size_t>(width - filled), '.');
  std::string eta = done > 0 ? "ETA " + format_duration(elapsed / done * (total_ - done)) : "ETA --";
  if (done >= total_) eta = "took " + format_duration(elapsed);
  std::cerr << "\r" << label_ << " [" << bar << "] " << done << "/" << total_ << "  " << eta << "  " << note << "\033[K"
            << std::flush;
}

void ProgressBar::finish() {
  if (drawn_) std::cerr << "\n";
  drawn_ = false;
}

}  // namespace cavla::cli
