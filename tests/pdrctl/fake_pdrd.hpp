#pragma once
/// @file
/// A stand-in for pdrd's control socket in pdrctl's tests: a real AF_UNIX stream socket in a
/// temporary directory and a thread that answers each request line with what the test's script
/// says — canned replies, record lines, garbage, nothing at all, or a closed connection. Every
/// request line it receives is kept (raw and parsed) for the test to check. Test code only.

#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "support/temp_dir.hpp"

namespace pdr::ctl::test {

namespace fs = std::filesystem;
using nlohmann::json;

using pdr::test::TempDir;

/// {"ok":true,"id":<the request's>, members…} and its '\n', as pdrd's ControlServer lays a reply out.
inline std::string ok_line(const json& request, const json& members = json::object()) {
  json j = json::object();
  j["ok"] = true;
  if (request.is_object() && request.contains("id")) j["id"] = request["id"];
  for (auto it = members.begin(); it != members.end(); ++it) j[it.key()] = it.value();
  return j.dump() + "\n";
}

/// {"ok":false,"id":…,"error":{"code":…,"message":…}} and its '\n' (no id when `request` has none).
inline std::string error_line(const json& request, const std::string& code, const std::string& message) {
  json j = json::object();
  j["ok"] = false;
  if (request.is_object() && request.contains("id")) j["id"] = request["id"];
  j["error"] = {{"code", code}, {"message", message}};
  return j.dump() + "\n";
}

class FakePdrd {
 public:
  /// What to send back for one request line: raw text (each line with its '\n', or not), then
  /// optionally close the connection.
  struct Answer {
    std::vector<std::string> lines;
    bool close = false;
    bool stream = false;  ///< from now on, this connection gets the stream's lines (every kStreamPeriod)
  };
  /// The n-th line (n = 0, 1, … per connection) of a stream, with its '\n'.
  using Stream = std::function<std::string(std::uint64_t n)>;
  static constexpr std::chrono::milliseconds kStreamPeriod{10};
  /// Called on the server thread for each request line (parsed; a line that is not JSON is passed
  /// as a JSON string of its text).
  using Script = std::function<Answer(const json& request)>;

  /// Binds and listens at `path` (socket file mode 0666 unless the test chmods it) and starts serving.
  /// `greeting`: sent to each connection when it is accepted (and the connection then closed with
  /// `close_after_greeting`: pdrd's answer to a client beyond control.max_clients).
  FakePdrd(std::string path, Script script, Stream stream = {}, std::string greeting = {},
           bool close_after_greeting = false)
      : path_(std::move(path)),
        script_(std::move(script)),
        stream_(std::move(stream)),
        greeting_(std::move(greeting)),
        close_after_greeting_(close_after_greeting) {
    listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (listen_fd_ < 0) throw std::system_error(errno, std::generic_category(), "socket");
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    if (path_.size() >= sizeof(addr.sun_path)) throw std::invalid_argument("socket path too long: " + path_);
    std::memcpy(addr.sun_path, path_.c_str(), path_.size() + 1);
    if (::bind(listen_fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0)
      throw std::system_error(errno, std::generic_category(), "bind " + path_);
    ::chmod(path_.c_str(), 0666);
    if (::listen(listen_fd_, 16) != 0) throw std::system_error(errno, std::generic_category(), "listen");
    if (::pipe(stop_pipe_) != 0) throw std::system_error(errno, std::generic_category(), "pipe");
    thread_ = std::thread([this] { serve(); });
  }
  ~FakePdrd() {
    const char b = 'x';
    [[maybe_unused]] const ssize_t n = ::write(stop_pipe_[1], &b, 1);
    thread_.join();
    for (const Client& c : clients_) ::close(c.fd);
    ::close(listen_fd_);
    ::close(stop_pipe_[0]);
    ::close(stop_pipe_[1]);
    ::unlink(path_.c_str());
  }
  FakePdrd(const FakePdrd&) = delete;
  FakePdrd& operator=(const FakePdrd&) = delete;

  const std::string& path() const { return path_; }
  /// The request lines received so far, parsed (a non-JSON line as a JSON string).
  std::vector<json> requests() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return requests_;
  }
  /// Connections accepted so far.
  int connections() const { return connections_.load(); }

 private:
  struct Client {
    int fd = -1;
    std::string in;
    bool streaming = false;
    std::uint64_t next = 0;
  };

  void serve() {
    auto next_tick = std::chrono::steady_clock::now();
    for (;;) {
      const auto now = std::chrono::steady_clock::now();
      if (now >= next_tick) {
        for (Client& c : clients_)
          if (c.streaming && stream_ && c.fd >= 0) send_all(c.fd, stream_(c.next++));
        next_tick = now + kStreamPeriod;
      }
      std::vector<pollfd> fds{{stop_pipe_[0], POLLIN, 0}, {listen_fd_, POLLIN, 0}};
      for (const Client& c : clients_) fds.push_back({c.fd, POLLIN, 0});
      if (::poll(fds.data(), fds.size(), static_cast<int>(kStreamPeriod.count())) < 0 && errno != EINTR) return;
      if ((fds[0].revents & POLLIN) != 0) return;
      if ((fds[1].revents & POLLIN) != 0) {
        const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
        if (fd >= 0) {
          ++connections_;
          if (!greeting_.empty()) send_all(fd, greeting_);
          if (close_after_greeting_) ::close(fd);
          else clients_.push_back(Client{fd, {}});
        }
      }
      for (std::size_t i = 2; i < fds.size(); ++i) {
        if ((fds[i].revents & (POLLIN | POLLHUP | POLLERR)) == 0) continue;
        Client& c = clients_[i - 2];
        char buf[4096];
        const ssize_t n = ::recv(c.fd, buf, sizeof buf, MSG_DONTWAIT);
        if (n <= 0) {
          if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;
          ::close(c.fd);
          c.fd = -1;
          continue;
        }
        c.in.append(buf, static_cast<std::size_t>(n));
        std::size_t nl;
        while (c.fd >= 0 && (nl = c.in.find('\n')) != std::string::npos) {
          const std::string line = c.in.substr(0, nl);
          c.in.erase(0, nl + 1);
          json req;
          try {
            req = json::parse(line);
          } catch (const json::exception&) {
            req = line;
          }
          {
            std::lock_guard<std::mutex> lock(mutex_);
            requests_.push_back(req);
          }
          const Answer a = script_(req);
          for (const std::string& s : a.lines) send_all(c.fd, s);
          if (a.stream) c.streaming = true;
          if (a.close) {
            ::close(c.fd);
            c.fd = -1;
          }
        }
      }
      std::erase_if(clients_, [](const Client& c) { return c.fd < 0; });
    }
  }

  static void send_all(int fd, const std::string& s) {
    std::size_t off = 0;
    while (off < s.size()) {
      const ssize_t n = ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
      if (n > 0) {
        off += static_cast<std::size_t>(n);
      } else if (n < 0 && errno == EINTR) {
        continue;
      } else {
        return;  // the client went away
      }
    }
  }

  std::string path_;
  Script script_;
  Stream stream_;
  std::string greeting_;
  bool close_after_greeting_ = false;
  int listen_fd_ = -1;
  int stop_pipe_[2] = {-1, -1};
  std::vector<Client> clients_;  // the server thread's only
  mutable std::mutex mutex_;
  std::vector<json> requests_;
  std::atomic<int> connections_{0};
  std::thread thread_;
};

/// A record line as ControlServer's format_record() lays it out (the members in TraceWriter's column
/// order), with its '\n'; the numbers as given (JSON text).
inline std::string record_line(const std::string& t_s, const std::string& r, const std::string& y,
                               const std::string& u, const std::string& spool, const std::string& e,
                               const std::string& y_3, const std::string& u_2, const std::string& tau,
                               const std::string& faults, const std::string& flags, const std::string& wake,
                               const std::string& exec) {
  return "{\"record\":{\"t_s\":" + t_s + ",\"r\":" + r + ",\"y\":" + y + ",\"u\":" + u + ",\"spool_percent\":" + spool +
         ",\"e\":" + e + ",\"y_3\":" + y_3 + ",\"u_2\":" + u_2 + ",\"tau_s\":" + tau + ",\"faults\":" + faults +
         ",\"flags\":" + flags + ",\"wake_latency_us\":" + wake + ",\"exec_us\":" + exec + "}}\n";
}

/// The n-th record of a simple stream: t_s = 0.01·(n+1), r = 1.5, y = 1.25, u = 0.5, faults 1
/// (EncoderStale), flags 16 (controlled).
inline std::string simple_record(std::uint64_t n) {
  return record_line(std::to_string(0.01 * static_cast<double>(n + 1)), "1.5", "1.25", "0.5", "3.125", "0.25", "0",
                     "0", "0", "1", "16", "12.5", "3.5");
}

/// A status reply's members as supervisor_control.cpp's status_json() lays them out: every member,
/// with values a test can recognize.
inline json sample_status() {
  return json::parse(R"({
    "state": "controlling", "controller": "proposed", "rate_hz": 250, "bus": "socketcan can0",
    "uptime_s": 3723.5, "t_s": 3720.004, "r": 1.5, "y": 1.49873, "u": 2.3456, "spool_percent": 12.345,
    "e": 0.00127, "u_2": -0.0123, "tau_s": 3.4658,
    "faults": [
      {"name": "EncoderStale", "latched": true, "safe_state": true, "raised": 3, "last_raised_s": 3700.25},
      {"name": "Overrun", "latched": false, "safe_state": false, "raised": 1, "last_raised_s": null}
    ],
    "reference": {"source": "socket", "target": 1.5, "rate_limit_per_s": 1.0, "accel_limit_per_s2": null,
                  "min": -5.0, "max": 5.0, "operator_enabled": true, "plc_enabled": true},
    "retuner": {"state": "engaged", "f0_hz": 0.23, "tau_s": 3.4658, "retunes": 2,
                "last_estimate": {"f0_hz": 0.2301, "f0_sd_hz": 0.0004, "tau_s": 3.46},
                "last_decision": {"t_s": 300.0, "action": "retune", "f0_hz": 0.23, "tau_s": 3.4658,
                                  "confidence": 0.98, "detail": "moved by 6 sigma"}},
    "latency": {"window_s": 60,
                "wake_last_window": {"samples": 15000, "p50_us": 12.5, "p99_us": 40.25, "p999_us": 80.5, "max_us": 120.0},
                "exec_last_window": {"samples": 15000, "p50_us": 3.5, "p99_us": 7.25, "p999_us": 9.5, "max_us": 15.0},
                "wake_since_start": {"samples": 930001, "p50_us": 12.0, "p99_us": 41.0, "p999_us": 90.0, "max_us": 250.0},
                "exec_since_start": {"samples": 930001, "p50_us": 3.0, "p99_us": 8.0, "p999_us": 10.0, "max_us": 30.0}},
    "counters": {"cycles": 930001, "overruns": 1, "skipped": 2, "exec_over_period": 0, "safe_cycles": 250,
                 "disabled_cycles": 0, "encoder_frames": 929000, "encoder_rejected": 4, "setpoint_frames": 0,
                 "setpoint_rejected": 0, "setpoint_ignored": 0, "foreign_frames": 7, "error_frames": 0,
                 "rx_faults": 0, "kernel_dropped": 0, "valve_sent": 930001, "sync_sent": 930001, "tx_faults": 0,
                 "records_dropped": 0, "events_dropped": 0, "commands_applied": 3, "commands_refused": 1,
                 "encoder_rejected_by_reason": {"DlcTooShort": 3, "OutOfRange": 1},
                 "setpoint_rejected_by_reason": {}},
    "last_command": {"serial": 7, "cmd": "set-reference", "outcome": "refused",
                     "reason": "outside [reference.min, reference.max]", "t_s": 3701.5, "value": 9},
    "heartbeat_stalled": false, "clients": 1
  })");
}

}  // namespace pdr::ctl::test
