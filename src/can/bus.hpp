#pragma once
/// @file
/// Bus: the one interface the control loop, the plant emulator and the tests talk CAN through.
/// Implementations: SocketCanBus (kernel SocketCAN), UdpBus (cannelloni-compatible CAN over UDP),
/// FakeBus (scripted, for unit tests). One virtual call per frame is the price of swapping them (it is
/// I/O, not a block of the diagram).
///
/// Threading contract, common to all implementations:
///  - The RT thread owns the bus: begin_cycle(), receive(), send() and stats() are called from it only
///    (RT-safe: wait-free; the only syscalls are one non-blocking recvmsg/recvmsg+copy or write/sendto
///    per call). Stats reach other threads through the loop's telemetry records, not by sharing.
///  - service() is called from one non-RT thread (a supervisor), at a low rate, or between cycles by
///    the same thread. It may open/bind/close sockets. It never blocks on the RT thread, and the RT
///    thread never blocks on it: they hand sockets over through lock-free one-slot mailboxes.
///
/// A cycle is: begin_cycle(); receive() until Empty or a per-cycle budget; compute; send().

#include <linux/can.h>

#include <chrono>
#include <cstdint>

#include "can/error_frame_codec.hpp"

namespace pdr::can {

/// Outcome of Bus::receive(). The faults are LinkDown, NoDevice and IoError (see is_fault()).
enum class [[nodiscard]] RxStatus : std::uint8_t {
  Frame,       ///< a data or remote frame was written to `frame`
  ErrorFrame,  ///< an error message frame (CAN_ERR_FLAG) was written to `frame` and counted by class
  Empty,       ///< nothing to read now (EAGAIN): the normal end of a cycle's reads
  Discarded,   ///< something was read and rejected (short read, CAN FD, malformed datagram, …) and
               ///< counted; call receive() again
  LinkDown,    ///< ENETDOWN: interface down (counted; a rebind is requested)
  NoDevice,    ///< ENODEV/ENXIO: interface gone (counted; a rebind is requested)
  IoError,     ///< any other errno (counted; BusStats::last_errno)
};

/// Outcome of Bus::send(). Everything but Sent is a counted fault; none is retried inside the call.
enum class [[nodiscard]] TxStatus : std::uint8_t {
  Sent,          ///< the frame was queued to the kernel
  QueueFull,     ///< ENOBUFS (qdisc full) or EAGAIN (socket send buffer full)
  LinkDown,      ///< ENETDOWN (a rebind is requested)
  NoDevice,      ///< ENODEV/ENXIO, or no peer (UdpBus) (a rebind is requested where applicable)
  InvalidFrame,  ///< rejected before the syscall: DLC > 8, or an 11-bit id with bits above bit 10 set
  IoError,       ///< any other errno
};

/// Outcome of Bus::service() (Non-RT side).
enum class ServiceStatus : std::uint8_t {
  Healthy,           ///< nothing to do
  Waiting,           ///< a rebind is needed but the interface is absent or down; will retry
  Published,         ///< a fresh socket was opened and bound; the RT side adopts it at its next cycle
  AwaitingAdoption,  ///< a published socket has not been adopted yet
};

/// True for RxStatus::LinkDown, NoDevice and IoError. RT-safe: wait-free.
constexpr bool is_fault(RxStatus s) noexcept {
  return s == RxStatus::LinkDown || s == RxStatus::NoDevice || s == RxStatus::IoError;
}
/// True for every TxStatus but Sent. RT-safe: wait-free.
constexpr bool is_fault(TxStatus s) noexcept { return s != TxStatus::Sent; }

/// Enumerator names, for logs. RT-safe: wait-free (string literals).
const char* to_string(RxStatus s) noexcept;
/// Enumerator names, for logs. RT-safe: wait-free (string literals).
const char* to_string(TxStatus s) noexcept;
/// Enumerator names, for logs. RT-safe: wait-free (string literals).
const char* to_string(ServiceStatus s) noexcept;

/// Which clock RxInfo::timestamp is on.
enum class RxClock : std::uint8_t {
  None,            ///< no timestamp
  KernelRealtime,  ///< kernel receive time (SO_TIMESTAMPNS), CLOCK_REALTIME: compare only with each other
  Monotonic,       ///< CLOCK_MONOTONIC, taken by the transport
  Simulated,       ///< FakeBus: cycle index × cycle period
};

/// RxInfo::flags bits.
inline constexpr std::uint32_t kRxKernelDrops = 1U << 0;  ///< dropped_before > 0
inline constexpr std::uint32_t kRxLate = 1U << 1;         ///< UdpBus: datagram arrived after a later one
inline constexpr std::uint32_t kRxDuplicate = 1U << 2;    ///< UdpBus: datagram repeats the previous sequence number

/// Metadata of one receive() call.
struct RxInfo {
  std::chrono::nanoseconds timestamp{0};  ///< receive time on `clock`
  RxClock clock = RxClock::None;          ///< clock of `timestamp`
  std::uint32_t flags = 0;                ///< kRx* bits
  std::uint32_t dropped_before = 0;       ///< frames the kernel dropped (full receive queue) before this one
  int error = 0;                          ///< errno for the fault statuses, else 0
};

/// Counters of one bus, owned and written by the RT thread (read them there, or copy them into a
/// telemetry record). All monotonically increasing.
struct BusStats {
  std::uint64_t rx_frames = 0;          ///< RxStatus::Frame returned
  std::uint64_t rx_error_frames = 0;    ///< RxStatus::ErrorFrame returned (classes in error_frames)
  std::uint64_t rx_kernel_dropped = 0;  ///< dropped by the kernel for a full receive queue (SO_RXQ_OVFL)
  std::uint64_t rx_bad_size = 0;        ///< reads of a size other than CAN_MTU, or a payload length > 8
  std::uint64_t rx_fd_rejected = 0;     ///< CAN FD frames rejected (CANFD_MTU reads, FD cannelloni records)
  std::uint64_t rx_discarded = 0;       ///< RxStatus::Discarded returned
  std::uint64_t rx_enetdown = 0;        ///< ENETDOWN on receive
  std::uint64_t rx_enodev = 0;          ///< ENODEV/ENXIO on receive
  std::uint64_t rx_io_errors = 0;       ///< other receive errors
  std::uint64_t tx_frames = 0;          ///< TxStatus::Sent returned
  std::uint64_t tx_enobufs = 0;         ///< ENOBUFS on send (queue full)
  std::uint64_t tx_eagain = 0;          ///< EAGAIN on send (send buffer full)
  std::uint64_t tx_enetdown = 0;        ///< ENETDOWN on send
  std::uint64_t tx_enodev = 0;          ///< ENODEV/ENXIO on send (UdpBus: no peer)
  std::uint64_t tx_invalid = 0;         ///< TxStatus::InvalidFrame returned
  std::uint64_t tx_io_errors = 0;       ///< other send errors
  std::uint64_t reopens = 0;            ///< fresh sockets adopted at a cycle boundary
  std::uint64_t rebind_discarded = 0;   ///< frames discarded from a fresh socket's backlog at adoption
  int last_errno = 0;                   ///< errno of the last fault
  ErrorFrameCounts error_frames;        ///< error frames by class
};

/// Classifies a frame a transport has just received and counts it in `stats`: an error frame
/// (CAN_ERR_FLAG) by class into error_frames and rx_error_frames, any other into rx_frames.
/// Shared by every Bus implementation. RT-safe: wait-free.
RxStatus account_received(const can_frame& frame, BusStats& stats) noexcept;

/// A CAN transport. Non-copyable and non-movable (implementations hold pointers into themselves).
class Bus {
 public:
  virtual ~Bus() = default;
  Bus(const Bus&) = delete;
  Bus& operator=(const Bus&) = delete;

  /// Marks a cycle boundary: adopts a socket service() has published (SocketCanBus), advances the
  /// script (FakeBus). Call once per cycle before the first receive(). RT-safe: wait-free.
  virtual void begin_cycle() noexcept = 0;

  /// Reads at most one frame without blocking. On Frame/ErrorFrame, `frame` and `info` are written;
  /// on other statuses `frame` is unspecified and `info.error` holds the errno of a fault.
  /// RT-safe: wait-free (one non-blocking recvmsg, or none).
  [[nodiscard]] virtual RxStatus receive(can_frame& frame, RxInfo& info) noexcept = 0;

  /// Queues one classic CAN frame without blocking; faults are counted and returned, never retried.
  /// RT-safe: wait-free (one non-blocking write/sendto, or none).
  [[nodiscard]] virtual TxStatus send(const can_frame& frame) noexcept = 0;

  /// The counters. RT-safe: wait-free; call from the RT thread (see the file comment).
  [[nodiscard]] virtual const BusStats& stats() const noexcept = 0;

  /// Non-RT housekeeping: closes retired sockets, and opens + binds a fresh one when the RT side has
  /// seen the interface go down or away and it is back. Never throws; failures are retried next call.
  /// Non-RT (syscalls: socket, ioctl, setsockopt, bind, close).
  virtual ServiceStatus service() noexcept = 0;

 protected:
  Bus() = default;
};

}  // namespace pdr::can
