#pragma once
/// @file
/// ControlServer: the transport of pdrd's local control socket (docs/control_socket.md). A Unix
/// stream socket at a filesystem path; newline-delimited JSON, one request object per line, one reply
/// line per request, and record lines for subscribers. The server owns the framing, the limits, the
/// server-side errors and the subscriptions; every other command goes to the Handler it was given
/// (the command semantics are not this class's business).
///
///   request   {"cmd":"NAME", ...arguments, "id": any}          ("id" optional, echoed)
///   reply     {"ok":true, "id":…, ...}   or   {"ok":false, "id":…, "error":{"code":"…","message":"…"}}
///   record    {"record":{"t_s":…,"r":…,"y":…,…}}              (subscribers only, after the reply)
///
/// What the server answers itself (error codes): bad_json (not JSON, not an object, invalid UTF-8,
/// nesting deeper than kMaxDepth), bad_request ("cmd" missing or not a string), bad_argument
/// (subscribe's rate_hz), internal (the handler threw), and, each followed by closing the client,
/// too_long, request_timeout, idle_timeout and busy. "subscribe" and "unsubscribe" are the server's
/// own commands.
///
/// Threading contract: one non-RT thread — the supervisor's — calls everything, constructor and
/// destructor included. Nothing blocks: the listening socket and every client socket are
/// non-blocking, every recv/send is MSG_DONTWAIT (send also MSG_NOSIGNAL), and the work of one
/// service() is bounded (accepts per call, bytes read and requests handled per client per call).
/// A client that does not read is never waited for: its output is queued in user space up to
/// Params::max_output_bytes, beyond which it is dropped.
///
/// Error policy: the constructor throws (socket setup is start-up). service() and publish() never
/// throw for anything a client does: a client's error is a reply line, a counter, and at worst that
/// client closed; an exception escaping one client's handling (std::bad_alloc, say) drops that client
/// and is counted (Stats::internal_errors).
///
/// Security: the socket file's mode and group are the gate (connect(2) needs write permission on
/// it, so a peer outside the group gets EACCES before the server sees it). Each client's SO_PEERCRED
/// (pid, uid, gid at connect time) is recorded at accept and passed to the handler with every request.
/// Non-RT.

#include <poll.h>
#include <sys/types.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "runtime/telemetry.hpp"

namespace pdr::app {

/// The peer's credentials, as SO_PEERCRED reported them at accept (the connecting process's pid and
/// its effective uid/gid at connect time). The defaults (-1) mean "unknown": a PeerCred that was never
/// filled in must not look like root's.
struct PeerCred {
  pid_t pid = 0;                        ///< 0: unknown
  uid_t uid = static_cast<uid_t>(-1);   ///< -1: unknown
  gid_t gid = static_cast<gid_t>(-1);   ///< -1: unknown
};

/// One parsed request line, as the handler sees it.
struct ControlRequest {
  std::string cmd;         ///< the "cmd" member (a string)
  nlohmann::json msg;      ///< the whole request object, "cmd" and "id" included (the handler reads its arguments)
  PeerCred peer;           ///< the client's credentials (at accept)
  std::uint64_t client = 0;  ///< the client's serial (1, 2, … in accept order), for logs
};

class ControlServer {
 public:
  using Clock = std::chrono::steady_clock;

  /// Deepest nesting of arrays/objects a request may have (the request object itself is depth 1).
  /// Checked by a scan of the line before it is parsed, so a hostile line costs one pass over its bytes.
  static constexpr int kMaxDepth = 16;
  /// Most connections one service() accepts (the rest wait in the listen backlog).
  static constexpr int kMaxAcceptsPerPass = 32;
  /// The listen(2) backlog.
  static constexpr int kListenBacklog = 64;
  /// How long accepting pauses after accept4 reported EMFILE/ENFILE/ENOBUFS/ENOMEM: the pending
  /// connection keeps the listening socket readable, so without a pause the caller's poll() would spin.
  static constexpr std::chrono::milliseconds kAcceptPause{100};

  /// Settings. The constructor checks them (std::invalid_argument).
  struct Params {
    std::string path;                       ///< socket path, e.g. /run/pdr/pdrd.sock (< 108 bytes); its directory must exist
    mode_t mode = 0660;                     ///< permission bits of the socket file (chmod after bind; ≤ 0777)
    std::optional<gid_t> group;             ///< the socket file's group (chown(path, -1, group) after bind) when set
    std::size_t max_clients = 16;           ///< further connections: accepted, sent one "busy" line, closed (≥ 1)
    std::size_t max_request_bytes = 65536;  ///< a longer line (without its '\n'): "too_long", then closed (≥ 16)
    std::size_t max_output_bytes = 1 << 20; ///< a client whose unsent output exceeds this is dropped (≥ 4096)
    std::size_t max_read_bytes_per_pass = 65536;      ///< bytes read from one client per service() (≥ 1)
    std::chrono::milliseconds request_timeout{5000};  ///< a started line must end within this (> 0)
    std::chrono::milliseconds idle_timeout{600000};   ///< a non-subscribed client silent this long is closed (> 0)
    double max_subscribe_hz = 1000.0;       ///< the highest subscription rate: the loop rate (the caller sets it)
    std::size_t max_requests_per_pass = 8;  ///< requests handled per client per service() (≥ 1)
  };

  /// Answers one request (any "cmd" but subscribe/unsubscribe). Returns the reply's members as an
  /// object; the server adds "ok":true unless the object sets a boolean "ok" itself, and always sets
  /// "id" to the request's (a handler's own "id" is dropped). null is taken as {}. A std::exception
  /// it throws becomes {"ok":false,"error":{"code":"internal","message":what()}} and the server goes
  /// on. Called from service() only; it must not call service() or the destructor (publish(),
  /// stats() and clients() are fine).
  using Handler = std::function<nlohmann::json(const ControlRequest&)>;

  /// What the server counted. All monotonically increasing.
  struct Stats {
    std::uint64_t accepted = 0;         ///< connections taken as clients
    std::uint64_t refused_full = 0;     ///< connections beyond max_clients: sent "busy", closed
    std::uint64_t accept_errors = 0;    ///< accept4 failures other than EAGAIN/EINTR/ECONNABORTED
    std::uint64_t accept_emfile = 0;    ///< of which EMFILE/ENFILE/ENOBUFS/ENOMEM (accepting paused kAcceptPause)
    std::uint64_t closed_by_peer = 0;   ///< clients gone by EOF, ECONNRESET or EPIPE
    std::uint64_t peer_resets = 0;      ///< of which ECONNRESET/EPIPE (recv or send)
    std::uint64_t io_errors = 0;        ///< clients closed for another recv/send errno (last_errno)
    std::uint64_t dropped_slow = 0;     ///< clients dropped because their unsent output exceeded max_output_bytes
    std::uint64_t dropped_timeout = 0;  ///< clients closed because a started line did not end within request_timeout
    std::uint64_t dropped_idle = 0;     ///< clients closed after idle_timeout without a byte (not subscribed)
    std::uint64_t too_long = 0;         ///< lines longer than max_request_bytes (the client closed)
    std::uint64_t bad_json = 0;         ///< bad_json replies
    std::uint64_t bad_request = 0;      ///< bad_request replies
    std::uint64_t bad_argument = 0;     ///< bad_argument replies (the server's own commands)
    std::uint64_t requests = 0;         ///< non-empty lines taken (every reply above and below included)
    std::uint64_t handler_calls = 0;    ///< requests passed to the handler
    std::uint64_t handler_errors = 0;   ///< handler calls that threw (internal replies)
    std::uint64_t subscribes = 0;       ///< accepted subscribe requests
    std::uint64_t records_sent = 0;     ///< record lines queued to subscribers
    std::uint64_t bytes_received = 0;   ///< bytes read from clients
    std::uint64_t bytes_sent = 0;       ///< bytes written to clients
    std::uint64_t internal_errors = 0;  ///< exceptions caught while serving one client (that client dropped)
    int last_errno = 0;                 ///< errno of the last counted socket error
  };

  /// Validates `p`, removes a stale socket file at p.path (a socket nobody accepts on: ECONNREFUSED),
  /// binds, sets mode and group, and listens (non-blocking, SOCK_CLOEXEC). Non-RT.
  /// @throws std::invalid_argument for invalid Params or an empty handler.
  /// @throws std::system_error naming the path: EADDRINUSE "another pdrd is serving PATH" when
  ///         something accepts on it; EEXIST when PATH exists and is not a socket (it is never
  ///         removed); ENOENT when its directory is missing; ENAMETOOLONG; the errno of a failed
  ///         socket/bind/chown/chmod/listen otherwise.
  ControlServer(Params p, Handler h);
  /// Closes every client and the listening socket, and unlinks the path if it is still the socket
  /// this server bound (not one another process has put there since). Non-RT.
  ~ControlServer();
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  /// Appends the listening socket (POLLIN; left out while accepting is paused) and every client that
  /// has something to wait for (POLLIN while its input is open; POLLOUT while output is pending) to
  /// `fds`. service() does not read revents: it tries every socket, non-blocking. Non-RT.
  void add_poll_fds(std::vector<pollfd>& fds) const;

  /// One pass: accept, read, parse, dispatch (handler, subscribe), write, time out, close. Never
  /// blocks; bounded work (see Params). `now` is the caller's steady clock: every timeout is judged
  /// by it (tests pass their own). Non-RT.
  void service(Clock::time_point now);

  /// Queues `rec` as one record line to every subscriber it is due for (decimation by rec.t_s: the
  /// first record after subscribing, then the first at or after each further 1/rate_hz of t_s, on the
  /// grid of that first record, so the rate does not drift). Formats the line once, and only when a
  /// subscriber is due; a subscriber whose unsent output then exceeds max_output_bytes is dropped.
  /// Never blocks, never writes (service() does). Non-RT.
  void publish(const runtime::CycleRecord& rec);

  /// The counters. Non-RT.
  const Stats& stats() const noexcept { return stats_; }
  /// Connected clients (refused ones not counted; a dropped one no longer). Non-RT.
  std::size_t clients() const noexcept { return clients_.size(); }
  /// Clients subscribed to records. Non-RT.
  std::size_t subscribers() const noexcept;
  /// The socket path. Non-RT.
  const std::string& path() const noexcept { return params_.path; }

 private:
  /// A client's way out. The reason is counted (and logged) when it is decided, not here.
  enum class Close : std::uint8_t {
    No,          ///< served
    AfterFlush,  ///< not read any more; closed once its output is sent, or at close_by
    Now,         ///< closed at the end of this service()/publish(); its output is discarded
  };

  /// One connection.
  struct Client {
    int fd = -1;
    std::uint64_t serial = 0;
    PeerCred peer;
    std::string in;                // received bytes not yet taken as lines, from in_off
    std::size_t in_off = 0;        // start of the unprocessed input
    std::size_t scan = 0;          // bytes from in_off already searched for '\n'
    Clock::time_point line_started{};  // when the current unfinished line's first byte was read
    Clock::time_point last_input{};    // accept, or the last pass that read a byte
    std::deque<std::shared_ptr<const std::string>> out;  // queued lines (shared among subscribers)
    std::size_t out_off = 0;       // bytes of out.front() already sent
    std::size_t out_bytes = 0;     // unsent bytes in `out`
    bool eof = false;              // the peer shut down its sending side (recv returned 0)
    Close close = Close::No;
    Clock::time_point close_by{};  // AfterFlush: closed at this time even if `out` is not sent
    bool subscribed = false;
    double rate_hz = 0.0;
    bool grid_set = false;         // t0 known (the first record after subscribing has been due)
    double t0_s = 0.0;             // t_s of the first record after subscribing
    double next_k = 0.0;           // the next due record: t_s ≥ t0 + next_k / rate_hz
    double last_t_s = 0.0;         // the last record's t_s seen (t_s going back restarts the grid)
  };

  void accept_clients(Clock::time_point now);
  void serve(Client& c, Clock::time_point now);
  void read_input(Client& c, Clock::time_point now);
  std::size_t take_lines(Client& c, Clock::time_point now, std::size_t budget);
  void handle_line(Client& c, std::string_view line);
  void call_handler(Client& c, std::string cmd, nlohmann::json msg, const nlohmann::json* id);
  void subscribe(Client& c, const nlohmann::json& msg, const nlohmann::json* id);
  void write_output(Client& c);
  void check_timeouts(Client& c, Clock::time_point now);
  void enqueue(Client& c, std::shared_ptr<const std::string> line);
  void reply(Client& c, std::string line);
  void finish(Client& c, const char* code, const std::string& message, Clock::time_point now);
  void peer_error(Client& c, int err);
  static bool due(Client& c, double t_s) noexcept;
  void sweep();

  Params params_;
  Handler handler_;
  int listen_fd_ = -1;
  dev_t dev_ = 0;   // the socket file this server bound (unlinked only while it is still this one)
  ino_t ino_ = 0;
  std::vector<Client> clients_;
  std::uint64_t next_serial_ = 1;
  std::optional<Clock::time_point> accept_paused_until_;
  bool in_service_ = false;
  Stats stats_;
};

}  // namespace pdr::app
