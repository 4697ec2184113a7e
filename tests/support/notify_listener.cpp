#include "support/notify_listener.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <random>
#include <stdexcept>
#include <system_error>
#include <utility>

namespace pdr::test {
namespace {

[[noreturn]] void throw_errno(int err, const std::string& what) {
  throw std::system_error(err, std::generic_category(), "NotifyListener: " + what);
}

std::string temp_root() {
  const char* tmp = std::getenv("TMPDIR");
  // sun_path holds 108 bytes; keep room for "/pdr-notify-XXXXXX/notify".
  if (tmp != nullptr && tmp[0] == '/' && std::strlen(tmp) < 64) return tmp;
  return "/tmp";
}

std::vector<std::string_view> lines_of(std::string_view text) {
  std::vector<std::string_view> lines;
  while (!text.empty()) {
    const std::size_t nl = text.find('\n');
    lines.push_back(text.substr(0, nl));
    if (nl == std::string_view::npos) break;
    text.remove_prefix(nl + 1);
  }
  return lines;
}

}  // namespace

bool has_assignment(std::string_view datagram, std::string_view assignment) {
  const bool prefix = !assignment.empty() && assignment.back() == '=';
  for (const std::string_view line : lines_of(datagram)) {
    if (line == assignment || (prefix && line.starts_with(assignment))) return true;
  }
  return false;
}

std::optional<std::string> notify_field(std::string_view datagram, std::string_view key) {
  std::optional<std::string> value;
  for (const std::string_view line : lines_of(datagram)) {
    if (line.size() > key.size() && line.starts_with(key) && line[key.size()] == '=') {
      value = std::string(line.substr(key.size() + 1));
    }
  }
  return value;
}

NotifyListener::NotifyListener(Namespace where) {
  if (where == Namespace::Abstract) {
    static std::atomic<unsigned> counter{0};
    std::random_device rd;
    bind_at("@pdr-notify-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + "-" +
            std::to_string(rd()));
    return;
  }
  std::string dir = temp_root() + "/pdr-notify-XXXXXX";
  if (::mkdtemp(dir.data()) == nullptr) throw_errno(errno, "mkdtemp " + dir);
  temp_dir_ = dir;
  try {
    bind_at(dir + "/notify");
  } catch (...) {
    ::rmdir(temp_dir_.c_str());
    throw;
  }
}

NotifyListener::NotifyListener(std::string address) { bind_at(address); }

void NotifyListener::bind_at(const std::string& address) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  const bool abstract = !address.empty() && address[0] == '@';
  if (!abstract && (address.empty() || address[0] != '/')) {
    throw std::invalid_argument("NotifyListener: '" + address + "' is neither absolute nor '@'-prefixed");
  }
  if (address.size() > sizeof(addr.sun_path) - (abstract ? 0 : 1)) {
    throw std::invalid_argument("NotifyListener: '" + address + "' does not fit sun_path");
  }
  std::memcpy(addr.sun_path, address.data(), address.size());
  if (abstract) addr.sun_path[0] = '\0';
  const auto size = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + address.size() + (abstract ? 0 : 1));

  fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd_ < 0) throw_errno(errno, "socket");
  const int on = 1;
  if (::setsockopt(fd_, SOL_SOCKET, SO_PASSCRED, &on, sizeof(on)) < 0 ||
      ::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), size) < 0) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    throw_errno(err, "bind " + address);
  }
  path_ = address;
  unlink_path_ = !abstract;
}

NotifyListener::~NotifyListener() {
  close();
  if (unlink_path_) ::unlink(path_.c_str());
  if (!temp_dir_.empty()) ::rmdir(temp_dir_.c_str());
}

void NotifyListener::close() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

std::optional<NotifyListener::Datagram> NotifyListener::receive_datagram(std::chrono::milliseconds timeout) {
  if (fd_ < 0) return std::nullopt;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    std::array<char, 65536> buffer;
    alignas(cmsghdr) std::array<char, CMSG_SPACE(sizeof(ucred))> control{};
    iovec iov{buffer.data(), buffer.size()};
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control.data();
    msg.msg_controllen = control.size();
    const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT | MSG_CMSG_CLOEXEC);
    if (n >= 0) {
      if ((msg.msg_flags & MSG_TRUNC) != 0) throw std::runtime_error("NotifyListener: datagram over 64 KiB");
      Datagram d{std::string(buffer.data(), static_cast<std::size_t>(n)), 0, 0};
      for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_CREDENTIALS) {
          ucred cred{};
          std::memcpy(&cred, CMSG_DATA(c), sizeof(cred));
          d.sender_pid = cred.pid;
          d.sender_uid = cred.uid;
        }
      }
      received_.push_back(d);
      return d;
    }
    if (errno != EAGAIN && errno != EINTR) throw_errno(errno, "recvmsg " + path_);
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return std::nullopt;
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(left.count())) < 0 && errno != EINTR) throw_errno(errno, "poll " + path_);
  }
}

std::optional<std::string> NotifyListener::receive(std::chrono::milliseconds timeout) {
  auto d = receive_datagram(timeout);
  if (!d) return std::nullopt;
  return std::move(d->text);
}

std::optional<NotifyListener::Datagram> NotifyListener::wait_for(std::string_view assignment,
                                                                 std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    auto d = receive_datagram(left.count() > 0 ? left : std::chrono::milliseconds{0});
    if (!d) return std::nullopt;
    if (has_assignment(d->text, assignment)) return d;
  }
}

}  // namespace pdr::test
