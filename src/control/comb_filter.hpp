#pragma once
/// @file
/// CombFilter: the modified comb filter Q(s) of eq. (29), realized as ONE IIR comb.
///
///   Q(s) = a(1 - e^{-σs})/(1 + b e^{-σs}) + a(1 + e^{-σs})/(1 - b e^{-σs}),  2a + b = 1   (29)
///        = 2a (1 + b e^{-2σs}) / (1 - b² e^{-2σs})                                       (one delay line)
///   |Q(jω)| = 1 at ω = kπ/σ, and 2a(1-b)/(1+b²) midway (0.2 for a = 0.25, b = 0.5)       (31)
///   σ = (L + τ)/2 puts the peaks on the harmonics that e^{-(L+τ)s} cancels                (32)
///
///   N = 2σ/Ts samples (fractional, linearly interpolated), direct form II:
///     w(k) = x(k) + b² w(k - N)
///     q(k) = 2a (w(k) + b w(k - N))
///
/// Ports: x = Y3 (output units), q = Q Y3 (output units).

#include <complex>
#include <type_traits>

#include "control/delay_line.hpp"

namespace pdr::control {

class CombFilter {
 public:
  struct Params {
    double a = 0.25;         ///< eq. (29) weight; 2a + b = 1
    double b = 0.5;          ///< eq. (29) pole radius, 0 <= b < 1
    double sigma_s = 0.0;    ///< comb delay σ; peaks at kπ/σ rad/s
    double max_sigma_s = 0.0;///< largest σ the history is sized for
    double ts_s = 0.0;       ///< sample time
  };
  static_assert(std::is_trivially_copyable_v<Params>);

  /// @throws std::invalid_argument if 2a + b != 1 (|2a + b - 1| > 1e-9), b outside [0, 1),
  ///         σ < Ts/2, σ > max_sigma_s, or ts_s <= 0.
  static void validate(const Params& p);

  CombFilter() = default;
  /// Sizes the history for max_sigma_s. Non-RT. @throws std::invalid_argument (see validate()).
  explicit CombFilter(const Params& params);

  /// One sample of the difference equation. RT-safe: wait-free.
  double step(double x) noexcept {
    const double w_n = w_.read(n_ - 1.0);  // w(k - N): read before w(k) is pushed
    const double w = x + b2_ * w_n;
    w_.push(w);
    return two_a_ * (w + p_.b * w_n);
  }
  /// Zero history. RT-safe: wait-free.
  void reset() noexcept { w_.reset(); }
  /// Appends w(k) to the history without producing an output: the warm start of a shadow comb,
  /// oldest value first (see U2Path::fill_shadow). RT-safe: wait-free.
  void prime(double w) noexcept { w_.push(w); }
  /// Applies new a, b, σ (already validated against the same max_sigma_s). RT-safe: wait-free.
  void set_params(const Params& params) noexcept;
  const Params& params() const noexcept { return p_; }
  const DelayLine& state() const noexcept { return w_; }

  /// Q(e^{jωTs}) of the realization (with the interpolated delay). Non-RT.
  std::complex<double> frequency_response(double omega_rad_s) const;
  /// The paper's continuous Q(jω), eq. (29). Non-RT.
  static std::complex<double> continuous_response(double a, double b, double sigma_s, double omega_rad_s);

 private:
  Params p_{};
  double n_ = 2.0;
  double b2_ = 0.25;
  double two_a_ = 0.5;
  DelayLine w_{};
};

}  // namespace pdr::control
