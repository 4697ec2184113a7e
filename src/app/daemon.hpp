#pragma once
/// @file
/// Daemon: pdrd's wiring. Two threads:
///  - the RT thread: rt_setup (SCHED_FIFO, affinity, mlockall, stack pre-fault), then
///    ControlLoop::run() until told to stop; it talks to the rest only through the telemetry rings,
///    the tuning mailbox, the fault latch and the heartbeat;
///  - the supervisor (the calling thread): signals (signalfd: SIGTERM/SIGINT stop, SIGHUP reloads
///    the tuning), logging of the RT events with spdlog, the online retuner fed from the cycle
///    records, the bus's non-RT service() (rebinds), sd_notify READY/STATUS/WATCHDOG/STOPPING, the
///    optional trace, and the statistics at exit. WATCHDOG=1 is sent only while the RT heartbeat
///    advances, so a stuck RT thread gets the service restarted by systemd.
/// Non-RT (all of it; the RT part is ControlLoop).

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "config/daemon_config.hpp"

namespace pdr::app {

/// Command-line options besides the config.
struct RunOptions {
  std::vector<std::string> overrides;     ///< --set key=value, applied to the file and to every reload
  std::string stats_json;                 ///< --stats-json FILE: loop statistics at exit
  std::string trace_csv;                  ///< --trace FILE: cycle records as CSV
  std::uint64_t trace_every = 1;          ///< --trace-every N: one row per N cycles
  double duration_s = 0.0;                ///< --duration-s: stop after this much loop time (0: run until a signal)
};

/// Runs the daemon until SIGTERM/SIGINT (or duration_s). Returns the process exit status: 0 after a
/// clean stop, 1 when the RT thread could not start (require_realtime) or its firewall caught an
/// exception. @throws std::system_error / std::invalid_argument for start-up failures (bus setup,
/// a design the controller refuses); main() reports them.
int run_daemon(const config::DaemonConfig& config, const RunOptions& options);

}  // namespace pdr::app
