#pragma once
/// @file
/// Retuner: the online identification of the periodic disturbance and the decisions that retune
/// τ and Q (issue 3). It consumes the observer error e (not y: e does not depend on r, U2 or Y3
/// when the model matches), decimates it, analyses a sliding window with PeriodEstimator every
/// `update_period_s`, and decides:
///   - start as `astrom` (compensation off) until the first confident estimate, confirmed by the
///     next analysis (same period within 3 σ) → Engage;
///   - Retune only when a new period differs from the active one beyond its uncertainty (5 σ of
///     the new estimate: a later, longer window also refines an early engagement) AND by enough
///     to matter (the residual the difference leaves at the highest harmonic exceeds 0.2 × the
///     target, 1 %), on two consecutive analyses; a Fitted τ when its phase at the highest line
///     moves by more than half the target;
///   - Freeze while the output is saturated and for settle_s after an onset or the end of a
///     saturation (the data of those seconds are discarded: the inner loop rings); after an
///     Engage/Retune no decision is taken for settle_s, but the window is kept: with a matching
///     model e does not depend on U2 at all, and with a mismatching one a switch changes the
///     lines' amplitude and phase, not their frequency — discarding would cost a whole window of
///     precision;
///   - Disengage when the periodic part vanishes or no τ fits, on two consecutive analyses;
///   - a change of the disturbance (a speed change, lines appearing or vanishing) shows first in
///     the newest part of the window: when the newest half disagrees with the whole, the older
///     half is discarded (Discard) so the estimate follows the new disturbance within a window.
///     A newest half that finds nothing disagrees only if the whole window's harmonics explain
///     less than half as much of it as of the whole (else the half merely missed a line).
/// Every analysis is an event (time, lines, f0, τ, σ, confidence, action).
/// Non-RT: the daemon runs it on its analysis thread; pdr-sim calls it synchronously per sample.

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "analysis/decimator.hpp"
#include "analysis/period_estimator.hpp"
#include "control/controller.hpp"

namespace pdr::analysis {

/// One decision of the retuner.
struct RetuneEvent {
  enum class Action { Collect, Hold, Engage, Retune, Disengage, Freeze, Discard };
  double t_s = 0.0;
  Action action = Action::Collect;
  std::size_t lines = 0;
  double f0_hz = 0.0;
  double f0_sd_hz = 0.0;
  double tau_s = 0.0;
  double sigma_s = 0.0;
  double confidence = 0.0;
  std::string detail;
};

/// "collect", "hold", "engage", "retune", "disengage", "freeze", "discard".
std::string_view to_string(RetuneEvent::Action a);

class Retuner {
 public:
  struct Params {
    double ts_s = 1e-3;             ///< controller sample time
    int decimation = 40;            ///< e is analysed at 1/(ts_s · decimation)
    double window_s = 90.0;         ///< longest analysis window
    double min_window_s = 25.0;     ///< first analysis once this much clean data is in
    double update_period_s = 5.0;   ///< analyses run this often
    double settle_s = 10.0;         ///< data discarded after an onset, a retune or a saturation
    int confirmations = 2;          ///< consecutive analyses needed to retune or disengage
    double min_confidence = 0.5;    ///< an estimate is confident at or above this
    double fade_s = 2.0;            ///< cross-fade of the bumpless switch
    double onset_ratio = 4.0;       ///< short-term RMS of e over long-term RMS that marks an onset
    PeriodEstimator::Params estimator{};  ///< rate_hz, max_window_s are filled in from the above
    double q_a = 0.25;              ///< Q of every tuning produced
    double q_b = 0.5;
  };

  /// @throws std::invalid_argument for inconsistent params.
  explicit Retuner(const Params& p);

  /// Feeds e(k) and whether the valve command was limited at sample k.
  void push(double e, bool saturated);
  /// Runs an analysis when one is due (t_s: time of the last pushed sample). Returns the tuning
  /// to switch to (bumplessly) when the decision changes it.
  std::optional<control::Controller::Tuning> poll(double t_s);

  const std::vector<RetuneEvent>& events() const noexcept { return events_; }
  const Estimate& last_estimate() const noexcept { return last_; }
  /// The estimate behind the active tuning (Kind::None while compensation is off).
  const Estimate& active_estimate() const noexcept { return active_estimate_; }
  /// The tuning the retuner believes is active (compensation off until Engage).
  const control::Controller::Tuning& active() const noexcept { return active_; }
  /// Time of the last Engage/Retune while engaged; nullopt if never or disengaged since.
  std::optional<double> converged_at_s() const noexcept { return converged_at_; }
  std::size_t retunes() const noexcept { return retunes_; }
  const Params& params() const noexcept { return p_; }

 private:
  bool confident(const Estimate& e) const;
  bool differs(const Estimate& e) const;
  control::Controller::Tuning tuning_of(const Estimate& e) const;
  void discard_all(double until_s);
  RetuneEvent event_of(double t, RetuneEvent::Action a, const Estimate& e, std::string detail) const;

  Params p_;
  Decimator decimator_;
  PeriodEstimator estimator_;
  std::vector<double> window_;   ///< decimated e, oldest first (trimmed to window_s)
  std::size_t max_samples_ = 0;
  double rate_hz_ = 0.0;
  double t_ = 0.0;               ///< time of the last pushed sample
  double frozen_until_ = 0.0;
  double decide_after_ = 0.0;
  bool was_saturated_ = false;
  double next_analysis_s_ = 0.0;
  double short_ms_ = 0.0, long_ms_ = 0.0;  ///< EMAs of e² on the decimated stream
  double short_alpha_ = 0.0, long_alpha_ = 0.0;
  double rms_ready_s_ = 0.0;
  control::Controller::Tuning active_{};
  Estimate active_estimate_{};
  Estimate last_{};
  Estimate candidate_{};        ///< confident estimate awaiting confirmation before Engage
  int pending_retune_ = 0;
  int pending_off_ = 0;
  std::optional<double> converged_at_;
  std::size_t retunes_ = 0;
  std::vector<RetuneEvent> events_;
};

}  // namespace pdr::analysis
