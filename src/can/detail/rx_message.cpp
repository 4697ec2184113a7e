#include "can/detail/rx_message.hpp"

#include <cerrno>
#include <cstring>

namespace pdr::can::detail {

void RxMessage::init(void* buffer, std::size_t size, void* name, socklen_t name_size) noexcept {
  iov_.iov_base = buffer;
  iov_.iov_len = size;
  msg_.msg_iov = &iov_;
  msg_.msg_iovlen = 1;
  msg_.msg_name = name;
  name_size_ = name != nullptr ? name_size : 0;
  msg_.msg_namelen = name_size_;
  msg_.msg_control = control_;
  msg_.msg_controllen = sizeof(control_);
  msg_.msg_flags = 0;
}

ssize_t RxMessage::receive(int fd) noexcept {
  // recvmsg overwrites these three with what it returned; everything else stays as init() built it.
  msg_.msg_namelen = name_size_;
  msg_.msg_controllen = sizeof(control_);
  msg_.msg_flags = 0;
  return ::recvmsg(fd, &msg_, MSG_DONTWAIT);
}

RxMeta RxMessage::meta() const noexcept {
  RxMeta m{};
  auto* msg = const_cast<msghdr*>(&msg_);  // the CMSG macros take a non-const msghdr; nothing is written
  for (cmsghdr* c = CMSG_FIRSTHDR(msg); c != nullptr; c = CMSG_NXTHDR(msg, c)) {
    if (c->cmsg_level != SOL_SOCKET) continue;
    if (c->cmsg_type == SCM_TIMESTAMPNS && c->cmsg_len >= CMSG_LEN(sizeof(std::timespec))) {
      std::memcpy(&m.timestamp, CMSG_DATA(c), sizeof(std::timespec));
      m.has_timestamp = true;
    } else if (c->cmsg_type == SO_RXQ_OVFL && c->cmsg_len >= CMSG_LEN(sizeof(std::uint32_t))) {
      std::memcpy(&m.drop_count, CMSG_DATA(c), sizeof(std::uint32_t));
      m.has_drop_count = true;
    }
  }
  return m;
}

ErrnoClass classify_errno(int err) noexcept {
  switch (err) {
    case EAGAIN:
#if EWOULDBLOCK != EAGAIN
    case EWOULDBLOCK:
#endif
    case EINTR:
      return ErrnoClass::Again;
    case ENOBUFS:
      return ErrnoClass::NoBufs;
    case ENETDOWN:
    case ENETUNREACH:
    case EHOSTUNREACH:
      return ErrnoClass::NetDown;
    case ENODEV:
    case ENXIO:
      return ErrnoClass::NoDevice;
    default:
      return ErrnoClass::Other;
  }
}

bool set_int_option(int fd, int level, int name, int value) noexcept {
  return ::setsockopt(fd, level, name, &value, sizeof(value)) == 0;
}

}  // namespace pdr::can::detail
