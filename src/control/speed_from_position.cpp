#include "control/speed_from_position.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "common/format.hpp"

namespace pdr::control {

namespace {
constexpr std::uint64_t kMaxRange = std::uint64_t{1} << 32;  // 0x6002 is UNSIGNED32; a 32-bit field wraps here
}

void SpeedFromPosition::validate(const Params& p) {
  const auto fail = [](const std::string& what) { throw std::invalid_argument("speed from position: " + what); };
  if (p.resolution == 0) fail("resolution (counts per revolution) must be >= 1");
  if (p.range_counts < 2 || p.range_counts > kMaxRange)
    fail("total measuring range must be 2..2^32 counts, got " + std::to_string(p.range_counts));
  if (!(p.ts_s > 0.0) || !std::isfinite(p.ts_s)) fail("ts_s must be a finite number > 0, got " + format_number(p.ts_s));
  if (!(p.filter_time_constant_s >= 0.0) || !std::isfinite(p.filter_time_constant_s))
    fail("filter time constant must be a finite number >= 0, got " + format_number(p.filter_time_constant_s));
  if (!(p.max_speed_rad_s > 0.0) || !std::isfinite(p.max_speed_rad_s))
    fail("max speed must be a finite number > 0, got " + format_number(p.max_speed_rad_s));
  if (p.max_gap_samples == 0) fail("max gap must be >= 1 sample");
  // The largest plausible difference must stay below half the range, or a wrap could pass for it.
  const double counts = p.max_speed_rad_s * p.max_gap_samples * p.ts_s * p.resolution / (2.0 * std::numbers::pi);
  if (counts >= 0.5 * static_cast<double>(p.range_counts))
    fail("max speed " + format_number(p.max_speed_rad_s) + " rad/s over " + std::to_string(p.max_gap_samples) +
         " samples is " + format_number(counts) + " counts, not below half the range (" +
         std::to_string(p.range_counts / 2) + "): the counter's wrap would be ambiguous");
}

SpeedFromPosition::SpeedFromPosition(const Params& params)
    : p_(params), rad_per_count_(2.0 * std::numbers::pi / params.resolution) {
  validate(p_);
}

SpeedFromPosition::Result SpeedFromPosition::step(std::int64_t position_counts, std::uint64_t sample) noexcept {
  const std::uint64_t n = sample - last_sample_;
  if (!started_ || sample <= last_sample_ || n > p_.max_gap_samples) {
    started_ = true;
    filtered_ = false;
    last_position_ = position_counts;
    last_sample_ = sample;
    return {Status::Started, 0.0};
  }
  // Δp mod R in [−R/2, R/2); R <= 2^32 and both positions are fields of at most 32 bits, so the
  // difference and its residue fit an int64 exactly.
  const auto r = static_cast<std::int64_t>(p_.range_counts);
  std::int64_t d = (position_counts - last_position_) % r;
  if (d >= r / 2 + r % 2) d -= r;
  else if (d < -(r / 2)) d += r;
  const double dt = static_cast<double>(n) * p_.ts_s;
  const double v = static_cast<double>(d) * rad_per_count_ / dt;
  last_position_ = position_counts;
  last_sample_ = sample;
  if (!(std::abs(v) <= p_.max_speed_rad_s)) {
    filtered_ = false;
    return {Status::Implausible, v};
  }
  if (!filtered_ || p_.filter_time_constant_s == 0.0) {
    y_ = v;
    filtered_ = true;
  } else {
    const double alpha = std::exp(-dt / p_.filter_time_constant_s);
    y_ = alpha * y_ + (1.0 - alpha) * v;
  }
  return {Status::Speed, y_};
}

double SpeedFromPosition::lag_s() const {
  if (p_.filter_time_constant_s == 0.0) return 0.5 * p_.ts_s;
  const double alpha = std::exp(-p_.ts_s / p_.filter_time_constant_s);
  return 0.5 * p_.ts_s + alpha * p_.ts_s / (1.0 - alpha);
}

double SpeedFromPosition::quantization_noise_rad_s() const {
  const double alpha = p_.filter_time_constant_s == 0.0 ? 0.0 : std::exp(-p_.ts_s / p_.filter_time_constant_s);
  return rad_per_count_ / std::sqrt(12.0) * (1.0 - alpha) / p_.ts_s * std::sqrt(2.0 / (1.0 + alpha));
}

std::complex<double> SpeedFromPosition::frequency_response(double omega_rad_s) const {
  using namespace std::complex_literals;
  const double h = p_.ts_s;
  const double x = 0.5 * omega_rad_s * h;
  const std::complex<double> z_inv = std::exp(-2i * x);
  const double alpha = p_.filter_time_constant_s == 0.0 ? 0.0 : std::exp(-h / p_.filter_time_constant_s);
  // (1 − z⁻¹)/(jωTs) = e^{−jx} sin(x)/x, x = ωTs/2: written so, it keeps its precision as ω → 0.
  const std::complex<double> difference = std::exp(-1i * x) * (x == 0.0 ? 1.0 : std::sin(x) / x);
  return difference * (1.0 - alpha) / (1.0 - alpha * z_inv);
}

}  // namespace pdr::control
