#include "config/scenario.hpp"

#include <cmath>

namespace pdr::config {

std::size_t Scenario::samples() const {
  return static_cast<std::size_t>(std::llround(duration_s * sample_rate_hz));
}

}  // namespace pdr::config
