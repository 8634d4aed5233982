#pragma once
// Private to the `cavla` executable: a progress bar with ETA on stderr for long verbs.

#include <chrono>
#include <string>

namespace cavla::cli {

class ProgressBar {
 public:
  ProgressBar(std::string label, int total);
  /// Redraws at most every 0.25 s (and always at the end): "label [####....] 12/50  ETA 1m05s  note".
  void update(int done, const std::string& note = "");
  /// Ends the line.
  void finish();

 private:
  std::string label_;
  int total_;
  std::chrono::steady_clock::time_point start_, last_draw_;
  bool drawn_ = false;
};

/// "1m05s", "42s", "1h02m".
std::string format_duration(double seconds);

}  // namespace cavla::cli
