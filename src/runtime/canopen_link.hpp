#pragma once
/// @file
/// CanopenLink: the RT thread's half of the CANopen master, a block the control loop owns when
/// `canopen.enabled` (the supervisor's half boots the nodes: canopen/node_boot.hpp). The RT thread
/// stays the only user of the bus: the master's NMT and SDO requests reach it through `tx`, and the
/// service frames of the configured nodes go back through `rx` with their receive time. Per cycle:
///
///   on_frame()    each received frame: a heartbeat or boot-up of a node (its time, its state), an
///                 EMCY of a node (counted, latched), an SDO reply of a node, the valve's status PDO
///                 (its status word and actual spool, decoded) — all but the status PDO are also
///                 copied to `rx` for the master; returns false for any other frame (the loop's own)
///   supervise()   heartbeat consumers: a node whose heartbeat is older than its timeout is lost, and
///                 so is a booted node whose heartbeat says it left OPERATIONAL (CiA 301's reaction to
///                 a consumer timeout or a bus-off, 0x1029, is pre-operational or stopped); a boot-up
///                 from a node the master had booted is a reset (it lost its configuration); the valve
///                 in a CiA 408 fault state; the master's verdict (booted or not) per node
///   valve_output() the control word and whether the valve follows the set-point (ValveEnabler)
///   transmit()    pdrd's heartbeat (0x700 + master id [05]) every master_heartbeat, then up to
///                 tx_per_cycle of the master's queued frames, after the loop's own frames
///
/// A node is ready when the master has booted it (mark_booted), its heartbeat is fresh and says
/// OPERATIONAL, and (valve) a status PDO has come since that boot and says no fault. A lost or
/// reset node stays not ready until the master boots it again; the master learns of each loss and
/// reset from drops() (a count, so that no lost event can leave a node unbooted). The valve's
/// status word goes back to 0 (NOT_READY) at every boot-up, loss and new boot, so that a word from
/// before can never make the valve look ACTIVE. RT-safe: wait-free (no allocation after
/// construction, non-blocking bus I/O only).

#include <linux/can.h>

#include <array>
#include <chrono>
#include <cstdint>

#include "can/bus.hpp"
#include "can/valve_codec.hpp"
#include "canopen/cia408.hpp"
#include "canopen/emcy.hpp"
#include "canopen/nmt.hpp"
#include "runtime/spsc_queue.hpp"

namespace pdr::runtime {

/// A frame for the master, with the time the RT loop read it (ns since the loop's start).
struct ServiceFrame {
  can_frame frame{};
  std::int64_t t_ns = 0;
};
static_assert(std::is_trivially_copyable_v<ServiceFrame>);

/// The two slaves, as indices.
enum class CanopenNode : std::uint8_t { Encoder = 0, Valve = 1 };
inline constexpr std::size_t kCanopenNodes = 2;
const char* to_string(CanopenNode n) noexcept;

struct CanopenLinkSettings {
  canopen::NodeId master = 1;
  std::chrono::nanoseconds master_heartbeat{std::chrono::milliseconds(50)};
  std::array<canopen::NodeId, kCanopenNodes> node{0x10, 0x20};
  std::array<std::chrono::nanoseconds, kCanopenNodes> heartbeat_timeout{std::chrono::milliseconds(150),
                                                                       std::chrono::milliseconds(150)};
  bool valve_cia408 = true;  ///< false: a raw valve (no status PDO, no state machine)
  canopen::ValveSafeState safe_state = canopen::ValveSafeState::Disabled;
  can::ValveLayout valve_status{};  ///< the valve's status PDO (cia408)
  bool auto_fault_reset = false;    ///< the loop resets a valve fault itself (see ControlLoop)
  std::chrono::nanoseconds fault_reset_delay{std::chrono::seconds(1)};
  int fault_reset_max = 3;
  int tx_per_cycle = 4;             ///< master frames sent per cycle at most
};

class CanopenLink {
 public:
  /// Events of one cycle, for the loop to raise faults and emit events; bit i is CanopenNode i.
  struct Supervision {
    std::uint8_t lost = 0;       ///< heartbeat timed out this cycle
    std::uint8_t reset = 0;      ///< an unexpected boot-up arrived this cycle
    std::uint8_t emergency = 0;  ///< an EMCY (other than "error reset") arrived this cycle
    bool valve_fault_now = false;  ///< the valve entered a CiA 408 fault state this cycle
    bool ready = false;          ///< every node ready (see the file comment)
  };

  /// Counters (RT thread).
  struct Stats {
    std::array<std::uint64_t, kCanopenNodes> heartbeats{};
    std::array<std::uint64_t, kCanopenNodes> boot_ups{};
    std::array<std::uint64_t, kCanopenNodes> emergencies{};
    std::array<std::uint64_t, kCanopenNodes> losses{};   ///< heartbeat timeouts and left OPERATIONAL
    std::array<std::uint64_t, kCanopenNodes> resets{};   ///< boot-ups of a booted node
    std::uint64_t valve_status_frames = 0;
    std::uint64_t valve_status_rejected = 0;
    std::uint64_t rx_forward_dropped = 0;  ///< the master's queue was full
    std::uint64_t master_frames_sent = 0;
    std::uint64_t master_heartbeats_sent = 0;
    std::uint64_t tx_faults = 0;
  };

  /// What the loop and the master know of a node.
  struct NodeState {
    bool booted = false;           ///< the master says its boot script ran (mark_booted)
    bool heard = false;            ///< a heartbeat arrived since the last loss (or start)
    canopen::NmtState nmt = canopen::NmtState::BootUp;
    std::int64_t last_heartbeat_ns = 0;
    canopen::Emergency last_emcy{};
  };

  /// @throws std::invalid_argument for invalid node ids (0, > 127, equal), non-positive times, an
  ///         invalid valve status layout, tx_per_cycle < 1.
  CanopenLink(const CanopenLinkSettings& settings, SpscQueue<can_frame>& tx, SpscQueue<ServiceFrame>& rx);

  /// One received frame; false when it is none of the nodes' service frames. RT-safe: wait-free.
  bool on_frame(const can_frame& frame, std::int64_t now_ns) noexcept;
  /// The cycle's supervision (call once per cycle, after the frames). RT-safe: wait-free.
  Supervision supervise(std::int64_t now_ns) noexcept;
  /// The master's verdict on a node (its boot ran, or it is being booted again). RT-safe: wait-free.
  void mark_booted(CanopenNode n, bool booted) noexcept;
  /// The valve's control word and whether it follows the set-point; `active`: pdrd wants to control.
  /// RT-safe: wait-free.
  canopen::ValveEnabler::Output valve_output(bool active) noexcept;
  /// Asks the valve for a fault reset (a rising edge of R over the next two cycles). RT-safe: wait-free.
  void request_fault_reset() noexcept { enabler_.request_reset(); }
  /// pdrd's heartbeat when due, then the master's frames. RT-safe: wait-free.
  void transmit(can::Bus& bus, std::int64_t now_ns) noexcept;

  const NodeState& node(CanopenNode n) const noexcept { return nodes_[static_cast<std::size_t>(n)]; }
  std::uint16_t valve_status_word() const noexcept { return status_word_; }
  double valve_actual_spool_percent() const noexcept { return actual_spool_; }
  canopen::ValveState valve_state() const noexcept { return canopen::valve_state(status_word_); }
  const Stats& stats() const noexcept { return stats_; }
  /// Losses + resets of a node since start: the master boots it again whenever this grows.
  std::uint64_t drops(CanopenNode n) const noexcept {
    const auto i = static_cast<std::size_t>(n);
    return stats_.losses[i] + stats_.resets[i];
  }

 private:
  bool ready(std::size_t i, std::int64_t now_ns) const noexcept;
  void forget_valve_status() noexcept;
  void forward(const can_frame& frame, std::int64_t now_ns) noexcept;

  CanopenLinkSettings settings_;
  SpscQueue<can_frame>& tx_;
  SpscQueue<ServiceFrame>& rx_;
  canopen::ValveEnabler enabler_;
  std::array<NodeState, kCanopenNodes> nodes_{};
  std::uint8_t pending_reset_ = 0;
  std::uint8_t pending_left_ = 0;   ///< booted nodes whose heartbeat left OPERATIONAL
  bool status_fresh_ = false;       ///< a valve status PDO came since the valve's last boot
  std::uint8_t pending_emcy_ = 0;
  std::uint16_t status_word_ = 0;  ///< NOT_READY until the valve's first status PDO
  double actual_spool_ = 0.0;
  bool valve_faulted_ = false;
  std::int64_t next_heartbeat_ns_ = 0;
  Stats stats_;
};

}  // namespace pdr::runtime
