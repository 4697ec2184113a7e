#include "control/relay_feedback.hpp"

#include <cmath>
#include <stdexcept>

#include "common/format.hpp"

namespace pdr::control {

void RelayFeedback::validate(const Params& p) {
  const auto fail = [](const std::string& what) { throw std::invalid_argument("relay: " + what); };
  for (double v : {p.u0, p.d_high, p.d_low, p.hysteresis, p.y_ref})
    if (!std::isfinite(v)) fail("every parameter must be finite");
  if (!(p.d_high > 0.0)) fail("d_high must be > 0, got " + format_number(p.d_high));
  if (!(p.d_low > 0.0)) fail("d_low must be > 0, got " + format_number(p.d_low));
  if (!(p.hysteresis >= 0.0)) fail("hysteresis must be >= 0, got " + format_number(p.hysteresis));
}

RelayFeedback::RelayFeedback(const Params& params) : p_(params) { validate(p_); }

double RelayFeedback::step(double y) noexcept {
  const double e = p_.y_ref - y;
  if (!started_) {
    started_ = true;
    high_ = e > 0.0;
  } else if (high_ && e < -p_.hysteresis) {
    high_ = false;
    ++switches_;
  } else if (!high_ && e > p_.hysteresis) {
    high_ = true;
    ++switches_;
  }
  return high_ ? p_.u0 + p_.d_high : p_.u0 - p_.d_low;
}

}  // namespace pdr::control
