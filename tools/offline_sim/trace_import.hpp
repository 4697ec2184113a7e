#pragma once
/// @file
/// Reads a pdrd trace (`pdrd --trace FILE`, one row per cycle: t_s,r,y,u,spool_percent,e,y_3,u_2,
/// tau_s,faults,flags,...) into a RunResult with the same metrics and trace columns as a simulated
/// run, so a run over CAN is reported, compared and plotted exactly like pdr-sim's (report.hpp,
/// plot.hpp). Non-RT.

#include <stdexcept>
#include <string>

#include "config/scenario.hpp"
#include "control/design.hpp"
#include "offline_sim/simulation.hpp"

namespace pdr::sim {

/// A trace file that cannot be read or parsed; the message names the file and the line.
class TraceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The run of `kind` recorded in `csv_path`. Metrics use the scenario's windows and Ts (each row's
/// sample index is round(t_s / Ts); rows the daemon skipped are simply absent). Rows before the
/// controller took over (flag kCycleControlled unset: waiting for the encoder, or safe) still count
/// in the metrics, as r - y. @throws TraceError.
RunResult import_trace(const std::string& csv_path, control::ControllerKind kind, const config::Scenario& scenario);

}  // namespace pdr::sim
