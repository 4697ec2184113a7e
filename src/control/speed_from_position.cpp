#include "control/speed_from_position.hpp"

#include <algorithm>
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
  if (p.field_bits != 8 && p.field_bits != 16 && p.field_bits != 32)
    fail("the position field must be 8, 16 or 32 bits, got " + std::to_string(p.field_bits));
  const std::uint64_t span = std::uint64_t{1} << p.field_bits;
  if (p.range_counts < 2 || p.range_counts > std::min(kMaxRange, span))
    fail("total measuring range must be 2..2^" + std::to_string(p.field_bits) + " counts (the field), got " +
         std::to_string(p.range_counts));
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
  field_mask_ = (std::uint64_t{1} << p_.field_bits) - 1;
  warmup_ = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::ceil(p_.filter_time_constant_s / p_.ts_s - 1e-9)));
}

std::int64_t SpeedFromPosition::difference(std::int64_t position) const noexcept {
  // Both positions are residues in [0, 2^b) with b <= 32, and R <= 2^b: the difference and its
  // residue fit an int64 exactly.
  const auto r = static_cast<std::int64_t>(p_.range_counts);
  std::int64_t d = (position - last_position_) % r;
  if (d >= r / 2 + r % 2) d -= r;
  else if (d < -(r / 2)) d += r;
  return d;
}

void SpeedFromPosition::restart(std::int64_t position, std::uint64_t sample, bool warm_up) noexcept {
  started_ = true;
  last_position_ = position;
  last_sample_ = sample;
  if (warm_up) {
    filtered_ = false;
    warm_counts_ = 0;
    warm_start_ = sample;
  }
}

SpeedFromPosition::Result SpeedFromPosition::step(std::int64_t position_counts, std::uint64_t sample) noexcept {
  // The field's unsigned value: CiA 406 counts 0..R−1, whatever signedness the field was read with.
  const auto p = static_cast<std::int64_t>(static_cast<std::uint64_t>(position_counts) & field_mask_);
  const std::uint64_t n = sample - last_sample_;
  if (!started_ || sample <= last_sample_ || n > p_.max_gap_samples) {
    restart(p, sample, true);
    return {Status::Started, 0.0};
  }
  const std::int64_t d = difference(p);
  const double dt = static_cast<double>(n) * p_.ts_s;
  const double v = static_cast<double>(d) * rad_per_count_ / dt;
  if (!(std::abs(v) <= p_.max_speed_rad_s)) {
    restart(p, sample, !filtered_);  // past the warm-up the filter keeps its speed
    return {Status::Implausible, v};
  }
  last_position_ = p;
  last_sample_ = sample;
  if (!filtered_) {
    warm_counts_ += d;
    const std::uint64_t w = sample - warm_start_;
    if (w < warmup_) return {Status::Started, 0.0};
    y_ = static_cast<double>(warm_counts_) * rad_per_count_ / (static_cast<double>(w) * p_.ts_s);
    filtered_ = true;
    return {Status::Speed, y_};
  }
  if (p_.filter_time_constant_s == 0.0) {
    y_ = v;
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
