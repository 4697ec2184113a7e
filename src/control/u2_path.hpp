#pragma once
/// @file
/// U2Path: the periodic-compensation path of Fig. 2 — the extra delay e^{-τs}, the comb Q(s) and
/// the inverse model Pm^{-1} F_LP(s) — with the bumpless switch between two tunings (τ, Q).
///
///   y_3 = e^{-τs} e                     the additional delay (read from e's history)
///   q   = Q(s) x,  x = y_3               comb, eq. (29); proposed-lag: x = e^{-(τ - T_F)s} e
///   u_2 = Pm^{-1}(s) F_LP(s) q           F_LP = 1/(T_F s + 1), eq. (17)'s U2 term
///   L + τ = 2σ                            Q's peaks on the harmonics e^{-(L+τ)s} cancels (32)
///
///   Difference equations (Ts, N = 2σ/Ts fractional, linear interpolation):
///     y_3(k) = (1 - α) e(k - n) + α e(k - n - 1),  τ/Ts = n + α          (DelayLine::read)
///     q(k)   = CombFilter::step(x(k))                                     (comb_filter.hpp)
///     u_2(k) = LinearFilter::step(q(k))         Tustin realization of Pm^{-1} F_LP
///
/// The bumpless switch (request()): changing τ and σ abruptly makes the read pointers jump and the
/// comb's recursion read history built with the old N, a large jump of u. So two branches exist,
/// both preallocated: the active one runs; the shadow one gets the new tuning and goes through
///   Filling  its comb's w history is rebuilt from e's history by the truncated sum
///            w(j) = Σ_{m<kWarmTerms} b^{2m} x(j - mN) (error b^{2·kWarmTerms}), kWarmChunk values
///            per sample, so the cost of one sample stays bounded;
///   Preroll  5 T_F of running unused, so that Pm^{-1} F_LP settles on the new q;
///   Fading   y_3, q, u_2 cross-faded linearly over fade_s: (1 - α)·old + α·new, α: 0 → 1;
/// and then becomes the active branch. Switching between equivalent tunings (k → k + 1 periods) is
/// bump-free by itself; the switch makes every change so.
///
/// Ports: e's history (output units, owned by the Controller, pushed before step()); y_3, q in
/// output units; u_2 in command units.

#include <array>
#include <complex>
#include <cstdint>
#include <type_traits>

#include "control/comb_filter.hpp"
#include "control/delay_line.hpp"
#include "control/linear_filter.hpp"

namespace pdr::control {

class U2Path {
 public:
  /// The part of the tuning that may change while running (τ, Q). Trivially copyable so a retuner
  /// can publish it through a mailbox; validated against the design by validate_tuning()
  /// (controller_design.hpp) off the RT thread.
  struct Tuning {
    bool compensation = true;  ///< y_3 and u_2 active
    double tau_s = 0.0;        ///< τ
    double sigma_s = 0.0;      ///< σ
    double q_a = 0.25;         ///< a of eq. (29)
    double q_b = 0.5;          ///< b of eq. (29)
  };
  static_assert(std::is_trivially_copyable_v<Tuning>);

  struct Params {
    bool available = false;         ///< the structure has a U2 path (proposed kinds); else u_2 = 0 always
    double ts_s = 0.0;              ///< sample time
    double max_sigma_s = 0.0;       ///< largest σ the combs are sized for
    double lead_s = 0.0;            ///< proposed-lag: the comb reads e at τ - lead_s (T_F); else 0
    double preroll_s = 0.0;         ///< Preroll length (5 T_F)
    double fade_s = 2.0;            ///< Fading length
    LinearFilter::Params inverse{}; ///< Pm^{-1} F_LP, discretized
  };
  static_assert(std::is_trivially_copyable_v<Params>);

  /// The three arrows of the path for one sample.
  struct Output {
    double y_3 = 0.0;  ///< e^{-τs} e
    double q = 0.0;    ///< Q x
    double u_2 = 0.0;  ///< Pm^{-1} F_LP q
  };

  enum class Phase : std::uint8_t { Steady, Filling, Preroll, Fading };

  /// Why request() did or did not start a switch (the caller logs the truth).
  enum class RequestStatus : std::uint8_t {
    Started,        ///< the shadow branch has the new tuning; the switch runs
    SwitchRunning,  ///< a switch is still running: nothing changed, ask again when it is done
    NoPeriodicPath, ///< this structure (pi, smith, astrom) has no U2 path: the tuning is dropped
  };

  /// History values the warm start rebuilds per sample (bounds its cost to ~8 interpolated reads each).
  static constexpr int kWarmChunk = 256;
  /// Terms of the truncated comb sum; e's history must hold them (history_s()).
  static constexpr int kWarmTerms = 8;
  /// Pre-roll in time constants of F_LP.
  static constexpr double kPrerollLowpassConstants = 5.0;

  U2Path() = default;
  /// Sizes both branches for max_sigma_s. Non-RT.
  /// @throws std::invalid_argument for ts_s <= 0, max_sigma_s < Ts/2, fade_s <= 0 or preroll_s < 0.
  explicit U2Path(const Params& params);

  /// The e history the path reads (τ, the lead tap and the warm start's kWarmTerms comb periods),
  /// for a largest τ of max_tau_s. Non-RT.
  static double history_s(double max_tau_s, double max_sigma_s, double ts_s) noexcept {
    return max_tau_s + kWarmTerms * 2.0 * max_sigma_s + (kWarmChunk + 4) * ts_s;
  }

  /// One sample, after e(k) was pushed into `e`: the active branch's y_3, q, u_2, cross-faded with
  /// the shadow during a switch (which this advances). RT-safe: wait-free (bounded work).
  Output step(const DelayLine& e) noexcept {
    // Inline: the structures without a U2 path (and a steady one) pay no call for it.
    if (phase_ == Phase::Steady) return step_branch(branch_[active_], e);
    return step_switching(e);
  }

  /// Applies a validated tuning at once with fresh path state (start-up, tests); ends a running
  /// switch. RT-safe: wait-free.
  void set_tuning(const Tuning& t) noexcept;
  /// Starts the bumpless switch to a validated tuning. RT-safe: wait-free.
  [[nodiscard]] RequestStatus request(const Tuning& t) noexcept;
  /// True from request() until the cross-fade has completed. RT-safe: wait-free.
  bool switching() const noexcept { return phase_ != Phase::Steady; }
  Phase phase() const noexcept { return phase_; }
  /// The active tuning (the old one until a switch completes). RT-safe: wait-free.
  const Tuning& tuning() const noexcept { return branch_[active_].tuning; }
  /// True when the active branch compensates (u_2 can be non-zero). RT-safe: wait-free.
  bool compensating() const noexcept { return p_.available && tuning().compensation; }
  /// Zero path state (both branches); the tunings stay. RT-safe: wait-free.
  void reset() noexcept;
  const Params& params() const noexcept { return p_; }

  /// Frequency responses of the active branch as realized (at e^{jωTs}). Non-RT.
  std::complex<double> q_response(double w) const { return branch_[active_].q.frequency_response(w); }
  std::complex<double> inverse_response(double w) const { return branch_[active_].inverse.frequency_response(w); }
  /// e^{-τs} as read (with interpolation), and the comb's tap (e^{-(τ - lead)s}).
  std::complex<double> tau_response(double w) const;
  std::complex<double> tap_response(double w) const;

 private:
  /// One branch: the taps of e's history, its comb and its Pm^{-1} F_LP.
  struct Branch {
    Tuning tuning{};
    double tau_samples = 0.0;  ///< y_3's tap
    double tap_samples = 0.0;  ///< the comb's input tap (τ - lead)
    CombFilter q;
    LinearFilter inverse;
  };

  void configure(Branch& b, const Tuning& t) noexcept;
  /// y_3, q, u_2 of one branch for this sample (zeros when it does not compensate).
  Output step_branch(Branch& b, const DelayLine& e) noexcept {
    Output o;
    if (!p_.available || !b.tuning.compensation) return o;
    o.y_3 = e.read(b.tau_samples);
    o.q = b.q.step(p_.lead_s != 0.0 ? e.read(b.tap_samples) : o.y_3);
    o.u_2 = b.inverse.step(o.q);
    return o;
  }
  /// step() while a switch runs: Filling, Preroll or Fading.
  Output step_switching(const DelayLine& e) noexcept;
  /// Rebuilds up to kWarmChunk values of the shadow comb's history; true when it is complete.
  bool fill_shadow(const DelayLine& e) noexcept;

  Params p_{};
  std::array<Branch, 2> branch_{};
  int active_ = 0;
  Phase phase_ = Phase::Steady;
  long fill_behind_ = 0;     ///< the next w to rebuild is w(k - fill_behind_)
  long preroll_left_ = 0;    ///< samples of pre-roll left
  double fade_alpha_ = 0.0;  ///< 0 = old branch, 1 = new
  double fade_step_ = 0.0;   ///< α increment per sample
};

}  // namespace pdr::control
