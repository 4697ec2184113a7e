#pragma once
/// @file
/// Saturation: the valve command's output limits and rate limit.
///
///   window(k) = [max(u_min, u(k-1) - r Ts), min(u_max, u(k-1) + r Ts)]
///   u(k)      = clamp(u_c(k), window(k))
///
/// The output limits are hard: if u(k-1) lies outside them (reset() to such a command) the
/// window collapses onto the nearest limit rather than letting the rate limit hold u outside.
/// A NaN command holds u(k-1) (it never reaches the valve nor the state); reset(NaN) starts
/// from clamp(0, u_min, u_max) as the constructor does.
///
/// Ports: u_c (requested command), u (applied command), both in command units (e.g. % spool).

#include <cmath>
#include <limits>
#include <type_traits>

namespace pdr::control {

class Saturation {
 public:
  struct Params {
    double u_min = -std::numeric_limits<double>::infinity();  ///< lower output limit
    double u_max = std::numeric_limits<double>::infinity();   ///< upper output limit
    double rate_max_per_s = std::numeric_limits<double>::infinity(); ///< |du/dt| limit, > 0
    double ts_s = 0.0;                                         ///< sample time
  };
  static_assert(std::is_trivially_copyable_v<Params>);

  struct Window {
    double lo;
    double hi;
  };

  Saturation() = default;
  /// @throws std::invalid_argument if u_min >= u_max, rate_max_per_s <= 0, limits are NaN, or ts_s <= 0.
  explicit Saturation(const Params& params);

  /// The interval the command may take this sample. RT-safe: wait-free.
  Window window() const noexcept {
    const double lo = max(p_.u_min, u_prev_ - p_.rate_max_per_s * p_.ts_s);
    const double hi = min(p_.u_max, u_prev_ + p_.rate_max_per_s * p_.ts_s);
    return {min(lo, p_.u_max), max(hi, p_.u_min)};  // output limits win over the rate limit
  }
  /// Clamps into window() and remembers the result; a NaN command holds u(k-1). RT-safe: wait-free.
  double apply(double u_c) noexcept {
    const Window w = window();
    if (std::isnan(u_c)) u_c = u_prev_;
    u_prev_ = u_c < w.lo ? w.lo : (u_c > w.hi ? w.hi : u_c);
    return u_prev_;
  }
  /// Last applied command (u(k-1) before apply()). RT-safe: wait-free.
  double last() const noexcept { return u_prev_; }
  /// Sets u(k-1) (bumpless start from a known command). RT-safe: wait-free.
  void reset(double u_prev = 0.0) noexcept {
    u_prev_ = std::isnan(u_prev) ? (p_.u_min > 0.0 ? p_.u_min : (p_.u_max < 0.0 ? p_.u_max : 0.0)) : u_prev;
  }
  const Params& params() const noexcept { return p_; }

 private:
  static double max(double a, double b) noexcept { return a > b ? a : b; }
  static double min(double a, double b) noexcept { return a < b ? a : b; }
  Params p_{};
  double u_prev_ = 0.0;
};

}  // namespace pdr::control
