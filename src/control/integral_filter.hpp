#pragma once
/// @file
/// IntegralFilter: a controller block with an explicit integrator, G(s) = k_i/s + G_rest(s),
/// so that anti-windup reaches the integrator. C(s) = Pm^{-1}/(λs) (eqs. 9, 11, 13) and the
/// rational part of M(s) (eq. 16) are both of this form.
///
///   integrator, trapezoidal (Tustin):  I(k) = ι(k) + (k_i Ts/2) v(k)
///                                      ι(k+1) = ι(k) + k_i Ts v(k) + (Ts/T_t) Δu(k)   (back-calculation)
///   rest:                              G_rest Tustin-discretized (LinearFilter)
///   output:                            y(k) = I(k) + G_rest(v)(k)
///
/// Anti-windup: Δu = (what the saturation let through) - (what this block asked for), <= 0 when the
/// output hit the upper limit. T_t > 0 selects back-calculation with tracking time T_t;
/// T_t = 0 selects conditional integration (ι holds while Δu != 0 and v pushes further out).

#include <type_traits>

#include "control/linear_filter.hpp"

namespace pdr::control {

class IntegralFilter {
 public:
  struct Params {
    double k_i = 0.0;             ///< integrator gain (residue of G at s = 0), 1/s
    LinearFilter::Params rest{};  ///< G_rest, Tustin
    double tracking_time_s = 0.0; ///< T_t; 0 = conditional integration
    double ts_s = 0.0;            ///< sample time
  };
  static_assert(std::is_trivially_copyable_v<Params>);

  struct State {
    double iota = 0.0;  ///< integrator state ι
  };

  /// Splits G(s) (proper, at most a simple pole at 0) and discretizes it. Non-RT.
  /// @throws std::invalid_argument (see split_integrator(), LinearFilter::tustin()).
  static Params design(const TransferFunction& g, double ts_s, double tracking_time_s);

  IntegralFilter() = default;
  /// @throws std::invalid_argument for non-finite gains, T_t < 0 or ts_s <= 0.
  explicit IntegralFilter(const Params& params);

  /// y(k) for input v(k), state not advanced. RT-safe: wait-free.
  double output(double v) const noexcept { return s_.iota + 0.5 * p_.k_i * p_.ts_s * v + rest_.output(v); }
  /// Advances with v(k) and the anti-windup deficit Δu(k). RT-safe: wait-free.
  void update(double v, double deficit) noexcept {
    rest_.update(v);
    const double d_iota = p_.k_i * p_.ts_s * v;
    if (p_.tracking_time_s > 0.0) {
      s_.iota += d_iota + (p_.ts_s / p_.tracking_time_s) * deficit;
    } else if (!(deficit < 0.0 && d_iota > 0.0) && !(deficit > 0.0 && d_iota < 0.0)) {
      s_.iota += d_iota;
    }
  }
  /// Zero state. RT-safe: wait-free.
  void reset() noexcept {
    s_ = State{};
    rest_.reset();
  }
  const Params& params() const noexcept { return p_; }
  const State& state() const noexcept { return s_; }
  /// Sets the integrator so that the output for a constant input v equals y (bumpless start). Non-RT.
  void preset(double v, double y);
  /// Moves the integrator so that output(v) equals y now, the rest's state untouched (bumpless
  /// resume from a command that was applied from outside). RT-safe: wait-free.
  void align_output(double v, double y) noexcept { s_.iota += y - output(v); }

  /// H(e^{jωTs}) = k_i (Ts/2)(z+1)/(z-1) + H_rest. Non-RT.
  std::complex<double> frequency_response(double omega_rad_s) const;

 private:
  Params p_{};
  State s_{};
  LinearFilter rest_{};
};

}  // namespace pdr::control
