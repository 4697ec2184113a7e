#include "offline_sim/metrics.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "control/reference_schedule.hpp"

namespace pdr::sim {

std::int64_t MetricsAccumulator::first_sample_at(double t_s, double ts_s) {
  // A window edge given at a sample instant includes that sample, despite rounding in t/Ts: the
  // rule of the reference profile's steps.
  return control::ReferenceSchedule::first_sample_at(t_s, ts_s);
}

MetricsAccumulator::MetricsAccumulator(const Params& params)
    : p_(params),
      min_(std::numeric_limits<double>::infinity()),
      max_(-std::numeric_limits<double>::infinity()) {
  if (!(p_.ts_s > 0.0) || !std::isfinite(p_.ts_s)) throw std::invalid_argument("metrics: ts_s must be > 0");
  if (!(p_.from_s >= 0.0) || !(p_.to_s >= p_.from_s) || !(p_.steady_from_s >= 0.0) || !std::isfinite(p_.to_s) ||
      !std::isfinite(p_.steady_from_s))
    throw std::invalid_argument("metrics: need 0 <= from_s <= to_s and steady_from_s >= 0, all finite");
  k_from_ = first_sample_at(p_.from_s, p_.ts_s);
  k_to_ = first_sample_at(p_.to_s, p_.ts_s);
  k_steady_ = first_sample_at(p_.steady_from_s, p_.ts_s);
}

Metrics MetricsAccumulator::result() const {
  Metrics m;
  m.ise = ise_ * p_.ts_s;
  m.iae = iae_ * p_.ts_s;
  m.itae = itae_ * p_.ts_s;
  m.window_samples = n_window_;
  m.steady_samples = n_steady_;
  if (n_steady_ > 0) {
    const double n = static_cast<double>(n_steady_);
    m.ripple_rms = std::sqrt(sum2_ / n);
    m.ripple_mean = sum_ / n;
    m.ripple_halfpp = 0.5 * (max_ - min_);
  } else {
    m.ripple_rms = m.ripple_halfpp = m.ripple_mean = std::numeric_limits<double>::quiet_NaN();
  }
  return m;
}

}  // namespace pdr::sim
