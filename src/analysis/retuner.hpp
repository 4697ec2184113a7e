#pragma once
/// @file
/// Retuner: the online identification of the periodic disturbance and the decisions that retune
/// τ and Q. It consumes the observer error e (not y: e does not depend on r, U2 or Y3 when the
/// model matches), decimates it, and every `update_period_s` poll() runs these steps:
///   1. collect   — no decision until min_window_s of clean data is in (Collect);
///   2. analyse   — PeriodEstimator on the newest window_s; a change of the disturbance (a speed
///                  change, lines appearing or vanishing) shows first in the newest half: when the
///                  newest half disagrees with the whole, the older half is discarded (Discard) so
///                  the estimate follows the new disturbance within a window. A newest half that
///                  finds nothing disagrees only if the whole window's harmonics explain less than
///                  half as much of it as of the whole (else the half merely missed a line);
///   3. settle    — after an Engage/Retune no decision is taken for settle_s (Hold), but the window
///                  is kept: with a matching model e does not depend on U2 at all, and with a
///                  mismatching one a switch changes the lines' amplitude and phase, not their
///                  frequency — discarding would cost a whole window of precision;
///   4. decide    — compensation off: Engage on a confident estimate that the next analysis
///                  confirms (the same period within 3 σ). Engaged: Disengage when the periodic part
///                  vanishes or no τ fits, on `confirmations` consecutive analyses; Retune only when
///                  a new period differs from the active one beyond its uncertainty (5 σ of the new
///                  estimate: a later, longer window also refines an early engagement) AND by
///                  enough to matter (the residual the difference leaves at the highest harmonic
///                  exceeds 0.2 × the target, 1 %), on `confirmations` consecutive analyses; a
///                  Fitted τ when its phase at the highest line moves by more than half the target.
/// Between polls, push() freezes the analysis while the output is saturated and for settle_s after
/// an onset (e's short-term RMS jumping above its long-term one) or the end of a saturation: those
/// seconds are discarded (Freeze), the inner loop rings.
///
/// Every analysis and decision is an event (time, lines, f0, τ, σ, confidence, action, why). Events
/// wait in a bounded list until the owner drains them (drain_events()); the daemon drains every
/// supervisor pass, pdr-sim after each poll. Nothing the retuner keeps grows with run time.
/// Non-RT: the daemon runs it on its supervisor thread; pdr-sim calls it synchronously per sample.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "analysis/decimator.hpp"
#include "analysis/period_estimator.hpp"
#include "control/design.hpp"
#include "control/u2_path.hpp"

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

/// True when the design runs the online retuner: a structure with a U2 path and `tau_s: auto`.
/// The one policy of pdrd and pdr-sim.
bool runs_retuner(const control::Design& design) noexcept;

class Retuner {
 public:
  using Tuning = control::U2Path::Tuning;

  /// The knobs (config: controller.retuner.*); each default here and nowhere else. What the loop
  /// fixes (Ts, L, the τ range, Q's a and b) comes from the design the retuner serves.
  struct Params {
    int decimation = 0;             ///< e is analysed at 1/(Ts · decimation); 0: to about kAnalysisRateHz
    double window_s = 90.0;         ///< longest analysis window
    double min_window_s = 25.0;     ///< first analysis once this much clean data is in
    double update_period_s = 5.0;   ///< analyses run this often
    double settle_s = 10.0;         ///< data discarded after an onset or a saturation; no decision after a switch
    int confirmations = 2;          ///< consecutive analyses needed to retune or disengage
    double min_confidence = 0.5;    ///< an estimate is confident at or above this
    double onset_ratio = 4.0;       ///< short-term RMS of e over long-term RMS that marks an onset
    PeriodEstimator::Params estimator{};  ///< segment_s, frequency band, line threshold, residual target
  };

  /// The analysis rate `decimation: 0` aims at.
  static constexpr double kAnalysisRateHz = 25.0;
  /// The decimation the retuner runs at for a sample time ts_s: params.decimation, or with 0 the one
  /// that brings 1/ts_s nearest kAnalysisRateHz (at least 1).
  static int decimation_for(const Params& params, double ts_s) noexcept;
  /// Undrained events kept at most; beyond, the oldest are dropped (and counted).
  static constexpr std::size_t kMaxPendingEvents = 4096;

  /// Derives the analysis setup from the design: Ts, decimation, the estimator's rate, window, L,
  /// τ range (one sample, or T_F + one sample for proposed-lag, up to the design's max τ), Q.
  /// @throws std::invalid_argument for inconsistent params.
  Retuner(const Params& params, const control::Design& design);

  /// Feeds e(k) and whether the valve command was limited at sample k.
  void push(double e, bool saturated);
  /// Runs an analysis when one is due (t_s: time of the last pushed sample). Returns the tuning
  /// to switch to (bumplessly) when the decision changes it.
  std::optional<Tuning> poll(double t_s);

  /// The events since the last drain, oldest first.
  const std::vector<RetuneEvent>& events() const noexcept { return events_; }
  /// Hands the events since the last drain to the caller and forgets them.
  std::vector<RetuneEvent> drain_events();
  /// Events dropped because nobody drained them (kMaxPendingEvents).
  std::uint64_t events_dropped() const noexcept { return events_dropped_; }

  /// The operator's freeze (pdrctl retuner freeze): analyses go on (last_estimate() stays current)
  /// but no decision is taken, so the active tuning stays; thaw restarts the confirmations.
  void set_frozen(bool frozen) noexcept;
  bool frozen() const noexcept { return operator_frozen_; }
  /// Makes the next poll() analyse whatever its update period says (pdrctl retuner analyze-now).
  void analyze_now() noexcept { next_analysis_s_ = 0.0; }

  const Estimate& last_estimate() const noexcept { return last_; }
  /// The estimate behind the active tuning (Kind::None while compensation is off).
  const Estimate& active_estimate() const noexcept { return active_estimate_; }
  /// The tuning the retuner believes is active (compensation off until Engage).
  const Tuning& active() const noexcept { return active_; }
  /// Time of the last Engage/Retune while engaged; nullopt if never or disengaged since.
  std::optional<double> converged_at_s() const noexcept { return converged_at_; }
  std::size_t retunes() const noexcept { return retunes_; }
  const Params& params() const noexcept { return p_; }
  double ts_s() const noexcept { return ts_s_; }
  int decimation() const noexcept { return decimation_; }
  const PeriodEstimator::Setup& estimator_setup() const noexcept { return estimator_.setup(); }
  /// Q's a and b of every tuning produced (the design's).
  double q_a() const noexcept { return q_a_; }
  double q_b() const noexcept { return q_b_; }

 private:
  Estimate analyse_window(double t_s);
  std::optional<Tuning> decide_engage(double t_s, const Estimate& est);
  std::optional<Tuning> decide_engaged(double t_s, const Estimate& est);
  bool confident(const Estimate& e) const;
  bool differs(const Estimate& e) const;
  Tuning tuning_of(const Estimate& e) const;
  Tuning off() const { return Tuning{false, 0.0, 0.0, q_a_, q_b_}; }
  void discard_all(double until_s);
  void record(double t, RetuneEvent::Action a, const Estimate& e, std::string detail);

  Params p_;
  double ts_s_;
  int decimation_;
  double q_a_, q_b_;
  Decimator decimator_;
  PeriodEstimator estimator_;
  std::vector<double> window_;   ///< decimated e, oldest first (trimmed to window_s)
  std::size_t max_samples_ = 0;
  double rate_hz_ = 0.0;
  double t_ = 0.0;               ///< time of the last pushed sample
  double frozen_until_ = 0.0;
  bool operator_frozen_ = false;
  double decide_after_ = 0.0;
  bool was_saturated_ = false;
  double next_analysis_s_ = 0.0;
  double short_ms_ = 0.0, long_ms_ = 0.0;  ///< EMAs of e² on the decimated stream
  double short_alpha_ = 0.0, long_alpha_ = 0.0;
  double rms_ready_s_ = 0.0;
  Tuning active_{};
  Estimate active_estimate_{};
  Estimate last_{};
  Estimate candidate_{};        ///< confident estimate awaiting confirmation before Engage
  int pending_retune_ = 0;
  int pending_off_ = 0;
  std::optional<double> converged_at_;
  std::size_t retunes_ = 0;
  std::vector<RetuneEvent> events_;
  std::uint64_t events_dropped_ = 0;
};

}  // namespace pdr::analysis
