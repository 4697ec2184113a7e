#pragma once
/// @file
/// The design of a Controller (Non-RT, may throw): from a `Design` (model, λ, β, φ, τ, Q, F_LP,
/// limits) to every block's validated Params, the checks that every loop of the diagram is
/// internally stable, and the report strings. The Controller (controller.hpp) only composes what
/// this produces; validate_tuning() checks a tuning against a design without any controller.
///
///   C(s)  = Pm^{-1}(s)/(λs), made proper with γ              (9); FOPDT → PI (11), IPDT → P (13)
///           pi: Kp (1 + 1/(Ti s) + Td s/(Td/10 s + 1)), SIMC gains unless given
///   M(s)  = R(s)/(β + Z(s)),  R = Pm^{-1}/(s(φs + 1))         (16), factored (stabilizer.hpp)
///   U2    = Pm^{-1}(s) F_LP(s),  F_LP = 1/(T_F s + 1)         (u2_path.hpp)
///   Pm, Pm e^{-Ls}: exact ZOH + modified z-transform          (plant_model.hpp)
///
/// The loops checked (with P = Pm e^{-Ls}, e depends on d only, so y_3 closes no new loop):
///   C loop     1 + C Pm: the discrete closed-loop spectral radius < 1 (not pi);
///   pi loop    1 + C Pm e^{-Ls}: no zero in Re s > 0 (argument principle, count_rhp_zeros);
///   M loop     1 + M Pm e^{-Ls}: no zero in Re s > 0 (argument principle);
///   and the stability of C's and R's rest, of Q (b < 1) and of Pm^{-1} F_LP.

#include <string>
#include <vector>

#include "control/design.hpp"
#include "control/integral_filter.hpp"
#include "control/plant_model.hpp"
#include "control/saturation.hpp"
#include "control/stabilizer.hpp"
#include "control/transfer_function.hpp"
#include "control/u2_path.hpp"

namespace pdr::control {

/// The design as built, for reports and the daemon's start-up log.
struct DesignSummary {
  std::string kind;
  std::string model;
  std::string c;          ///< C(s) as designed
  std::string c_rule;     ///< how the pi baseline's gains were obtained
  std::string m;          ///< M(s)'s rational part R(s)
  std::string inverse;    ///< Pm^{-1} F_LP
  double c_kp = 0.0;      ///< C's proportional part (rest at DC), for the report
  double c_ki = 0.0;      ///< C's integral gain
  std::vector<std::string> checks;  ///< stability checks passed
};

/// Every block of the diagram, designed, discretized and checked.
struct ControllerBlocks {
  PlantModel::Params model{};          ///< y_m = Pm (u - u_m)
  PlantModel::Params delayed_model{};  ///< y_1 = Pm e^{-Ls} (u - u_m)
  DelayLine::Params e_history{};       ///< e, read at τ (and by the U2 path's taps and warm start)
  IntegralFilter::Params c{};          ///< C
  Stabilizer::Params m{};              ///< M (a zero R when the structure has no M)
  U2Path::Params u2{};                 ///< e^{-τs}, Q, Pm^{-1} F_LP and the switch
  Saturation::Params limits{};         ///< output and rate limits
  U2Path::Tuning tuning{};             ///< the tuning to start with (compensation off with τ auto)
  TransferFunction c_tf;               ///< C(s) as designed (continuous)
  TransferFunction r_tf;               ///< M's rational part R(s) as designed (continuous)
  DesignSummary summary;
};

/// Designs and checks every block. Non-RT.
/// @throws std::invalid_argument naming the parameter and why, including "not internally stable: …".
ControllerBlocks design_controller(const Design& design);

/// Checks a tuning against a design: τ within the e history (max_tau_s), σ = (L + τ)/2 (eq. 32),
/// a valid Q (2a + b = 1, 0 <= b < 1), proposed-lag's τ >= T_F. A tuning with the compensation off
/// is always valid. Non-RT (the supervisor, before it publishes a tuning).
/// @throws std::invalid_argument naming the parameter.
void validate_tuning(const Design& design, const U2Path::Tuning& tuning);

/// The largest σ the combs are sized for: (L + max τ)/2 plus one sample.
double max_sigma_s(const Design& design);

}  // namespace pdr::control
