#include "subprocess.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include "cavla_bridge/participant.hpp"

namespace cavla {

Subprocess::Subprocess(const std::vector<std::string>& argv) {
  if (argv.empty()) throw BridgeError("Subprocess: no command");
  int out[2], in[2];
  if (::pipe(out) != 0 || ::pipe(in) != 0) throw BridgeError("Subprocess: pipe failed");
  pid_ = ::fork();
  if (pid_ < 0) throw BridgeError("Subprocess: fork failed");
  if (pid_ == 0) {
    ::dup2(out[1], STDOUT_FILENO);
    ::dup2(in[0], STDIN_FILENO);
    ::close(out[0]);
    ::close(out[1]);
    ::close(in[0]);
    ::close(in[1]);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    ::execv(args[0], args.data());
    ::_exit(127);
  }
  ::close(out[1]);
  ::close(in[0]);
  out_ = ::fdopen(out[0], "r");
  in_fd_ = in[1];
}

Subprocess::~Subprocess() {
  kill();
  if (out_) std::fclose(out_);
  close_stdin();
}

std::string Subprocess::line() {
  char buf[65536];
  if (!out_ || !std::fgets(buf, sizeof buf, out_)) return "";
  std::string s(buf);
  if (!s.empty() && s.back() == '\n') s.pop_back();
  return s;
}

void Subprocess::close_stdin() {
  if (in_fd_ >= 0) ::close(in_fd_);
  in_fd_ = -1;
}

void Subprocess::kill() {
  if (pid_ <= 0) return;
  ::kill(pid_, SIGKILL);
  ::waitpid(pid_, nullptr, 0);
  pid_ = -1;
}

int Subprocess::wait() {
  if (pid_ <= 0) return -1;
  int status = 0;
  ::waitpid(pid_, &status, 0);
  pid_ = -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace cavla
