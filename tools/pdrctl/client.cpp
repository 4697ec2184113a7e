#include "pdrctl/client.hpp"

#include <fcntl.h>
#include <grp.h>
#include <poll.h>
#include <pwd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>
#include <utility>

namespace pdr::ctl {

namespace {

using nlohmann::json;

/// Milliseconds to `deadline` for poll(2): 0 when past, rounded up otherwise (so a wait never
/// ends a fraction of a millisecond early and spins), capped at a day.
int poll_ms(Clock::time_point deadline) {
  const auto left = deadline - Clock::now();
  if (left <= Clock::duration::zero()) return 0;
  const auto ms = std::chrono::ceil<std::chrono::milliseconds>(left).count();
  return static_cast<int>(std::min<decltype(ms)>(ms, 86'400'000));
}

std::string errno_text(int err) { return std::strerror(err); }

std::string directory_of(const std::string& path) {
  const auto slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

/// "srw-rw---- root:pdr" of the file at `path`, or "" when it cannot be stat'ed.
std::string describe_file(const std::string& path) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) return "";
  char mode[11] = "----------";
  if (S_ISSOCK(st.st_mode)) mode[0] = 's';
  else if (S_ISDIR(st.st_mode)) mode[0] = 'd';
  else if (S_ISLNK(st.st_mode)) mode[0] = 'l';
  const char rwx[] = "rwxrwxrwx";
  for (int i = 0; i < 9; ++i)
    if ((st.st_mode & (0400u >> i)) != 0) mode[1 + i] = rwx[i];
  std::string owner = std::to_string(st.st_uid), group = std::to_string(st.st_gid);
  if (const passwd* pw = ::getpwuid(st.st_uid); pw != nullptr) owner = pw->pw_name;
  if (const struct group* gr = ::getgrgid(st.st_gid); gr != nullptr) group = gr->gr_name;
  return std::string(mode) + " " + owner + ":" + group;
}

[[noreturn]] void connect_failed(const std::string& path, int err) {
  switch (err) {
    case ENOENT: {
      const std::string dir = directory_of(path);
      struct stat st {};
      if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
        throw ConnectError("cannot connect to " + path + ": no such socket, and its directory " + dir +
                           " does not exist (is pdrd running? --socket or $PDR_SOCKET name another path)");
      throw ConnectError("cannot connect to " + path +
                         ": no such socket (is pdrd running, with control.socket at this path? --socket or "
                         "$PDR_SOCKET name another path)");
    }
    case EACCES:
    case EPERM: {
      const std::string file = describe_file(path);
      throw ConnectError("cannot connect to " + path + ": permission denied" + (file.empty() ? "" : " (" + file + ")") +
                         ": connecting needs write permission on the socket file (be in its group: pdrd's "
                         "control.group) and search permission on its directories");
    }
    case ECONNREFUSED: {
      struct stat st {};
      if (::stat(path.c_str(), &st) == 0 && !S_ISSOCK(st.st_mode))
        throw ConnectError("cannot connect to " + path + ": not a socket (" + describe_file(path) + ")");
      throw ConnectError("cannot connect to " + path +
                         ": connection refused: no pdrd is listening there (it is not running, or the socket "
                         "is a stale one left by a pdrd that ended)");
    }
    case ENOTDIR:
      throw ConnectError("cannot connect to " + path + ": a component of the path is not a directory");
    case EAGAIN:
      throw ConnectError("cannot connect to " + path +
                         ": pdrd is listening but not accepting (its listen backlog stayed full until the timeout)");
    default:
      throw ConnectError("cannot connect to " + path + ": " + errno_text(err));
  }
}

}  // namespace

Message parse_message(std::string line) {
  Message m;
  try {
    m.json = json::parse(line);
  } catch (const json::exception& e) {
    std::string shown = line.size() > 200 ? line.substr(0, 200) + "..." : line;
    throw ProtocolError("malformed line from pdrd (not JSON: " + std::string(e.what()) + "): " + shown);
  }
  if (!m.json.is_object()) {
    std::string shown = line.size() > 200 ? line.substr(0, 200) + "..." : line;
    throw ProtocolError(std::string("malformed line from pdrd (a JSON ") + m.json.type_name() +
                        ", not an object): " + shown);
  }
  m.line = std::move(line);
  return m;
}

Reply to_reply(const Message& m, std::uint64_t expected_id) {
  const json& j = m.json;
  const auto shown = [&m] { return m.line.size() > 200 ? m.line.substr(0, 200) + "..." : m.line; };
  if (m.is_record()) throw ProtocolError("a record line where a reply was expected: " + shown());
  const auto ok = j.find("ok");
  if (ok == j.end() || !ok->is_boolean())
    throw ProtocolError("malformed reply from pdrd (no boolean \"ok\"): " + shown());
  const auto id = j.find("id");
  if (id != j.end()) {
    if (!id->is_number_unsigned() || id->get<std::uint64_t>() != expected_id)
      throw ProtocolError("a reply to another request (id " + id->dump() + ", expected " + std::to_string(expected_id) +
                          "): " + shown());
  } else if (ok->get<bool>()) {
    throw ProtocolError("malformed reply from pdrd (no \"id\": the request's is echoed): " + shown());
  }
  Reply r;
  r.ok = ok->get<bool>();
  r.body = j;
  r.line = m.line;
  if (!r.ok) {
    const auto err = j.find("error");
    if (err == j.end() || !err->is_object() || !err->contains("code") || !(*err)["code"].is_string())
      throw ProtocolError("malformed error reply from pdrd (no error.code): " + shown());
    r.code = (*err)["code"].get<std::string>();
    if (const auto msg = err->find("message"); msg != err->end() && msg->is_string()) r.message = msg->get<std::string>();
  }
  return r;
}

std::optional<std::string> error_of(const Message& m) {
  const json& j = m.json;
  const auto ok = j.find("ok");
  if (ok == j.end() || !ok->is_boolean() || ok->get<bool>()) return std::nullopt;
  const auto err = j.find("error");
  if (err == j.end() || !err->is_object()) return std::string("(no error object)");
  const auto code = err->find("code");
  const auto msg = err->find("message");
  return (code != err->end() && code->is_string() ? code->get<std::string>() : std::string("?")) + ": " +
         (msg != err->end() && msg->is_string() ? msg->get<std::string>() : std::string());
}

Connection::Connection(std::string path, Clock::time_point deadline) : path_(std::move(path)) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path_.empty()) throw ConnectError("cannot connect: the socket path is empty");
  if (path_.size() >= sizeof(addr.sun_path))
    throw ConnectError("cannot connect to " + path_ + ": the path is " + std::to_string(path_.size()) +
                       " bytes, a Unix socket's is at most " + std::to_string(sizeof(addr.sun_path) - 1));
  std::memcpy(addr.sun_path, path_.c_str(), path_.size() + 1);
  fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw ConnectError("cannot connect to " + path_ + ": socket: " + errno_text(errno));
  for (;;) {
    if (::connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) == 0) return;
    const int err = errno;
    if (err == EINTR) continue;
    // A Unix listener with a full backlog refuses a non-blocking connect with EAGAIN: retried.
    if (err == EAGAIN && Clock::now() < deadline) {
      ::poll(nullptr, 0, std::min(10, poll_ms(deadline)));
      continue;
    }
    ::close(fd_);
    fd_ = -1;
    connect_failed(path_, err);
  }
}

Connection::~Connection() {
  if (fd_ >= 0) ::close(fd_);
}

std::uint64_t Connection::send(std::string_view cmd, const json& args, Clock::time_point deadline) {
  json req = json::object();
  req["cmd"] = cmd;
  if (args.is_object())
    for (auto it = args.begin(); it != args.end(); ++it) req[it.key()] = it.value();
  const std::uint64_t id = next_id_++;
  req["id"] = id;
  const std::string line = req.dump() + "\n";
  std::size_t off = 0;
  while (off < line.size()) {
    const ssize_t n = ::send(fd_, line.data() + off, line.size() - off, MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n > 0) {
      off += static_cast<std::size_t>(n);
      continue;
    }
    const int err = errno;
    if (err == EINTR) continue;
    if (err == EAGAIN || err == EWOULDBLOCK) {
      pollfd p{fd_, POLLOUT, 0};
      const int rc = ::poll(&p, 1, poll_ms(deadline));
      if (rc == 0) throw TimeoutError("pdrd did not take the request '" + std::string(cmd) + "'");
      if (rc < 0 && errno != EINTR) throw ProtocolError("poll: " + errno_text(errno));
      continue;
    }
    if (err == EPIPE || err == ECONNRESET)
      throw ProtocolError("pdrd closed the connection before taking the request '" + std::string(cmd) + "'");
    throw ProtocolError("sending '" + std::string(cmd) + "' to " + path_ + ": " + errno_text(err));
  }
  return id;
}

std::optional<Message> Connection::take() {
  const auto nl = in_.find('\n', scanned_);
  if (nl == std::string::npos) {
    scanned_ = in_.size();
    if (in_.size() > kMaxLineBytes)
      throw ProtocolError("a line from pdrd longer than " + std::to_string(kMaxLineBytes) + " bytes");
    return std::nullopt;
  }
  std::string line = in_.substr(0, nl);
  in_.erase(0, nl + 1);
  scanned_ = 0;
  if (!line.empty() && line.back() == '\r') line.pop_back();
  return parse_message(std::move(line));
}

bool Connection::fill(Clock::time_point deadline) {
  pollfd p{fd_, POLLIN, 0};
  for (;;) {
    const int rc = ::poll(&p, 1, poll_ms(deadline));
    if (rc > 0) break;
    if (rc == 0) return false;
    if (errno != EINTR) throw ProtocolError("poll: " + errno_text(errno));
    if (Clock::now() >= deadline) return false;
  }
  char buf[65536];
  for (;;) {
    const ssize_t n = ::recv(fd_, buf, sizeof buf, MSG_DONTWAIT);
    if (n > 0) {
      in_.append(buf, static_cast<std::size_t>(n));
      return true;
    }
    if (n == 0) {
      if (in_.empty()) throw ProtocolError("pdrd closed the connection");
      throw ProtocolError("pdrd closed the connection in the middle of a line: " +
                          (in_.size() > 200 ? in_.substr(0, 200) + "..." : in_));
    }
    const int err = errno;
    if (err == EINTR) continue;
    if (err == EAGAIN || err == EWOULDBLOCK) return true;  // spurious wake-up: the caller loops
    if (err == ECONNRESET) throw ProtocolError("pdrd reset the connection");
    throw ProtocolError("receiving from " + path_ + ": " + errno_text(err));
  }
}

std::optional<Message> Connection::next(Clock::time_point deadline) {
  for (;;) {
    if (auto m = take()) return m;
    if (!fill(deadline)) return std::nullopt;
  }
}

Reply Connection::call(std::string_view cmd, const json& args, Clock::time_point deadline) {
  std::uint64_t id = 0;
  try {
    id = send(cmd, args, deadline);
  } catch (const TimeoutError&) {
    throw;
  } catch (const ProtocolError&) {
    // A server that turns a connection away (busy: too many clients) sends one error line and
    // closes, possibly before the request went out: that line is the answer, if it is there.
    std::optional<Message> m;
    try {
      m = next(Clock::time_point{});
    } catch (const ProtocolError&) {
    }
    if (m && error_of(*m)) return to_reply(*m, 0);
    throw;
  }
  for (;;) {
    std::optional<Message> m = next(deadline);
    if (!m) throw TimeoutError("no reply to '" + std::string(cmd) + "' from pdrd at " + path_);
    if (m->is_record()) continue;
    return to_reply(*m, id);
  }
}

}  // namespace pdr::ctl
