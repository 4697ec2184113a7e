#pragma once
/// @file
/// Test support for the executables' tests: a child process with its stdout and stderr in files,
/// and a free UDP port on loopback. Non-RT.

#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace pdr::test {

/// fork + execv of argv[0]; killed (SIGKILL) and reaped by the destructor if still running.
class ChildProcess {
 public:
  /// `env`: extra NAME=value entries; `in_child`: runs in the child before exec (setrlimit, setuid).
  /// @throws std::system_error if fork fails.
  explicit ChildProcess(const std::vector<std::string>& argv, const std::vector<std::string>& env = {},
                        std::function<void()> in_child = {});
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  pid_t pid() const noexcept { return pid_; }
  bool running() const noexcept { return pid_ > 0 && !status_; }
  void signal(int sig) const;
  /// Exit status (128 + signal for a killed child), or nullopt if still running after `timeout`
  /// (then it is killed).
  std::optional<int> wait(std::chrono::milliseconds timeout);
  std::string out() const;
  std::string err() const;
  /// stdout followed by stderr.
  std::string output() const { return out() + err(); }

 private:
  pid_t pid_ = -1;
  std::filesystem::path out_, err_;
  std::optional<int> status_;
};

/// A UDP port on 127.0.0.1 that was free a moment ago (bound to 0, read back, released).
std::uint16_t free_udp_port();

}  // namespace pdr::test
