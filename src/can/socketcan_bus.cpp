#include "can/socketcan_bus.hpp"

#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <system_error>
#include <utility>

#include "can/error_frame_codec.hpp"

namespace pdr::can {

std::vector<can_filter> make_exact_filters(std::span<const CanId> ids) {
  if (ids.size() > CAN_RAW_FILTER_MAX) {
    throw std::invalid_argument("SocketCanBus: " + std::to_string(ids.size()) + " rx ids, at most " +
                                std::to_string(CAN_RAW_FILTER_MAX));
  }
  std::vector<can_filter> filters;
  filters.reserve(ids.size());
  for (const CanId& id : ids) {
    if (!is_valid(id)) {
      throw std::invalid_argument("SocketCanBus: rx id " + std::to_string(id.id) +
                                  (id.extended ? " does not fit 29 bits" : " does not fit 11 bits"));
    }
    // IDE is part of the mask: a standard filter rejects extended frames with the same low bits.
    // RTR is not: remote frames on the id come through, so the decoder rejects them and the caller
    // counts them (CodecStatus::RemoteFrame) instead of the kernel dropping them unseen.
    const canid_t id_mask = id.extended ? CAN_EFF_MASK : CAN_SFF_MASK;
    filters.push_back(can_filter{to_canid(id), CAN_EFF_FLAG | id_mask});
  }
  return filters;
}

SocketCanBus::SocketCanBus(Config config) : config_(std::move(config)) {
  if (config_.interface.empty() || config_.interface.size() >= IFNAMSIZ) {
    throw std::invalid_argument("SocketCanBus: interface name '" + config_.interface + "' must have 1.." +
                                std::to_string(IFNAMSIZ - 1) + " characters");
  }
  filters_ = make_exact_filters(config_.rx_ids);
  rx_msg_.init(&rx_buf_, sizeof(rx_buf_), nullptr, 0);
  const OpenResult r = open_socket(config_.require_link_up);
  if (r.fd < 0) {
    throw std::system_error(r.error, std::generic_category(), std::string(r.step) + " " + config_.interface);
  }
  fd_ = r.fd;
}

SocketCanBus::~SocketCanBus() {
  for (int fd : {fd_, pending_fd_.load(), retired_fd_.load()}) {
    if (fd >= 0) ::close(fd);
  }
}

SocketCanBus::OpenResult SocketCanBus::open_socket(bool require_up) const noexcept {
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) return {-1, errno, "socket"};
  const auto fail = [fd](const char* step, int err) {
    ::close(fd);
    return OpenResult{-1, err, step};
  };

  ifreq ifr{};
  std::memcpy(ifr.ifr_name, config_.interface.c_str(), config_.interface.size() + 1);  // size < IFNAMSIZ
  if (::ioctl(fd, SIOCGIFINDEX, &ifr) < 0) return fail("SIOCGIFINDEX", errno);
  const int ifindex = ifr.ifr_ifindex;

  // Filters before bind, so no unfiltered frame is ever queued. Zero filters: receive no data frames.
  const void* filters = filters_.empty() ? nullptr : filters_.data();
  const auto filters_size = static_cast<socklen_t>(filters_.size() * sizeof(can_filter));
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters, filters_size) < 0) {
    return fail("setsockopt CAN_RAW_FILTER", errno);
  }
  const can_err_mask_t err_mask = config_.error_mask & CAN_ERR_MASK;
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask)) < 0) {
    return fail("setsockopt CAN_RAW_ERR_FILTER", errno);
  }
  if (!detail::set_int_option(fd, SOL_SOCKET, SO_RXQ_OVFL, 1)) return fail("setsockopt SO_RXQ_OVFL", errno);
  if (!detail::set_int_option(fd, SOL_SOCKET, SO_TIMESTAMPNS, 1)) return fail("setsockopt SO_TIMESTAMPNS", errno);
  if (!detail::set_int_option(fd, SOL_SOCKET, SO_SNDBUF, config_.sndbuf_bytes)) {
    return fail("setsockopt SO_SNDBUF", errno);
  }
  if (config_.rcvbuf_bytes > 0 && !detail::set_int_option(fd, SOL_SOCKET, SO_RCVBUF, config_.rcvbuf_bytes)) {
    return fail("setsockopt SO_RCVBUF", errno);
  }
  if (require_up) {
    if (::ioctl(fd, SIOCGIFFLAGS, &ifr) < 0) return fail("SIOCGIFFLAGS", errno);
    // bind() to a down interface succeeds and only flags ENETDOWN on the socket: check first.
    if ((ifr.ifr_flags & IFF_UP) == 0) return fail("link up", ENETDOWN);
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifindex;
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) < 0) return fail("bind", errno);
  return {fd, 0, ""};
}

void SocketCanBus::begin_cycle() noexcept {
  if (pending_fd_.load(std::memory_order_relaxed) < 0) return;  // the every-cycle path: one load
  const int fresh = pending_fd_.exchange(-1, std::memory_order_acq_rel);
  if (fresh < 0) return;
  // Empty by construction: service() publishes only after it has emptied this slot.
  retired_fd_.store(fd_, std::memory_order_release);
  fd_ = fresh;
  drops_.reset();
  unreported_drops_ = 0;
  ++stats_.reopens;
  // Cleared before the drain, so a fault the fresh socket reports right away raises a new request.
  rebind_requested_.store(false, std::memory_order_release);
  // The fresh socket was bound while the old one was still read: its backlog may repeat frames
  // already delivered. Start clean, with a bounded number of non-blocking reads.
  for (int i = 0; i < kRebindDrainLimit; ++i) {
    const ssize_t n = rx_msg_.receive(fd_);
    if (n < 0) {
      const int err = errno;
      if (detail::classify_errno(err) != detail::ErrnoClass::Again) {
        RxInfo ignored{};
        static_cast<void>(rx_fault(err, ignored));  // counted; it re-raises the request if needed
      }
      break;
    }
    ++stats_.rebind_discarded;
  }
}

RxStatus SocketCanBus::rx_fault(int err, RxInfo& info) noexcept {
  info.error = err;
  stats_.last_errno = err;
  switch (detail::classify_errno(err)) {
    case detail::ErrnoClass::NetDown:
      ++stats_.rx_enetdown;
      request_rebind();
      return RxStatus::LinkDown;
    case detail::ErrnoClass::NoDevice:
      ++stats_.rx_enodev;
      request_rebind();
      return RxStatus::NoDevice;
    default:
      ++stats_.rx_io_errors;
      return RxStatus::IoError;
  }
}

RxStatus SocketCanBus::receive(can_frame& frame, RxInfo& info) noexcept {
  info = RxInfo{};
  const ssize_t n = rx_msg_.receive(fd_);
  if (n < 0) {
    const int err = errno;
    if (detail::classify_errno(err) == detail::ErrnoClass::Again) return RxStatus::Empty;
    return rx_fault(err, info);
  }
  const detail::RxMeta meta = rx_msg_.meta();
  const std::uint32_t dropped = drops_.update(meta);
  stats_.rx_kernel_dropped += dropped;
  unreported_drops_ += dropped;

  if (static_cast<std::size_t>(n) == CANFD_MTU) {
    ++stats_.rx_fd_rejected;
    ++stats_.rx_discarded;
    return RxStatus::Discarded;
  }
  if (static_cast<std::size_t>(n) != CAN_MTU || (rx_msg_.flags() & MSG_TRUNC) != 0 || rx_buf_.len > CAN_MAX_DLEN) {
    ++stats_.rx_bad_size;
    ++stats_.rx_discarded;
    return RxStatus::Discarded;
  }
  std::memcpy(&frame, &rx_buf_, CAN_MTU);
  if (meta.has_timestamp) {
    info.timestamp = detail::to_duration(meta.timestamp);
    info.clock = RxClock::KernelRealtime;
  }
  info.dropped_before = unreported_drops_;
  if (unreported_drops_ != 0) info.flags |= kRxKernelDrops;
  unreported_drops_ = 0;

  return account_received(frame, stats_);
}

TxStatus SocketCanBus::tx_fault(int err) noexcept {
  stats_.last_errno = err;
  switch (detail::classify_errno(err)) {
    case detail::ErrnoClass::NoBufs:
      ++stats_.tx_enobufs;
      return TxStatus::QueueFull;
    case detail::ErrnoClass::Again:
      ++stats_.tx_eagain;
      return TxStatus::QueueFull;
    case detail::ErrnoClass::NetDown:
      ++stats_.tx_enetdown;
      request_rebind();
      return TxStatus::LinkDown;
    case detail::ErrnoClass::NoDevice:
      ++stats_.tx_enodev;
      request_rebind();
      return TxStatus::NoDevice;
    case detail::ErrnoClass::Other:
      break;
  }
  ++stats_.tx_io_errors;
  return TxStatus::IoError;
}

TxStatus SocketCanBus::send(const can_frame& frame) noexcept {
  if (!is_well_formed(frame)) {
    ++stats_.tx_invalid;
    return TxStatus::InvalidFrame;
  }
  const ssize_t n = ::write(fd_, &frame, CAN_MTU);
  if (n == static_cast<ssize_t>(CAN_MTU)) {
    ++stats_.tx_frames;
    return TxStatus::Sent;
  }
  if (n >= 0) {  // a raw CAN socket writes whole frames or nothing; count it if it ever does not
    ++stats_.tx_io_errors;
    return TxStatus::IoError;
  }
  return tx_fault(errno);
}

ServiceStatus SocketCanBus::service() noexcept {
  if (const int old = retired_fd_.exchange(-1, std::memory_order_acq_rel); old >= 0) ::close(old);
  if (!rebind_requested_.load(std::memory_order_acquire)) return ServiceStatus::Healthy;
  if (pending_fd_.load(std::memory_order_acquire) >= 0) return ServiceStatus::AwaitingAdoption;
  const OpenResult r = open_socket(/*require_up=*/true);
  if (r.fd < 0) {
    last_service_errno_ = r.error;
    ++open_failures_;
    return ServiceStatus::Waiting;
  }
  pending_fd_.store(r.fd, std::memory_order_release);
  return ServiceStatus::Published;
}

}  // namespace pdr::can
