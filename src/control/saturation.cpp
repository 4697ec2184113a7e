#include "control/saturation.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "common/format.hpp"

namespace pdr::control {

Saturation::Saturation(const Params& params) : p_(params) {
  if (std::isnan(p_.u_min) || std::isnan(p_.u_max) || !(p_.u_min < p_.u_max))
    throw std::invalid_argument("Saturation: need u_min < u_max, got [" + format_number(p_.u_min) + ", " +
                                format_number(p_.u_max) + "]");
  if (!(p_.rate_max_per_s > 0.0))
    throw std::invalid_argument("Saturation: rate limit must be > 0, got " + format_number(p_.rate_max_per_s));
  if (!(p_.ts_s > 0.0)) throw std::invalid_argument("Saturation: ts_s must be > 0");
  u_prev_ = std::clamp(0.0, p_.u_min, p_.u_max);
}

}  // namespace pdr::control
