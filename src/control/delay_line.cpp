#include "control/delay_line.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "common/format.hpp"

namespace pdr::control {

DelayLine::DelayLine(const Params& params) : params_(params) {
  if (!(params.ts_s > 0.0) || !std::isfinite(params.ts_s)) throw std::invalid_argument("DelayLine: ts_s must be > 0");
  if (!(params.max_delay_s >= 0.0) || !std::isfinite(params.max_delay_s))
    throw std::invalid_argument("DelayLine: max_delay_s must be >= 0 and finite");
  const double needed = std::ceil(params.max_delay_s / params.ts_s) + 3.0;  // n, n+1 and a spare
  if (needed > static_cast<double>(1u << 26))
    throw std::invalid_argument("DelayLine: max_delay_s = " + format_number(params.max_delay_s) + " s at ts_s = " +
                                format_number(params.ts_s) + " s needs more than 2^26 samples");
  std::size_t size = 2;
  while (static_cast<double>(size) < needed) size <<= 1;
  buf_.assign(size, 0.0);
  mask_ = size - 1;
  head_ = 0;
}

void DelayLine::reset() noexcept {
  std::fill(buf_.begin(), buf_.end(), 0.0);
  head_ = 0;
}

std::complex<double> DelayLine::frequency_response(double delay_samples, double omega_rad_s, double ts_s) {
  const double n = std::floor(delay_samples);
  const double alpha = delay_samples - n;
  const double wt = omega_rad_s * ts_s;
  return (1.0 - alpha) * std::polar(1.0, -wt * n) + alpha * std::polar(1.0, -wt * (n + 1.0));
}

}  // namespace pdr::control
