#pragma once
/// @file
/// LinearFilter: a proper rational controller block G(s), Tustin-discretized.
///
///   G(s) = num(s)/den(s)  --Tustin, s = (2/Ts)(z-1)/(z+1)-->  H(z) = Cd (zI - Ad)^{-1} Bd + Dd
///   difference equation:  y(k) = Cd x(k) + Dd u(k);   x(k+1) = Ad x(k) + Bd u(k)
///
/// Used for F_LP(s), the rest of C(s) after its integrator, M(s)'s rational part and
/// Pm^{-1}(s) F_LP(s). Ports: u and y in the units of the signals they connect.

#include <array>
#include <complex>
#include <type_traits>

#include "control/discretize.hpp"

namespace pdr::control {

class LinearFilter {
 public:
  /// Discrete realization; trivially copyable so it can cross threads in a mailbox.
  struct Params {
    int n = 0;                                        ///< state dimension, 0..kMaxOrder
    std::array<double, kMaxOrder * kMaxOrder> a{};    ///< Ad, row-major
    std::array<double, kMaxOrder> b{};                ///< Bd
    std::array<double, kMaxOrder> c{};                ///< Cd
    double d = 0.0;                                   ///< Dd
    double ts_s = 0.0;                                ///< sample time
  };
  static_assert(std::is_trivially_copyable_v<Params>);

  struct State {
    std::array<double, kMaxOrder> x{};
  };

  /// Tustin image of a proper G(s). Non-RT.
  /// @throws std::invalid_argument if G is improper or of order > kMaxOrder, or ts_s <= 0.
  static Params tustin(const TransferFunction& g, double ts_s);

  /// A static gain k (n = 0).
  static Params gain(double k, double ts_s);

  LinearFilter() = default;
  /// @throws std::invalid_argument if params are not finite or n is out of range.
  explicit LinearFilter(const Params& params);

  /// y(k) = Cd x(k) + Dd u(k) without advancing the state. RT-safe: wait-free.
  double output(double u) const noexcept {
    double y = p_.d * u;
    for (int i = 0; i < p_.n; ++i) y += p_.c[i] * s_.x[i];
    return y;
  }
  /// x(k+1) = Ad x(k) + Bd u(k). RT-safe: wait-free.
  void update(double u) noexcept {
    std::array<double, kMaxOrder> next{};
    for (int i = 0; i < p_.n; ++i) {
      double acc = p_.b[i] * u;
      for (int j = 0; j < p_.n; ++j) acc += p_.a[i * kMaxOrder + j] * s_.x[j];
      next[i] = acc;
    }
    s_.x = next;
  }
  /// output() then update(). RT-safe: wait-free.
  double step(double u) noexcept {
    const double y = output(u);
    update(u);
    return y;
  }
  /// Zero state. RT-safe: wait-free.
  void reset() noexcept { s_ = State{}; }
  /// Sets the state to the steady state for a constant input u (x = (I - Ad)^{-1} Bd u). Non-RT.
  void set_steady_state(double u);
  /// Replaces the coefficients at a cycle boundary; the state is kept. RT-safe: wait-free.
  void set_params(const Params& params) noexcept { p_ = params; }
  const Params& params() const noexcept { return p_; }
  const State& state() const noexcept { return s_; }

  /// H(e^{jωTs}) of the realization. Non-RT.
  std::complex<double> frequency_response(double omega_rad_s) const;

 private:
  Params p_{};
  State s_{};
};

}  // namespace pdr::control
