#pragma once
// Private: a child process with its stdin and stdout on pipes (the bench's peer and the tests'
// second process). The destructor kills it.

#include <sys/types.h>

#include <cstdio>
#include <string>
#include <vector>

namespace cavla {

class Subprocess {
 public:
  /// Starts argv[0] with the given arguments. Throws BridgeError when it cannot.
  explicit Subprocess(const std::vector<std::string>& argv);
  ~Subprocess();
  Subprocess(const Subprocess&) = delete;
  Subprocess& operator=(const Subprocess&) = delete;

  /// The next line of its stdout without the newline; empty at the end of its output.
  std::string line();
  /// Closes its stdin (the peer's signal to finish).
  void close_stdin();
  void kill();
  /// Waits for it to exit; its exit status, or -1 when it was killed by a signal.
  int wait();

 private:
  pid_t pid_ = -1;
  FILE* out_ = nullptr;
  int in_fd_ = -1;
};

}  // namespace cavla
