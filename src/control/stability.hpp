#pragma once
/// @file
/// Stability checks (Non-RT): nominal internal stability of every loop of a design, and the
/// robust-stability certificate of eq. (33).

#include <complex>
#include <functional>
#include <string>
#include <vector>

#include "control/transfer_function.hpp"

namespace pdr::control {

/// Number of zeros in Re s > 0 of the retarded quasi-polynomial f(s) = p(s) + q(s) e^{-Ls}
/// (deg p > deg q), by the argument principle along s = jω:
///   N = deg p / 2 - Δ_{ω: 0 -> ∞} arg f(jω) / π.
/// @throws std::invalid_argument if deg p <= deg q, L < 0, or f has a zero on (or numerically
///         at) the imaginary axis, so that no count can be given.
int count_rhp_zeros(const Polynomial& p, const Polynomial& q, double dead_time_s);

/// Result of the small-gain test of Fig. 4 / eq. (33): P = P0 (1 + Δ) stays stable for every
/// stable Δ with |Δ(jω)| < 1/|H(jω)|.
struct RobustnessCertificate {
  double max_abs_h = 0.0;            ///< max over the grid of |H(jω)|
  double omega_at_max_rad_s = 0.0;   ///< where it is reached
  double admissible_delta = 0.0;     ///< 1 / max |H|: a uniform bound on |Δ| that is certified
  std::size_t grid_points = 0;
};

/// Maximizes |h(ω)| up to `omega_max_rad_s` (Nyquist): a scan with 8 points per oscillation
/// period `ripple_rad_s` in ω (2π/(L+τ) for delayed loops; log-spaced below 1 rad/s), then a
/// golden-section refinement of every local maximum within 80 % of the largest.
RobustnessCertificate certify(const std::function<std::complex<double>(double)>& h, double ripple_rad_s,
                              double omega_max_rad_s);

}  // namespace pdr::control
