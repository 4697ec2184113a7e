#include "plant/disturbance.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <stdexcept>
#include <string>

#include "common/format.hpp"

namespace pdr::plant {

namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("disturbance: " + what);
}

// First sample k with k Ts >= t (a step given at a sample instant lands on that sample).
std::int64_t first_sample_at(double t_s, double ts_s) {
  return static_cast<std::int64_t>(std::ceil(t_s / ts_s - 1e-9));
}

}  // namespace

Disturbance::Disturbance(const Params& params) : p_(params) {
  const double ts = p_.ts_s;
  require(ts > 0.0 && std::isfinite(ts), "ts_s must be > 0, got " + format_number(ts));
  const double nyquist = 0.5 / ts;
  for (std::size_t i = 0; i < p_.harmonics.size(); ++i) {
    const Harmonic& h = p_.harmonics[i];
    const std::string name = "harmonics[" + std::to_string(i) + "].";
    require(h.amplitude >= 0.0 && std::isfinite(h.amplitude),
            name + "amplitude must be finite and >= 0, got " + format_number(h.amplitude));
    require(h.frequency_hz > 0.0 && h.frequency_hz < nyquist,
            name + "frequency_hz must be in (0, " + format_number(nyquist) + "), got " +
                format_number(h.frequency_hz));
    require(std::isfinite(h.phase_rad), name + "phase_rad must be finite");
    require(std::isfinite(h.from_s) && h.from_s >= 0.0 && !(h.to_s <= h.from_s),
            name + "needs 0 <= from_s < to_s, got [" + format_number(h.from_s) + ", " + format_number(h.to_s) + ")");
  }
  for (std::size_t i = 0; i < p_.steps.size(); ++i) {
    const Step& s = p_.steps[i];
    require(std::isfinite(s.at_s) && s.at_s >= 0.0 && s.at_s / ts < 9e18,
            "steps[" + std::to_string(i) + "].at_s must be finite and >= 0");
    require(std::isfinite(s.value), "steps[" + std::to_string(i) + "].value must be finite");
  }
  require(p_.noise.rms >= 0.0 && std::isfinite(p_.noise.rms),
          "noise.rms must be finite and >= 0, got " + format_number(p_.noise.rms));
  require(p_.noise.bandwidth_hz > 0.0 && std::isfinite(p_.noise.bandwidth_hz),
          "noise.bandwidth_hz must be > 0, got " + format_number(p_.noise.bandwidth_hz));

  const std::size_t n = p_.harmonics.size();
  z_re_.assign(n, 0.0);
  z_im_.assign(n, 0.0);
  rot_re_.resize(n);
  rot_im_.resize(n);
  from_k_.resize(n);
  to_k_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double w = 2.0 * std::numbers::pi * p_.harmonics[i].frequency_hz * ts;
    rot_re_[i] = std::cos(w);
    rot_im_[i] = std::sin(w);
    from_k_[i] = first_sample_at(p_.harmonics[i].from_s, ts);
    to_k_[i] = std::isfinite(p_.harmonics[i].to_s) && p_.harmonics[i].to_s / ts < 9e18
                   ? first_sample_at(p_.harmonics[i].to_s, ts)
                   : std::numeric_limits<std::int64_t>::max();
  }

  std::vector<std::size_t> order(p_.steps.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return p_.steps[a].at_s < p_.steps[b].at_s; });
  for (std::size_t i : order) {
    step_k_.push_back(first_sample_at(p_.steps[i].at_s, ts));
    step_value_.push_back(p_.steps[i].value);
  }

  a_ = std::exp(-2.0 * std::numbers::pi * p_.noise.bandwidth_hz * ts);
  c_ = std::sqrt(1.0 - a_ * a_) * p_.noise.rms;
  reset();
}

void Disturbance::reset() noexcept {
  k_ = 0;
  next_reseed_ = 0;
  next_step_ = 0;
  step_sum_ = 0.0;
  rng_.seed(p_.noise.seed);
  has_spare_ = false;
  spare_ = 0.0;
  x_ = p_.noise.rms > 0.0 ? p_.noise.rms * normal() : 0.0;
  parts_ = Parts{};
  reseed();
}

// Exact phase from the integer sample count: θ_i(k) = 2π frac(f_i Ts k) + φ_i.
void Disturbance::reseed() noexcept {
  const double k = static_cast<double>(k_);
  for (std::size_t i = 0; i < z_re_.size(); ++i) {
    const Harmonic& h = p_.harmonics[i];
    const double cycles = h.frequency_hz * p_.ts_s * k;
    const double theta = 2.0 * std::numbers::pi * (cycles - std::floor(cycles)) + h.phase_rad;
    z_re_[i] = h.amplitude * std::cos(theta);
    z_im_[i] = h.amplitude * std::sin(theta);
  }
  next_reseed_ = k_ + kReseedSamples;
}

// Box–Muller on two uniforms of 53 bits; the second normal of each pair is kept for the next call.
double Disturbance::normal() noexcept {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  constexpr double kTwoPow53 = 0x1.0p-53;
  const double u1 = static_cast<double>((rng_() >> 11) + 1) * kTwoPow53;  // (0, 1]: log is finite
  const double u2 = static_cast<double>(rng_() >> 11) * kTwoPow53;        // [0, 1)
  const double radius = std::sqrt(-2.0 * std::log(u1));
  const double angle = 2.0 * std::numbers::pi * u2;
  spare_ = radius * std::sin(angle);
  has_spare_ = true;
  return radius * std::cos(angle);
}

double Disturbance::step() noexcept {
  if (k_ == next_reseed_) reseed();
  double periodic = 0.0;
  for (std::size_t i = 0; i < z_re_.size(); ++i) {
    if (k_ >= from_k_[i] && k_ < to_k_[i]) periodic += z_im_[i];
    const double re = z_re_[i] * rot_re_[i] - z_im_[i] * rot_im_[i];
    const double im = z_re_[i] * rot_im_[i] + z_im_[i] * rot_re_[i];
    z_re_[i] = re;
    z_im_[i] = im;
  }
  while (next_step_ < step_k_.size() && step_k_[next_step_] <= k_) step_sum_ += step_value_[next_step_++];
  const double noise = x_;
  if (c_ != 0.0) x_ = a_ * x_ + c_ * normal();
  parts_ = Parts{periodic, step_sum_, noise};
  ++k_;
  return periodic + step_sum_ + noise;
}

double Disturbance::periodic_reference(const Params& params, double t_s) {
  double d = 0.0;
  for (const Harmonic& h : params.harmonics)
    if (t_s >= h.from_s && t_s < h.to_s)
      d += h.amplitude * std::sin(2.0 * std::numbers::pi * h.frequency_hz * t_s + h.phase_rad);
  return d;
}

}  // namespace pdr::plant
