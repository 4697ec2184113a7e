#include "can/udp_bus.hpp"

#include <arpa/inet.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <stdexcept>
#include <system_error>

#include "can/error_frame_codec.hpp"

namespace pdr::can {
namespace {

sockaddr_in make_address(const std::string& address, std::uint16_t port, const char* what) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  if (::inet_pton(AF_INET, address.c_str(), &a.sin_addr) != 1) {
    throw std::invalid_argument(std::string("UdpBus: ") + what + " '" + address + "' is not a dotted IPv4 address");
  }
  return a;
}

}  // namespace

UdpBus::UdpBus(const Config& config) : accept_any_sender_(config.accept_any_sender) {
  const sockaddr_in local = make_address(config.local_address, config.local_port, "local_address");
  if (!config.peer_address.empty()) set_peer(config.peer_address, config.peer_port);
  const std::string where = "udp " + config.local_address + ":" + std::to_string(config.local_port);

  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw std::system_error(errno, std::generic_category(), "socket " + where);
  const auto fail = [this, &where](const char* step) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    throw std::system_error(err, std::generic_category(), std::string(step) + " " + where);
  };
  if (!detail::set_int_option(fd_, SOL_SOCKET, SO_TIMESTAMPNS, 1)) fail("setsockopt SO_TIMESTAMPNS");
  if (!detail::set_int_option(fd_, SOL_SOCKET, SO_RXQ_OVFL, 1)) fail("setsockopt SO_RXQ_OVFL");
  if (config.rcvbuf_bytes > 0 && !detail::set_int_option(fd_, SOL_SOCKET, SO_RCVBUF, config.rcvbuf_bytes)) {
    fail("setsockopt SO_RCVBUF");
  }
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&local), sizeof(local)) < 0) fail("bind");
  sockaddr_in bound{};
  socklen_t bound_size = sizeof(bound);
  if (::getsockname(fd_, reinterpret_cast<sockaddr*>(&bound), &bound_size) < 0) fail("getsockname");
  local_port_ = ntohs(bound.sin_port);
  rx_msg_.init(rx_buf_.data(), rx_buf_.size(), &rx_from_, sizeof(rx_from_));
}

UdpBus::~UdpBus() {
  if (fd_ >= 0) ::close(fd_);
}

void UdpBus::set_peer(const std::string& address, std::uint16_t port) {
  peer_ = make_address(address, port, "peer_address");
  has_peer_ = true;
}

RxStatus UdpBus::reject(cannelloni::DatagramStatus status) noexcept {
  using cannelloni::DatagramStatus;
  switch (status) {
    case DatagramStatus::TooShort: ++udp_.rx_too_short; break;
    case DatagramStatus::BadVersion: ++udp_.rx_bad_version; break;
    case DatagramStatus::BadOpCode: ++udp_.rx_bad_opcode; break;
    case DatagramStatus::Truncated: ++udp_.rx_truncated; break;
    case DatagramStatus::CountMismatch: ++udp_.rx_count_mismatch; break;
    case DatagramStatus::BadLength: ++udp_.rx_bad_length; break;
    case DatagramStatus::BadCanId: ++udp_.rx_bad_id; break;
    case DatagramStatus::Ok: break;
  }
  ++stats_.rx_discarded;
  return RxStatus::Discarded;
}

RxStatus UdpBus::deliver(can_frame& frame, RxInfo& info) noexcept {
  const std::span<const std::uint8_t> datagram(rx_buf_.data(), rx_size_);
  rx_cursor_ = cannelloni::next_classic_frame(datagram, rx_cursor_, frame);
  if (rx_cursor_ == 0) return RxStatus::Empty;  // only FD records were left
  info = rx_info_;
  rx_info_.dropped_before = 0;  // reported once, with the datagram's first frame
  rx_info_.flags &= ~kRxKernelDrops;
  return account_received(frame, stats_);
}

RxStatus UdpBus::receive(can_frame& frame, RxInfo& info) noexcept {
  info = RxInfo{};
  if (rx_cursor_ != 0) {
    if (const RxStatus s = deliver(frame, info); s != RxStatus::Empty) return s;
  }
  const ssize_t n = rx_msg_.receive(fd_);
  if (n < 0) {
    const int err = errno;
    info.error = err;
    switch (detail::classify_errno(err)) {
      case detail::ErrnoClass::Again: info.error = 0; return RxStatus::Empty;
      case detail::ErrnoClass::NetDown: stats_.last_errno = err; ++stats_.rx_enetdown; return RxStatus::LinkDown;
      case detail::ErrnoClass::NoDevice: stats_.last_errno = err; ++stats_.rx_enodev; return RxStatus::NoDevice;
      default: stats_.last_errno = err; ++stats_.rx_io_errors; return RxStatus::IoError;
    }
  }
  const detail::RxMeta meta = rx_msg_.meta();
  const std::uint32_t dropped = drops_.update(meta);
  stats_.rx_kernel_dropped += dropped;
  unreported_drops_ += dropped;
  if ((rx_msg_.flags() & MSG_TRUNC) != 0) {
    ++udp_.rx_oversize;
    ++stats_.rx_discarded;
    return RxStatus::Discarded;
  }
  if (has_peer_ && !accept_any_sender_ &&
      (rx_msg_.name_length() < sizeof(sockaddr_in) || rx_from_.sin_family != AF_INET ||
       rx_from_.sin_addr.s_addr != peer_.sin_addr.s_addr)) {
    ++udp_.rx_foreign;
    ++stats_.rx_discarded;
    return RxStatus::Discarded;
  }
  const std::span<const std::uint8_t> datagram(rx_buf_.data(), static_cast<std::size_t>(n));
  const cannelloni::DatagramInfo d = cannelloni::check_datagram(datagram);
  if (d.status != cannelloni::DatagramStatus::Ok) return reject(d.status);

  ++udp_.rx_datagrams;
  stats_.rx_fd_rejected += d.fd_frames;
  std::uint32_t flags = 0;
  if (!have_seq_) {
    have_seq_ = true;
    last_seq_ = d.seq_no;
  } else {
    const cannelloni::SeqResult seq = cannelloni::classify_sequence(last_seq_, d.seq_no);
    switch (seq.verdict) {
      case cannelloni::SeqVerdict::InOrder: last_seq_ = d.seq_no; break;
      case cannelloni::SeqVerdict::Gap: udp_.rx_lost += seq.missing; last_seq_ = d.seq_no; break;
      case cannelloni::SeqVerdict::Late: ++udp_.rx_reordered; flags |= kRxLate; break;
      case cannelloni::SeqVerdict::Duplicate: ++udp_.rx_duplicate; flags |= kRxDuplicate; break;
    }
  }
  if (d.classic_frames == 0) {  // a keep-alive (count 0) or FD records only
    ++udp_.rx_empty;
    ++stats_.rx_discarded;
    return RxStatus::Discarded;
  }
  rx_info_ = RxInfo{};
  if (meta.has_timestamp) {
    rx_info_.timestamp = detail::to_duration(meta.timestamp);
    rx_info_.clock = RxClock::KernelRealtime;
  }
  rx_info_.dropped_before = unreported_drops_;
  if (unreported_drops_ != 0) flags |= kRxKernelDrops;
  unreported_drops_ = 0;
  rx_info_.flags = flags;
  rx_size_ = static_cast<std::size_t>(n);
  rx_cursor_ = cannelloni::kHeaderBytes;
  return deliver(frame, info);
}

TxStatus UdpBus::send(const can_frame& frame) noexcept {
  const std::size_t size = cannelloni::encode_datagram(frame, tx_seq_, tx_buf_);
  if (size == 0) {
    ++stats_.tx_invalid;
    return TxStatus::InvalidFrame;
  }
  if (!has_peer_) {
    ++stats_.tx_enodev;
    return TxStatus::NoDevice;
  }
  const ssize_t n = ::sendto(fd_, tx_buf_.data(), size, MSG_DONTWAIT | MSG_NOSIGNAL,
                             reinterpret_cast<const sockaddr*>(&peer_), sizeof(peer_));
  if (n == static_cast<ssize_t>(size)) {
    ++tx_seq_;  // only datagrams that left count, so the peer sees no gap for a refused send
    ++udp_.tx_datagrams;
    ++stats_.tx_frames;
    return TxStatus::Sent;
  }
  const int err = n < 0 ? errno : EMSGSIZE;
  stats_.last_errno = err;
  switch (detail::classify_errno(err)) {
    case detail::ErrnoClass::NoBufs: ++stats_.tx_enobufs; return TxStatus::QueueFull;
    case detail::ErrnoClass::Again: ++stats_.tx_eagain; return TxStatus::QueueFull;
    case detail::ErrnoClass::NetDown: ++stats_.tx_enetdown; return TxStatus::LinkDown;
    case detail::ErrnoClass::NoDevice: ++stats_.tx_enodev; return TxStatus::NoDevice;
    case detail::ErrnoClass::Other: break;
  }
  ++stats_.tx_io_errors;
  return TxStatus::IoError;
}

}  // namespace pdr::can
