#pragma once
/// @file
/// PlantModel: Pm(s) e^{-Ls} (internal model of Figs. 1–2, and the simulated true plant P(s)).
///
///   G(s) = num(s)/den(s) strictly proper, L = d Ts + θ, 0 <= θ < Ts
///   ZOH + modified z-transform (exact at the samples for a piecewise-constant input):
///     x(k+1) = Φ x(k) + Γ0 u(k-d) + Γ1 u(k-d-1)
///     y(k)   = C x(k)                                  (no feedthrough: no algebraic loop)
///   Φ = e^{A Ts}, Γ0 = ∫_0^{Ts-θ} e^{As} ds B, Γ1 = e^{A(Ts-θ)} ∫_0^θ e^{As} ds B.
///
/// Ports: u (valve command, % or model units), y (model output, e.g. rad/s).

#include <array>
#include <complex>
#include <type_traits>

#include "control/delay_line.hpp"
#include "control/discretize.hpp"

namespace pdr::control {

class PlantModel {
 public:
  struct Params {
    int n = 0;                                      ///< state dimension, 1..kMaxOrder
    std::array<double, kMaxOrder * kMaxOrder> phi{}; ///< Φ, row-major
    std::array<double, kMaxOrder> gamma0{};         ///< Γ0
    std::array<double, kMaxOrder> gamma1{};         ///< Γ1
    std::array<double, kMaxOrder> c{};              ///< C
    int d = 0;                                      ///< whole samples of dead time
    double theta_s = 0.0;                           ///< fractional dead time θ
    double ts_s = 0.0;                              ///< sample time
  };
  static_assert(std::is_trivially_copyable_v<Params>);

  struct State {
    std::array<double, kMaxOrder> x{};
  };

  /// ZOH image of G(s) e^{-L s}. Non-RT.
  /// @throws std::invalid_argument (see discretize_zoh()).
  static Params zoh(const TransferFunction& g, double dead_time_s, double ts_s);

  PlantModel() = default;
  /// Allocates the input history for d + 2 samples. Non-RT.
  /// @throws std::invalid_argument for inconsistent params.
  explicit PlantModel(const Params& params);

  /// y(k) = C x(k). RT-safe: wait-free.
  double output() const noexcept {
    double y = 0.0;
    for (int i = 0; i < p_.n; ++i) y += p_.c[i] * s_.x[i];
    return y;
  }
  /// Applies u(k) and advances to k+1. RT-safe: wait-free.
  void update(double u) noexcept {
    u_.push(u);
    const double u_d = u_.tap(static_cast<std::size_t>(p_.d));
    const double u_d1 = u_.tap(static_cast<std::size_t>(p_.d) + 1);
    std::array<double, kMaxOrder> next{};
    for (int i = 0; i < p_.n; ++i) {
      double acc = p_.gamma0[i] * u_d + p_.gamma1[i] * u_d1;
      for (int j = 0; j < p_.n; ++j) acc += p_.phi[i * kMaxOrder + j] * s_.x[j];
      next[i] = acc;
    }
    s_.x = next;
  }
  /// Zero state and input history. RT-safe: wait-free.
  void reset() noexcept {
    s_ = State{};
    u_.reset();
  }
  const Params& params() const noexcept { return p_; }
  const State& state() const noexcept { return s_; }

  /// H(e^{jωTs}) = C (zI - Φ)^{-1} (Γ0 + Γ1 z^{-1}) z^{-d}. Non-RT.
  std::complex<double> frequency_response(double omega_rad_s) const;

 private:
  Params p_{};
  State s_{};
  DelayLine u_{};
};

}  // namespace pdr::control
