#pragma once
/// @file
/// Controller: Fig. 2 of Shen & Li (2014), and the baselines it is compared with, as one
/// statically composed discrete-time block. The daemon, the emulator and the simulator all
/// instantiate this class; only the I/O around it differs.
///
/// ```
///                       +--------------------------- y_3 ------------------------+
///                       |                                                        |
///   r --(+)--(+)--> [ C ] -- u_1 --(+)----------(+)--> [sat] --> u --> P(s) --+--> y
///        ^ -   ^ +                  ^            ^ u_m                 (+ d)   |
///        |     |                    | u_2        |                             |
///        |     +-- y_3              |          [ M ] <---------------+         |
///        |                  [ Pm^{-1} F_LP ]                         | e       |
///        |                          ^ q                              |         |
///        |                       [ Q ] <-- y_3 -- [e^{-τs}] <--------+         |
///        |                                                           |         |
///        +--------- y_m ------ [ Pm ] <-- u - u_m                   (+)<- y_1 -+ (-y)
///                                 |                                  ^
///                                 +---------- [ e^{-Ls} ] -- y_1 ----+
/// ```
///   y_m = Pm (u - u_m)          undelayed internal model (fed what was applied, minus M's part)
///   y_1 = e^{-Ls} y_m           delayed internal model (ZOH + modified z-transform, exact)
///   e   = y_1 - y               observer error
///   y_3 = e^{-τs} e             additional delay
///   u_1 = C (r - y_m + y_3)     forward controller (eq. 9)
///   q   = Q y_3                 comb (eq. 29); for proposed-lag Q reads e^{-(τ - T_F)s} e instead
///   u_2 = Pm^{-1} F_LP q        periodic compensation
///   u_m = M e                   stabilizer (eq. 16)
///   u   = sat(u_1 + u_m, then u_2 in the headroom left)
///
/// The baselines: `astrom` sets y_3 = u_2 = 0 (Fig. 1); `smith` is u_1 = C(r - y_m + e), u_m = 0;
/// `pi` is u_1 = C_pi (r - y). With P = Pm e^{-Ls}:
///   Y/R = Pm C e^{-Ls}/(Pm C + 1)                                                        (6)
///   Y/D = [1 - Q F_LP e^{-(τ+L)s} + C Pm (1 - e^{-(τ+L)s})]/(Pm C + 1) · Pm e^{-Ls}/(Pm M e^{-Ls} + 1)  (7, corrected)

#include <array>
#include <complex>
#include <string>
#include <type_traits>
#include <vector>

#include "control/comb_filter.hpp"
#include "control/delay_line.hpp"
#include "control/design.hpp"
#include "control/integral_filter.hpp"
#include "control/linear_filter.hpp"
#include "control/plant_model.hpp"
#include "control/saturation.hpp"
#include "control/stability.hpp"
#include "control/stabilizer.hpp"

namespace pdr::control {

class Controller {
 public:
  /// The part of the tuning that may change while running (τ, Q). Trivially copyable so a
  /// retuner can publish it through a mailbox; validated by validate_tuning() off the RT thread.
  struct Tuning {
    bool compensation = true;  ///< y_3 and u_2 active (proposed kinds only)
    double tau_s = 0.0;        ///< τ
    double sigma_s = 0.0;      ///< σ
    double q_a = 0.25;         ///< a
    double q_b = 0.5;          ///< b
  };
  static_assert(std::is_trivially_copyable_v<Tuning>);

  /// Every named arrow of the diagram for one sample (telemetry, CSV).
  struct Signals {
    double r = 0.0, y = 0.0;
    double y_m = 0.0, y_1 = 0.0, e = 0.0, y_3 = 0.0;
    double u_1 = 0.0, u_m = 0.0, q = 0.0, u_2 = 0.0;
    double u_requested = 0.0;  ///< u_1 + u_m + u_2 before limits
    double u = 0.0;            ///< applied command
    bool saturated = false;
    bool input_rejected = false;  ///< r or y was not finite: u held; only the models and e's history advanced

  };
  static_assert(std::is_trivially_copyable_v<Signals>);

  /// The design as built, for reports.
  struct Summary {
    std::string kind;
    std::string model;
    std::string c;          ///< C(s) as designed
    std::string c_rule;     ///< how the pi baseline's gains were obtained
    std::string m;          ///< M(s)'s rational part R(s)
    std::string inverse;    ///< Pm^{-1} F_LP
    double c_kp = 0.0;      ///< C's proportional part (rest at DC), for the report
    double c_ki = 0.0;      ///< C's integral gain
    double tau_s = 0.0, sigma_s = 0.0;
    std::vector<std::string> checks;  ///< stability checks passed
  };

  /// Builds every block, checks nominal internal stability of every loop and sizes every buffer.
  /// Non-RT.
  /// @throws std::invalid_argument naming the parameter and why (including "not internally stable").
  explicit Controller(const Design& design);

  /// One sample: reads r(k), y(k), returns u(k) and every internal signal. A non-finite r or y
  /// is rejected (Signals::input_rejected): u is held and no controller state absorbs it; the
  /// caller decides when a run of rejections becomes a fault. RT-safe: wait-free, no allocation,
  /// deterministic.
  const Signals& step(double r, double y) noexcept;

  /// Zero state (plant at rest). RT-safe: wait-free.
  void reset() noexcept;
  /// One sample in which y is unavailable and the plant is getting `u_applied` from outside (the
  /// daemon's safe valve command while the encoder is stale): the models run on u_applied, e's
  /// history repeats its last value, the U2 path keeps stepping on that history (so the comb stays
  /// in phase; its output is not applied), C and M do not integrate, and Signals::u = u_applied. The
  /// next step() resumes bumplessly: C's integrator is moved so that the first u equals
  /// u_applied, and the rate limit starts from it. RT-safe: wait-free.
  void hold(double u_applied) noexcept;

  /// Checks a tuning against this controller's buffers. Non-RT.
  /// @throws std::invalid_argument naming the parameter.
  void validate_tuning(const Tuning& t) const;
  /// Applies a validated tuning at once, with fresh U2-path state (start-up, tests). RT-safe: wait-free.
  void set_tuning(const Tuning& t) noexcept;
  /// Starts a bumpless switch to a validated tuning (NOTES.md): a shadow branch with the new τ, σ
  /// is warm-started from the stored e history (its comb's w history is rebuilt from the truncated
  /// sum w(j) = Σ_m b^{2m} x(j - mN), kWarmChunk values per sample), pre-rolled for 5 T_F so that
  /// Pm^{-1} F_LP settles, then y_3 and u_2 are cross-faded linearly over fade_s and the shadow
  /// becomes the active branch. Returns false (and changes nothing) while a switch is running.
  /// RT-safe: wait-free (bounded work per sample).
  [[nodiscard]] bool request_tuning(const Tuning& t, double fade_s) noexcept;
  /// True from request_tuning() until the cross-fade has completed. RT-safe: wait-free.
  bool transition_active() const noexcept { return phase_ != Phase::Steady; }
  /// The active tuning (the old one until a switch completes).
  const Tuning& tuning() const noexcept { return branch_[active_].tuning; }
  /// History values the warm start rebuilds per sample (bounds its cost to ~8 interpolated reads each).
  static constexpr int kWarmChunk = 256;
  /// Terms of the truncated comb sum; e's history is sized for them.
  static constexpr int kWarmTerms = 8;
  const Design& design() const noexcept { return design_; }
  const Summary& summary() const noexcept { return summary_; }
  const Signals& signals() const noexcept { return sig_; }

  /// Frequency responses of the blocks as realized (discrete, at e^{jωTs}). Non-RT.
  std::complex<double> c_response(double w) const { return c_.frequency_response(w); }
  std::complex<double> m_response(double w) const;
  std::complex<double> q_response(double w) const { return branch_[active_].q.frequency_response(w); }
  std::complex<double> inverse_response(double w) const { return branch_[active_].inverse.frequency_response(w); }
  std::complex<double> model_response(double w) const { return y_m_.frequency_response(w); }
  std::complex<double> delayed_model_response(double w) const { return y_1_.frequency_response(w); }
  /// e^{-τs} as read (with interpolation), and the U2 path's tap.
  std::complex<double> tau_response(double w) const;
  std::complex<double> u2_tap_response(double w) const;

  /// H(e^{jωTs}) from v to z of Fig. 4 (eq. 33 with the realized blocks; for the baselines the
  /// same small-gain loop of their own structure). Non-RT.
  std::complex<double> uncertainty_loop(double w) const;
  /// The certificate: max |H| over a grid to Nyquist. Non-RT.
  RobustnessCertificate certificate() const;

 private:
  bool uses_model_inverse() const noexcept;
  bool compensating() const noexcept;
  void check_internal_stability();

  /// One U2 path: the taps of e^{-τs}, its comb and its Pm^{-1} F_LP. Two exist, so a retune can
  /// build the new one while the old one runs.
  struct Branch {
    Tuning tuning{};
    double tau_samples = 0.0;
    double tau_u2_samples = 0.0;
    CombFilter q;
    LinearFilter inverse;
  };
  enum class Phase { Steady, Filling, Preroll, Fading };

  void configure(Branch& b, const Tuning& t) noexcept;
  /// One sample of the U2 path(s) after e was pushed: y_3, q, u_2 of the active branch, cross-faded
  /// with the shadow during a switch (which this advances). RT-safe: wait-free.
  void advance_u2(double& y_3, double& q, double& u_2) noexcept;
  bool fill_shadow() noexcept;

  Design design_;
  Summary summary_{};
  Signals sig_{};
  ControllerKind kind_;
  double gamma_s_ = 0.0;
  std::array<Branch, 2> branch_{};
  int active_ = 0;
  Phase phase_ = Phase::Steady;
  long fill_behind_ = 0;      ///< the next w to rebuild is w(k - fill_behind_)
  long preroll_left_ = 0;     ///< samples of pre-roll left
  double fade_alpha_ = 0.0;   ///< 0 = old branch, 1 = new
  double fade_step_ = 0.0;    ///< α increment per sample
  bool with_m_ = false;
  TransferFunction c_tf_;   ///< C(s) as designed (for the pi loop's stability check)
  TransferFunction m_tf_;   ///< M's rational part R(s) as designed (for the M loop's check)

  PlantModel y_m_;       ///< Pm
  PlantModel y_1_;       ///< Pm e^{-Ls}
  DelayLine e_history_;  ///< e, read at τ (and at τ - T_F)
  IntegralFilter c_;     ///< C
  Stabilizer m_;         ///< M
  Saturation sat_;
  bool resume_pending_ = false;  ///< hold() ran: the next step() aligns C's output with the held u
};

}  // namespace pdr::control
