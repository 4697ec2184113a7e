#pragma once
/// @file
/// Supervisor: pdrd's non-RT side, one method per duty, each with its own state. run() waits for a
/// signal (or 20 ms) and makes one pass over the duties, in this order:
///
///   on_signals()    signalfd: SIGTERM/SIGINT stop the RT loop (it sends the safe command);
///                   SIGHUP reloads the config (reload()): only controller.tau_s / controller.q with
///                   a fixed τ change live, any other changed key is named and refused
///   on_rt_state()   the RT thread's setup: its warnings once; a refusal (require_realtime) ends
///                   the daemon with status 1
///   on_events()     the RT loop's EventRecords → log lines (event_log.hpp)
///   on_cycles()     the CycleRecords → the retuner (e, saturation), the --trace CSV, LiveStats,
///                   the control socket's subscribers, the last record for STATUS
///   on_retuner()    the retuner's events → log lines (drained: nothing it keeps grows); its tuning →
///                   publish()
///   on_snapshots()  the loop's counter snapshots → LiveStats (what `status` shows)
///   on_canopen()    the CANopen master (canopen.enabled, CanopenMaster): the nodes' boots, their
///                   steps and failures logged; on_snapshots() gives it the loop's loss-and-reset
///                   counts, and a node whose count grew is booted again
///   on_identifier() the identification experiment (Identifier): fed by on_events(), on_cycles()
///                   and on_snapshots(); fits a completed record on its worker thread and writes
///                   the record and the model
///   on_control()    the control socket (ControlServer::service: accept, read, answer, write); its
///                   commands go to the RT loop through Io::commands; subscribers get the cycle
///                   records on_cycles() publishes
///   on_bus()        Bus::service() (socket rebinds, off the RT thread)
///   on_heartbeat()  the RT heartbeat: a stall logged once (HeartbeatMonitor), READY=1 at the first
///                   beat, WATCHDOG=1 only while it advances (WatchdogGate), STATUS= every
///                   status_period_s
///
/// publish() is the one way a tuning reaches the RT loop: TuningGate (validation against the design,
/// the policy pdr-sim shares) and then the parameter mailbox. A new duty — a control socket, a
/// CANopen manager — is a new member object with its own state and tests, and one on_…() call in
/// pass(); a duty with a file descriptor adds it to wait()'s poll set. No duty blocks: pass() must
/// come round at least every 20 ms so that the watchdog and the RT rings are served.
/// Non-RT (the daemon's main thread).

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <poll.h>

#include <nlohmann/json.hpp>

#include "analysis/retuner.hpp"
#include "analysis/tuning_gate.hpp"
#include "app/canopen_master.hpp"
#include "app/control_server.hpp"
#include "app/daemon.hpp"
#include "app/heartbeat_monitor.hpp"
#include "app/identifier.hpp"
#include "app/live_stats.hpp"
#include "app/rt_thread.hpp"
#include "app/sd_notify.hpp"
#include "app/stats_json.hpp"
#include "app/trace_writer.hpp"
#include "app/watchdog_gate.hpp"
#include "can/bus.hpp"
#include "config/daemon_config.hpp"
#include "runtime/control_loop.hpp"
#include "runtime/param_mailbox.hpp"
#include "runtime/telemetry.hpp"

namespace pdr::app {

class Supervisor {
 public:
  using Clock = std::chrono::steady_clock;
  using Tuning = control::U2Path::Tuning;

  /// What the supervisor serves; everything outlives it.
  struct Io {
    runtime::ControlLoop& loop;
    can::Bus& bus;
    runtime::Telemetry& telemetry;
    runtime::ParamMailbox<runtime::TuningRequest>& tunings;
    SdNotifier& notifier;
    int signal_fd = -1;  ///< signalfd for SIGTERM/SIGINT/SIGHUP; -1: none (tests)
    /// The operator's commands to the RT loop (the control socket's set-reference, enable, …);
    /// null: the loop was built without a queue, and those commands are refused.
    runtime::SpscQueue<runtime::OperatorCommand>* commands = nullptr;
    /// The CANopen master's queues (canopen.enabled); null: no master runs.
    const runtime::CanopenQueues* canopen = nullptr;
  };

  /// What a reload did (SIGHUP or the control socket's `reload`).
  struct ReloadOutcome {
    bool ok = false;
    std::string message;  ///< what changed, or why it was refused
  };

  /// A heartbeat that has not moved for this long is logged as a stall.
  static constexpr std::chrono::milliseconds kStallAfter{500};
  /// The longest wait between two passes.
  static constexpr std::chrono::milliseconds kPassPeriod{20};

  /// Opens the trace (if asked for) and builds the retuner where the design runs one.
  /// @throws std::system_error (trace file), std::invalid_argument (retuner settings).
  Supervisor(const config::DaemonConfig& config, const RunOptions& options, Io io);

  /// Serves the duties until the RT thread has finished and its rings are drained; then joins it,
  /// sends STOPPING=1 and writes the statistics. The firewall: whatever escapes a duty stops the RT
  /// loop first (which sends the safe command). Returns the exit status: 0, or 1 when the RT setup
  /// was refused, the firewall caught something, or the RT loop latched InternalError.
  int run(RtThread& rt);

  /// One pass over the duties (run() calls it; tests call it directly). `rt` may be null (tests).
  void pass(Clock::time_point now, RtThread* rt);

  // The duties, in pass() order.
  void on_signals(RtThread* rt);
  void on_rt_state(const RtThread& rt);
  void on_events();
  void on_cycles();
  void on_retuner();
  void on_snapshots();
  void on_canopen(Clock::time_point now);
  void on_identifier();
  void on_control(Clock::time_point now);
  void on_bus();
  void on_heartbeat(Clock::time_point now, bool rt_running);

  /// One control-socket request (ControlServer's handler; docs/control_socket.md). Every command
  /// that changes state is logged with the peer's pid and uid. Non-RT (supervisor_control.cpp).
  nlohmann::json handle(const ControlRequest& req);
  /// The `status` reply's members.
  nlohmann::json status_json(Clock::time_point now) const;

  /// Validates a tuning (TuningGate) and publishes it to the RT loop; a refused one raises
  /// ParamRejected and is logged with the reason. `origin`: "retuner", "reloaded".
  void publish(const Tuning& t, const char* origin);
  /// SIGHUP (or `reload` on the control socket): reloads the config file with the command line's
  /// --set overrides.
  ReloadOutcome reload();

  bool stop_requested() const noexcept { return stop_requested_; }
  bool ready_sent() const noexcept { return ready_; }
  bool heartbeat_stalled() const noexcept { return heartbeat_.stalled(); }
  const RunSummary& summary() const noexcept { return summary_; }
  const analysis::Retuner* retuner() const noexcept { return retuner_ ? &*retuner_ : nullptr; }
  const runtime::CycleRecord& last_record() const noexcept { return last_; }
  const LiveStats& live() const noexcept { return live_; }
  /// The CANopen master; null without canopen.enabled.
  const CanopenMaster* canopen_master() const noexcept { return canopen_.get(); }
  /// The control socket's server; null when control.enabled is false or its default directory is missing.
  const ControlServer* control_server() const noexcept { return control_.get(); }
  /// The identification duty.
  const Identifier& identifier() const noexcept { return identifier_; }

 private:
  void wait();
  void status_line();
  void open_control_socket();
  nlohmann::json queue_command(const ControlRequest& req, runtime::OperatorCommand::Kind kind, double value);
  nlohmann::json queue(const ControlRequest& req, runtime::OperatorCommand c, const std::string& what);
  nlohmann::json identify_command(const ControlRequest& req);
  nlohmann::json retuner_command(const ControlRequest& req);

  const config::DaemonConfig& config_;
  const RunOptions& options_;
  Io io_;
  double ts_s_;
  std::unique_ptr<TraceWriter> trace_;
  std::optional<analysis::Retuner> retuner_;
  analysis::TuningGate gate_;
  std::optional<config::DaemonConfig> reloaded_;   ///< the config a reload made the running one
  const config::DaemonConfig* running_;            ///< config_ or *reloaded_
  HeartbeatMonitor heartbeat_{kStallAfter};
  WatchdogGate watchdog_;
  runtime::CycleRecord last_{};
  LiveStats live_;
  std::optional<analysis::RetuneEvent> last_decision_;  ///< the retuner's newest event but collect
  std::unique_ptr<ControlServer> control_;
  std::unique_ptr<CanopenMaster> canopen_;
  Identifier identifier_;
  std::uint64_t next_command_serial_ = 1;
  Clock::time_point started_ = Clock::now();
  std::vector<pollfd> poll_fds_;
  RunSummary summary_;
  Clock::time_point next_status_{};
  bool ready_ = false;
  bool rt_reported_ = false;
  bool stop_requested_ = false;
  int exit_code_ = 0;
};

}  // namespace pdr::app
