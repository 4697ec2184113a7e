#pragma once
/// @file
/// FakeBus: a scripted Bus for unit tests of the code above the transport (control loop, supervisor,
/// emulator). Frames to receive are queued with a delay in cycles; faults are injected the way the
/// kernel reports them (error frames, ENETDOWN/ENODEV once on read then on every write, ENOBUFS on
/// write, SO_RXQ_OVFL drop counts, bad-size reads); what the code under test sends is recorded with
/// its cycle. All storage is allocated in the constructor: nothing allocates afterwards.
///
/// Cycles: begin_cycle() advances the cycle counter (0 before the first call). A frame pushed with
/// delay d during cycle c becomes receivable in cycle c + d; receivable entries come out in push order.
///
/// Link model (mirrors SocketCanBus; see its rebind contract): set_link(Down) makes the next receive()
/// return LinkDown once (then Empty) and every send() LinkDown; set_link(Gone) does the same with
/// NoDevice, and the "socket" stays unbound after the link returns (receive Empty, send NoDevice)
/// until a rebind. Either raises a rebind request; service() publishes a rebind once set_link(Up),
/// and the next begin_cycle() adopts it (BusStats::reopens). The receive queue survives a rebind.
///
/// Threading: as Bus. The scripting and inspection functions belong to the RT thread too (or to the
/// test before the run starts); set_link() and service() may be called from another thread.

#include <linux/can.h>

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "can/bus.hpp"

namespace pdr::can {

class FakeBus final : public Bus {
 public:
  /// Capacities and timing.
  struct Config {
    std::size_t rx_capacity = 256;   ///< scripted receive entries in flight
    std::size_t tx_capacity = 1024;  ///< sent frames recorded (later ones are counted in sent_overflow())
    std::chrono::nanoseconds cycle_period{std::chrono::milliseconds(1)};  ///< for Simulated timestamps
  };

  /// State of the simulated interface.
  enum class Link : std::uint8_t {
    Up,    ///< frames flow
    Down,  ///< `ip link set … down`: ENETDOWN
    Gone,  ///< `ip link del …`: ENODEV; the old socket stays unbound until a rebind
  };

  /// A frame the code under test sent, with the cycle it was sent in.
  struct SentFrame {
    can_frame frame;      ///< the frame
    std::uint64_t cycle;  ///< cycle() at send()
  };

  /// Allocates the queues. Non-RT.
  /// @throws std::invalid_argument for a zero capacity or a cycle_period <= 0.
  explicit FakeBus(const Config& config);
  /// FakeBus(Config{}). Non-RT.
  FakeBus();

  /// Queues a frame (data, remote, or error if CAN_ERR_FLAG is set; malformed frames are delivered as
  /// they are, like the kernel would). False when the queue is full. RT-safe: wait-free.
  bool push_frame(const can_frame& frame, std::uint32_t delay_cycles = 0) noexcept;
  /// Queues an error frame with these CAN_ERR_* classes and controller byte (data[1]), DLC 8.
  /// False when the queue is full. RT-safe: wait-free.
  bool push_error_frame(std::uint32_t error_classes, std::uint8_t controller = 0,
                        std::uint32_t delay_cycles = 0) noexcept;
  /// Queues a one-shot receive fault: LinkDown or NoDevice (which also raise a rebind request when
  /// returned) or IoError. False for other statuses or a full queue. RT-safe: wait-free.
  bool push_rx_fault(RxStatus fault, std::uint32_t delay_cycles = 0) noexcept;
  /// Queues a rejected read (a short read or CAN FD frame): receive() returns Discarded and counts
  /// rx_bad_size. False when the queue is full. RT-safe: wait-free.
  bool push_discard(std::uint32_t delay_cycles = 0) noexcept;
  /// Frames "dropped by the kernel": reported on the next delivered frame (RxInfo::dropped_before,
  /// BusStats::rx_kernel_dropped). RT-safe: wait-free.
  void add_kernel_drops(std::uint32_t frames) noexcept;
  /// The next `count` sends of well-formed frames return `status` (QueueFull counts as ENOBUFS),
  /// without recording the frame. RT-safe: wait-free.
  void fail_sends(TxStatus status, std::uint32_t count) noexcept;
  /// Sets the simulated link state (see the file comment). RT-safe: wait-free; any thread.
  void set_link(Link link) noexcept;

  /// Frames sent so far (up to tx_capacity). RT-safe: wait-free.
  std::span<const SentFrame> sent() const noexcept { return {sent_.data(), sent_size_}; }
  /// Forgets the recorded frames. RT-safe: wait-free.
  void clear_sent() noexcept { sent_size_ = 0; }
  /// Sends not recorded because the record was full. RT-safe: wait-free.
  std::uint64_t sent_overflow() const noexcept { return sent_overflow_; }
  /// Current cycle (number of begin_cycle() calls). RT-safe: wait-free.
  std::uint64_t cycle() const noexcept { return cycle_; }
  /// Scripted entries not yet received (due or not). RT-safe: wait-free.
  std::size_t queued() const noexcept { return live_; }

  /// Advances the cycle; adopts a published rebind. RT-safe: wait-free.
  void begin_cycle() noexcept override;
  /// Returns the first due entry in push order, or Empty. RT-safe: wait-free (bounded scan).
  [[nodiscard]] RxStatus receive(can_frame& frame, RxInfo& info) noexcept override;
  /// Records the frame, or returns an injected/link fault. RT-safe: wait-free.
  [[nodiscard]] TxStatus send(const can_frame& frame) noexcept override;
  /// The counters. RT-safe: wait-free.
  [[nodiscard]] const BusStats& stats() const noexcept override { return stats_; }
  /// Publishes a rebind when one is requested and the link is Up. Non-RT (cheap; any thread).
  ServiceStatus service() noexcept override;

 private:
  enum class Kind : std::uint8_t { Frame, Fault, Discard };
  struct Entry {
    Kind kind = Kind::Frame;
    bool live = false;
    RxStatus fault = RxStatus::IoError;
    std::uint64_t due = 0;
    can_frame frame{};
  };

  bool push(const Entry& entry) noexcept;
  RxStatus fault(RxStatus status, RxInfo& info) noexcept;

  std::chrono::nanoseconds cycle_period_;
  std::vector<Entry> rx_;
  std::uint64_t head_ = 0;  // oldest slot that may be live
  std::uint64_t tail_ = 0;  // next slot to fill
  std::size_t live_ = 0;
  std::vector<SentFrame> sent_;
  std::size_t sent_size_ = 0;
  std::uint64_t sent_overflow_ = 0;
  std::uint64_t cycle_ = 0;
  std::uint32_t pending_drops_ = 0;
  TxStatus fail_status_ = TxStatus::Sent;
  std::uint32_t fail_count_ = 0;
  std::uint32_t reported_epoch_ = 0;  // link_epoch_ whose one-shot read fault receive() returned
  BusStats stats_{};

  std::atomic<Link> link_{Link::Up};
  std::atomic<std::uint32_t> link_epoch_{0};  // +1 per transition into Down or Gone
  std::atomic<bool> unbound_{false};          // Gone happened: the old socket lost its binding
  std::atomic<bool> rebind_requested_{false};
  std::atomic<bool> rebind_published_{false};
  static_assert(std::atomic<Link>::is_always_lock_free && std::atomic<bool>::is_always_lock_free &&
                std::atomic<std::uint32_t>::is_always_lock_free);
};

}  // namespace pdr::can
