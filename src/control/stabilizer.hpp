#pragma once
/// @file
/// Stabilizer: the disturbance-rejection controller M(s) of Figs. 1–2 (eqs. 14, 16).
///
///   M(s) = Pm^{-1}(s) / ((1 + βs - e^{-Ls})(φs + 1))                                  (16)
///
/// 1 + βs - e^{-Ls} has a root at s = 0. Realizing it as a recursion gives an exact pole at z = 1
/// that Pm^{-1}'s s (integrating Pm) would have to cancel: an unstable pole–zero cancellation.
/// So it is factored analytically, 1 + βs - e^{-Ls} = s (β + Z(s)), Z(s) = (1 - e^{-Ls})/s
/// (the integral over the last L seconds), and the 1/s goes into the rational part:
///
///   M(s) = R(s) · 1/(β + Z(s)),   R(s) = Pm^{-1}(s) / (s (φs + 1))  (made proper if needed)
///
/// Discretization, L = (n + f) Ts, trapezoidal rule on Z (Z_d(1) = L exactly):
///   Z_d(z) = Ts Σ_i c_i z^{-i},  c_0 = 1/2, c_1..c_{n-1} = 1, c_n = 1/2 + f - f²/2, c_{n+1} = f²/2
///   w(k)   = (v(k) - Ts Σ_{i>=1} c_i w(k-i)) / (β + Ts/2)          (v = e, the observer error)
///   u_M(k) = R(w)(k)                                                (IntegralFilter, Tustin)
/// β + Z_d(z) has all its zeros inside the unit circle for β > Ts/2 (diagonal dominance of
/// (1 - z^{-1})(β + Z_d)), so the recursion is stable; the interior sum Σ_{1..n-1} w is a running
/// sum rebuilt exactly every n-1 samples (no drift over months of operation).
///
/// Ports: v = e (output units), u_M (command units).

#include <complex>
#include <cstddef>
#include <type_traits>

#include "control/delay_line.hpp"
#include "control/integral_filter.hpp"

namespace pdr::control {

class Stabilizer {
 public:
  struct Params {
    double beta_s = 1.0;           ///< β of eq. (14)
    double dead_time_s = 0.0;      ///< model dead time L
    IntegralFilter::Params r{};    ///< R(s) = Pm^{-1}/(s(φs+1)), discretized
    double ts_s = 0.0;             ///< sample time
  };
  static_assert(std::is_trivially_copyable_v<Params>);

  struct State {
    double interior_sum = 0.0;  ///< Σ_{i=1}^{n-1} w(k-i)
    double shadow_sum = 0.0;    ///< the same sum being rebuilt from scratch
    std::size_t shadow_count = 0;
    double w = 0.0;             ///< last w(k)
  };

  /// @throws std::invalid_argument if β <= Ts/2, L < 2 Ts, or the parts are invalid.
  explicit Stabilizer(const Params& params);
  Stabilizer() = default;

  /// u_M(k) for v(k), state not advanced. RT-safe: wait-free.
  double output(double v) noexcept {
    w_now_ = compute_w(v);
    return r_.output(w_now_);
  }
  /// Advances with the input given to output() and the anti-windup deficit. RT-safe: wait-free.
  void update(double deficit) noexcept {
    r_.update(w_now_, deficit);
    const double w_out = n_ >= 2 ? w_.tap(n_ - 2) : 0.0;  // w(k-n+1) leaves the interior
    s_.interior_sum += w_now_ - w_out;
    if (n_ >= 2) {
      s_.shadow_sum += w_now_;
      if (++s_.shadow_count == n_ - 1) {
        s_.interior_sum = s_.shadow_sum;
        s_.shadow_sum = 0.0;
        s_.shadow_count = 0;
      }
    } else {
      s_.interior_sum = 0.0;
    }
    s_.w = w_now_;
    w_.push(w_now_);
  }
  /// Zero state. RT-safe: wait-free.
  void reset() noexcept;
  const Params& params() const noexcept { return p_; }
  const State& state() const noexcept { return s_; }

  /// M(e^{jωTs}) of the realization. Non-RT.
  std::complex<double> frequency_response(double omega_rad_s) const;

 private:
  double compute_w(double v) const noexcept {
    const double past = s_.interior_sum + c_n_ * w_.tap(n_ - 1) + c_n1_ * w_.tap(n_);
    return (v - p_.ts_s * past) / (p_.beta_s + 0.5 * p_.ts_s);
  }
  Params p_{};
  State s_{};
  std::size_t n_ = 2;
  double c_n_ = 0.5;
  double c_n1_ = 0.0;
  double w_now_ = 0.0;
  DelayLine w_{};
  IntegralFilter r_{};
};

}  // namespace pdr::control
