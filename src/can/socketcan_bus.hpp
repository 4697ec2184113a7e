#pragma once
/// @file
/// SocketCanBus: a raw CAN socket (PF_CAN/SOCK_RAW/CAN_RAW, O_NONBLOCK) bound to one interface, set up
/// the way can-utils' candump/cansend do it:
///
///  - CAN_RAW_FILTER: one filter per configured id (make_exact_filters()), so a standard 0x190 never
///    matches an extended 0x190; remote frames (RTR) on a configured id do match and are delivered,
///    so the layer above can count them as rejected (CodecStatus::RemoteFrame); no ids = no data frames.
///  - CAN_RAW_ERR_FILTER: the error classes of Config::error_mask (bus-off, controller, restarted,
///    protocol, TX timeout, transceiver, no-ACK by default; not BUSERROR, which may flood).
///  - SO_RXQ_OVFL and SO_TIMESTAMPNS, read from the cmsgs of recvmsg; the msghdr/iovec/control buffer
///    is built once, at construction. Every read must be exactly CAN_MTU bytes: CAN FD frames and short
///    reads are counted and rejected (the receive buffer is CANFD_MTU long, so an FD frame cannot
///    pass as a truncated CAN_MTU read).
///  - a minimal SO_SNDBUF, so a full TX path shows up at once as EAGAIN/ENOBUFS; CAN_RAW_LOOPBACK stays
///    on (other local sockets, e.g. the emulator on vcan, see our frames), CAN_RAW_RECV_OWN_MSGS off.
///  - ENOBUFS/EAGAIN/ENETDOWN/ENODEV are counted faults, never retried inside the call.
///
/// Threading and rebind contract:
///
///   RT thread (RT-safe: wait-free):  begin_cycle(), receive(), send(), stats(), link_state()
///   one non-RT thread (Non-RT):      service(), last_service_errno(), open_failures()
///   either, RT thread stopped:       constructor, destructor
///
///  1. receive()/send() use the RT-owned socket only. ENETDOWN (link down) or ENODEV/ENXIO (interface
///     deleted) is counted, returned as LinkDown/NoDevice, and raises a rebind request (an atomic flag).
///     The RT thread keeps calling receive()/send() on the old socket meanwhile (it returns EAGAIN or
///     the same fault: cheap, non-blocking).
///  2. service() sees the request. When the interface exists and is IFF_UP, it opens, configures and
///     binds a fresh socket and publishes its fd in a one-slot atomic mailbox. If the interface is
///     absent or down it returns Waiting and tries again on its next call: the caller sets the rate.
///  3. begin_cycle() — the cycle boundary — takes a published fd (one relaxed load when there is none),
///     makes it current, drains the fresh socket's backlog (at most kRebindDrainLimit reads, counted
///     in rebind_discarded: those frames arrived while the old socket was still read, so they could be
///     duplicates), clears the request, counts a reopen, and hands the old fd back through a second
///     one-slot mailbox. service() closes it on its next call: close() never runs on the RT thread.
///  Both mailboxes hold an int in a lock-free std::atomic; only service() fills the first and only
///  begin_cycle() the second, and service() publishes only after emptying the second, so neither can
///  overflow. Frames queued in the old socket when it is swapped out are lost (≤ 1 cycle; a link fault
///  has latched by then anyway).
///
/// The same rebind covers `ip link set can0 down/up` and `ip link del/add`; a down/up keeps the
/// kernel-side binding, a delete/re-add does not (new ifindex), and one path handles both.

#include <linux/can.h>
#include <linux/can/error.h>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "can/bus.hpp"
#include "can/can_id.hpp"
#include "can/detail/rx_message.hpp"

namespace pdr::can {

/// One CAN_RAW_FILTER per id: can_mask = IDE | (29- or 11-bit id mask), can_id = id with the IDE bit
/// for extended ids. The id and its format must match exactly; the RTR bit is left out of the mask,
/// so data and remote frames of the id both pass (a remote frame is the decoder's to reject and
/// count, docs/can_frames.md). The kernel checks such a filter by mask/value (af_can.c: rx_fil),
/// not in its single-id lists, which take only masks with RTR: a few ids cost nothing. Non-RT.
/// @throws std::invalid_argument for an id that does not fit its format, or more than
///         CAN_RAW_FILTER_MAX ids.
std::vector<can_filter> make_exact_filters(std::span<const CanId> ids);

class SocketCanBus final : public Bus {
 public:
  /// Error classes subscribed by default (CAN_RAW_ERR_FILTER).
  static constexpr can_err_mask_t kDefaultErrorMask = CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_PROT |
                                                      CAN_ERR_TRX | CAN_ERR_ACK | CAN_ERR_BUSOFF |
                                                      CAN_ERR_RESTARTED;
  /// Most reads begin_cycle() spends draining a freshly adopted socket.
  static constexpr int kRebindDrainLimit = 64;

  /// Socket setup.
  struct Config {
    std::string interface = "can0";                ///< interface name (< IFNAMSIZ characters)
    std::vector<CanId> rx_ids;                     ///< ids to receive (exact filters); empty: none
    can_err_mask_t error_mask = kDefaultErrorMask; ///< CAN_ERR_* classes to receive as error frames
    int sndbuf_bytes = 0;   ///< SO_SNDBUF request; 0 = minimal (the kernel raises it to its floor, 4608)
    int rcvbuf_bytes = 0;   ///< SO_RCVBUF request; 0 = kernel default
    bool require_link_up = true;  ///< constructor throws when the interface is not IFF_UP
  };

  /// Opens, configures and binds the socket. Non-RT.
  /// @throws std::invalid_argument for an empty or too long interface name or invalid rx ids.
  /// @throws std::system_error(errno, std::generic_category(), "<step> <interface>") when a setup step
  ///         fails, e.g. "socket can0" (EAFNOSUPPORT: no kernel CAN), "SIOCGIFINDEX can9" (ENODEV),
  ///         "bind can0", or "link up can0" (ENETDOWN, with require_link_up).
  explicit SocketCanBus(Config config);
  /// Closes every socket it holds. Non-RT; the RT thread must have stopped using the bus.
  ~SocketCanBus() override;

  /// Adopts a socket service() published (see the file comment). RT-safe: wait-free.
  void begin_cycle() noexcept override;
  /// One non-blocking recvmsg. RT-safe: wait-free.
  [[nodiscard]] RxStatus receive(can_frame& frame, RxInfo& info) noexcept override;
  /// One non-blocking write of CAN_MTU bytes. RT-safe: wait-free.
  [[nodiscard]] TxStatus send(const can_frame& frame) noexcept override;
  /// The counters (RT thread). RT-safe: wait-free.
  [[nodiscard]] const BusStats& stats() const noexcept override { return stats_; }
  /// Closes a retired socket; opens and publishes a fresh one when a rebind is requested and the
  /// interface is up. Non-RT; one thread at a time.
  ServiceStatus service() noexcept override;

  /// Rebind state, as the RT side sees it.
  enum class LinkState : std::uint8_t {
    Up,             ///< no fault seen since the current socket was adopted
    RebindPending,  ///< a fault was seen; waiting for service() and the next begin_cycle()
  };
  /// The rebind state. RT-safe: wait-free.
  LinkState link_state() const noexcept {
    return rebind_requested_.load(std::memory_order_relaxed) ? LinkState::RebindPending : LinkState::Up;
  }
  /// errno of service()'s last failed open (0 if none). Non-RT (the service thread).
  int last_service_errno() const noexcept { return last_service_errno_; }
  /// Failed opens in service(). Non-RT (the service thread).
  std::uint64_t open_failures() const noexcept { return open_failures_; }
  /// The interface name. RT-safe: wait-free; any thread (immutable after construction).
  const std::string& interface() const noexcept { return config_.interface; }

 private:
  struct OpenResult {
    int fd = -1;
    int error = 0;
    const char* step = "";
  };
  OpenResult open_socket(bool require_up) const noexcept;
  RxStatus rx_fault(int err, RxInfo& info) noexcept;
  TxStatus tx_fault(int err) noexcept;
  void request_rebind() noexcept { rebind_requested_.store(true, std::memory_order_release); }

  Config config_;
  std::vector<can_filter> filters_;

  // RT side.
  int fd_ = -1;
  canfd_frame rx_buf_{};  // CANFD_MTU long, so an FD frame reads as 72 bytes instead of truncating to 16
  detail::RxMessage rx_msg_;
  detail::DropTracker drops_;
  std::uint32_t unreported_drops_ = 0;
  BusStats stats_{};

  // RT <-> service handover (see the file comment).
  std::atomic<bool> rebind_requested_{false};
  std::atomic<int> pending_fd_{-1};  // service -> RT
  std::atomic<int> retired_fd_{-1};  // RT -> service
  static_assert(std::atomic<bool>::is_always_lock_free && std::atomic<int>::is_always_lock_free);

  // Service side.
  int last_service_errno_ = 0;
  std::uint64_t open_failures_ = 0;
};

}  // namespace pdr::can
