#pragma once
/// @file
/// UdpBus: CAN over UDP in the cannelloni v2 format (cannelloni_codec.hpp), so the daemon and the plant
/// emulator can run as separate processes on hosts without kernel CAN, and a real cannelloni
/// (`cannelloni -I can0 -R <host> -r <port> -l <port>`) can bridge either end to a CAN interface.
/// Classic CAN only: CAN FD records are skipped and counted (BusStats::rx_fd_rejected).
///
///  - One non-blocking IPv4 UDP socket bound to a local address/port; frames go to one configured peer.
///  - send(): one datagram per frame (count = 1), no batching, so there is nothing to flush and a frame
///    leaves in the cycle that sent it; seq_no increments per datagram. A datagram is at most
///    kMaxSingleFrameBytes (18) bytes.
///  - receive(): one recvmsg per datagram; a datagram may carry many records (a real cannelloni batches)
///    and they are returned one per call. A datagram is validated whole before its first frame is
///    returned; malformed ones (too short, bad version/op code, count vs length mismatch, len > 8,
///    truncated, bad id, larger than the 2048-byte receive buffer) are rejected as a unit, counted by
///    kind in UdpStats, and returned as Discarded. Datagrams from a host other than the peer are
///    discarded and counted (cannelloni compares the address only, so does this).
///  - Sequence numbers (u8, wrap-around): gaps are counted as lost datagrams, arrivals behind the
///    newest as reordered (their frames carry kRxLate), repeats as duplicates (kRxDuplicate). A
///    reordered datagram has been counted as lost when the gap was seen: net loss = lost − reordered.
///  - SO_TIMESTAMPNS gives kernel receive times (RxClock::KernelRealtime, shared by a datagram's
///    frames); SO_RXQ_OVFL gives datagrams dropped by a full socket buffer (BusStats::rx_kernel_dropped
///    counts datagrams here, not frames).
///
/// Threading: as Bus. UDP sockets survive link changes, so begin_cycle() and service() have nothing to
/// do. set_peer() is Non-RT and must not run concurrently with send().

#include <netinet/in.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

#include "can/bus.hpp"
#include "can/cannelloni_codec.hpp"
#include "can/detail/rx_message.hpp"

namespace pdr::can {

/// The UDP ports pdr's programs use by default (bus.udp.local_port / peer_port): pdrd binds
/// kPdrdUdpPort and sends to kPlantUdpPort, pdr-plant the other way round.
inline constexpr std::uint16_t kPdrdUdpPort = 20000;
inline constexpr std::uint16_t kPlantUdpPort = 20001;

class UdpBus final : public Bus {
 public:
  /// Receive buffer: larger than any datagram a cannelloni sends (1472-byte UDP payload by default).
  static constexpr std::size_t kRxBufferBytes = 2048;

  /// Socket setup. Addresses are dotted IPv4.
  struct Config {
    std::string local_address = "127.0.0.1";  ///< address to bind ("0.0.0.0": all)
    std::uint16_t local_port = kPdrdUdpPort;  ///< port to bind; 0 = an ephemeral port (see local_port())
    std::string peer_address;                 ///< where send() goes; empty = no peer until set_peer()
                                              ///< (without a peer, datagrams from any host are taken)
    std::uint16_t peer_port = kPlantUdpPort;  ///< peer port
    bool accept_any_sender = false;           ///< false: discard datagrams not from peer_address
    int rcvbuf_bytes = 0;                     ///< SO_RCVBUF request; 0 = kernel default
  };

  /// Counters specific to the UDP transport (RT thread, like BusStats).
  struct UdpStats {
    std::uint64_t rx_datagrams = 0;       ///< datagrams accepted
    std::uint64_t rx_empty = 0;           ///< accepted datagrams with count = 0 (or only FD records)
    std::uint64_t rx_too_short = 0;       ///< DatagramStatus::TooShort
    std::uint64_t rx_bad_version = 0;     ///< DatagramStatus::BadVersion
    std::uint64_t rx_bad_opcode = 0;      ///< DatagramStatus::BadOpCode
    std::uint64_t rx_truncated = 0;       ///< DatagramStatus::Truncated
    std::uint64_t rx_count_mismatch = 0;  ///< DatagramStatus::CountMismatch
    std::uint64_t rx_bad_length = 0;      ///< DatagramStatus::BadLength
    std::uint64_t rx_bad_id = 0;          ///< DatagramStatus::BadCanId
    std::uint64_t rx_oversize = 0;        ///< datagrams larger than kRxBufferBytes (MSG_TRUNC)
    std::uint64_t rx_foreign = 0;         ///< datagrams from a host other than the peer
    std::uint64_t rx_lost = 0;            ///< datagrams skipped over by sequence number
    std::uint64_t rx_reordered = 0;       ///< datagrams that arrived after a later one
    std::uint64_t rx_duplicate = 0;       ///< datagrams repeating the previous sequence number
    std::uint64_t tx_datagrams = 0;       ///< datagrams sent

    /// Datagrams rejected as malformed, all kinds. RT-safe: wait-free.
    std::uint64_t rx_malformed() const noexcept {
      return rx_too_short + rx_bad_version + rx_bad_opcode + rx_truncated + rx_count_mismatch + rx_bad_length +
             rx_bad_id + rx_oversize;
    }
  };

  /// Creates, configures (SO_TIMESTAMPNS, SO_RXQ_OVFL, optional SO_RCVBUF) and binds the socket. Non-RT.
  /// @throws std::invalid_argument for an address that is not dotted IPv4.
  /// @throws std::system_error(errno, std::generic_category(), "bind udp 127.0.0.1:20000") and the like
  ///         when a setup step fails.
  explicit UdpBus(const Config& config);
  /// Closes the socket. Non-RT; the RT thread must have stopped using the bus.
  ~UdpBus() override;

  /// Nothing to adopt. RT-safe: wait-free.
  void begin_cycle() noexcept override {}
  /// Returns the next frame of the current datagram, or reads one datagram (one recvmsg).
  /// RT-safe: wait-free.
  [[nodiscard]] RxStatus receive(can_frame& frame, RxInfo& info) noexcept override;
  /// Sends the frame as one datagram (one sendto). RT-safe: wait-free.
  [[nodiscard]] TxStatus send(const can_frame& frame) noexcept override;
  /// The counters (RT thread). RT-safe: wait-free.
  [[nodiscard]] const BusStats& stats() const noexcept override { return stats_; }
  /// Always Healthy: a UDP socket needs no rebind. Non-RT.
  ServiceStatus service() noexcept override { return ServiceStatus::Healthy; }

  /// The UDP-specific counters (RT thread). RT-safe: wait-free.
  const UdpStats& udp_stats() const noexcept { return udp_; }
  /// The bound local port (the ephemeral one when Config::local_port was 0). RT-safe: wait-free; any
  /// thread (immutable after construction).
  std::uint16_t local_port() const noexcept { return local_port_; }
  /// Sets the peer send() goes to (and the sender accepted, unless accept_any_sender). Non-RT; not
  /// concurrently with send() or receive().
  /// @throws std::invalid_argument for an address that is not dotted IPv4.
  void set_peer(const std::string& address, std::uint16_t port);

 private:
  RxStatus reject(cannelloni::DatagramStatus status) noexcept;
  RxStatus deliver(can_frame& frame, RxInfo& info) noexcept;

  bool accept_any_sender_ = false;
  int fd_ = -1;
  std::uint16_t local_port_ = 0;
  bool has_peer_ = false;
  sockaddr_in peer_{};

  // Receive side (RT thread).
  alignas(8) std::array<std::uint8_t, kRxBufferBytes> rx_buf_{};
  sockaddr_in rx_from_{};
  detail::RxMessage rx_msg_;
  detail::DropTracker drops_;
  std::uint32_t unreported_drops_ = 0;  // dropped before datagrams not yet delivered
  std::size_t rx_size_ = 0;    // bytes of the current datagram
  std::size_t rx_cursor_ = 0;  // offset of its next record; 0: no datagram in progress
  RxInfo rx_info_{};           // metadata shared by the current datagram's frames
  bool have_seq_ = false;
  std::uint8_t last_seq_ = 0;

  // Send side (RT thread).
  std::array<std::uint8_t, cannelloni::kMaxSingleFrameBytes> tx_buf_{};
  std::uint8_t tx_seq_ = 0;

  BusStats stats_{};
  UdpStats udp_{};
};

}  // namespace pdr::can
