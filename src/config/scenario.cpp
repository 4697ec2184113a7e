#include "config/scenario.hpp"

#include <cmath>

namespace pdr::config {

std::size_t Scenario::samples() const {
  return static_cast<std::size_t>(std::llround(duration_s * sample_rate_hz));
}

double Scenario::reference_at(double t_s) const {
  double r = 0.0;
  for (const ReferenceStep& s : reference)
    if (s.at_s <= t_s) r = s.value;
  return r;
}

}  // namespace pdr::config
