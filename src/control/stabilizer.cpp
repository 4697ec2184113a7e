#include "control/stabilizer.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "common/format.hpp"

namespace pdr::control {

namespace {
// Checked before the w history is sized from L, so that errors name these parameters.
const Stabilizer::Params& checked(const Stabilizer::Params& p) {
  if (!(p.ts_s > 0.0)) throw std::invalid_argument("M: ts_s must be > 0");
  if (!(p.beta_s > 0.5 * p.ts_s) || !std::isfinite(p.beta_s))
    throw std::invalid_argument("M: beta must be > Ts/2 = " + format_number(0.5 * p.ts_s) + " s, got " +
                                format_number(p.beta_s));
  if (!(p.dead_time_s >= 2.0 * p.ts_s) || !std::isfinite(p.dead_time_s))
    throw std::invalid_argument("M: the model dead time must be >= 2 samples (" + format_number(2.0 * p.ts_s) +
                                " s), got " + format_number(p.dead_time_s));
  return p;
}
}  // namespace

Stabilizer::Stabilizer(const Params& params)
    : p_(checked(params)), w_(DelayLine::Params{params.dead_time_s + 2.0 * params.ts_s, params.ts_s}), r_(params.r) {
  double samples = p_.dead_time_s / p_.ts_s;
  if (std::abs(samples - std::round(samples)) < 1e-9) samples = std::round(samples);
  n_ = static_cast<std::size_t>(std::floor(samples));
  const double f = samples - static_cast<double>(n_);
  c_n_ = 0.5 + f - 0.5 * f * f;
  c_n1_ = 0.5 * f * f;
}

void Stabilizer::reset() noexcept {
  s_ = State{};
  w_now_ = 0.0;
  w_.reset();
  r_.reset();
}

std::complex<double> Stabilizer::frequency_response(double omega_rad_s) const {
  const std::complex<double> z1 = std::polar(1.0, -omega_rad_s * p_.ts_s);  // z^{-1}
  // Z_d / Ts = 1/2 + Σ_{i=1}^{n-1} z^{-i} + c_n z^{-n} + c_{n+1} z^{-n-1}, the sum in closed form.
  const auto n = static_cast<double>(n_);
  const std::complex<double> zn = std::polar(1.0, -omega_rad_s * p_.ts_s * n);  // z^{-n}
  const std::complex<double> interior =
      std::abs(1.0 - z1) < 1e-15 ? std::complex<double>(n - 1.0) : (z1 - zn) / (1.0 - z1);
  const std::complex<double> zd = 0.5 + interior + c_n_ * zn + c_n1_ * zn * z1;
  return r_.frequency_response(omega_rad_s) / (p_.beta_s + p_.ts_s * zd);
}

}  // namespace pdr::control
