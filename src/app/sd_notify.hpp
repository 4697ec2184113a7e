#pragma once
/// @file
/// SdNotifier: the sd_notify(3) protocol, implemented here over one AF_UNIX SOCK_DGRAM socket instead
/// of through libsystemd, so the daemon behaves the same under systemd, in the tests and on hosts
/// without libsystemd.
///
/// Protocol (sd_notify(3), systemd.service(5)):
///  - $NOTIFY_SOCKET names the service manager's datagram socket: an absolute filesystem path
///    ("/run/systemd/notify") or, with a leading '@', a name in the abstract namespace (the '@'
///    becomes the leading NUL of sun_path, and the address length excludes any trailing NUL).
///  - One datagram is one notification: newline-separated KEY=VALUE assignments, e.g.
///    "READY=1\nSTATUS=running at 1 kHz".
///  - $WATCHDOG_USEC (decimal µs, > 0) asks for "WATCHDOG=1" at least that often (ping at half the
///    interval); $WATCHDOG_PID, when set, names the process the request is for, so a child that
///    inherited the environment does not take it as its own.
///  - The kernel stamps each datagram with the sender's credentials; the pid it reports is the
///    process id (thread group id), so with NotifyAccess=main any thread of the main process may
///    send, e.g. WATCHDOG=1 from a supervisor thread.
///
/// Every send is sendto(MSG_DONTWAIT | MSG_NOSIGNAL) on the socket opened at construction: it never
/// blocks (a full receive queue is EAGAIN) and never raises SIGPIPE. The destination is named on
/// every send rather than connect()ed once, so a manager that re-creates its socket (daemon-reexec)
/// is reached again and a listener that is not up yet costs one failed send, not a dead notifier.
///
/// Threading: the send calls may run concurrently from several threads (each is one sendto; the
/// last error is an atomic). Construction, move and destruction must not race with them.
/// Nothing here is RT-safe: the messages are composed in std::string. The daemon's RT loop publishes
/// a heartbeat; a non-RT supervisor thread calls watchdog().

#include <sys/socket.h>
#include <sys/types.h>
#include <sys/un.h>

#include <atomic>
#include <chrono>
#include <string>
#include <string_view>

namespace pdr::app {

class SdNotifier {
 public:
  /// A notifier configured from the environment: $NOTIFY_SOCKET (unset or empty: disabled),
  /// $WATCHDOG_USEC and $WATCHDOG_PID (see watchdog_interval()). The environment is left as it is.
  /// Call it before other threads start (getenv). Non-RT.
  /// @throws std::invalid_argument if $NOTIFY_SOCKET is set but is neither an absolute path nor
  ///         '@'-prefixed, or does not fit sun_path.
  /// @throws std::system_error if the socket cannot be created.
  static SdNotifier from_environment();

  /// A disabled notifier: every send returns false. Non-RT.
  SdNotifier() noexcept = default;

  /// A notifier sending to `socket_path` ("/abs/path" or "@abstract"; empty: disabled) that
  /// reports `watchdog_interval` (µs; zero: no watchdog requested). Non-RT.
  /// @throws std::invalid_argument for a malformed or too long path, or a negative interval.
  /// @throws std::system_error if socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC) fails.
  explicit SdNotifier(std::string socket_path, std::chrono::microseconds watchdog_interval = {});

  /// Takes over `other`'s socket; `other` is left disabled. Non-RT.
  SdNotifier(SdNotifier&& other) noexcept;
  /// Closes this socket and takes over `other`'s; `other` is left disabled. Non-RT.
  SdNotifier& operator=(SdNotifier&& other) noexcept;
  SdNotifier(const SdNotifier&) = delete;
  SdNotifier& operator=(const SdNotifier&) = delete;
  /// Closes the socket. Non-RT.
  ~SdNotifier();

  /// True when a notification socket is configured. Non-RT.
  bool enabled() const noexcept { return fd_ >= 0; }
  /// The socket address as given ("/run/systemd/notify", "@name"), empty when disabled. Non-RT.
  const std::string& socket_path() const noexcept { return path_; }
  /// The watchdog interval the manager asked for (µs), or zero: no watchdog requested, the request
  /// is for another process ($WATCHDOG_PID), $WATCHDOG_USEC is not a positive decimal number, or the
  /// notifier is disabled. Send watchdog() at least every interval / 2. Non-RT.
  std::chrono::microseconds watchdog_interval() const noexcept {
    return enabled() ? watchdog_interval_ : std::chrono::microseconds{};
  }

  /// Sends "READY=1\nSTATUS=<status>" (startup finished), the status made one line by one_line().
  /// Never throws (a failed allocation is a failed send, last_error() == ENOMEM). Non-RT.
  /// @return true if the datagram was sent; see notify().
  bool ready(std::string_view status) noexcept;
  /// Sends "STATUS=<status>", a one-line summary for `systemctl status`. Non-RT.
  bool status(std::string_view status) noexcept;
  /// Sends "WATCHDOG=1" (keep-alive). Non-RT (a syscall), but allocation-free.
  bool watchdog() noexcept;
  /// Sends "RELOADING=1\nMONOTONIC_USEC=<CLOCK_MONOTONIC now>\nSTATUS=<status>" when a reload
  /// (SIGHUP) starts; ready() ends it. Non-RT.
  bool reloading(std::string_view status) noexcept;
  /// Sends "STOPPING=1\nSTATUS=<status>" when shutdown starts. Non-RT.
  bool stopping(std::string_view status) noexcept;
  /// Sends `message` as one datagram, unchanged. Never throws. Non-RT.
  /// @return true if the whole datagram was sent. False when disabled (last_error() is then 0) or
  ///         when sendto failed (last_error() holds its errno: ENOENT or ECONNREFUSED when nobody
  ///         listens, EAGAIN when the listener's queue is full, ...).
  bool notify(std::string_view message) noexcept;

  /// errno of the most recent send, 0 if it succeeded or the notifier is disabled. Non-RT.
  int last_error() const noexcept { return last_error_.load(std::memory_order_relaxed); }

  /// The value of a STATUS= line: `status` with every CR/LF replaced by a space, so that it cannot
  /// end the line and inject another assignment. Non-RT.
  static std::string one_line(std::string_view status);

 private:
  bool send_with_status(std::string_view head, std::string_view status) noexcept;
  void close_socket() noexcept;

  std::string path_;
  sockaddr_un address_{};
  socklen_t address_size_ = 0;
  std::chrono::microseconds watchdog_interval_{};
  int fd_ = -1;
  std::atomic<int> last_error_{0};
};

/// Parses $WATCHDOG_USEC / $WATCHDOG_PID the way the manager sets them: `usec` must be a positive
/// decimal number of µs (no sign, no spaces; null or anything else: zero), and a non-null `pid`
/// must be the decimal `own_pid` (another pid or garbage: zero, the request is not ours). Non-RT.
std::chrono::microseconds parse_watchdog_interval(const char* usec, const char* pid, pid_t own_pid) noexcept;

}  // namespace pdr::app
