#pragma once
/// @file
/// Exact discretizations used at design time (Non-RT):
///  - ZOH with a fractional input delay (modified z-transform) for the plant and internal models;
///  - Tustin (bilinear) for the controller blocks C(s), M(s)'s rational part and Pm^{-1} F_LP.

#include <Eigen/Dense>

#include "control/transfer_function.hpp"

namespace pdr::control {

/// Largest state dimension of any discretized block (fixed so that blocks never allocate).
inline constexpr int kMaxOrder = 6;

/// SISO continuous state space x' = A x + B u, y = C x + D u (controllable canonical form).
struct ContinuousStateSpace {
  Eigen::MatrixXd a;
  Eigen::VectorXd b;
  Eigen::RowVectorXd c;
  double d = 0.0;
};

/// Controllable canonical realization of a proper G(s).
/// @throws std::invalid_argument if G is improper, its order exceeds kMaxOrder or den's leading
///         coefficient is zero.
ContinuousStateSpace realize(const TransferFunction& g);

/// ZOH discretization of x' = A x + B u(t - L) at step h, with L = d h + θ, 0 <= θ < h:
///   x(k+1) = Φ x(k) + Γ0 u(k-d) + Γ1 u(k-d-1),
///   Φ = e^{Ah}, Γ0 = ∫_0^{h-θ} e^{As} ds B, Γ1 = e^{A(h-θ)} ∫_0^θ e^{As} ds B.
/// Exact at the sampling instants for a piecewise-constant input (Åström & Wittenmark §2.3).
struct ZohDelayed {
  Eigen::MatrixXd phi;
  Eigen::VectorXd gamma0;
  Eigen::VectorXd gamma1;
  Eigen::RowVectorXd c;
  int d = 0;            ///< whole samples of delay
  double theta_s = 0.0; ///< fractional remainder θ
};

/// @throws std::invalid_argument for h <= 0, L < 0, or a G that is not strictly proper.
ZohDelayed discretize_zoh(const TransferFunction& g, double dead_time_s, double ts_s);

/// Tustin discretization of a proper G(s) (s = (2/h)(z-1)/(z+1)):
///   Ad = (I - Ah/2)^{-1}(I + Ah/2), Bd = (I - Ah/2)^{-1} B h, Cd = C (I - Ah/2)^{-1},
///   Dd = D + C (I - Ah/2)^{-1} B h/2.
struct DiscreteStateSpace {
  Eigen::MatrixXd a;
  Eigen::VectorXd b;
  Eigen::RowVectorXd c;
  double d = 0.0;
};

/// @throws std::invalid_argument like realize(), or for h <= 0.
DiscreteStateSpace discretize_tustin(const TransferFunction& g, double ts_s);

/// H(z) = Cd (zI - Ad)^{-1} Bd + Dd at z = e^{jωh}.
std::complex<double> frequency_response(const DiscreteStateSpace& ss, double omega_rad_s, double ts_s);

}  // namespace pdr::control
