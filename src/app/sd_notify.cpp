#include "app/sd_notify.hpp"

#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <system_error>
#include <utility>

namespace pdr::app {
namespace {

constexpr std::string_view kWatchdog = "WATCHDOG=1";

/// Whole-string decimal without sign or spaces; false for anything else, including overflow.
template <class Int>
bool parse_decimal(const char* text, Int& out) noexcept {
  if (text == nullptr) return false;
  const std::size_t n = std::strlen(text);
  if (n == 0 || text[0] < '0' || text[0] > '9') return false;  // from_chars would take a '-'
  const auto [end, ec] = std::from_chars(text, text + n, out);
  return ec == std::errc{} && end == text + n;
}

std::string describe(const std::string& path) { return "SdNotifier: notification socket '" + path + "'"; }

}  // namespace

std::chrono::microseconds parse_watchdog_interval(const char* usec, const char* pid, pid_t own_pid) noexcept {
  std::chrono::microseconds::rep interval = 0;
  if (!parse_decimal(usec, interval) || interval <= 0) return {};
  if (pid != nullptr) {
    long long for_pid = 0;
    if (!parse_decimal(pid, for_pid) || for_pid != static_cast<long long>(own_pid)) return {};
  }
  return std::chrono::microseconds{interval};
}

SdNotifier SdNotifier::from_environment() {
  const char* socket_path = std::getenv("NOTIFY_SOCKET");
  if (socket_path == nullptr || socket_path[0] == '\0') return SdNotifier{};
  return SdNotifier(socket_path,
                    parse_watchdog_interval(std::getenv("WATCHDOG_USEC"), std::getenv("WATCHDOG_PID"), ::getpid()));
}

SdNotifier::SdNotifier(std::string socket_path, std::chrono::microseconds watchdog_interval)
    : path_(std::move(socket_path)), watchdog_interval_(watchdog_interval) {
  if (watchdog_interval_.count() < 0) {
    throw std::invalid_argument("SdNotifier: watchdog interval " + std::to_string(watchdog_interval_.count()) +
                                " us is negative (allowed: >= 0, 0 = no watchdog)");
  }
  if (path_.empty()) return;  // disabled

  const bool abstract = path_[0] == '@';
  if (!abstract && path_[0] != '/') {
    throw std::invalid_argument(describe(path_) + " is neither an absolute path nor '@'-prefixed (abstract)");
  }
  if (path_.find('\0') != std::string::npos) throw std::invalid_argument(describe(path_) + " contains a NUL byte");
  if (abstract && path_.size() < 2) throw std::invalid_argument(describe(path_) + " names no abstract socket");
  // A filesystem path needs its terminating NUL inside sun_path; an abstract name does not (the
  // leading NUL takes the place of the '@').
  const std::size_t capacity = sizeof(address_.sun_path) - (abstract ? 0 : 1);
  if (path_.size() > capacity) {
    throw std::invalid_argument(describe(path_) + " is " + std::to_string(path_.size()) +
                                " bytes long (allowed: at most " + std::to_string(capacity) + ")");
  }

  address_.sun_family = AF_UNIX;
  std::memcpy(address_.sun_path, path_.data(), path_.size());
  if (abstract) address_.sun_path[0] = '\0';
  address_size_ = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + path_.size() + (abstract ? 0 : 1));

  fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd_ < 0) throw std::system_error(errno, std::generic_category(), "socket AF_UNIX for " + describe(path_));
}

SdNotifier::SdNotifier(SdNotifier&& other) noexcept
    : path_(std::move(other.path_)),
      address_(other.address_),
      address_size_(other.address_size_),
      watchdog_interval_(other.watchdog_interval_),
      fd_(std::exchange(other.fd_, -1)),
      last_error_(other.last_error()) {
  other.path_.clear();
}

SdNotifier& SdNotifier::operator=(SdNotifier&& other) noexcept {
  if (this != &other) {
    close_socket();
    path_ = std::move(other.path_);
    other.path_.clear();
    address_ = other.address_;
    address_size_ = other.address_size_;
    watchdog_interval_ = other.watchdog_interval_;
    fd_ = std::exchange(other.fd_, -1);
    last_error_.store(other.last_error(), std::memory_order_relaxed);
  }
  return *this;
}

SdNotifier::~SdNotifier() { close_socket(); }

void SdNotifier::close_socket() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool SdNotifier::notify(std::string_view message) noexcept {
  if (fd_ < 0) {
    last_error_.store(0, std::memory_order_relaxed);
    return false;
  }
  ssize_t sent = -1;
  do {
    sent = ::sendto(fd_, message.data(), message.size(), MSG_DONTWAIT | MSG_NOSIGNAL,
                    reinterpret_cast<const sockaddr*>(&address_), address_size_);
  } while (sent < 0 && errno == EINTR);
  if (sent < 0) {
    last_error_.store(errno, std::memory_order_relaxed);
    return false;
  }
  if (static_cast<std::size_t>(sent) != message.size()) {  // a datagram goes whole or not at all
    last_error_.store(EMSGSIZE, std::memory_order_relaxed);
    return false;
  }
  last_error_.store(0, std::memory_order_relaxed);
  return true;
}

std::string SdNotifier::one_line(std::string_view status) {
  std::string line(status);
  for (char& c : line) {
    if (c == '\n' || c == '\r' || c == '\0') c = ' ';
  }
  return line;
}

bool SdNotifier::send_with_status(std::string_view head, std::string_view status) noexcept {
  if (fd_ < 0) return notify({});
  std::string message;
  try {
    message.reserve(head.size() + status.size());
    message.append(head);
    message.append(one_line(status));
  } catch (const std::exception&) {  // bad_alloc: report it like a failed send, never throw
    last_error_.store(ENOMEM, std::memory_order_relaxed);
    return false;
  }
  return notify(message);
}

bool SdNotifier::ready(std::string_view status) noexcept { return send_with_status("READY=1\nSTATUS=", status); }

bool SdNotifier::status(std::string_view status) noexcept { return send_with_status("STATUS=", status); }

bool SdNotifier::watchdog() noexcept { return notify(kWatchdog); }

bool SdNotifier::stopping(std::string_view status) noexcept { return send_with_status("STOPPING=1\nSTATUS=", status); }

bool SdNotifier::reloading(std::string_view status) noexcept {
  if (fd_ < 0) return notify({});
  timespec now{};
  ::clock_gettime(CLOCK_MONOTONIC, &now);
  const auto usec = static_cast<std::uint64_t>(now.tv_sec) * 1000000U + static_cast<std::uint64_t>(now.tv_nsec) / 1000U;
  constexpr std::string_view kKey = "RELOADING=1\nMONOTONIC_USEC=";
  constexpr std::string_view kStatus = "\nSTATUS=";
  std::array<char, kKey.size() + std::numeric_limits<std::uint64_t>::digits10 + 1 + kStatus.size()> head{};
  char* p = std::copy(kKey.begin(), kKey.end(), head.data());
  p = std::to_chars(p, head.data() + head.size(), usec).ptr;
  p = std::copy(kStatus.begin(), kStatus.end(), p);
  return send_with_status(std::string_view(head.data(), static_cast<std::size_t>(p - head.data())), status);
}

}  // namespace pdr::app
