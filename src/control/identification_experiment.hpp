#pragma once
/// @file
/// IdentificationExperiment: a step (or bump) test or a relay-feedback experiment run by pdrd in
/// place of the controller, guarded, from a checked operating point (docs/commissioning.md). The
/// record it produces — the open-loop lead at u_0 and the excitation, flagged kCycleExperiment in the
/// cycle records — is what analysis::identify() fits.
///
/// Phases, in this order (each judged on the loop's time t, so an overrun's skipped cycles count):
///   1. Settling — the controller still runs; the block watches y and u. The operating point is
///      steady when y stays within a band of width steady_band for steady_window_s and its trend
///      over that window (the least-squares slope times its length) is below half the band — a slow
///      approach that happens to stay within the band is not steady: then
///        u_0 = mean u,  y_0 = mean y   over that window,
///      and the excitation's commands must lie within the controller's limits [u_min, u_max]
///      (u_0 + Δu for a step; u_0 + d_high and u_0 − d_low for the relay), else OutOfLimits.
///      Not steady within settle_timeout_s → NotSteady. Nothing has moved: the controller goes on.
///   While it drives, u moves at most rate_max_per_s (the controller's own rate limit, which the
///   valve is designed for): a step is then a ramp, and the record holds the u that was sent.
///   2. Lead — u = u_0 open loop for lead_s: the still stretch at the operating point that the fit
///      takes y_0 (and an integrating axis' u_b) from.
///   3. Exciting — for duration_s:
///        step     u = u_0 + Δu                       (pulse_s > 0: for pulse_s, then u_0 again)
///        relay    control::RelayFeedback around y_r = y_0:  u = u_0 + d_high or u_0 − d_low
///   4. Finished — Completed after duration_s; the controller resumes bumplessly (from r = y).
/// Guards in 2 and 3, every cycle: |y − y_0| > max_excursion → Excursion. An abort in 2 or 3
/// (Excursion, the operator's abort) gives the safe command for that cycle, then the controller
/// resumes bumplessly from r = y; a fault or a disable ends the experiment (Fault, Disabled) and the
/// loop's own safe state takes over. The block knows nothing of faults: ControlLoop ends it.
///
/// Ports: t (s since the loop's start), y (plant output units), u of the controller (controller
/// units) → u (controller units) while it drives. RT-safe: wait-free after construction.

#include <cstdint>
#include <limits>
#include <type_traits>

#include "control/relay_feedback.hpp"

namespace pdr::control {

class IdentificationExperiment {
 public:
  enum class Kind : std::uint8_t {
    Step,   ///< a step, or with pulse_s a bump (for an integrating axis)
    Relay,  ///< relay feedback (asymmetric: d_high ≠ d_low gives K)
  };
  enum class Phase : std::uint8_t { Idle, Settling, Lead, Exciting, Finished };
  enum class Outcome : std::uint8_t {
    None,         ///< not finished
    Completed,    ///< the whole excitation ran
    Operator,     ///< aborted by the operator (pdrctl abort)
    NotSteady,    ///< the operating point was not steady within settle_timeout_s
    OutOfLimits,  ///< the excitation's commands would leave [u_min, u_max]
    Excursion,    ///< |y − y_0| exceeded max_excursion
    Fault,        ///< the loop went to its safe state (a fault)
    Disabled,     ///< the axis was disabled (operator or PLC)
  };

  struct Params {
    Kind kind = Kind::Step;
    double steady_window_s = 2.0;   ///< > 0: y within the band this long is steady
    double steady_band = 0.05;      ///< > 0, output units: the band's width (peak to peak of y)
    double settle_timeout_s = 30.0; ///< >= steady_window_s: not steady by then → NotSteady
    double lead_s = 2.0;            ///< > 0: open loop at u_0 before the excitation
    double duration_s = 20.0;       ///< > 0: the excitation
    double max_excursion = 1.0;     ///< > 0, output units: |y − y_0| limit in phases 2 and 3
    double step_u = 1.0;            ///< step: Δu, controller units, ≠ 0
    double pulse_s = 0.0;           ///< step: > 0 a bump of this length (< duration_s); 0 the step is held
    double d_high = 1.0;            ///< relay: > 0
    double d_low = 1.0;             ///< relay: > 0
    double hysteresis = 0.0;        ///< relay: ε >= 0, output units
    double u_min = -std::numeric_limits<double>::infinity();  ///< the controller's limits (the loop sets them)
    double u_max = std::numeric_limits<double>::infinity();
    double rate_max_per_s = std::numeric_limits<double>::infinity();  ///< > 0: the controller's |u̇| limit
  };
  static_assert(std::is_trivially_copyable_v<Params>);

  /// What is wrong with `p` (a sentence naming the parameter), or nullptr. RT-safe: wait-free.
  static const char* check(const Params& p) noexcept;
  /// @throws std::invalid_argument with check()'s sentence.
  static void validate(const Params& p);

  /// One cycle's decision.
  struct Output {
    bool drives = false;  ///< u below replaces the controller's (the controller holds on it)
    bool safe = false;    ///< an abort in Lead or Exciting: the valve gets the safe command this cycle
    double u = 0.0;       ///< drives: the command
  };

  IdentificationExperiment() = default;

  /// Starts phase 1 at time t. Params must pass check() (the loop checks before). RT-safe: wait-free.
  void start(const Params& p, double t_s) noexcept;
  /// One cycle at time t with the measurement y and `u_controller`, what the controller would command
  /// (read in Settling only; the loop computes it only while drives() is false). RT-safe: wait-free.
  Output step(double t_s, double y, double u_controller) noexcept;
  /// Ends a running experiment with `why` (Operator, Fault, Disabled); the returned Output is the
  /// cycle's (safe for Operator in Lead or Exciting). RT-safe: wait-free.
  Output abort(Outcome why) noexcept;
  /// True when the next step() drives u (Lead, Exciting): the loop need not run the controller.
  bool drives() const noexcept { return phase_ == Phase::Lead || phase_ == Phase::Exciting; }
  /// Running: Settling, Lead or Exciting.
  bool running() const noexcept { return phase_ == Phase::Settling || drives(); }

  Phase phase() const noexcept { return phase_; }
  Outcome outcome() const noexcept { return outcome_; }
  const Params& params() const noexcept { return p_; }
  /// The operating point (valid from Lead on).
  double u0() const noexcept { return u0_; }
  double y0() const noexcept { return y0_; }
  /// Time in the current phase, and the time the phases still to run will take at least
  /// (Settling counts the rest of its window; its timeout is the worst case). RT-safe: wait-free.
  double elapsed_s() const noexcept { return t_ - phase_start_; }
  double remaining_s() const noexcept;
  /// The relay's switches so far.
  std::uint64_t switches() const noexcept { return relay_.switches(); }

 private:
  void enter(Phase ph) noexcept;
  Output finish(Outcome why, bool safe) noexcept;
  Output settle(double y, double u_controller) noexcept;
  /// The window is steady: u_0, y_0 from it, the limits checked, the lead next. `u` is this cycle's.
  Output steady(double u) noexcept;
  Output excite(double y) noexcept;
  Output drive(double u) noexcept;

  Params p_{};
  Phase phase_ = Phase::Idle;
  Outcome outcome_ = Outcome::None;
  double t_ = 0.0;
  double phase_start_ = 0.0;
  // Settling's window: since window_start_, y within [y_lo_, y_hi_]; sums for the means.
  double window_start_ = 0.0;
  double y_lo_ = 0.0, y_hi_ = 0.0;
  double sum_u_ = 0.0, sum_y_ = 0.0;
  double sum_t_ = 0.0, sum_tt_ = 0.0, sum_ty_ = 0.0;  ///< t from window_start_, for the trend
  std::uint64_t n_ = 0;
  double u0_ = 0.0, y0_ = 0.0;
  double u_last_ = 0.0;        ///< the last command, for the rate limit
  double t_last_ = 0.0;
  bool lead_pending_ = false;  ///< Lead entered, its first cycle not yet run
  RelayFeedback relay_{};
};

const char* to_string(IdentificationExperiment::Kind k) noexcept;
const char* to_string(IdentificationExperiment::Phase p) noexcept;
const char* to_string(IdentificationExperiment::Outcome o) noexcept;

}  // namespace pdr::control
