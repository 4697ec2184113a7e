#pragma once
/// @file
/// CanopenMaster: the supervisor's CANopen duty (docs/canopen.md) — the boot of the encoder and the
/// valve (canopen::NodeBoot, scripts from canopen/boot_script.hpp), each step logged with its node
/// and time; a failed boot logged with the step, the object and why, and tried again after a
/// back-off (1, 2, 4 … 30 s); a finished boot told to the RT loop (OperatorCommand NodeBooted, sent
/// again at the next pass if the queue was full), a node the loop reports lost or reset booted again
/// — told by the loop's snapshot counters (LoopSnapshot::node_drops), not by its events, which a
/// full ring may drop. Its frames go to the RT loop through `tx`
/// (the loop sends them after its cycle's own); the nodes' service frames come back through `rx`.
/// Non-RT (the supervisor's thread); never blocks.

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "canopen/boot_script.hpp"
#include "canopen/emcy.hpp"
#include "canopen/node_boot.hpp"
#include "config/daemon_config.hpp"
#include "runtime/canopen_link.hpp"
#include "runtime/control_loop.hpp"
#include "runtime/spsc_queue.hpp"
#include "runtime/telemetry.hpp"

namespace pdr::app {

class CanopenMaster {
 public:
  struct Io {
    runtime::SpscQueue<can_frame>& tx;
    runtime::SpscQueue<runtime::ServiceFrame>& rx;
    runtime::SpscQueue<runtime::OperatorCommand>& commands;
  };
  /// The first retry after a failed boot, doubled after each failure up to kMaxRetryAfter.
  static constexpr std::chrono::seconds kRetryAfter{1};
  static constexpr std::chrono::seconds kMaxRetryAfter{30};

  /// Builds both scripts (the config has checked that they build). @throws std::invalid_argument.
  CanopenMaster(const config::DaemonConfig& config, Io io);

  /// One pass at `now` (any monotonic time base): the frames the loop passed on → the boots;
  /// timeouts and retries; finished and failed boots. Non-RT.
  void service(std::chrono::nanoseconds now);
  /// The RT loop's snapshot: a node whose loss-and-reset count grew is booted again. Non-RT.
  void on_snapshot(const runtime::LoopSnapshot& s, std::chrono::nanoseconds now);
  /// The `canopen` member of `status` (docs/control_socket.md). Non-RT.
  nlohmann::json status_json(std::chrono::nanoseconds now) const;

  /// Per node: "waiting" (retry pending), "booting", "booted", "failed".
  std::string state(runtime::CanopenNode n) const;
  /// True while a boot runs: the supervisor then comes round every kBusyPassPeriod, so that each SDO
  /// round trip costs a few ms, not a whole pass period.
  bool busy() const noexcept;
  static constexpr std::chrono::milliseconds kBusyPassPeriod{2};
  /// Boots finished since start, per node.
  std::uint64_t boots(runtime::CanopenNode n) const { return nodes_[static_cast<std::size_t>(n)].boots; }

 private:
  /// Frames to the loop's queue; false when it is full (the boot's timeout sends it again).
  struct Sink final : canopen::FrameSink {
    runtime::SpscQueue<can_frame>& tx;
    explicit Sink(runtime::SpscQueue<can_frame>& q) : tx(q) {}
    bool send(const can_frame& f) noexcept override { return tx.try_push(f); }
  };
  struct Node {
    runtime::CanopenNode which;
    std::string name;
    std::unique_ptr<canopen::NodeBoot> boot;
    bool booted = false;
    bool tell_pending = false;       ///< NodeBooted not yet queued (the queue was full)
    std::uint64_t drops_seen = 0;    ///< the loop's LoopSnapshot::node_drops last acted on
    bool retry_pending = false;
    std::chrono::nanoseconds retry_at{0};
    std::chrono::nanoseconds retry_after{kRetryAfter};
    std::uint64_t boots = 0, failures = 0;
    std::string last_failure;
    std::chrono::nanoseconds last_boot_took{0};
    bool emcy_seen = false;
    canopen::Emergency last_emcy{};
    std::chrono::nanoseconds last_emcy_at{0};
  };

  void start(Node& n, std::chrono::nanoseconds now, const char* why);
  /// Queues NodeBooted / NodeBooting; false when the queue is full.
  bool tell_loop(const Node& n, bool booted);
  void log_steps(Node& n);

  const config::DaemonConfig& config_;
  Io io_;
  Sink sink_;
  std::array<Node, runtime::kCanopenNodes> nodes_;
  bool started_ = false;
  std::uint64_t serial_ = 1;
};

}  // namespace pdr::app
