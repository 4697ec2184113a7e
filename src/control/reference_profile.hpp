#pragma once
/// @file
/// ReferenceProfile: the set-point r of the diagram as the axis may follow it — a rate and an
/// acceleration limit on the target r* that a source gives (the config's schedule, the cell PLC's
/// set-point PDO, an operator over the control socket). One block for the daemon's loop and the
/// simulator, so that pdr-sim predicts the r(k) that pdrd applies.
///
///   |ṙ| <= v_max,  |r̈| <= a_max,  r → r* in the least time, without overshoot when it starts at rest
///
/// Discretization (time-optimal on the sample grid, h = Ts, speed v(k) = (r(k) - r(k-1))/h):
///   from speed w the shortest stop brakes by a_max h per sample, covering B(w) = h Σ_{j>=1} max(0, w - j a_max h);
///   so the largest admissible speed towards r* at distance d is the w with w h + B(w) = |d|:
///     u = |d| / (a_max h²),  m = ⌊(√(1 + 8u) - 1)/2⌋,  f = (u - m(m+1)/2)/(m+1),  w_cap = a_max h (m + f)
///   v(k) = clamp(sign(d) min(v_max, w_cap), v(k-1) - a_max h, v(k-1) + a_max h),  r(k) = r(k-1) + v(k) h
/// Following w_cap lands on r* exactly (the last speeds are a_max h f, then 0). Without an
/// acceleration limit v(k) = sign(d) min(v_max, |d|/h); without either limit r(k) = r*(k) (the
/// paper's step references). A target that moves closer than the braking distance of the current
/// speed is overshot — at a_max, never with a jump.
///
/// Bumpless starts: reset(y) puts r at the measured speed at rest (the loop does it at start, at an
/// operator enable and after a recovery), so control never starts with a step of r - y.
///
/// Ports: r* (plant-output units, rad/s for the manipulator) → r (same units).

#include <cmath>
#include <limits>
#include <type_traits>

namespace pdr::control {

class ReferenceProfile {
 public:
  struct Params {
    double rate_limit_per_s = std::numeric_limits<double>::infinity();    ///< v_max, units/s; inf: none
    double accel_limit_per_s2 = std::numeric_limits<double>::infinity();  ///< a_max, units/s²; inf: none
    double ts_s = 1e-3;                                                   ///< sample time h
  };
  static_assert(std::is_trivially_copyable_v<Params>);

  /// @throws std::invalid_argument for a limit that is not > 0 (inf is allowed: no limit) or a
  ///         ts_s that is not a finite number > 0.
  static void validate(const Params& p);

  ReferenceProfile() = default;
  /// Non-RT. @throws std::invalid_argument (see validate()).
  explicit ReferenceProfile(const Params& params);

  /// One sample towards the target (finite; the sources check theirs). RT-safe: wait-free.
  double step(double target) noexcept;
  /// r = r0 at rest: the bumpless start. RT-safe: wait-free.
  void reset(double r0) noexcept {
    r_ = r0;
    v_ = 0.0;
  }
  /// r(k) and v(k) of the last step (or the reset). RT-safe: wait-free.
  double value() const noexcept { return r_; }
  double rate() const noexcept { return v_; }
  /// True when r follows the target without a limit (both limits inf). RT-safe: wait-free.
  bool unlimited() const noexcept { return std::isinf(p_.rate_limit_per_s) && std::isinf(p_.accel_limit_per_s2); }
  const Params& params() const noexcept { return p_; }

 private:
  Params p_{};
  double r_ = 0.0;
  double v_ = 0.0;
};

}  // namespace pdr::control
