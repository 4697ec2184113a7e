#include "analysis/retuner.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "common/format.hpp"

namespace pdr::analysis {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
const auto fmt = format_number;

// push(): the onset detector's EMAs of e², and when the long one becomes a reference.
constexpr double kShortRmsS = 2.0;
constexpr double kLongRmsS = 30.0;
constexpr double kRmsReadyS = 2.0;
// Step 2: the newest half is analysed once the window holds two minimal windows and the half holds
// 1.5 Welch segments; it disagrees by kind, by f0 (5 σ and half the residual target), or by being
// confident where the whole is not.
constexpr double kHalfMinWindows = 2.0;
constexpr double kHalfMinSegments = 1.5;
constexpr double kChangeSigmas = 5.0;
constexpr double kChangeResidualFraction = 0.5;
constexpr double kStillExplainedFraction = 0.5;
// Step 4: confirmation of an Engage (3 σ, or τ within 2 samples for Fitted), and what makes a new
// estimate differ: 5 σ and a residual above 0.2 × the target (Harmonic), a phase change at the
// highest line above 0.5 × the target (Fitted).
constexpr double kConfirmSigmas = 3.0;
constexpr double kConfirmFittedSamples = 2.0;
constexpr double kRetuneSigmas = 5.0;
constexpr double kMattersFraction = 0.2;
constexpr double kFittedPhaseFraction = 0.5;

const Retuner::Params& checked(const Retuner::Params& p, const control::Design& d) {
  if (!(d.ts_s > 0.0) || !std::isfinite(d.ts_s)) throw std::invalid_argument("retuner: ts_s must be > 0");
  if (p.decimation < 0) throw std::invalid_argument("retuner: decimation must be >= 1 (0: automatic)");
  return p;
}

PeriodEstimator::Setup setup_of(const Retuner::Params& p, const control::Design& d, int decimation) {
  PeriodEstimator::Setup s;
  s.rate_hz = 1.0 / (d.ts_s * decimation);
  s.max_window_s = p.window_s;
  s.dead_time_s = d.model.dead_time_s;
  // τ can be as short as one controller sample; proposed-lag reads e at τ - T_F, so τ > T_F.
  s.tau_min_s = std::max(d.ts_s, d.kind == control::ControllerKind::ProposedLag ? d.lowpass_time_constant_s + d.ts_s
                                                                                : d.ts_s);
  s.tau_max_s = d.max_tau_or_default();
  return s;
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

bool runs_retuner(const control::Design& design) noexcept {
  return control::has_u2_path(design.kind) && std::isnan(design.tau_s);
}

int Retuner::decimation_for(const Params& p, double ts_s) noexcept {
  return p.decimation > 0 ? p.decimation
                          : std::max(1, static_cast<int>(std::lround(1.0 / ts_s / kAnalysisRateHz)));
}

Retuner::Retuner(const Params& p, const control::Design& design)
    : p_(checked(p, design)),
      ts_s_(design.ts_s),
      decimation_(decimation_for(p, design.ts_s)),
      q_a_(design.q_a),
      q_b_(design.q_b),
      decimator_({decimation_, 1.0 / design.ts_s}),
      estimator_(p.estimator, setup_of(p, design, decimation_)) {
  if (!(p.window_s >= p.min_window_s) || !(p.min_window_s >= p.estimator.segment_s))
    throw std::invalid_argument("retuner: need segment_s <= min_window_s <= window_s");
  if (!(p.update_period_s > 0.0)) throw std::invalid_argument("retuner: update_period_s must be > 0");
  if (!(p.settle_s >= 0.0)) throw std::invalid_argument("retuner: settle_s must be >= 0");
  if (p.confirmations < 1) throw std::invalid_argument("retuner: confirmations must be >= 1");
  rate_hz_ = estimator_.setup().rate_hz;
  max_samples_ = static_cast<std::size_t>(std::ceil(p.window_s * rate_hz_));
  window_.reserve(2 * max_samples_);
  short_alpha_ = 1.0 / (kShortRmsS * rate_hz_);
  long_alpha_ = 1.0 / (kLongRmsS * rate_hz_);
  next_analysis_s_ = p.min_window_s;
  active_ = off();
}

void Retuner::record(double t, RetuneEvent::Action a, const Estimate& e, std::string detail) {
  if (events_.size() >= kMaxPendingEvents) {
    // Nobody drains: keep the newest half, count the rest (bounded for months either way).
    const std::size_t drop = events_.size() / 2;
    events_.erase(events_.begin(), events_.begin() + static_cast<long>(drop));
    events_dropped_ += drop;
  }
  events_.push_back(
      RetuneEvent{t, a, e.lines.size(), e.f0_hz, e.f0_sd_hz, e.tau_s, e.sigma_s, e.confidence, std::move(detail)});
}

std::vector<RetuneEvent> Retuner::drain_events() {
  std::vector<RetuneEvent> out;
  out.swap(events_);
  return out;
}

void Retuner::discard_all(double until_s) {
  window_.clear();
  frozen_until_ = std::max(frozen_until_, until_s);
}

void Retuner::push(double e, bool saturated) {
  t_ += ts_s_;
  if (saturated) {
    if (!was_saturated_) record(t_, RetuneEvent::Action::Freeze, last_, "output saturated");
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
    record(t_, RetuneEvent::Action::Freeze, last_, "onset: e's RMS rose " + fmt(std::sqrt(short_ms_ / long_ms_)) + "x");
    discard_all(t_ + p_.settle_s);
    long_ms_ = short_ms_;  // the new level is the reference from now on
  }
  if (long_ms_ == 0.0 && y != 0.0) {
    long_ms_ = short_ms_ = y * y;
    rms_ready_s_ = t_ + kRmsReadyS;
  }
  if (t_ < frozen_until_) return;
  window_.push_back(y);
  if (window_.size() >= 2 * max_samples_) window_.erase(window_.begin(), window_.end() - static_cast<long>(max_samples_));
}

bool Retuner::confident(const Estimate& e) const {
  return e.kind != Estimate::Kind::None && e.confidence >= p_.min_confidence;
}

bool Retuner::differs(const Estimate& e) const {
  const Estimate& a = active_estimate_;
  if (e.kind != a.kind) return true;
  const double target = p_.estimator.residual_target;
  if (e.kind == Estimate::Kind::Harmonic) {
    const double df = std::abs(e.f0_hz - a.f0_hz);
    int h_max = 1;
    for (const Line& l : e.lines) h_max = std::max(h_max, l.harmonic);
    // The residual the difference would leave at the highest harmonic, 2π h k Δf/f0.
    const double residual = kTwoPi * h_max * std::max(e.k, 1) * df / e.f0_hz;
    // 5 σ, not 3: the frozen active estimate is compared with ~100 overlapping windows per 10 min,
    // and at 3 σ a calibrated f0_sd_hz retunes an unchanged period in ~10 % of such runs. 5 σ is
    // ≈ 1.5x the "matters" threshold at 90 s, so what it lets pass still leaves < residual_target.
    // Against the NEW estimate's σ: a later, longer window that places the period 5 of its own σ
    // away from the one engaged early (on a short window) is a better estimate, not noise. The
    // "matters" test stops flapping once the active estimate is good.
    return df > kRetuneSigmas * e.f0_sd_hz && residual > kMattersFraction * target;
  }
  // Fitted: the phase a change of τ makes at the highest line, 2π f_max Δτ, must matter.
  double f_max = 0.0;
  for (const Line& l : e.lines) f_max = std::max(f_max, l.frequency_hz);
  return kTwoPi * f_max * std::abs(e.tau_s - a.tau_s) > kFittedPhaseFraction * target;
}

Retuner::Tuning Retuner::tuning_of(const Estimate& e) const { return Tuning{true, e.tau_s, e.sigma_s, q_a_, q_b_}; }

// Step 2: the whole window, and the newest half when it can tell a change.
Estimate Retuner::analyse_window(double t_s) {
  const double have_s = static_cast<double>(window_.size()) / rate_hz_;
  const std::size_t n = std::min(window_.size(), max_samples_);
  const std::span<const double> all(window_.data() + window_.size() - n, n);
  Estimate est = estimator_.analyze(all);
  if (!(have_s >= kHalfMinWindows * p_.min_window_s && 0.5 * have_s >= kHalfMinSegments * p_.estimator.segment_s))
    return est;
  const std::span<const double> newest = all.last(n / 2);
  Estimate recent = estimator_.analyze(newest);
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
    if (explained >= kStillExplainedFraction * est.periodic_fraction) kinds_differ = false;
  }
  const bool f0_differ = recent.kind == Estimate::Kind::Harmonic && est.kind == Estimate::Kind::Harmonic &&
                         std::abs(recent.f0_hz - est.f0_hz) > kChangeSigmas * std::hypot(recent.f0_sd_hz, est.f0_sd_hz) &&
                         kTwoPi * std::abs(recent.f0_hz - est.f0_hz) / est.f0_hz >
                             kChangeResidualFraction * p_.estimator.residual_target;
  const bool recent_confident_other = confident(recent) && !confident(est);
  if (kinds_differ || f0_differ || recent_confident_other) {
    window_.erase(window_.begin(), window_.end() - static_cast<long>(n / 2));
    record(t_s, RetuneEvent::Action::Discard, recent,
           "the newest half disagrees with the whole window (" + est.reason + " vs " + recent.reason +
               "): older data discarded");
    return recent;
  }
  return est;
}

// Step 4, compensation off: Engage on a confident estimate that the previous analysis confirms (the
// same period within 3 σ): a narrow-band noise peak also passes the line tests now and then, but it
// wanders between analyses by far more than its nominal σ, while a line does not.
std::optional<Retuner::Tuning> Retuner::decide_engage(double t_s, const Estimate& est) {
  const bool confirmed =
      confident(est) && confident(candidate_) && est.kind == candidate_.kind &&
      (est.kind == Estimate::Kind::Harmonic
           ? std::abs(est.f0_hz - candidate_.f0_hz) <= kConfirmSigmas * std::hypot(est.f0_sd_hz, candidate_.f0_sd_hz)
           : std::abs(est.tau_s - candidate_.tau_s) <= kConfirmFittedSamples * ts_s_);
  candidate_ = confident(est) ? est : Estimate{};
  if (!confirmed) {
    record(t_s, RetuneEvent::Action::Hold, est,
           (confident(est) ? "confident, awaiting confirmation: " : "not confident: ") + est.reason);
    return std::nullopt;
  }
  candidate_ = Estimate{};
  active_ = tuning_of(est);
  active_estimate_ = est;
  converged_at_ = t_s;
  pending_retune_ = pending_off_ = 0;
  record(t_s, RetuneEvent::Action::Engage, est, est.reason);
  decide_after_ = t_s + p_.settle_s;
  return active_;
}

// Step 4, engaged: Disengage, Retune, or Hold.
std::optional<Retuner::Tuning> Retuner::decide_engaged(double t_s, const Estimate& est) {
  if (est.kind == Estimate::Kind::None) {
    pending_retune_ = 0;
    if (++pending_off_ < p_.confirmations) {
      record(t_s, RetuneEvent::Action::Hold, est, "periodic part gone? (" + est.reason + ")");
      return std::nullopt;
    }
    active_ = off();
    active_estimate_ = Estimate{};
    converged_at_.reset();
    pending_off_ = 0;
    record(t_s, RetuneEvent::Action::Disengage, est, est.reason);
    return active_;
  }
  pending_off_ = 0;
  if (!(confident(est) && differs(est))) {
    pending_retune_ = 0;
    record(t_s, RetuneEvent::Action::Hold, est, "consistent with the active tuning");
    return std::nullopt;
  }
  if (++pending_retune_ < p_.confirmations) {
    record(t_s, RetuneEvent::Action::Hold, est,
           "differs from the active f0 " + fmt(active_estimate_.f0_hz) + " Hz (" + std::to_string(pending_retune_) +
               " of " + std::to_string(p_.confirmations) + ")");
    return std::nullopt;
  }
  active_ = tuning_of(est);
  active_estimate_ = est;
  converged_at_ = t_s;
  ++retunes_;
  pending_retune_ = 0;
  record(t_s, RetuneEvent::Action::Retune, est, est.reason);
  decide_after_ = t_s + p_.settle_s;
  return active_;
}

void Retuner::set_frozen(bool frozen) noexcept {
  operator_frozen_ = frozen;
  pending_retune_ = 0;
  pending_off_ = 0;
  candidate_ = Estimate{};
}

std::optional<Retuner::Tuning> Retuner::poll(double t_s) {
  if (t_s < next_analysis_s_) return std::nullopt;
  next_analysis_s_ = t_s + p_.update_period_s;
  // 1. Collect.
  const double have_s = static_cast<double>(window_.size()) / rate_hz_;
  if (t_s < frozen_until_ || have_s < p_.min_window_s) {
    record(t_s, RetuneEvent::Action::Collect, Estimate{},
           "collecting: " + fmt(have_s) + " s of clean data of " + fmt(p_.min_window_s));
    return std::nullopt;
  }
  // 2. Analyse.
  const Estimate est = analyse_window(t_s);
  last_ = est;
  // 3. Settle (or frozen by the operator).
  if (operator_frozen_) {
    record(t_s, RetuneEvent::Action::Hold, est, "frozen by the operator");
    return std::nullopt;
  }
  if (t_s < decide_after_) {
    record(t_s, RetuneEvent::Action::Hold, est, "settling after a switch");
    return std::nullopt;
  }
  // 4. Decide.
  return active_.compensation ? decide_engaged(t_s, est) : decide_engage(t_s, est);
}

}  // namespace pdr::analysis
