#include "control/discretize.hpp"

#include <unsupported/Eigen/MatrixFunctions>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "common/format.hpp"

namespace pdr::control {

ContinuousStateSpace realize(const TransferFunction& g) {
  if (!g.is_proper()) throw std::invalid_argument("realize: " + g.to_string() + " is improper");
  const Polynomial den = trim(g.den);
  if (den.front() == 0.0) throw std::invalid_argument("realize: zero denominator");
  const int n = degree(den);
  if (n > kMaxOrder)
    throw std::invalid_argument("realize: order " + std::to_string(n) + " of " + g.to_string() +
                                " exceeds " + std::to_string(kMaxOrder));
  // Normalize: s^n + a1 s^{n-1} + ... + an; num padded to n+1 coefficients b0..bn.
  Polynomial a = scale(den, 1.0 / den.front());
  Polynomial b(n + 1, 0.0);
  const Polynomial num = trim(g.num);
  for (std::size_t i = 0; i < num.size(); ++i) b[n + 1 - num.size() + i] = num[i] / den.front();
  ContinuousStateSpace ss;
  ss.a = Eigen::MatrixXd::Zero(n, n);
  ss.b = Eigen::VectorXd::Zero(n);
  ss.c = Eigen::RowVectorXd::Zero(n);
  ss.d = b[0];
  for (int j = 0; j < n; ++j) {
    ss.a(0, j) = -a[j + 1];
    ss.c(j) = b[j + 1] - a[j + 1] * b[0];
  }
  for (int i = 1; i < n; ++i) ss.a(i, i - 1) = 1.0;
  if (n > 0) ss.b(0) = 1.0;
  return ss;
}

namespace {
// [e^{At}, ∫_0^t e^{As} ds B] from one exponential of the augmented matrix [[A, B], [0, 0]] t.
std::pair<Eigen::MatrixXd, Eigen::VectorXd> exp_and_integral(const ContinuousStateSpace& ss, double t) {
  const int n = static_cast<int>(ss.a.rows());
  Eigen::MatrixXd aug = Eigen::MatrixXd::Zero(n + 1, n + 1);
  aug.topLeftCorner(n, n) = ss.a * t;
  aug.topRightCorner(n, 1) = ss.b * t;
  const Eigen::MatrixXd e = aug.exp();
  return {e.topLeftCorner(n, n), e.topRightCorner(n, 1)};
}
}  // namespace

ZohDelayed discretize_zoh(const TransferFunction& g, double dead_time_s, double ts_s) {
  if (!(ts_s > 0.0) || !std::isfinite(ts_s)) throw std::invalid_argument("discretize_zoh: sample time must be > 0");
  if (!(dead_time_s >= 0.0) || !std::isfinite(dead_time_s))
    throw std::invalid_argument("discretize_zoh: dead time must be >= 0");
  if (!g.is_strictly_proper())
    throw std::invalid_argument("discretize_zoh: " + g.to_string() + " must be strictly proper");
  const ContinuousStateSpace ss = realize(g);
  ZohDelayed z;
  double delay_samples = dead_time_s / ts_s;
  // Snap a delay that is a whole number of samples up to rounding.
  const double nearest = std::round(delay_samples);
  if (std::abs(delay_samples - nearest) < 1e-9) delay_samples = nearest;
  // The whole samples are an int: a longer delay would overflow the conversion (undefined behaviour).
  if (!(delay_samples < static_cast<double>(std::numeric_limits<int>::max())))
    throw std::invalid_argument("discretize_zoh: dead time " + format_number(dead_time_s) + " s is " +
                                format_number(delay_samples) + " samples; it must be fewer than " +
                                std::to_string(std::numeric_limits<int>::max()));
  z.d = static_cast<int>(std::floor(delay_samples));
  z.theta_s = (delay_samples - z.d) * ts_s;
  const auto [phi, gamma] = exp_and_integral(ss, ts_s);
  z.phi = phi;
  z.c = ss.c;
  if (z.theta_s == 0.0) {
    z.gamma0 = gamma;
    z.gamma1 = Eigen::VectorXd::Zero(gamma.size());
  } else {
    const auto [phi_rest, gamma_rest] = exp_and_integral(ss, ts_s - z.theta_s);
    const auto [phi_theta, gamma_theta] = exp_and_integral(ss, z.theta_s);
    (void)phi_theta;
    z.gamma0 = gamma_rest;
    z.gamma1 = phi_rest * gamma_theta;
  }
  return z;
}

DiscreteStateSpace discretize_tustin(const TransferFunction& g, double ts_s) {
  if (!(ts_s > 0.0) || !std::isfinite(ts_s)) throw std::invalid_argument("discretize_tustin: sample time must be > 0");
  const ContinuousStateSpace ss = realize(g);
  const int n = static_cast<int>(ss.a.rows());
  DiscreteStateSpace dss;
  dss.d = ss.d;
  if (n == 0) {
    dss.a.resize(0, 0);
    dss.b.resize(0);
    dss.c.resize(0);
    return dss;
  }
  const Eigen::MatrixXd eye = Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd m = (eye - ss.a * (ts_s / 2.0)).inverse();
  dss.a = m * (eye + ss.a * (ts_s / 2.0));
  dss.b = m * ss.b * ts_s;
  dss.c = ss.c * m;
  dss.d = ss.d + (ss.c * m * ss.b)(0) * ts_s / 2.0;
  return dss;
}

std::complex<double> frequency_response(const DiscreteStateSpace& ss, double omega_rad_s, double ts_s) {
  const int n = static_cast<int>(ss.a.rows());
  if (n == 0) return ss.d;
  const std::complex<double> z = std::polar(1.0, omega_rad_s * ts_s);
  const Eigen::MatrixXcd zi_a = z * Eigen::MatrixXcd::Identity(n, n) - ss.a.cast<std::complex<double>>();
  const Eigen::VectorXcd x = zi_a.partialPivLu().solve(ss.b.cast<std::complex<double>>());
  return (ss.c.cast<std::complex<double>>() * x)(0) + ss.d;
}

}  // namespace pdr::control
