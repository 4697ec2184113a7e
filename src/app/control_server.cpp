#include "app/control_server.hpp"

#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/uio.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <exception>
#include <stdexcept>
#include <system_error>
#include <utility>

#include "common/format.hpp"

namespace pdr::app {

namespace {

using nlohmann::json;

/// Bytes one recv() asks for.
constexpr std::size_t kReadChunk = 16384;
/// Most iovecs one sendmsg() gathers (each a queued line).
constexpr std::size_t kMaxIov = 64;
/// Most sendmsg() calls per client per pass (each ends the pass on EAGAIN anyway).
constexpr int kMaxSendsPerPass = 16;
/// EINTR retries of one recv/send before the pass moves on.
constexpr int kMaxEintr = 4;
/// Longest error message sent back (nlohmann's parse errors quote the input read so far).
constexpr std::size_t kMaxMessageBytes = 240;
/// Decimation tolerance, in subscription periods: t_s is cycle · period in floating point, so the
/// record on a due time can land a rounding error before it.
constexpr double kGridTolerance = 1e-6;

/// Every string that goes out is dumped with invalid UTF-8 replaced (U+FFFD): a message can quote
/// the client's bytes, and the handler's reply is not ours to trust. Never throws for content.
std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

std::string clip(std::string s) {
  if (s.size() > kMaxMessageBytes) {
    s.resize(kMaxMessageBytes);
    s += "...";
  }
  return s;
}

/// One reply line: "ok" first, then "id" (when the request had one), then `members` but theirs.
std::string reply_line(bool ok, const json* id, const json& members) {
  std::string s = ok ? "{\"ok\":true" : "{\"ok\":false";
  if (id != nullptr) {
    s += ",\"id\":";
    s += dump(*id);
  }
  if (members.is_object()) {
    for (auto it = members.begin(); it != members.end(); ++it) {
      if (it.key() == "ok" || it.key() == "id") continue;
      s += ',';
      s += dump(json(it.key()));
      s += ':';
      s += dump(it.value());
    }
  }
  s += "}\n";
  return s;
}

std::string error_line(const json* id, const char* code, const std::string& message) {
  return reply_line(false, id, json{{"error", {{"code", code}, {"message", clip(message)}}}});
}

/// The 1-based byte offset of the first bracket that opens a level deeper than `max_depth`
/// (strings skipped), or 0. A JSON value nested deeper than that is refused before it is parsed.
std::size_t too_deep(std::string_view s, int max_depth) noexcept {
  int depth = 0;
  bool in_string = false;
  bool escaped = false;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const char ch = s[i];
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (ch == '\\') {
        escaped = true;
      } else if (ch == '"') {
        in_string = false;
      }
      continue;
    }
    switch (ch) {
      case '"': in_string = true; break;
      case '[':
      case '{':
        if (++depth > max_depth) return i + 1;
        break;
      case ']':
      case '}':
        if (depth > 0) --depth;
        break;
      default: break;
    }
  }
  return 0;
}

/// nlohmann's what() without its "[json.exception.parse_error.101] " prefix.
std::string without_prefix(const char* what) {
  std::string s = what;
  if (s.rfind("[json.exception.", 0) == 0) {
    const auto end = s.find("] ");
    if (end != std::string::npos) s.erase(0, end + 2);
  }
  return s;
}

void append_double(std::string& s, double v) {
  if (!std::isfinite(v)) {  // JSON has no inf/nan
    s += "null";
    return;
  }
  if (v == 0.0 && std::signbit(v)) {  // "-0" would read back as the integer 0
    s += "-0.0";
    return;
  }
  std::array<char, 32> buf{};
  // Shortest representation that reads back as the same double (C++17 to_chars).
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  s.append(buf.data(), r.ptr);
}

/// The record line of a subscription: the columns of TraceWriter (pdrd --trace), doubles round-trippable.
std::string format_record(const runtime::CycleRecord& rec) {
  std::string s;
  s.reserve(384);
  const auto field = [&s](const char* name, double v) {
    s += ",\"";
    s += name;
    s += "\":";
    append_double(s, v);
  };
  s += "{\"record\":{\"t_s\":";
  append_double(s, rec.t_s);
  field("r", rec.r);
  field("y", rec.y);
  field("u", rec.u);
  field("spool_percent", rec.spool_percent);
  field("e", rec.e);
  field("y_3", rec.y_3);
  field("u_2", rec.u_2);
  field("tau_s", rec.tau_s);
  s += ",\"faults\":";
  s += std::to_string(rec.faults);
  s += ",\"flags\":";
  s += std::to_string(rec.flags);
  field("wake_latency_us", rec.wake_latency_ns / 1000.0);
  field("exec_us", rec.exec_ns / 1000.0);
  s += "}}\n";
  return s;
}

PeerCred peer_cred(int fd) noexcept {
  ucred cred{};
  socklen_t len = sizeof(cred);
  if (::getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cred, &len) != 0 || len != sizeof(cred)) return PeerCred{};
  return PeerCred{cred.pid, cred.uid, cred.gid};
}

std::string where(const std::string& path) { return "control socket " + path; }

[[noreturn]] void fail(int err, const std::string& what) { throw std::system_error(err, std::generic_category(), what); }

std::string directory_of(const std::string& path) {
  const auto slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

void validate(const ControlServer::Params& p, const ControlServer::Handler& h) {
  const auto refuse = [](const std::string& key, const std::string& value, const char* allowed) {
    throw std::invalid_argument("ControlServer: " + key + " = " + value + ": out of range; allowed: " + allowed);
  };
  if (p.path.empty()) throw std::invalid_argument("ControlServer: path is empty");
  if ((p.mode & ~static_cast<mode_t>(0777)) != 0) refuse("mode", std::to_string(p.mode), "permission bits within 0777");
  if (p.max_clients < 1) refuse("max_clients", std::to_string(p.max_clients), ">= 1");
  if (p.max_request_bytes < 16) refuse("max_request_bytes", std::to_string(p.max_request_bytes), ">= 16");
  if (p.max_output_bytes < 4096) refuse("max_output_bytes", std::to_string(p.max_output_bytes), ">= 4096");
  if (p.max_read_bytes_per_pass < 1) refuse("max_read_bytes_per_pass", "0", ">= 1");
  if (p.request_timeout.count() <= 0) refuse("request_timeout", std::to_string(p.request_timeout.count()) + " ms", "> 0");
  if (p.idle_timeout.count() <= 0) refuse("idle_timeout", std::to_string(p.idle_timeout.count()) + " ms", "> 0");
  if (!std::isfinite(p.max_subscribe_hz) || p.max_subscribe_hz <= 0.0) {
    refuse("max_subscribe_hz", format_number(p.max_subscribe_hz), "a finite number > 0");
  }
  if (p.max_requests_per_pass < 1) refuse("max_requests_per_pass", "0", ">= 1");
  if (!h) throw std::invalid_argument("ControlServer: the handler is empty");
}

/// A socket file at `path` from an earlier run: removed if nothing accepts on it (ECONNREFUSED).
/// Anything else there is refused and left alone.
void remove_stale(const std::string& path, const sockaddr_un& addr) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) {
    const int err = errno;
    if (err == ENOENT) return;  // nothing there (or no directory: bind says which)
    fail(err, where(path) + ": lstat");
  }
  if (!S_ISSOCK(st.st_mode)) {
    fail(EEXIST, where(path) + ": exists and is not a socket (left as it is: remove it or choose another path)");
  }
  const int probe = ::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (probe < 0) fail(errno, where(path) + ": socket (probing the existing socket)");
  const int rc = ::connect(probe, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr));
  const int err = rc == 0 ? 0 : errno;
  ::close(probe);
  // Connected, or EAGAIN (its backlog is full): a listener is there.
  if (rc == 0 || err == EAGAIN || err == EINPROGRESS) {
    fail(EADDRINUSE, where(path) + ": another pdrd is serving " + path);
  }
  if (err == ENOENT) return;  // gone meanwhile
  if (err != ECONNREFUSED) fail(err, where(path) + ": connect (probing the existing socket)");
  if (::unlink(path.c_str()) != 0 && errno != ENOENT) fail(errno, where(path) + ": unlink of the stale socket");
  spdlog::info("control: removed the stale socket {} (nothing accepted on it)", path);
}

}  // namespace

ControlServer::ControlServer(Params p, Handler h) : params_(std::move(p)), handler_(std::move(h)) {
  validate(params_, handler_);
  const std::string& path = params_.path;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.size() >= sizeof(addr.sun_path)) {
    fail(ENAMETOOLONG, where(path) + ": longer than " + std::to_string(sizeof(addr.sun_path) - 1) + " bytes");
  }
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);

  remove_stale(path, addr);

  listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) fail(errno, where(path) + ": socket");
  // Linux creates the socket file with the socket inode's mode less the umask: set before bind, the
  // file never has more permission bits than asked for, not even until the chmod below makes them exact.
  (void)::fchmod(listen_fd_, params_.mode);
  if (::bind(listen_fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    const int err = errno;
    ::close(listen_fd_);
    listen_fd_ = -1;
    if (err == ENOENT) {
      fail(err, where(path) + ": bind: the directory " + directory_of(path) +
                    " does not exist (pdrd does not create it; under systemd, RuntimeDirectory= does)");
    }
    if (err == EADDRINUSE) fail(err, where(path) + ": bind: another process bound " + path + " meanwhile");
    fail(err, where(path) + ": bind");
  }
  const auto undo = [this, &path](int err, const std::string& step) {
    ::close(listen_fd_);
    listen_fd_ = -1;
    ::unlink(path.c_str());
    fail(err, where(path) + ": " + step);
  };
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) undo(errno, "lstat after bind");
  dev_ = st.st_dev;
  ino_ = st.st_ino;
  if (params_.group && ::lchown(path.c_str(), static_cast<uid_t>(-1), *params_.group) != 0) {
    undo(errno, "chown to group " + std::to_string(*params_.group));
  }
  if (::chmod(path.c_str(), params_.mode) != 0) undo(errno, "chmod");
  if (::listen(listen_fd_, kListenBacklog) != 0) undo(errno, "listen");
}

ControlServer::~ControlServer() {
  // Only the file this server bound (another process may have put its own there since), checked
  // while the bound socket still holds that file's inode, so its number cannot have been reused.
  struct stat st {};
  if (ino_ != 0 && ::lstat(params_.path.c_str(), &st) == 0 && st.st_dev == dev_ && st.st_ino == ino_) {
    ::unlink(params_.path.c_str());
  }
  for (Client& c : clients_) {
    if (c.fd >= 0) ::close(c.fd);
  }
  if (listen_fd_ >= 0) ::close(listen_fd_);
}

void ControlServer::add_poll_fds(std::vector<pollfd>& fds) const {
  if (listen_fd_ >= 0 && !accept_paused_until_) fds.push_back(pollfd{listen_fd_, POLLIN, 0});
  for (const Client& c : clients_) {
    short events = 0;
    if (c.close == Close::No && !c.eof) events |= POLLIN;
    if (c.close != Close::Now && c.out_bytes > 0) events |= POLLOUT;
    // Nothing to wait for: left out, or a peer's hang-up would make poll() return at once, forever.
    if (events != 0) fds.push_back(pollfd{c.fd, events, 0});
  }
}

std::size_t ControlServer::subscribers() const noexcept {
  return static_cast<std::size_t>(
      std::count_if(clients_.begin(), clients_.end(), [](const Client& c) { return c.subscribed && c.close == Close::No; }));
}

void ControlServer::service(Clock::time_point now) {
  if (in_service_) return;  // from the handler: not reentrant
  in_service_ = true;
  struct Reset {
    bool& flag;
    ~Reset() { flag = false; }
  } reset{in_service_};

  try {
    accept_clients(now);
  } catch (const std::exception& e) {
    ++stats_.internal_errors;
    spdlog::error("control: accepting: {}", e.what());
  }
  for (Client& c : clients_) {
    try {
      serve(c, now);
    } catch (const std::exception& e) {
      ++stats_.internal_errors;
      c.close = Close::Now;
      spdlog::error("control: client {} dropped: {}", c.serial, e.what());
    }
  }
  sweep();
}

void ControlServer::accept_clients(Clock::time_point now) {
  if (accept_paused_until_) {
    if (now < *accept_paused_until_) return;
    accept_paused_until_.reset();
  }
  for (int i = 0; i < kMaxAcceptsPerPass; ++i) {
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
      const int err = errno;
      if (err == EINTR || err == ECONNABORTED) continue;
      if (err == EAGAIN || err == EWOULDBLOCK) return;
      ++stats_.accept_errors;
      stats_.last_errno = err;
      if (err == EMFILE || err == ENFILE || err == ENOBUFS || err == ENOMEM) ++stats_.accept_emfile;
      // The connection stays queued, so the listening socket stays readable: pause instead of spinning.
      accept_paused_until_ = now + kAcceptPause;
      spdlog::warn("control: accept on {}: {}; accepting paused for {} ms", params_.path, std::strerror(err),
                   kAcceptPause.count());
      return;
    }
    const std::uint64_t serial = next_serial_++;
    const PeerCred peer = peer_cred(fd);
    if (clients_.size() >= params_.max_clients) {
      // Told why, then closed: one non-blocking send into a fresh socket's empty buffer.
      const std::string line =
          error_line(nullptr, "busy", "too many clients (" + std::to_string(params_.max_clients) + "); try again later");
      const ssize_t n = ::send(fd, line.data(), line.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
      if (n > 0) stats_.bytes_sent += static_cast<std::uint64_t>(n);
      ::close(fd);
      ++stats_.refused_full;
      spdlog::debug("control: client {} (pid {} uid {}) refused: {} clients already", serial, peer.pid, peer.uid,
                    clients_.size());
      continue;
    }
    Client c;
    c.fd = fd;
    c.serial = serial;
    c.peer = peer;
    c.last_input = now;
    c.line_started = now;
    try {
      clients_.push_back(std::move(c));
    } catch (...) {
      ::close(fd);
      throw;
    }
    ++stats_.accepted;
    spdlog::debug("control: client {} connected (pid {} uid {} gid {})", serial, peer.pid, peer.uid, peer.gid);
  }
}

void ControlServer::serve(Client& c, Clock::time_point now) {
  if (c.close == Close::Now) return;
  std::size_t budget = params_.max_requests_per_pass;
  // Lines left over from an earlier pass first; more input only when none is waiting, so the buffer
  // holds at most one pass's read beyond the longest line.
  budget -= take_lines(c, now, budget);
  if (budget > 0 && c.close == Close::No && !c.eof) {
    read_input(c, now);
    take_lines(c, now, budget);
  }
  check_timeouts(c, now);
  if (c.close == Close::No && c.eof && !c.subscribed && c.in_off == c.in.size()) {
    // The peer has said all it will: its replies go out, then it is closed. A subscriber that
    // half-closed keeps receiving records until a send fails.
    ++stats_.closed_by_peer;
    c.close = Close::AfterFlush;
    c.close_by = now + params_.request_timeout;
    spdlog::debug("control: client {} closed its end", c.serial);
  }
  write_output(c);
  if (c.close == Close::AfterFlush && (c.out_bytes == 0 || now >= c.close_by)) c.close = Close::Now;
}

void ControlServer::read_input(Client& c, Clock::time_point now) {
  std::array<char, kReadChunk> buf;
  // The unfinished line's clock starts with its first byte: with this read when nothing unfinished
  // was buffered, or when this read ends a line (what follows it is a new line).
  const bool no_tail = c.in.size() == c.in_off || c.in.back() == '\n';
  bool newline = false;
  std::size_t got = 0;
  int eintr = 0;
  while (got < params_.max_read_bytes_per_pass) {
    const std::size_t want = std::min(buf.size(), params_.max_read_bytes_per_pass - got);
    const ssize_t n = ::recv(c.fd, buf.data(), want, MSG_DONTWAIT);
    if (n > 0) {
      const auto len = static_cast<std::size_t>(n);
      c.in.append(buf.data(), len);
      got += len;
      stats_.bytes_received += len;
      if (std::memchr(buf.data(), '\n', len) != nullptr) newline = true;
      if (len < want) break;  // drained, most likely: spare the EAGAIN call
      continue;
    }
    if (n == 0) {
      c.eof = true;
      break;
    }
    const int err = errno;
    if (err == EINTR && ++eintr <= kMaxEintr) continue;
    if (err == EAGAIN || err == EWOULDBLOCK || err == EINTR) break;
    peer_error(c, err);
    break;
  }
  if (got > 0) {
    c.last_input = now;
    if (no_tail || newline) c.line_started = now;
  }
}

std::size_t ControlServer::take_lines(Client& c, Clock::time_point now, std::size_t budget) {
  std::size_t taken = 0;
  while (taken < budget && c.close == Close::No) {
    const char* base = c.in.data() + c.in_off;
    const std::size_t avail = c.in.size() - c.in_off;
    const void* nl = c.scan < avail ? std::memchr(base + c.scan, '\n', avail - c.scan) : nullptr;
    std::size_t len = 0;
    std::size_t consumed = 0;
    if (nl == nullptr) {
      c.scan = avail;
      if (avail > params_.max_request_bytes) {
        ++stats_.too_long;
        finish(c, "too_long", "request line longer than " + std::to_string(params_.max_request_bytes) + " bytes", now);
        break;
      }
      if (!c.eof || avail == 0) break;
      len = avail;  // the peer's last line, unterminated: taken as it is
      consumed = avail;
    } else {
      len = static_cast<std::size_t>(static_cast<const char*>(nl) - base);
      consumed = len + 1;
      if (len > params_.max_request_bytes) {
        ++stats_.too_long;
        finish(c, "too_long", "request line longer than " + std::to_string(params_.max_request_bytes) + " bytes", now);
        break;
      }
    }
    std::string_view line(base, len);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);  // CRLF framing (nc -C, telnet)
    ++taken;
    if (line.find_first_not_of(" \t") != std::string_view::npos) handle_line(c, line);
    c.in_off += consumed;
    c.scan = 0;
  }
  if (c.in_off == c.in.size()) {
    c.in.clear();
    c.in_off = 0;
  } else if (c.in_off > 0) {
    c.in.erase(0, c.in_off);
    c.in_off = 0;
  }
  return taken;
}

void ControlServer::handle_line(Client& c, std::string_view line) {
  ++stats_.requests;
  if (const std::size_t at = too_deep(line, kMaxDepth); at != 0) {
    ++stats_.bad_json;
    reply(c, error_line(nullptr, "bad_json",
                        "nesting deeper than " + std::to_string(kMaxDepth) + " at byte " + std::to_string(at)));
    return;
  }
  json msg;
  try {
    msg = json::parse(line);
  } catch (const json::parse_error& e) {
    ++stats_.bad_json;
    reply(c, error_line(nullptr, "bad_json", "not JSON: at byte " + std::to_string(e.byte) + ": " + without_prefix(e.what())));
    return;
  } catch (const json::exception& e) {  // e.g. out_of_range.406: a number beyond a double's range
    ++stats_.bad_json;
    reply(c, error_line(nullptr, "bad_json", "not JSON: " + without_prefix(e.what())));
    return;
  }
  if (!msg.is_object()) {
    ++stats_.bad_json;
    reply(c, error_line(nullptr, "bad_json",
                        std::string("not a JSON object (") + msg.type_name() + "): a request is one object per line"));
    return;
  }
  std::optional<json> id;
  if (const auto it = msg.find("id"); it != msg.end()) id = *it;
  const json* idp = id ? &*id : nullptr;
  const auto cmd = msg.find("cmd");
  if (cmd == msg.end()) {
    ++stats_.bad_request;
    reply(c, error_line(idp, "bad_request", "no \"cmd\" member"));
    return;
  }
  if (!cmd->is_string()) {
    ++stats_.bad_request;
    reply(c, error_line(idp, "bad_request", std::string("\"cmd\" must be a string, not ") + cmd->type_name()));
    return;
  }
  std::string name = cmd->get<std::string>();
  if (name == "subscribe") {
    subscribe(c, msg, idp);
  } else if (name == "unsubscribe") {
    const bool was = c.subscribed;
    c.subscribed = false;
    reply(c, reply_line(true, idp, json{{"unsubscribed", was}}));
  } else {
    call_handler(c, std::move(name), std::move(msg), idp);
  }
}

void ControlServer::call_handler(Client& c, std::string cmd, json msg, const json* id) {
  ++stats_.handler_calls;
  const ControlRequest request{std::move(cmd), std::move(msg), c.peer, c.serial};
  json answer;
  std::string failure;
  try {
    answer = handler_(request);
  } catch (const std::exception& e) {
    failure = e.what();
  } catch (...) {
    failure = "unknown exception";
  }
  if (failure.empty()) {
    if (answer.is_null()) answer = json::object();
    if (!answer.is_object()) {
      failure = std::string("handler reply is not an object but ") + answer.type_name();
    } else if (const auto ok = answer.find("ok"); ok != answer.end() && !ok->is_boolean()) {
      failure = std::string("handler reply's \"ok\" is not a boolean but ") + ok->type_name();
    }
  }
  if (!failure.empty()) {
    ++stats_.handler_errors;
    spdlog::error("control: client {}: command {}: {}", c.serial, request.cmd, failure);
    reply(c, error_line(id, "internal", failure));
    return;
  }
  const auto ok = answer.find("ok");
  reply(c, reply_line(ok == answer.end() || ok->get<bool>(), id, answer));
}

void ControlServer::subscribe(Client& c, const json& msg, const json* id) {
  const std::string allowed = "allowed: a number in (0, " + format_number(params_.max_subscribe_hz) + "] Hz";
  const auto rate = msg.find("rate_hz");
  std::string problem;
  if (rate == msg.end()) {
    problem = "rate_hz: missing; " + allowed;
  } else if (!rate->is_number()) {
    problem = "rate_hz = " + dump(*rate) + ": not a number; " + allowed;
  } else {
    const double hz = rate->get<double>();
    if (!std::isfinite(hz) || hz <= 0.0 || hz > params_.max_subscribe_hz) {
      problem = "rate_hz = " + format_number(hz) + ": out of range; " + allowed;
    } else {
      c.subscribed = true;
      c.rate_hz = hz;
      c.grid_set = false;  // the next record is due at once
      ++stats_.subscribes;
      reply(c, reply_line(true, id, json{{"subscribed", {{"rate_hz", *rate}}}}));
      spdlog::debug("control: client {} subscribed at {} Hz", c.serial, format_number(hz));
      return;
    }
  }
  ++stats_.bad_argument;
  reply(c, error_line(id, "bad_argument", problem));
}

void ControlServer::check_timeouts(Client& c, Clock::time_point now) {
  if (c.close != Close::No) return;
  const bool unfinished_line = !c.eof && c.in.size() > c.in_off && c.in.back() != '\n';
  if (unfinished_line && now - c.line_started >= params_.request_timeout) {
    ++stats_.dropped_timeout;
    finish(c, "request_timeout",
           "request line not ended within " + std::to_string(params_.request_timeout.count()) + " ms", now);
    return;
  }
  if (!c.subscribed && !c.eof && now - c.last_input >= params_.idle_timeout) {
    ++stats_.dropped_idle;
    finish(c, "idle_timeout", "no request for " + std::to_string(params_.idle_timeout.count()) + " ms", now);
  }
}

void ControlServer::finish(Client& c, const char* code, const std::string& message, Clock::time_point now) {
  spdlog::info("control: client {} (pid {} uid {}) closed: {}: {}", c.serial, c.peer.pid, c.peer.uid, code, message);
  reply(c, error_line(nullptr, code, message));
  if (c.close == Close::No) {
    c.close = Close::AfterFlush;
    c.close_by = now + params_.request_timeout;
  }
}

void ControlServer::reply(Client& c, std::string line) { enqueue(c, std::make_shared<const std::string>(std::move(line))); }

void ControlServer::enqueue(Client& c, std::shared_ptr<const std::string> line) {
  if (c.close == Close::Now) return;
  c.out_bytes += line->size();
  c.out.push_back(std::move(line));
  if (c.out_bytes > params_.max_output_bytes) {
    ++stats_.dropped_slow;
    spdlog::info("control: client {} (pid {} uid {}) dropped: {} bytes of output unsent (limit {}): it does not read",
                 c.serial, c.peer.pid, c.peer.uid, c.out_bytes, params_.max_output_bytes);
    c.close = Close::Now;
    c.out.clear();
    c.out_off = 0;
    c.out_bytes = 0;
  }
}

void ControlServer::write_output(Client& c) {
  int eintr = 0;
  for (int round = 0; round < kMaxSendsPerPass && c.out_bytes > 0 && c.close != Close::Now; ++round) {
    std::array<iovec, kMaxIov> iov{};
    std::size_t n = 0;
    for (std::size_t i = 0; i < c.out.size() && n < kMaxIov; ++i) {
      const std::string& s = *c.out[i];
      const std::size_t off = i == 0 ? c.out_off : 0;
      iov[n++] = iovec{const_cast<char*>(s.data() + off), s.size() - off};
    }
    msghdr mh{};
    mh.msg_iov = iov.data();
    mh.msg_iovlen = n;
    const ssize_t sent = ::sendmsg(c.fd, &mh, MSG_DONTWAIT | MSG_NOSIGNAL);
    if (sent < 0) {
      const int err = errno;
      if (err == EINTR && ++eintr <= kMaxEintr) continue;
      if (err == EAGAIN || err == EWOULDBLOCK || err == EINTR) return;
      peer_error(c, err);
      return;
    }
    auto left = static_cast<std::size_t>(sent);
    stats_.bytes_sent += left;
    c.out_bytes -= left;
    while (left > 0) {
      const std::size_t rest = c.out.front()->size() - c.out_off;
      if (left < rest) {
        c.out_off += left;
        break;
      }
      left -= rest;
      c.out.pop_front();
      c.out_off = 0;
    }
  }
}

void ControlServer::peer_error(Client& c, int err) {
  stats_.last_errno = err;
  if (c.close == Close::AfterFlush) {  // already counted as what ended it (EOF, too_long, a timeout)
    c.close = Close::Now;
    return;
  }
  if (err == ECONNRESET || err == EPIPE) {
    ++stats_.peer_resets;
    ++stats_.closed_by_peer;
    spdlog::debug("control: client {} gone: {}", c.serial, std::strerror(err));
  } else {
    ++stats_.io_errors;
    spdlog::warn("control: client {} closed: {}", c.serial, std::strerror(err));
  }
  c.close = Close::Now;
}

bool ControlServer::due(Client& c, double t_s) noexcept {
  if (!std::isfinite(t_s)) return false;
  if (!c.grid_set || t_s < c.last_t_s) {  // the first record after subscribing, or time went back
    c.grid_set = true;
    c.t0_s = t_s;
    c.last_t_s = t_s;
    c.next_k = 1.0;
    return true;
  }
  c.last_t_s = t_s;
  // k, the record's place on the subscriber's grid, from t0 (not by adding periods up: no drift).
  const double k = (t_s - c.t0_s) * c.rate_hz;
  if (k + kGridTolerance < c.next_k) return false;
  c.next_k = std::floor(k + kGridTolerance) + 1.0;
  return true;
}

void ControlServer::publish(const runtime::CycleRecord& rec) {
  try {
    std::shared_ptr<const std::string> line;  // formatted once, for the first subscriber due
    for (Client& c : clients_) {
      if (!c.subscribed || c.close != Close::No || !due(c, rec.t_s)) continue;
      if (!line) line = std::make_shared<const std::string>(format_record(rec));
      enqueue(c, line);
      ++stats_.records_sent;
    }
  } catch (const std::exception& e) {
    ++stats_.internal_errors;
    spdlog::error("control: publishing a record: {}", e.what());
  }
  if (!in_service_) sweep();
}

void ControlServer::sweep() {
  for (Client& c : clients_) {
    if (c.close != Close::Now || c.fd < 0) continue;
    ::close(c.fd);
    c.fd = -1;
    spdlog::debug("control: client {} closed", c.serial);
  }
  std::erase_if(clients_, [](const Client& c) { return c.close == Close::Now; });
}

}  // namespace pdr::app
