#pragma once
/// @file
/// What a controller is built from: the nominal model, the tuning knobs of the paper and the
/// actuator limits. Plain values, validated by Controller's constructor (Non-RT).

#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "control/transfer_function.hpp"

namespace pdr::control {

/// The structures compared in the paper, plus one beyond it.
enum class ControllerKind {
  Pi,          ///< PI(D) on the measured output, SIMC-tuned from the model (baseline)
  Smith,       ///< classic Smith predictor: U = C(R - Ym - (Y - Y1))
  Astrom,      ///< Åström's modified Smith predictor, Fig. 1
  Proposed,    ///< Shen & Li, Fig. 2
  ProposedLag, ///< Fig. 2 with the U2 path's delay shortened by F_LP's time constant (docs/derivation.md 8.4)
};

/// "pi", "smith", "astrom", "proposed", "proposed-lag".
std::string_view to_string(ControllerKind kind);
/// Inverse of to_string(); nullopt for an unknown name.
std::optional<ControllerKind> parse_controller_kind(std::string_view name);
/// The structure has the U2 path of Fig. 2 (e^{-τs}, Q, Pm^{-1} F_LP): the proposed kinds.
constexpr bool has_u2_path(ControllerKind k) noexcept {
  return k == ControllerKind::Proposed || k == ControllerKind::ProposedLag;
}
/// The structure has the disturbance-rejection controller M (eq. 16): astrom and the proposed kinds.
constexpr bool has_stabilizer(ControllerKind k) noexcept { return k == ControllerKind::Astrom || has_u2_path(k); }
/// The structure inverts the model (Pm^{-1} in C, M, U2): every kind but the pi baseline.
constexpr bool inverts_model(ControllerKind k) noexcept { return k != ControllerKind::Pi; }

/// Every kind, in the order of the comparison table.
inline constexpr ControllerKind kAllControllerKinds[] = {ControllerKind::Pi, ControllerKind::Smith,
                                                         ControllerKind::Astrom, ControllerKind::Proposed,
                                                         ControllerKind::ProposedLag};

/// A process model G(s) e^{-Ls}.
struct ModelSpec {
  enum class Kind { Fopdt, Ipdt, Tf };
  Kind kind = Kind::Fopdt;
  double gain = 1.0;             ///< K
  double time_constant_s = 1.0;  ///< T: K/(Ts+1) for FOPDT, K/(Ts) for IPDT
  double dead_time_s = 0.0;      ///< L
  Polynomial num{1.0};           ///< Tf only, descending powers of s
  Polynomial den{1.0, 1.0};      ///< Tf only

  /// The dead-time-free part G(s). @throws std::invalid_argument for invalid numbers.
  TransferFunction rational() const;
  /// "0.3103 e^{-0.8342 s}/(0.8681 s + 1)" style text.
  std::string to_string() const;
};

/// Valve command limits.
struct Limits {
  double u_min = -std::numeric_limits<double>::infinity();
  double u_max = std::numeric_limits<double>::infinity();
  double rate_max_per_s = std::numeric_limits<double>::infinity();
};

/// The `pi` baseline: C(s) = Kp (1 + 1/(Ti s) + Td s/(Td/10 s + 1)). NaN = SIMC from the model.
struct PiSettings {
  double kp = std::numeric_limits<double>::quiet_NaN();
  double ti_s = std::numeric_limits<double>::quiet_NaN();
  double td_s = 0.0;
  double tau_c_s = std::numeric_limits<double>::quiet_NaN();  ///< SIMC closed-loop time constant (NaN = θ)
};

/// Everything a Controller is made from.
struct Design {
  ControllerKind kind = ControllerKind::Proposed;
  double ts_s = 1e-3;                  ///< sample time
  ModelSpec model;                     ///< Pm(s) e^{-Ls}, the controller's nominal model
  double lambda_s = 0.5;               ///< λ: C = Pm^{-1}/(λs), eq. (9)
  double beta_s = 1.0;                 ///< β of M, eq. (14)
  double phi_s = 0.5;                  ///< φ of M, eq. (16)
  double tau_s = 0.0;                  ///< τ, the additional delay e^{-τs}; NaN = auto (found online)
  double sigma_s = std::numeric_limits<double>::quiet_NaN();  ///< σ of Q; NaN = (L + τ)/2, eq. (32)
  double q_a = 0.25;                   ///< a of Q, eq. (29)
  double q_b = 0.5;                    ///< b of Q, eq. (29); 2a + b = 1
  double lowpass_time_constant_s = 0.2;///< T_F of F_LP(s) = 1/(T_F s + 1)
  double derivative_filter_s = std::numeric_limits<double>::quiet_NaN(); ///< γ for improper inverses; NaN = auto
  double max_tau_s = std::numeric_limits<double>::quiet_NaN();  ///< e-history size; NaN = max(2(L+τ), 10 s)
  double switch_fade_s = 2.0;          ///< cross-fade of a bumpless tuning switch (retuner or reload)
  Limits limits;
  PiSettings pi;

  /// σ actually used.
  double sigma_or_default() const {
    return std::isnan(sigma_s) ? (std::isnan(tau_s) ? 0.0 : 0.5 * (model.dead_time_s + tau_s)) : sigma_s;
  }
  /// τ capacity actually used.
  double max_tau_or_default() const;
};

}  // namespace pdr::control
