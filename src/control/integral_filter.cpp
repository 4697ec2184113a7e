#include "control/integral_filter.hpp"

#include <cmath>
#include <stdexcept>

namespace pdr::control {

IntegralFilter::Params IntegralFilter::design(const TransferFunction& g, double ts_s, double tracking_time_s) {
  const IntegratorSplit split = split_integrator(g);
  Params p;
  p.k_i = split.k_i;
  p.rest = LinearFilter::tustin(split.rest, ts_s);
  p.tracking_time_s = tracking_time_s;
  p.ts_s = ts_s;
  return p;
}

IntegralFilter::IntegralFilter(const Params& params) : p_(params), rest_(params.rest) {
  if (!std::isfinite(p_.k_i)) throw std::invalid_argument("IntegralFilter: k_i must be finite");
  if (!(p_.tracking_time_s >= 0.0) || !std::isfinite(p_.tracking_time_s))
    throw std::invalid_argument("IntegralFilter: tracking time must be >= 0");
  if (!(p_.ts_s > 0.0)) throw std::invalid_argument("IntegralFilter: sample time must be > 0");
}

void IntegralFilter::preset(double v, double y) {
  rest_.set_steady_state(v);
  s_.iota = y - 0.5 * p_.k_i * p_.ts_s * v - rest_.output(v);
}

std::complex<double> IntegralFilter::frequency_response(double omega_rad_s) const {
  const std::complex<double> z = std::polar(1.0, omega_rad_s * p_.ts_s);
  const std::complex<double> rest = rest_.frequency_response(omega_rad_s);
  if (p_.k_i == 0.0) return rest;  // else 0 · (z+1)/(z-1) is NaN at z = 1
  return p_.k_i * (p_.ts_s / 2.0) * (z + 1.0) / (z - 1.0) + rest;
}

}  // namespace pdr::control
