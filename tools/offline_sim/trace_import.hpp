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

/// The run of `kind` recorded in `csv_path`. Metrics use the scenario's windows and Ts. Each row's
/// sample index is its cycle index, round(t_s / Ts) - 1: pdrd stamps cycle i with t = (i + 1)·Ts (its
/// first deadline is one period after the start), and cycle i reads y sampled at i·Ts and commands
/// the plant over [i, i + 1)·Ts, as pdr-sim's sample i does. Rows the daemon skipped are absent. Rows before the
/// controller took over (flag kCycleControlled unset: waiting for the encoder, or safe) still count
/// in the metrics, as r - y. RunResult::hold_samples is the sample index of the first controlled
/// row (pdrd's start-up: safe until the encoder has delivered safety.recovery_cycles frames) and
/// hold_u the command of the rows before it, so a prediction can start the same way
/// (RunOptions::hold_samples). @throws TraceError.
RunResult import_trace(const std::string& csv_path, control::ControllerKind kind, const config::Scenario& scenario);

}  // namespace pdr::sim
