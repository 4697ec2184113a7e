#pragma once
/// @file
/// Tuning helpers (Non-RT): the paper's design rules, from (model, λ, β, φ, f0) to blocks.
///
///   C(s)  = Pm^{-1}(s) / (λ s)                                  (9); FOPDT -> PI (11), IPDT -> P (13)
///   M(s)  = Pm^{-1}(s) / ((1 + βs - e^{-Ls})(φs + 1))           (16)
///   τ     = k/f0 - L, smallest k ∈ ℕ with τ > 0                  (26)
///   σ     = (L + τ)/2                                           (32)
///   Q     from a, b with 2a + b = 1                             (29), (31)
/// Improper inverses get a derivative filter 1/(γs + 1)^r (r = the excess degree).

#include <complex>
#include <string>

#include "control/design.hpp"
#include "control/transfer_function.hpp"

namespace pdr::control {

/// γ for making `g` proper: a tenth of the fastest non-zero zero's time constant of g, at least 2 Ts;
/// `fallback_s` when g has no such zero.
double default_derivative_filter(const TransferFunction& g, double ts_s, double fallback_s);

/// C(s) = Pm^{-1}(s)/(λs), common factors s cancelled, made proper with γ.
/// @throws std::invalid_argument for λ <= 0.
TransferFunction forward_controller(const TransferFunction& pm, double lambda_s, double gamma_s);

/// R(s) = Pm^{-1}(s)/(s(φs + 1)) (M's rational part, after the analytic factoring of
/// 1 + βs - e^{-Ls} = s(β + Z(s))), made proper with γ. @throws std::invalid_argument for φ < 0.
TransferFunction stabilizer_rational(const TransferFunction& pm, double phi_s, double gamma_s);

/// The paper's M(jω) (eq. 16), with the same γ filter as stabilizer_rational().
std::complex<double> stabilizer_response(const TransferFunction& pm, double beta_s, double phi_s,
                                         double dead_time_s, double gamma_s, double omega_rad_s);

/// F_LP(s) Pm^{-1}(s) with F_LP = 1/(T_F s + 1) (T_F = 0: none), made proper with γ.
TransferFunction inverse_path(const TransferFunction& pm, double lowpass_time_constant_s, double gamma_s);

/// PI(D) gains of the `pi` baseline.
struct PiGains {
  double kp = 0.0;
  double ti_s = 0.0;
  double td_s = 0.0;
  std::string rule;  ///< how they were obtained, for the report
};

/// SIMC (Skogestad 2003) PI from the model: FOPDT Kp = T/(K(τc + L)), Ti = min(T, 4(τc + L));
/// IPDT Kp = T/(K(τc + L)), Ti = 4(τc + L); a tf model is first reduced by the half rule.
/// τc defaults to the effective delay θ. @throws std::invalid_argument for a model SIMC cannot reduce.
PiGains simc_pi(const ModelSpec& model, double tau_c_s);

/// C(s) = Kp (1 + 1/(Ti s) + Td s/((Td/10) s + 1)).
TransferFunction pid_transfer_function(const PiGains& g);

/// τ of eq. (26) for a fundamental f0: smallest k ∈ ℕ with τ = k/f0 - L > 0 (a τ below 1e-9/f0,
/// i.e. L a whole number of periods up to rounding, counts as 0).
/// @throws std::invalid_argument for f0 <= 0 or not finite, L < 0 or not finite.
double tau_for_period(double f0_hz, double dead_time_s);

/// σ of eq. (32).
inline double sigma_for(double dead_time_s, double tau_s) { return 0.5 * (dead_time_s + tau_s); }

}  // namespace pdr::control
