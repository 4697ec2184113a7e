#pragma once
/// @file
/// Robust stability of a built Controller (Non-RT): the small-gain loop of Fig. 4 with the blocks
/// as realized (discrete, at e^{jωTs}: the interpolated delays, the real Q, F_LP and φ), and its
/// certificate.
///
/// P = P0 (1 + Δ): with K the controller from y to u, the loop seen by Δ is H = -P0 K/(1 + P0 K), so
///   proposed   H = -P0 (F + M)/(1 + P0 M),  F = (e^{-τs} C + e^{-(τ-lead)s} Q Pm^{-1} F_LP)/(1 + C Pm)   (33)
///   astrom     H = -P0 M/(1 + P0 M)        (also proposed with the compensation off)
///   smith      H = -P0 C/(1 + C Pm)
///   pi         H = -P0 C/(1 + P0 C)
/// and P stays stable for every stable Δ with |Δ(jω)| < 1/|H(jω)|. The paper's closed-form bound
/// (38) is not a safe certificate (the implemented (a) exceeds it by ≈ 5 %): max |H| is evaluated
/// on a grid instead (certify(), stability.hpp).

#include <complex>

#include "control/controller.hpp"
#include "control/stability.hpp"

namespace pdr::control {

/// H(e^{jωTs}) from v to z of Fig. 4 for `controller`'s structure and active tuning. Non-RT.
std::complex<double> uncertainty_loop(const Controller& controller, double omega_rad_s);

/// max |H| over a grid to Nyquist and the admissible uniform |Δ| = 1/max |H|. Non-RT.
RobustnessCertificate certificate(const Controller& controller);

}  // namespace pdr::control
