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
/// step() computes the arrows in this order, one named variable each (Signals). The blocks' design
/// (Design → Params, the stability checks, the report strings) is controller_design.hpp; the U2 path
/// with its bumpless switch is u2_path.hpp; robust stability (Fig. 4, eq. 33) is robustness.hpp.
///
/// The baselines: `astrom` sets y_3 = u_2 = 0 (Fig. 1); `smith` is u_1 = C(r - y_m + e), u_m = 0;
/// `pi` is u_1 = C_pi (r - y). With P = Pm e^{-Ls}:
///   Y/R = Pm C e^{-Ls}/(Pm C + 1)                                                        (6)
///   Y/D = [1 - Q F_LP e^{-(τ+L)s} + C Pm (1 - e^{-(τ+L)s})]/(Pm C + 1) · Pm e^{-Ls}/(Pm M e^{-Ls} + 1)  (7, corrected)

#include <complex>
#include <type_traits>

#include "control/controller_design.hpp"
#include "control/delay_line.hpp"
#include "control/design.hpp"
#include "control/integral_filter.hpp"
#include "control/plant_model.hpp"
#include "control/saturation.hpp"
#include "control/stabilizer.hpp"
#include "control/u2_path.hpp"

namespace pdr::control {

class Controller {
 public:
  /// The part of the tuning that may change while running (τ, Q): U2Path::Tuning.
  using Tuning = U2Path::Tuning;
  /// The design as built, for reports.
  using Summary = DesignSummary;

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

  /// Designs every block (design_controller()), checks nominal internal stability of every loop and
  /// sizes every buffer. Non-RT.
  /// @throws std::invalid_argument naming the parameter and why (including "not internally stable").
  explicit Controller(const Design& design);

  /// One sample: reads r(k), y(k), returns u(k) and every internal signal. A non-finite r or y
  /// is rejected (Signals::input_rejected): u is held and no controller state absorbs it; the
  /// caller decides when a run of rejections becomes a fault. RT-safe: wait-free, no allocation,
  /// deterministic.
  const Signals& step(double r, double y) noexcept;

  /// One sample in which y is unavailable and the plant is getting `u_applied` from outside (the
  /// daemon's safe valve command while the encoder is stale): the models run on u_applied, e's
  /// history repeats its last value, the U2 path keeps stepping on that history (so the comb stays
  /// in phase; its output is not applied), C and M do not integrate, and Signals::u = u_applied. The
  /// next step() resumes bumplessly: C's integrator is moved so that the first u equals
  /// u_applied, and the rate limit starts from it. RT-safe: wait-free.
  void hold(double u_applied) noexcept;

  /// Zero state (plant at rest). RT-safe: wait-free.
  void reset() noexcept;

  /// Applies a tuning validated by validate_tuning(design(), t) at once, with fresh U2-path state
  /// (start-up, tests). RT-safe: wait-free.
  void set_tuning(const Tuning& t) noexcept { u2_.set_tuning(t); }
  /// Starts a bumpless switch to a validated tuning (U2Path::request: warm start, pre-roll, a
  /// cross-fade over design().switch_fade_s). Says why when it does not. RT-safe: wait-free.
  [[nodiscard]] U2Path::RequestStatus request_tuning(const Tuning& t) noexcept { return u2_.request(t); }
  /// True from request_tuning() until the cross-fade has completed. RT-safe: wait-free.
  bool transition_active() const noexcept { return u2_.switching(); }
  /// The active tuning (the old one until a switch completes). RT-safe: wait-free.
  const Tuning& tuning() const noexcept { return u2_.tuning(); }
  /// True while the U2 path compensates (a proposed kind with the compensation on). RT-safe.
  bool compensating() const noexcept { return u2_.compensating(); }

  const Design& design() const noexcept { return design_; }
  const Summary& summary() const noexcept { return summary_; }
  const Signals& signals() const noexcept { return sig_; }

  /// Frequency responses of the blocks as realized (discrete, at e^{jωTs}); robustness.hpp
  /// composes them. Non-RT.
  std::complex<double> c_response(double w) const { return c_.frequency_response(w); }
  std::complex<double> m_response(double w) const { return m_.frequency_response(w); }
  std::complex<double> q_response(double w) const { return u2_.q_response(w); }
  std::complex<double> inverse_response(double w) const { return u2_.inverse_response(w); }
  std::complex<double> model_response(double w) const { return y_m_.frequency_response(w); }
  std::complex<double> delayed_model_response(double w) const { return y_1_.frequency_response(w); }
  /// e^{-τs} as read (with interpolation), and the U2 path's comb tap.
  std::complex<double> tau_response(double w) const { return u2_.tau_response(w); }
  std::complex<double> u2_tap_response(double w) const { return u2_.tap_response(w); }

 private:
  Controller(const Design& design, ControllerBlocks&& blocks);
  /// The models take what the plant got minus M's part: y_m, y_1 advance one sample.
  void advance_models(double u_model) noexcept;
  /// e(k) enters e's history and the U2 path steps on it.
  U2Path::Output observe(double e) noexcept;

  Design design_;
  Summary summary_;
  Signals sig_{};
  PlantModel y_m_;       ///< Pm
  PlantModel y_1_;       ///< Pm e^{-Ls}
  DelayLine e_history_;  ///< e, read at τ (and at τ - T_F)
  IntegralFilter c_;     ///< C
  Stabilizer m_;         ///< M
  U2Path u2_;            ///< e^{-τs}, Q, Pm^{-1} F_LP
  Saturation sat_;
  bool resume_pending_ = false;  ///< hold() ran: the next step() aligns C's output with the held u
};

}  // namespace pdr::control
