#include "control/identification_experiment.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace pdr::control {

namespace {
/// Phase lengths are judged on t = ns · 1e-9, whose differences are off by rounding (t(16000) −
/// t(15000) < 1 s at 4 ms): a phase ends when its length is reached within this, not a cycle late.
constexpr double kTimeEps_s = 1e-9;
}  // namespace

const char* to_string(IdentificationExperiment::Kind k) noexcept {
  switch (k) {
    case IdentificationExperiment::Kind::Step: return "step";
    case IdentificationExperiment::Kind::Relay: return "relay";
  }
  return "unknown";
}

const char* to_string(IdentificationExperiment::Phase p) noexcept {
  switch (p) {
    case IdentificationExperiment::Phase::Idle: return "idle";
    case IdentificationExperiment::Phase::Settling: return "settling";
    case IdentificationExperiment::Phase::Lead: return "lead";
    case IdentificationExperiment::Phase::Exciting: return "exciting";
    case IdentificationExperiment::Phase::Finished: return "finished";
  }
  return "unknown";
}

const char* to_string(IdentificationExperiment::Outcome o) noexcept {
  switch (o) {
    case IdentificationExperiment::Outcome::None: return "none";
    case IdentificationExperiment::Outcome::Completed: return "completed";
    case IdentificationExperiment::Outcome::Operator: return "aborted by the operator";
    case IdentificationExperiment::Outcome::NotSteady: return "the operating point was not steady";
    case IdentificationExperiment::Outcome::OutOfLimits: return "the excitation would leave the controller's limits";
    case IdentificationExperiment::Outcome::Excursion: return "the speed left the allowed excursion";
    case IdentificationExperiment::Outcome::Fault: return "a fault put the valve in its safe state";
    case IdentificationExperiment::Outcome::Disabled: return "the axis was disabled";
  }
  return "unknown";
}

const char* IdentificationExperiment::check(const Params& p) noexcept {
  for (double v : {p.steady_window_s, p.steady_band, p.settle_timeout_s, p.lead_s, p.duration_s, p.max_excursion,
                   p.step_u, p.pulse_s, p.d_high, p.d_low, p.hysteresis})
    if (!std::isfinite(v)) return "every parameter must be a finite number";
  if (!(p.steady_window_s > 0.0)) return "steady_window_s must be > 0";
  if (!(p.steady_band > 0.0)) return "steady_band must be > 0";
  if (!(p.settle_timeout_s >= p.steady_window_s)) return "settle_timeout_s must be >= steady_window_s";
  if (!(p.lead_s > 0.0)) return "lead_s must be > 0";
  if (!(p.duration_s > 0.0)) return "duration_s must be > 0";
  if (!(p.max_excursion > 0.0)) return "max_excursion must be > 0";
  if (std::isnan(p.u_min) || std::isnan(p.u_max) || !(p.u_min < p.u_max)) return "u_min < u_max needed";
  if (!(p.rate_max_per_s > 0.0)) return "rate_max_per_s must be > 0";
  switch (p.kind) {
    case Kind::Step:
      if (p.step_u == 0.0) return "step: step_u must not be 0";
      if (!(p.pulse_s >= 0.0 && p.pulse_s < p.duration_s)) return "step: pulse_s must be in [0, duration_s)";
      return nullptr;
    case Kind::Relay:
      if (!(p.d_high > 0.0) || !(p.d_low > 0.0)) return "relay: d_high and d_low must be > 0";
      if (!(p.hysteresis >= 0.0)) return "relay: hysteresis must be >= 0";
      if (!(p.hysteresis < p.max_excursion)) return "relay: hysteresis must be below max_excursion";
      return nullptr;
  }
  return "kind must be step or relay";
}

void IdentificationExperiment::validate(const Params& p) {
  if (const char* why = check(p)) throw std::invalid_argument(std::string("identification experiment: ") + why);
}

void IdentificationExperiment::start(const Params& p, double t_s) noexcept {
  p_ = p;
  outcome_ = Outcome::None;
  lead_pending_ = false;
  relay_.restart(RelayFeedback::Params{});  // no switches of the previous relay shown while this one settles
  t_ = t_s;
  enter(Phase::Settling);
  window_start_ = t_s;
  n_ = 0;
}

void IdentificationExperiment::enter(Phase ph) noexcept {
  phase_ = ph;
  phase_start_ = t_;
}

IdentificationExperiment::Output IdentificationExperiment::finish(Outcome why, bool safe) noexcept {
  outcome_ = why;
  enter(Phase::Finished);
  return Output{false, safe, 0.0};
}

IdentificationExperiment::Output IdentificationExperiment::abort(Outcome why) noexcept {
  if (!running()) return Output{};
  // The operator's abort of a moving experiment: the safe command this cycle. A fault or a
  // disable has the loop's own safe command already.
  return finish(why, why == Outcome::Operator && drives());
}

IdentificationExperiment::Output IdentificationExperiment::step(double t_s, double y, double u_controller) noexcept {
  t_ = t_s;
  switch (phase_) {
    case Phase::Settling: return settle(y, u_controller);
    case Phase::Lead:
    case Phase::Exciting: return excite(y);
    case Phase::Idle:
    case Phase::Finished: break;
  }
  return Output{};
}

IdentificationExperiment::Output IdentificationExperiment::settle(double y, double u) noexcept {
  // The window restarts at the sample that leaves the band [min y, max y] of width steady_band.
  const auto restart = [this, y] {
    window_start_ = t_;
    y_lo_ = y_hi_ = y;
    sum_u_ = sum_y_ = sum_t_ = sum_tt_ = sum_ty_ = 0.0;
    n_ = 0;
  };
  if (n_ == 0 || std::max(y_hi_, y) - std::min(y_lo_, y) > p_.steady_band) restart();
  const double tw = t_ - window_start_;
  y_lo_ = std::min(y_lo_, y);
  y_hi_ = std::max(y_hi_, y);
  sum_u_ += u;
  sum_y_ += y;
  sum_t_ += tw;
  sum_tt_ += tw * tw;
  sum_ty_ += tw * y;
  ++n_;
  if (tw >= p_.steady_window_s - kTimeEps_s) {
    // The trend: the least-squares slope of y over the window, times its length.
    const auto n = static_cast<double>(n_);
    const double den = n * sum_tt_ - sum_t_ * sum_t_;
    const double slope = den > 0.0 ? (n * sum_ty_ - sum_t_ * sum_y_) / den : 0.0;
    if (std::abs(slope) * tw > 0.5 * p_.steady_band) {
      restart();  // drifting: a new window from this sample (until the timeout below)
      sum_u_ = u;
      sum_y_ = y;
      n_ = 1;
    } else {
      return steady(u);
    }
  }
  if (t_ - phase_start_ >= p_.settle_timeout_s - kTimeEps_s) return finish(Outcome::NotSteady, false);
  return Output{};
}

IdentificationExperiment::Output IdentificationExperiment::steady(double u) noexcept {
  u0_ = sum_u_ / static_cast<double>(n_);
  y0_ = sum_y_ / static_cast<double>(n_);
  const bool step = p_.kind == Kind::Step;
  const double hi = step ? u0_ + std::max(p_.step_u, 0.0) : u0_ + p_.d_high;
  const double lo = step ? u0_ + std::min(p_.step_u, 0.0) : u0_ - p_.d_low;
  if (hi > p_.u_max || lo < p_.u_min) return finish(Outcome::OutOfLimits, false);
  relay_.restart(RelayFeedback::Params{u0_, p_.d_high, p_.d_low, p_.hysteresis, y0_});
  u_last_ = u;  // the controller's last command, in this cycle: the lead moves from there
  t_last_ = t_;
  enter(Phase::Lead);
  lead_pending_ = true;  // this cycle's u is the controller's: the lead's time starts at its first cycle
  return Output{false, false, 0.0};
}

IdentificationExperiment::Output IdentificationExperiment::excite(double y) noexcept {
  if (lead_pending_) {
    lead_pending_ = false;
    phase_start_ = t_;
  }
  if (std::abs(y - y0_) > p_.max_excursion) return finish(Outcome::Excursion, true);
  if (phase_ == Phase::Lead && t_ - phase_start_ >= p_.lead_s - kTimeEps_s) enter(Phase::Exciting);
  if (phase_ == Phase::Lead) return drive(u0_);
  const double into = t_ - phase_start_;
  if (into >= p_.duration_s - kTimeEps_s) return finish(Outcome::Completed, false);
  if (p_.kind == Kind::Relay) return drive(relay_.step(y));
  const bool on = p_.pulse_s == 0.0 || into < p_.pulse_s - kTimeEps_s;
  return drive(on ? u0_ + p_.step_u : u0_);
}

IdentificationExperiment::Output IdentificationExperiment::drive(double u) noexcept {
  const double max_move = p_.rate_max_per_s * (t_ - t_last_);  // inf · 0 is NaN: no limit, see below
  if (std::isfinite(p_.rate_max_per_s) && std::abs(u - u_last_) > max_move)
    u = u > u_last_ ? u_last_ + max_move : u_last_ - max_move;
  u_last_ = u;
  t_last_ = t_;
  return Output{true, false, u};
}

double IdentificationExperiment::remaining_s() const noexcept {
  const double in = elapsed_s();
  switch (phase_) {
    case Phase::Settling: return std::max(0.0, p_.steady_window_s - (t_ - window_start_)) + p_.lead_s + p_.duration_s;
    case Phase::Lead: return std::max(0.0, p_.lead_s - (lead_pending_ ? 0.0 : in)) + p_.duration_s;
    case Phase::Exciting: return std::max(0.0, p_.duration_s - in);
    case Phase::Idle:
    case Phase::Finished: break;
  }
  return 0.0;
}

}  // namespace pdr::control
