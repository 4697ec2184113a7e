#pragma once
/// @file
/// The recvmsg plumbing SocketCanBus and UdpBus share: a msghdr, iovec and control buffer built once
/// (at construction, outside the loop), the SO_TIMESTAMPNS / SO_RXQ_OVFL cmsg parser, and the errno
/// classification. Internal to pdr::can.

#include <sys/socket.h>
#include <sys/types.h>
#include <sys/uio.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <ctime>

namespace pdr::can::detail {

/// What the control messages of one recvmsg carried.
struct RxMeta {
  bool has_timestamp = false;   ///< SCM_TIMESTAMPNS present
  std::timespec timestamp{};    ///< kernel receive time, CLOCK_REALTIME
  bool has_drop_count = false;  ///< SO_RXQ_OVFL present (the kernel adds it once the count is non-zero)
  std::uint32_t drop_count = 0; ///< cumulative frames dropped by this socket (sk_drops), wraps at 2^32
};

/// A msghdr/iovec/control buffer set up once; receive() only resets the lengths the kernel overwrites.
/// Holds pointers to the buffers given to init(): the owner must not move. Single-threaded.
class RxMessage {
 public:
  /// Space for SCM_TIMESTAMPNS (struct timespec) and SO_RXQ_OVFL (uint32), with room to spare.
  static constexpr std::size_t kControlBytes = 128;

  RxMessage() = default;
  RxMessage(const RxMessage&) = delete;
  RxMessage& operator=(const RxMessage&) = delete;

  /// Points the iovec at `buffer` and msg_name at `name` (may be null). Non-RT (once, at construction).
  void init(void* buffer, std::size_t size, void* name, socklen_t name_size) noexcept;
  /// One recvmsg(MSG_DONTWAIT). Returns the byte count, or -1 with errno set. RT-safe: wait-free.
  ssize_t receive(int fd) noexcept;
  /// Parses the control messages of the last receive(). RT-safe: wait-free.
  RxMeta meta() const noexcept;
  /// msg_flags of the last receive() (MSG_TRUNC, MSG_CTRUNC). RT-safe: wait-free.
  int flags() const noexcept { return msg_.msg_flags; }
  /// Length of the sender address of the last receive(). RT-safe: wait-free.
  socklen_t name_length() const noexcept { return msg_.msg_namelen; }

 private:
  msghdr msg_{};
  iovec iov_{};
  socklen_t name_size_ = 0;
  alignas(cmsghdr) unsigned char control_[kControlBytes]{};
};

/// Turns the cumulative SO_RXQ_OVFL count into "dropped since the previous read". RT-safe: wait-free.
class DropTracker {
 public:
  /// Frames dropped since the previous update (0 when the cmsg is absent). RT-safe: wait-free.
  std::uint32_t update(const RxMeta& meta) noexcept {
    if (!meta.has_drop_count) return 0;
    const std::uint32_t delta = meta.drop_count - last_;  // unsigned: correct across the 2^32 wrap
    last_ = meta.drop_count;
    return delta;
  }
  /// Starts over (a fresh socket counts from 0). RT-safe: wait-free.
  void reset() noexcept { last_ = 0; }

 private:
  std::uint32_t last_ = 0;
};

/// How the buses react to an errno.
enum class ErrnoClass : std::uint8_t {
  Again,     ///< EAGAIN/EWOULDBLOCK/EINTR
  NoBufs,    ///< ENOBUFS
  NetDown,   ///< ENETDOWN, ENETUNREACH, EHOSTUNREACH
  NoDevice,  ///< ENODEV, ENXIO
  Other,
};

/// Classifies an errno. RT-safe: wait-free.
ErrnoClass classify_errno(int err) noexcept;

/// A timespec as nanoseconds since its clock's epoch. RT-safe: wait-free.
inline std::chrono::nanoseconds to_duration(const std::timespec& ts) noexcept {
  return std::chrono::seconds(ts.tv_sec) + std::chrono::nanoseconds(ts.tv_nsec);
}

/// setsockopt of an int option; false with errno set on failure. Non-RT.
bool set_int_option(int fd, int level, int name, int value) noexcept;

}  // namespace pdr::can::detail
