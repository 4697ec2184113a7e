#include "control/u2_path.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "common/format.hpp"

namespace pdr::control {

U2Path::U2Path(const Params& params) : p_(params) {
  const double ts = p_.ts_s;
  if (!(ts > 0.0) || !std::isfinite(ts)) throw std::invalid_argument("U2 path: ts_s must be > 0, got " + format_number(ts));
  if (!(p_.fade_s > 0.0) || !std::isfinite(p_.fade_s))
    throw std::invalid_argument("fade_s must be > 0, got " + format_number(p_.fade_s));
  if (!(p_.preroll_s >= 0.0) || !std::isfinite(p_.preroll_s))
    throw std::invalid_argument("U2 path: preroll_s must be >= 0, got " + format_number(p_.preroll_s));
  // Both combs are built with a placeholder a, b, σ and sized for the largest σ; a tuning sets them.
  for (Branch& b : branch_) {
    b.q = CombFilter(CombFilter::Params{0.25, 0.5, p_.max_sigma_s, p_.max_sigma_s, ts});
    b.inverse = LinearFilter(p_.inverse);
  }
}

void U2Path::configure(Branch& b, const Tuning& t) noexcept {
  b.tuning = t;
  b.tau_samples = t.tau_s / p_.ts_s;
  b.tap_samples = p_.lead_s != 0.0 ? (t.tau_s - p_.lead_s) / p_.ts_s : b.tau_samples;
  if (t.compensation || t.sigma_s > 0.0) {
    CombFilter::Params qp = b.q.params();
    qp.a = t.q_a;
    qp.b = t.q_b;
    qp.sigma_s = t.sigma_s;
    b.q.set_params(qp);
  }
  b.q.reset();
  b.inverse.reset();
}

void U2Path::set_tuning(const Tuning& t) noexcept {
  phase_ = Phase::Steady;
  configure(branch_[active_], t);
}

U2Path::RequestStatus U2Path::request(const Tuning& t) noexcept {
  if (!p_.available) return RequestStatus::NoPeriodicPath;
  if (phase_ != Phase::Steady) return RequestStatus::SwitchRunning;
  configure(branch_[1 - active_], t);
  const double fade_samples = std::max(1.0, std::round(p_.fade_s / p_.ts_s));
  fade_step_ = 1.0 / fade_samples;
  fade_alpha_ = 0.0;
  if (t.compensation) {
    const double n = 2.0 * t.sigma_s / p_.ts_s;
    fill_behind_ = static_cast<long>(std::ceil(n)) + 2;  // the history the comb reads, and a spare
    preroll_left_ = static_cast<long>(std::ceil(p_.preroll_s / p_.ts_s));
    phase_ = Phase::Filling;
  } else {
    phase_ = Phase::Fading;  // the shadow is "off": nothing to warm up
  }
  return RequestStatus::Started;
}

void U2Path::reset() noexcept {
  for (Branch& b : branch_) {
    b.q.reset();
    b.inverse.reset();
  }
  phase_ = Phase::Steady;
}

bool U2Path::fill_shadow(const DelayLine& e) noexcept {
  // w(j) = Σ_{m<M} b^{2m} x(j - mN), x(j') = e(j' - τ_tap): the comb's state as if it had always
  // run with the new σ (truncation error b^{2M}).
  Branch& s = branch_[1 - active_];
  const double n = 2.0 * s.tuning.sigma_s / p_.ts_s;
  const double b2 = s.tuning.q_b * s.tuning.q_b;
  ++fill_behind_;  // one sample has passed since the last call
  for (int done = 0; done < kWarmChunk && fill_behind_ > 0; ++done) {
    --fill_behind_;
    double w = 0.0, weight = 1.0;
    for (int m = 0; m < kWarmTerms && weight > 1e-12; ++m) {
      w += weight * e.read(static_cast<double>(fill_behind_) + m * n + s.tap_samples);
      weight *= b2;
    }
    s.q.prime(w);
  }
  return fill_behind_ == 0;
}

U2Path::Output U2Path::step_switching(const DelayLine& e) noexcept {
  Output out = step_branch(branch_[active_], e);
  switch (phase_) {
    case Phase::Steady: break;
    case Phase::Filling:
      if (fill_shadow(e)) phase_ = preroll_left_ > 0 ? Phase::Preroll : Phase::Fading;
      break;
    case Phase::Preroll:
      (void)step_branch(branch_[1 - active_], e);  // runs unused, so that its Pm^{-1} F_LP settles
      if (--preroll_left_ <= 0) phase_ = Phase::Fading;
      break;
    case Phase::Fading: {
      const Output shadow = step_branch(branch_[1 - active_], e);
      fade_alpha_ = std::min(1.0, fade_alpha_ + fade_step_);
      const double a = fade_alpha_;
      out.y_3 = (1.0 - a) * out.y_3 + a * shadow.y_3;
      out.q = (1.0 - a) * out.q + a * shadow.q;
      out.u_2 = (1.0 - a) * out.u_2 + a * shadow.u_2;
      if (a >= 1.0) {
        active_ = 1 - active_;
        phase_ = Phase::Steady;
      }
      break;
    }
  }
  return out;
}

std::complex<double> U2Path::tau_response(double w) const {
  return DelayLine::frequency_response(branch_[active_].tau_samples, w, p_.ts_s);
}

std::complex<double> U2Path::tap_response(double w) const {
  return DelayLine::frequency_response(branch_[active_].tap_samples, w, p_.ts_s);
}

}  // namespace pdr::control
