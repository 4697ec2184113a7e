#include "control/reference_schedule.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "common/format.hpp"

namespace pdr::control {

std::int64_t ReferenceSchedule::first_sample_at(double t_s, double ts_s) noexcept {
  return static_cast<std::int64_t>(std::ceil(t_s / ts_s - 1e-9));
}

ReferenceSchedule::ReferenceSchedule(const Params& params) : p_(params) {
  if (!(p_.ts_s > 0.0) || !std::isfinite(p_.ts_s))
    throw std::invalid_argument("reference: ts_s must be > 0, got " + format_number(p_.ts_s));
  if (p_.steps.empty()) throw std::invalid_argument("reference needs at least one step");
  for (std::size_t i = 0; i < p_.steps.size(); ++i) {
    const Step& s = p_.steps[i];
    if (!std::isfinite(s.at_s) || s.at_s < 0.0 || !std::isfinite(s.value))
      throw std::invalid_argument("reference step " + std::to_string(i) + " (at_s " + format_number(s.at_s) +
                                  ", value " + format_number(s.value) + "): needs a finite at_s >= 0 and a finite value");
    // Its sample index must be an int64 (a step at 1e308 s made first_sample_at's conversion
    // undefined behaviour); 2^62 samples are 146 years at 1 GHz.
    if (!(s.at_s / p_.ts_s < 0x1p62))
      throw std::invalid_argument("reference step " + std::to_string(i) + ": at_s " + format_number(s.at_s) +
                                  " s is beyond any run at Ts = " + format_number(p_.ts_s) + " s");
    if (i > 0 && !(s.at_s > p_.steps[i - 1].at_s))
      throw std::invalid_argument("reference step " + std::to_string(i) + ": at_s must increase, got " +
                                  format_number(s.at_s) + " after " + format_number(p_.steps[i - 1].at_s));
    k_.push_back(first_sample_at(s.at_s, p_.ts_s));
    value_.push_back(s.value);
  }
}

double ReferenceSchedule::value_at(double t_s) const noexcept {
  double r = 0.0;
  for (const Step& s : p_.steps)
    if (s.at_s <= t_s) r = s.value;
  return r;
}

}  // namespace pdr::control
