#include "control/reference_profile.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "common/format.hpp"

namespace pdr::control {

void ReferenceProfile::validate(const Params& p) {
  if (!(p.ts_s > 0.0) || !std::isfinite(p.ts_s))
    throw std::invalid_argument("reference profile: ts_s must be a finite number > 0, got " + format_number(p.ts_s));
  if (!(p.rate_limit_per_s > 0.0))
    throw std::invalid_argument("reference profile: rate limit must be > 0 (or inf: none), got " +
                                format_number(p.rate_limit_per_s));
  if (!(p.accel_limit_per_s2 > 0.0))
    throw std::invalid_argument("reference profile: acceleration limit must be > 0 (or inf: none), got " +
                                format_number(p.accel_limit_per_s2));
}

ReferenceProfile::ReferenceProfile(const Params& params) : p_(params) { validate(p_); }

double ReferenceProfile::step(double target) noexcept {
  const double h = p_.ts_s;
  const double d = target - r_;
  if (unlimited()) {
    v_ = d / h;
    r_ = target;
    return r_;
  }
  if (d == 0.0 && v_ == 0.0) return r_;  // at rest on the target
  const double vmax = p_.rate_limit_per_s;
  const double a = p_.accel_limit_per_s2;
  double v = 0.0;
  if (std::isinf(a)) {
    v = std::copysign(std::min(vmax, std::abs(d) / h), d);
  } else {
    // The largest speed from which braking at a_max stops on the target (the file comment).
    const double ah = a * h;
    const double u = std::abs(d) / (ah * h);
    double m = std::floor((std::sqrt(1.0 + 8.0 * u) - 1.0) / 2.0);
    if ((m + 1.0) * (m + 2.0) / 2.0 <= u) m += 1.0;  // the square root's rounding, either way
    if (m * (m + 1.0) / 2.0 > u) m -= 1.0;
    const double f = (u - m * (m + 1.0) / 2.0) / (m + 1.0);
    const double w_cap = ah * (m + f);
    v = std::clamp(std::copysign(std::min(vmax, w_cap), d), v_ - ah, v_ + ah);
  }
  const double r = r_ + v * h;
  // Landing: the last step of a braking ends on the target up to rounding.
  const bool passed = (target - r) * d <= 0.0;
  r_ = passed && std::abs(target - r) <= 1e-12 * std::max(1.0, std::abs(target)) ? target : r;
  v_ = v;
  return r_;
}

}  // namespace pdr::control
