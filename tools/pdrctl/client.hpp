#pragma once
/// @file
/// The client end of pdrd's control socket (src/app/control_server.hpp is the transport, and
/// src/app/supervisor_control.cpp the commands): a Unix stream socket, newline-delimited JSON, one
/// request object per line, one reply line per request, record lines after a subscribe.
///
///   request   {"cmd":"NAME", ...arguments, "id": n}
///   reply     {"ok":true, "id":n, ...}   or   {"ok":false, "id":n, "error":{"code":"…","message":"…"}}
///   record    {"record":{"t_s":…,"r":…,…}}
///
/// A Connection is blocking in the caller's sense only: every wait is a poll(2) against a deadline
/// the caller gives, so nothing waits longer than it was told. Errors are exceptions naming what
/// went wrong: ConnectError (pdrctl's exit status 3) and ProtocolError (exit status 4; TimeoutError
/// is the kind of it that means "nothing within the deadline"). Single-threaded.

#include <chrono>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace pdr::ctl {

using Clock = std::chrono::steady_clock;

/// pdrctl's exit statuses (documented in its --help).
enum ExitStatus : int {
  kExitOk = 0,        ///< done
  kExitRefused = 1,   ///< pdrd answered {"ok":false,...}: its error code and message on stderr
  kExitUsage = 2,     ///< bad command line (or a FILE that cannot be written)
  kExitConnect = 3,   ///< cannot connect: no socket, permission denied, nobody listening
  kExitProtocol = 4,  ///< no reply within --timeout-s, a malformed reply, the connection lost
};

/// Cannot connect to the socket; the message names the path and the reason.
class ConnectError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// The daemon's side broke the protocol: a line that is not a JSON object, a reply without a
/// boolean "ok", the connection closed before the reply, a send or receive error.
class ProtocolError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// Nothing (or not a whole line) arrived before the deadline.
class TimeoutError : public ProtocolError {
 public:
  using ProtocolError::ProtocolError;
};

/// One line from the daemon: its text (without the '\n') and the parsed object.
struct Message {
  std::string line;
  nlohmann::json json;
  /// A record line of a subscription ({"record":{…}}, no "ok").
  bool is_record() const { return json.contains("record") && !json.contains("ok"); }
};

/// A reply, classified.
struct Reply {
  bool ok = false;
  nlohmann::json body;   ///< the whole reply object
  std::string code;      ///< error.code when !ok
  std::string message;   ///< error.message when !ok
  std::string line;      ///< the reply's text as received
};

/// Longest line accepted from the daemon (a status reply is a few kB).
inline constexpr std::size_t kMaxLineBytes = std::size_t{16} << 20;

/// Parses one line into a Message. @throws ProtocolError for text that is not a JSON object.
Message parse_message(std::string line);

/// Classifies `m` as the reply to the request with id `expected_id`. A reply without an "id" is
/// accepted only as an error: the server's connection-level errors (busy at connect, too_long,
/// request_timeout, idle_timeout, bad_json) carry none. @throws ProtocolError for a record line, a
/// missing or non-boolean "ok", another request's id, or an error without a string code.
Reply to_reply(const Message& m, std::uint64_t expected_id);

/// "code: message" of an error line ({"ok":false,"error":{…}}), with or without an id; nullopt for
/// anything else.
std::optional<std::string> error_of(const Message& m);

class Connection {
 public:
  /// Connects to the socket at `path`. A listener whose backlog is full (EAGAIN) is retried until
  /// `deadline`. @throws ConnectError saying which of: the path is too long for a Unix socket (or
  /// empty), no such file (and whether its directory exists), not a socket, permission denied (with
  /// the file's mode and owner), nobody listening (ECONNREFUSED: pdrd is not running, a stale
  /// socket), not accepting before the deadline, another errno.
  Connection(std::string path, Clock::time_point deadline);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  const std::string& path() const noexcept { return path_; }
  int fd() const noexcept { return fd_; }

  /// Sends {"cmd":cmd, <args' members>, "id":n} as one line and returns n (1, 2, … per
  /// connection). `args` is an object or null. @throws TimeoutError, ProtocolError.
  std::uint64_t send(std::string_view cmd, const nlohmann::json& args, Clock::time_point deadline);

  /// The next line, waiting until `deadline` at most; nullopt when no whole line arrived by then.
  /// A deadline in the past only takes what is already buffered or readable now (no wait).
  /// @throws ProtocolError: the connection closed ("closed by pdrd", with a partial line if one was
  /// pending), a receive error, a line over kMaxLineBytes or not a JSON object.
  std::optional<Message> next(Clock::time_point deadline);

  /// send() and then the reply to it, waiting until `deadline`. Record lines that arrive meanwhile
  /// are skipped. When the send fails because the server closed the connection, an error line it
  /// left (busy) is the reply. @throws TimeoutError ("no reply to CMD from pdrd at PATH" — the
  /// caller says within how long), ProtocolError.
  Reply call(std::string_view cmd, const nlohmann::json& args, Clock::time_point deadline);

 private:
  /// Reads what the socket has, waiting until `deadline` for the first byte. False at the deadline.
  bool fill(Clock::time_point deadline);
  std::optional<Message> take();

  std::string path_;
  int fd_ = -1;
  std::string in_;
  std::size_t scanned_ = 0;  // bytes of in_ already searched for '\n'
  std::uint64_t next_id_ = 1;
};

}  // namespace pdr::ctl
