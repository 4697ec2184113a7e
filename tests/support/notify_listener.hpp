#pragma once
/// @file
/// Test-only: the service manager's end of sd_notify(3). A NotifyListener binds an AF_UNIX
/// SOCK_DGRAM socket (a fresh temporary path, an abstract name, or a path the test chooses), so a
/// test can point $NOTIFY_SOCKET (or an SdNotifier) at path() and check what arrives: the exact
/// datagrams, and which process sent them (SO_PASSCRED, as systemd's NotifyAccess=main checks).
/// Used by sd_notify_test and by the daemon's end-to-end test (READY=1, periodic WATCHDOG=1,
/// STATUS=, STOPPING=1 from a real pdrd). Non-RT (test support).

#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace pdr::test {

class NotifyListener {
 public:
  /// Where a listener created without an explicit address lives.
  enum class Namespace {
    Filesystem,  ///< "<$TMPDIR or /tmp>/pdr-notify-XXXXXX/notify", removed with the listener
    Abstract,    ///< "@pdr-notify-<pid>-<n>-<random>", gone when the socket closes
  };

  /// One received notification.
  struct Datagram {
    std::string text;      ///< the datagram as sent, e.g. "READY=1\nSTATUS=running"
    pid_t sender_pid = 0;  ///< the sender's process id (the thread group id for any of its threads)
    uid_t sender_uid = 0;  ///< the sender's user id
  };

  /// Binds a listener at a new unique address. Non-RT.
  /// @throws std::system_error if the directory or socket cannot be made or bound.
  explicit NotifyListener(Namespace where = Namespace::Filesystem);
  /// Binds a listener at `address` ("/abs/path", which must not exist yet, or "@abstract"). The
  /// socket file that bind() creates is removed by the destructor. Non-RT.
  /// @throws std::system_error if it cannot be bound (EADDRINUSE, ...).
  /// @throws std::invalid_argument for an address that is not absolute or '@'-prefixed, or too long.
  explicit NotifyListener(std::string address);
  NotifyListener(const NotifyListener&) = delete;
  NotifyListener& operator=(const NotifyListener&) = delete;
  /// close(), then removes the socket file and the temporary directory it made.
  ~NotifyListener();

  /// The address to put in $NOTIFY_SOCKET. Non-RT.
  const std::string& path() const noexcept { return path_; }

  /// The next datagram's text, or nullopt if none arrives within `timeout` (or the listener is
  /// closed). Non-RT.
  std::optional<std::string> receive(std::chrono::milliseconds timeout);
  /// The next datagram with its sender's credentials, or nullopt after `timeout`. Non-RT.
  std::optional<Datagram> receive_datagram(std::chrono::milliseconds timeout);
  /// Receives until a datagram has a line equal to `assignment` ("READY=1"), or starting with it
  /// if it ends in '=' ("STATUS="); returns that datagram, or nullopt if `timeout` passes first.
  /// Datagrams received on the way stay in received(). Non-RT.
  std::optional<Datagram> wait_for(std::string_view assignment, std::chrono::milliseconds timeout);
  /// Every datagram received so far, oldest first. Non-RT.
  const std::vector<Datagram>& received() const noexcept { return received_; }

  /// Closes the socket but keeps a filesystem path in place, so that senders find a socket file
  /// nobody listens on (ECONNREFUSED). An abstract name simply disappears (ECONNREFUSED too).
  /// Non-RT.
  void close() noexcept;

 private:
  void bind_at(const std::string& address);

  std::string path_;
  std::string temp_dir_;  ///< made by the Filesystem constructor, removed by the destructor
  bool unlink_path_ = false;
  int fd_ = -1;
  std::vector<Datagram> received_;
};

/// True if `datagram` has the line `assignment`, or (for an `assignment` ending in '=') a line
/// starting with it. Non-RT.
bool has_assignment(std::string_view datagram, std::string_view assignment);

/// The value of the last `key`=… line of `datagram` (`key` without '='), or nullopt. Non-RT.
std::optional<std::string> notify_field(std::string_view datagram, std::string_view key);

}  // namespace pdr::test
