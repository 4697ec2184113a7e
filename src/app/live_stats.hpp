#pragma once
/// @file
/// LiveStats: what `pdrctl status` shows of the running loop, kept by the supervisor from what the
/// RT thread hands over (cycle records, events, counter snapshots). The RT thread is never asked:
/// everything here is derived from the telemetry rings.
///
///  - the newest CycleRecord (r, y, u, spool %, e, u_2, τ, faults, flags) and LoopSnapshot (counters,
///    r*, enables);
///  - wake-up latency and execution time: percentiles over the last `window` of records (a ring of
///    samples, allocated at construction) and since start (histograms, as the loop's own);
///  - per fault: raises (the loop's exact count from the snapshot) and the loop time of the newest
///    raise (from the FaultRaised events);
///  - the newest operator command's outcome (applied, or refused and why: its events).
/// Records the ring dropped (LoopCounters::records_dropped) are missing from the window; the
/// since-start figures of the loop itself come with --stats-json at exit.
/// Non-RT (the supervisor's thread).

#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "runtime/control_loop.hpp"
#include "runtime/fault_latch.hpp"
#include "runtime/latency_histogram.hpp"
#include "runtime/telemetry.hpp"

namespace pdr::app {

/// The state a cycle record shows.
enum class AxisState : std::uint8_t {
  Starting,     ///< no record yet
  Waiting,      ///< safe command: the encoder has not come up (or is recovering)
  Safe,         ///< safe command for a fault that puts the valve in its safe state
  Disabled,     ///< safe command: the operator (or the PLC's enable bit) disabled the axis
  Controlling,  ///< the controller computes u
};
const char* to_string(AxisState s) noexcept;

class LiveStats {
 public:
  /// Percentiles of one series, µs.
  struct Percentiles {
    std::uint64_t samples = 0;
    double p50_us = 0.0, p99_us = 0.0, p999_us = 0.0, max_us = 0.0;
  };
  /// The newest operator command the loop applied or refused (from its CommandApplied and
  /// CommandRefused events): what a client that queued one learns of its outcome.
  struct CommandOutcome {
    std::uint64_t serial = 0;       ///< the serial the supervisor answered with ("queued as #N")
    runtime::OperatorCommand::Kind kind = runtime::OperatorCommand::Kind::SetReference;
    bool applied = false;
    runtime::CommandRefusal refusal{};  ///< why, when !applied
    double value = 0.0;             ///< set-reference's value
    double t_s = 0.0;               ///< loop time of the cycle that took it
  };
  /// One fault's history.
  struct FaultEntry {
    std::uint64_t raised = 0;    ///< times raised since start
    double last_raised_s = -1.0; ///< loop time of the newest raise seen (-1: none seen)
  };

  /// `rate_hz`: the loop rate; `window`: the span of the "last minute" percentiles. Allocates the
  /// window's rings. @throws std::invalid_argument for rate_hz ≤ 0 or an empty window.
  LiveStats(double rate_hz, std::chrono::seconds window = std::chrono::seconds(60));

  void on_record(const runtime::CycleRecord& r);
  void on_event(const runtime::EventRecord& e, double ts_s);
  void on_snapshot(const runtime::LoopSnapshot& s) { snapshot_ = s; have_snapshot_ = true; }

  bool have_record() const noexcept { return records_ > 0; }
  const runtime::CycleRecord& last() const noexcept { return last_; }
  bool have_snapshot() const noexcept { return have_snapshot_; }
  const runtime::LoopSnapshot& snapshot() const noexcept { return snapshot_; }
  AxisState state() const noexcept;
  std::uint64_t records() const noexcept { return records_; }
  double window_s() const noexcept { return window_s_; }

  /// The window's percentiles: worked out once per new record, however many clients ask (a
  /// `status` costs a copy and three nth_element passes over the window only the first time).
  Percentiles wake_window() const { return window_percentiles(wake_, wake_cache_); }
  Percentiles exec_window() const { return window_percentiles(exec_, exec_cache_); }
  Percentiles wake_total() const { return histogram_percentiles(wake_total_); }
  Percentiles exec_total() const { return histogram_percentiles(exec_total_); }
  FaultEntry fault(runtime::Fault f) const noexcept;
  /// The newest command's outcome; none before the loop has taken one.
  const std::optional<CommandOutcome>& last_command() const noexcept { return last_command_; }

 private:
  struct Cached {
    std::uint64_t records = UINT64_MAX;  ///< records_ when `p` was worked out
    Percentiles p;
  };
  Percentiles window_percentiles(const std::vector<std::int32_t>& ring, Cached& cache) const;
  static Percentiles histogram_percentiles(const runtime::LatencyHistogram& h);

  double window_s_;
  std::vector<std::int32_t> wake_, exec_;  ///< rings of the last window's samples, ns
  std::size_t filled_ = 0, next_ = 0;
  mutable std::vector<std::int32_t> scratch_;  ///< for nth_element, sized like the rings
  mutable Cached wake_cache_, exec_cache_;
  runtime::LatencyHistogram wake_total_, exec_total_;
  runtime::CycleRecord last_{};
  runtime::LoopSnapshot snapshot_{};
  bool have_snapshot_ = false;
  std::uint64_t records_ = 0;
  std::array<double, runtime::kFaultCount> last_raised_s_{};
  std::optional<CommandOutcome> last_command_;
};

}  // namespace pdr::app
