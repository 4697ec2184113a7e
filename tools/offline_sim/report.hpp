#pragma once
/// @file
/// Reports of simulation runs: the console table (Table 1 of the paper, with ratios to Åström's
/// scheme), CSV traces and JSON summaries. Non-RT.
///
/// CSV: one row per trace point (every sample unless the trace was decimated), columns
///   [controller,] t_s, r, y, u, d, e, u2, y_m, y_1, y_3, u_1, u_m, q, u_requested, r_minus_y, saturated
/// where e is the observer error y_1 - y of Fig. 2 (Controller::Signals::e), u2 is Signals::u_2,
/// r_minus_y the tracking error the metrics use, saturated 0/1. The `controller` column is
/// present when the file holds more than one run (one block of rows per controller, in order).
///
/// JSON: one object per run, or a list of them (`--controller all`), with the keys
///   scenario, controller, refused, refusal, ise, iae, itae, ripple_rms, ripple_halfpp,
///   ripple_mean, tau_s, sigma_s, max_abs_u, saturated_samples, samples, max_abs_h,
///   omega_at_max_rad_s, admissible_delta, model, c, c_kp, c_ki, c_rule, m, inverse, checks;
/// numbers a refused run does not have are null.

#include <iosfwd>
#include <string>
#include <string_view>
#include <vector>

#include "config/scenario.hpp"
#include "offline_sim/simulation.hpp"

namespace pdr::sim {

/// The scenario and design header: plant, model, Ts, r, d, windows, and per controller C(s) with
/// Kp/Ki, τ, σ and the certificate (max |H|, admissible |Δ|).
void print_header(std::ostream& os, const config::Scenario& scenario, const std::vector<RunResult>& runs);

/// The comparison table: ISE, IAE, ITAE, ripple RMS and half peak-to-peak, max |u|, and each
/// one's ratio to the `astrom` run when there is one; refused runs as "refused: <reason>".
void print_table(std::ostream& os, const std::vector<RunResult>& runs);

/// Wall time of each run's loop and its speed as a multiple of real time.
void print_timing(std::ostream& os, const config::Scenario& scenario, const std::vector<RunResult>& runs);

/// Writes the traces of `runs` (refused runs and runs without trace are skipped).
/// @throws std::runtime_error naming the file if it cannot be written.
void write_csv(const std::string& path, const std::vector<RunResult>& runs);

/// A JSON string literal: quotes, backslash, control characters escaped (UTF-8 passes through).
std::string json_string(std::string_view s);

/// The JSON summary; a list when `as_list`, else the single object of runs.front().
std::string to_json(const config::Scenario& scenario, const std::vector<RunResult>& runs, bool as_list);

/// Writes to_json() to `path`. @throws std::runtime_error naming the file if it cannot be written.
void write_json(const std::string& path, const config::Scenario& scenario, const std::vector<RunResult>& runs,
                bool as_list);

}  // namespace pdr::sim
