#pragma once
/// @file
/// The offline simulation engine: one scenario, one controller kind, a plain fixed-step loop.
///
///   per sample k (t = k Ts):   y = P.output();  s = controller.step(r(t), y);  P.update(s.u + d(t))
///   (controller.hold(u0) instead of step() for k < RunOptions::hold_samples: pdrd's start-up)
///
/// P is the scenario's true plant, discretized exactly (control::PlantModel::zoh: ZOH with the
/// fractional dead time by the modified z-transform); the controller is the same
/// control::Controller the daemon runs, built from the scenario's Design with `kind` substituted.
/// Metrics accumulate online; a trace is kept only when asked for, decimated, in buffers sized
/// before the loop, so the loop itself does not allocate.

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "analysis/retuner.hpp"
#include "config/scenario.hpp"
#include "control/controller.hpp"
#include "control/design.hpp"
#include "control/stability.hpp"
#include "offline_sim/metrics.hpp"

namespace pdr::sim {

/// What to compute besides the metrics.
struct RunOptions {
  bool trace = false;                ///< keep a trace (for CSV and plots)
  std::size_t trace_decimation = 1;  ///< keep every n-th sample (k = 0, n, 2n, ...), n >= 1
  bool certificate = true;           ///< evaluate control::certificate() (a frequency sweep)
  bool certificate_in_parallel = true;  ///< sweep on a second thread, on a copy of the controller,
                                        ///< while the loop runs (simulate_all turns it off when it
                                        ///< already runs several simulations at once)
  /// Start-up as pdrd does it (runtime::ControlLoop): for samples k < hold_samples the plant gets
  /// hold_u and the controller runs Controller::hold(hold_u) instead of step() (pdrd's safe state
  /// until the encoder has delivered safety.recovery_cycles frames); from k = hold_samples on,
  /// step() resumes bumplessly. 0: the controller steps from k = 0 (the paper's simulations).
  std::size_t hold_samples = 0;
  double hold_u = 0.0;  ///< the command applied while holding (pdrd: the valve's safe set-point)
  bool setup_only = false;           ///< build everything a run builds (controller, retuner, plant,
                                     ///< disturbance, metrics; the certificate when `certificate`,
                                     ///< on this thread), simulate no sample (pdr-sim --check)
};

/// Decimated time series of one run: columns of equal length.
struct Trace {
  std::size_t decimation = 1;            ///< samples per trace point
  std::vector<double> t_s, r, y, u, d;   ///< time, set point, plant output, applied u, disturbance
  std::vector<double> e, y_m, y_1, y_3, u_1, u_m, q, u_2, u_requested;  ///< Controller::Signals
  std::vector<unsigned char> saturated;  ///< Signals::saturated, 0/1
  std::vector<double> tau_s;             ///< active τ (NaN while the compensation is off)
  /// Number of trace points.
  std::size_t size() const { return t_s.size(); }
};

/// Everything one controller run produces.
struct RunResult {
  control::ControllerKind kind = control::ControllerKind::Proposed;  ///< the kind simulated
  std::string controller;          ///< to_string(kind)
  bool refused = false;            ///< the Controller constructor refused the design
  std::string refusal;             ///< its reason (std::invalid_argument::what())
  std::string refused_key;         ///< "controller" (the Controller refused) or "controller.retuner"
  Metrics metrics;                 ///< of r - y
  double tau_s = 0.0;              ///< τ at the end of the run (NaN for pi, smith, astrom, or compensation off)
  double sigma_s = 0.0;            ///< σ at the end of the run (NaN likewise)
  bool auto_tuned = false;         ///< tau_s: auto — the retuner ran in the loop
  double f0_hz = 0.0;              ///< the active estimate's fundamental at the end (NaN if none)
  std::size_t retunes = 0;         ///< retunes after the first engagement
  std::optional<double> converged_at_s;  ///< time of the last engage/retune, if still engaged
  std::vector<analysis::RetuneEvent> events;  ///< every analysis and decision, in order
  double max_abs_u = 0.0;          ///< max |u| applied
  std::size_t saturated_samples = 0;  ///< samples with Signals::saturated
  std::size_t samples = 0;         ///< simulated samples
  bool has_certificate = false;    ///< `certificate` was computed (RunOptions::certificate)
  control::RobustnessCertificate certificate;  ///< max |H| and admissible |Δ| (eq. 33)
  control::Controller::Summary summary;        ///< the design as built: C(s), Kp, Ki, M, checks
  std::optional<Trace> trace;      ///< when RunOptions::trace
  std::size_t hold_samples = 0;    ///< the controller held before it stepped (RunOptions; for an
                                   ///< imported trace: the rows before the first controlled cycle)
  double hold_u = 0.0;             ///< the command applied while held
  double loop_wall_s = 0.0;        ///< wall time of the sample loop alone
  double loop_cpu_s = 0.0;         ///< CPU time of the sample loop (its thread)
  double certificate_wall_s = 0.0; ///< wall time of the certificate sweep
};

/// Simulates `scenario` under controller `kind`. With `controller.tau_s: auto` the proposed kinds
/// start with the compensation off and run analysis::Retuner synchronously in the loop (e and the
/// saturation flag each sample; a new tuning is validated and applied bumplessly through
/// Controller::request_tuning), deterministically. Non-RT (startup allocations, then a loop that
/// does not allocate).
/// A design the Controller refuses (std::invalid_argument from its constructor, e.g. "not
/// internally stable: ...") is returned as refused = true with the reason, not thrown.
/// @throws std::invalid_argument for an invalid plant, disturbance or options (which a
///         validated Scenario does not have).
RunResult simulate(const config::Scenario& scenario, control::ControllerKind kind, const RunOptions& options = {});

/// simulate() for each kind, in order; independent runs are spread over `threads` threads
/// (0 = one per hardware thread, 1 = sequential). The result order is the order of `kinds`.
std::vector<RunResult> simulate_all(const config::Scenario& scenario, std::span<const control::ControllerKind> kinds,
                                    const RunOptions& options = {}, unsigned threads = 1);

}  // namespace pdr::sim
