#include "control/comb_filter.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "common/format.hpp"

namespace pdr::control {

void CombFilter::validate(const Params& p) {
  if (!(p.ts_s > 0.0) || !std::isfinite(p.ts_s)) throw std::invalid_argument("Q: ts_s must be > 0");
  if (!std::isfinite(p.a) || !std::isfinite(p.b) || std::abs(2.0 * p.a + p.b - 1.0) > 1e-9)
    throw std::invalid_argument("Q: 2a + b must equal 1 (eq. 31), got a = " + format_number(p.a) +
                                ", b = " + format_number(p.b));
  if (!(p.b >= 0.0 && p.b < 1.0))
    throw std::invalid_argument("Q: b must be in [0, 1) for a stable comb, got " + format_number(p.b));
  if (!(p.max_sigma_s >= 0.0) || !std::isfinite(p.max_sigma_s))
    throw std::invalid_argument("Q: max_sigma_s must be >= 0 and finite, got " + format_number(p.max_sigma_s));
  if (!(p.sigma_s >= 0.5 * p.ts_s) || !std::isfinite(p.sigma_s))
    throw std::invalid_argument("Q: sigma_s must be >= Ts/2 (the comb needs 2σ >= one sample), got " +
                                format_number(p.sigma_s));
  if (!(p.sigma_s <= p.max_sigma_s))
    throw std::invalid_argument("Q: sigma_s " + format_number(p.sigma_s) + " exceeds the buffer's max_sigma_s " +
                                format_number(p.max_sigma_s) + " s");
}

// Validated before the history is sized, so that errors name Q's parameters, not DelayLine's.
CombFilter::CombFilter(const Params& params)
    : w_((validate(params), DelayLine::Params{2.0 * params.max_sigma_s, params.ts_s})) {
  set_params(params);
}

void CombFilter::set_params(const Params& params) noexcept {
  p_ = params;
  n_ = 2.0 * p_.sigma_s / p_.ts_s;
  b2_ = p_.b * p_.b;
  two_a_ = 2.0 * p_.a;
}

std::complex<double> CombFilter::frequency_response(double omega_rad_s) const {
  const std::complex<double> zn = DelayLine::frequency_response(n_, omega_rad_s, p_.ts_s);
  return two_a_ * (1.0 + p_.b * zn) / (1.0 - b2_ * zn);
}

std::complex<double> CombFilter::continuous_response(double a, double b, double sigma_s, double omega_rad_s) {
  const std::complex<double> e = std::polar(1.0, -omega_rad_s * sigma_s);
  return a * (1.0 - e) / (1.0 + b * e) + a * (1.0 + e) / (1.0 - b * e);
}

}  // namespace pdr::control
