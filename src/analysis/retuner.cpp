#include "analysis/retuner.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace pdr::analysis {

namespace {
std::string fmt(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}
}  // namespace

std::string_view to_string(RetuneEvent::Action a) {
  switch (a) {
    case RetuneEvent::Action::Collect: return "collect";
    case RetuneEvent::Action::Hold: return "hold";
    case RetuneEvent::Action::Engage: return "engage";
    case RetuneEvent::Action::Retune: return "retune";
    case RetuneEvent::Action::Disengage: return "disengage";
    case RetuneEvent::Action::Freeze: return "freeze";
    case RetuneEvent::Action::Discard: return "discard";
  }
  return "?";
}

namespace {
PeriodEstimator::Params estimator_params(const Retuner::Params& p) {
  PeriodEstimator::Params e = p.estimator;
  e.rate_hz = 1.0 / (p.ts_s * p.decimation);
  e.max_window_s = p.window_s;
  return e;
}
}  // namespace

namespace {
// Checked before the members are built from it (1/ts_s, the window sizes).
const Retuner::Params& checked(const Retuner::Params& p) {
  if (!(p.ts_s > 0.0) || !std::isfinite(p.ts_s)) throw std::invalid_argument("retuner: ts_s must be > 0");
  if (p.decimation < 1) throw std::invalid_argument("retuner: decimation must be >= 1");
  return p;
}
}  // namespace

Retuner::Retuner(const Params& p)
    : p_(checked(p)), decimator_({p.decimation, 1.0 / p.ts_s}), estimator_(estimator_params(p)) {
  if (!(p.window_s >= p.min_window_s) || !(p.min_window_s >= p.estimator.segment_s))
    throw std::invalid_argument("retuner: need segment_s <= min_window_s <= window_s");
  if (!(p.update_period_s > 0.0)) throw std::invalid_argument("retuner: update_period_s must be > 0");
  if (!(p.settle_s >= 0.0)) throw std::invalid_argument("retuner: settle_s must be >= 0");
  if (p.confirmations < 1) throw std::invalid_argument("retuner: confirmations must be >= 1");
  if (!(p.fade_s > 0.0)) throw std::invalid_argument("retuner: fade_s must be > 0");
  rate_hz_ = estimator_.params().rate_hz;
  max_samples_ = static_cast<std::size_t>(std::ceil(p.window_s * rate_hz_));
  window_.reserve(2 * max_samples_);
  short_alpha_ = 1.0 / (2.0 * rate_hz_);   // ≈ 2 s
  long_alpha_ = 1.0 / (30.0 * rate_hz_);   // ≈ 30 s
  next_analysis_s_ = p.min_window_s;
  active_ = control::Controller::Tuning{false, 0.0, 0.0, p.q_a, p.q_b};
}

void Retuner::discard_all(double until_s) {
  window_.clear();
  frozen_until_ = std::max(frozen_until_, until_s);
}

void Retuner::push(double e, bool saturated) {
  t_ += p_.ts_s;
  if (saturated) {
    if (!was_saturated_) events_.push_back(event_of(t_, RetuneEvent::Action::Freeze, last_, "output saturated"));
    was_saturated_ = true;
    discard_all(t_ + p_.settle_s);
  } else {
    was_saturated_ = false;
  }
  double y = 0.0;
  if (!decimator_.push(e, y)) return;
  // Onset detector: the short-term mean square of e jumps above the long-term one.
  short_ms_ += short_alpha_ * (y * y - short_ms_);
  long_ms_ += long_alpha_ * (y * y - long_ms_);
  if (t_ > rms_ready_s_ && long_ms_ > 0.0 && short_ms_ > p_.onset_ratio * p_.onset_ratio * long_ms_ &&
      t_ >= frozen_until_) {
    events_.push_back(event_of(t_, RetuneEvent::Action::Freeze, last_, "onset: e's RMS rose " +
                                                                          fmt(std::sqrt(short_ms_ / long_ms_)) + "x"));
    discard_all(t_ + p_.settle_s);
    long_ms_ = short_ms_;  // the new level is the reference from now on
  }
  if (long_ms_ == 0.0 && y != 0.0) {
    long_ms_ = short_ms_ = y * y;
    rms_ready_s_ = t_ + 2.0;
  }
  if (t_ < frozen_until_) return;
  window_.push_back(y);
  if (window_.size() >= 2 * max_samples_) window_.erase(window_.begin(), window_.end() - max_samples_);
}

bool Retuner::confident(const Estimate& e) const {
  return e.kind != Estimate::Kind::None && e.confidence >= p_.min_confidence;
}

bool Retuner::differs(const Estimate& e) const {
  const Estimate& a = active_estimate_;
  if (e.kind != a.kind) return true;
  if (e.kind == Estimate::Kind::Harmonic) {
    const double df = std::abs(e.f0_hz - a.f0_hz);
    const double sd = std::hypot(e.f0_sd_hz, a.f0_sd_hz);
    int h_max = 1;
    for (const Line& l : e.lines) h_max = std::max(h_max, l.harmonic);
    // The residual the difference would leave at the highest harmonic, 2π h k Δf/f0.
    const double residual = 2.0 * std::numbers::pi * h_max * std::max(e.k, 1) * df / e.f0_hz;
    // 5 σ, not 3: the frozen active estimate is compared with ~100 overlapping windows per 10 min,
    // and at 3 σ a calibrated f0_sd_hz retunes an unchanged period in ~10 % of such runs. 5 σ is
    // ≈ 1.5x the "matters" threshold at 90 s, so what it lets pass still leaves < residual_target.
    // Against the NEW estimate's σ: a later, longer window that places the period 5 of its own σ
    // away from the one engaged early (on a short window) is a better estimate, not noise. The
    // "matters" test stops flapping once the active estimate is good.
    (void)sd;
    return df > 5.0 * e.f0_sd_hz && residual > 0.2 * estimator_.params().residual_target;
  }
  // Fitted: the phase a change of τ makes at the highest line, 2π f_max Δτ, must matter.
  double f_max = 0.0;
  for (const Line& l : e.lines) f_max = std::max(f_max, l.frequency_hz);
  return 2.0 * std::numbers::pi * f_max * std::abs(e.tau_s - a.tau_s) > 0.5 * estimator_.params().residual_target;
}

control::Controller::Tuning Retuner::tuning_of(const Estimate& e) const {
  return control::Controller::Tuning{true, e.tau_s, e.sigma_s, p_.q_a, p_.q_b};
}

RetuneEvent Retuner::event_of(double t, RetuneEvent::Action a, const Estimate& e, std::string detail) const {
  return RetuneEvent{t, a, e.lines.size(), e.f0_hz, e.f0_sd_hz, e.tau_s, e.sigma_s, e.confidence, std::move(detail)};
}

std::optional<control::Controller::Tuning> Retuner::poll(double t_s) {
  if (t_s < next_analysis_s_) return std::nullopt;
  next_analysis_s_ = t_s + p_.update_period_s;
  const double have_s = static_cast<double>(window_.size()) / rate_hz_;
  if (t_s < frozen_until_ || have_s < p_.min_window_s) {
    events_.push_back(event_of(t_s, RetuneEvent::Action::Collect, Estimate{},
                               "collecting: " + fmt(have_s) + " s of clean data of " + fmt(p_.min_window_s)));
    return std::nullopt;
  }
  const std::size_t n = std::min(window_.size(), max_samples_);
  const std::span<const double> all(window_.data() + window_.size() - n, n);
  Estimate est = estimator_.analyze(all);
  // A change shows first in the newest half: if it disagrees with the whole, keep only it.
  // (Only when the newest half holds two Welch segments, or its spectrum is too coarse to judge.)
  if (have_s >= 2.0 * p_.min_window_s && 0.5 * have_s >= 1.5 * p_.estimator.segment_s) {
    const std::span<const double> newest = all.last(n / 2);
    const Estimate recent = estimator_.analyze(newest);
    bool kinds_differ = (recent.kind == Estimate::Kind::None) != (est.kind == Estimate::Kind::None);
    // The newest half finding nothing is a vanished periodic part only if the whole window's
    // harmonics no longer explain it; if they still explain half as much as in the whole, the half's
    // weaker statistics missed a line (a floor inflated by undetected neighbours' lobes), and
    // discarding the older half would throw away the data that found it.
    if (kinds_differ && recent.kind == Estimate::Kind::None && est.kind == Estimate::Kind::Harmonic) {
      std::vector<int> harmonics;
      for (const Line& l : est.lines)
        if (l.harmonic > 0) harmonics.push_back(l.harmonic);
      double mean = 0.0, r0 = 0.0;
      for (double v : newest) mean += v;
      mean /= static_cast<double>(newest.size());
      for (double v : newest) r0 += (v - mean) * (v - mean);
      const double explained = r0 > 0.0 ? 1.0 - estimator_.harmonic_residual(newest, est.f0_hz, harmonics) / r0 : 0.0;
      if (explained >= 0.5 * est.periodic_fraction) kinds_differ = false;
    }
    const bool f0_differ = recent.kind == Estimate::Kind::Harmonic && est.kind == Estimate::Kind::Harmonic &&
                           std::abs(recent.f0_hz - est.f0_hz) > 5.0 * std::hypot(recent.f0_sd_hz, est.f0_sd_hz) &&
                           2.0 * std::numbers::pi * std::abs(recent.f0_hz - est.f0_hz) / est.f0_hz >
                               0.5 * estimator_.params().residual_target;
    const bool recent_confident_other = confident(recent) && !confident(est);
    if (kinds_differ || f0_differ || recent_confident_other) {
      window_.erase(window_.begin(), window_.end() - static_cast<long>(n / 2));
      events_.push_back(event_of(t_s, RetuneEvent::Action::Discard, recent,
                                 "the newest half disagrees with the whole window (" + est.reason + " vs " +
                                     recent.reason + "): older data discarded"));
      est = recent;
    }
  }
  last_ = est;
  if (t_s < decide_after_) {
    events_.push_back(event_of(t_s, RetuneEvent::Action::Hold, est, "settling after a switch"));
    return std::nullopt;
  }
  if (!active_.compensation) {
    // Engage on a confident estimate that the previous analysis confirms (the same period within
    // 3 σ): a narrow-band noise peak also passes the line tests now and then, but it wanders
    // between analyses by far more than its nominal σ, while a line does not.
    const bool confirmed = confident(est) && confident(candidate_) && est.kind == candidate_.kind &&
                           (est.kind == Estimate::Kind::Harmonic
                                ? std::abs(est.f0_hz - candidate_.f0_hz) <= 3.0 * std::hypot(est.f0_sd_hz, candidate_.f0_sd_hz)
                                : std::abs(est.tau_s - candidate_.tau_s) <= 2.0 * p_.ts_s);
    candidate_ = confident(est) ? est : Estimate{};
    if (confirmed) {
      candidate_ = Estimate{};
      active_ = tuning_of(est);
      active_estimate_ = est;
      converged_at_ = t_s;
      pending_retune_ = pending_off_ = 0;
      events_.push_back(event_of(t_s, RetuneEvent::Action::Engage, est, est.reason));
      decide_after_ = t_s + p_.settle_s;
      return active_;
    }
    events_.push_back(event_of(t_s, RetuneEvent::Action::Hold, est,
                               (confident(est) ? "confident, awaiting confirmation: " : "not confident: ") + est.reason));
    return std::nullopt;
  }
  if (est.kind == Estimate::Kind::None) {
    pending_retune_ = 0;
    if (++pending_off_ >= p_.confirmations) {
      active_ = control::Controller::Tuning{false, 0.0, 0.0, p_.q_a, p_.q_b};
      active_estimate_ = Estimate{};
      converged_at_.reset();
      pending_off_ = 0;
      events_.push_back(event_of(t_s, RetuneEvent::Action::Disengage, est, est.reason));
      return active_;
    }
    events_.push_back(event_of(t_s, RetuneEvent::Action::Hold, est, "periodic part gone? (" + est.reason + ")"));
    return std::nullopt;
  }
  pending_off_ = 0;
  if (confident(est) && differs(est)) {
    if (++pending_retune_ >= p_.confirmations) {
      active_ = tuning_of(est);
      active_estimate_ = est;
      converged_at_ = t_s;
      ++retunes_;
      pending_retune_ = 0;
      events_.push_back(event_of(t_s, RetuneEvent::Action::Retune, est, est.reason));
      decide_after_ = t_s + p_.settle_s;
      return active_;
    }
    events_.push_back(event_of(t_s, RetuneEvent::Action::Hold, est,
                               "differs from the active f0 " + fmt(active_estimate_.f0_hz) + " Hz (1 of " +
                                   std::to_string(p_.confirmations) + ")"));
    return std::nullopt;
  }
  pending_retune_ = 0;
  events_.push_back(event_of(t_s, RetuneEvent::Action::Hold, est, "consistent with the active tuning"));
  return std::nullopt;
}

}  // namespace pdr::analysis
