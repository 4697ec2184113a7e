#include "control/linear_filter.hpp"

#include <cmath>
#include <stdexcept>

namespace pdr::control {

LinearFilter::Params LinearFilter::tustin(const TransferFunction& g, double ts_s) {
  const DiscreteStateSpace ss = discretize_tustin(g, ts_s);
  Params p;
  p.n = static_cast<int>(ss.a.rows());
  p.ts_s = ts_s;
  p.d = ss.d;
  for (int i = 0; i < p.n; ++i) {
    p.b[i] = ss.b(i);
    p.c[i] = ss.c(i);
    for (int j = 0; j < p.n; ++j) p.a[i * kMaxOrder + j] = ss.a(i, j);
  }
  return p;
}

LinearFilter::Params LinearFilter::gain(double k, double ts_s) {
  Params p;
  p.d = k;
  p.ts_s = ts_s;
  return p;
}

LinearFilter::LinearFilter(const Params& params) : p_(params) {
  if (p_.n < 0 || p_.n > kMaxOrder) throw std::invalid_argument("LinearFilter: state dimension out of range");
  if (!(p_.ts_s > 0.0)) throw std::invalid_argument("LinearFilter: sample time must be > 0");
  bool finite = std::isfinite(p_.d);
  for (double v : p_.a) finite = finite && std::isfinite(v);
  for (double v : p_.b) finite = finite && std::isfinite(v);
  for (double v : p_.c) finite = finite && std::isfinite(v);
  if (!finite) throw std::invalid_argument("LinearFilter: coefficients must be finite");
}

void LinearFilter::set_steady_state(double u) {
  if (p_.n == 0) return;
  Eigen::MatrixXd a(p_.n, p_.n);
  Eigen::VectorXd b(p_.n);
  for (int i = 0; i < p_.n; ++i) {
    b(i) = p_.b[i];
    for (int j = 0; j < p_.n; ++j) a(i, j) = p_.a[i * kMaxOrder + j];
  }
  const Eigen::VectorXd x = (Eigen::MatrixXd::Identity(p_.n, p_.n) - a).partialPivLu().solve(b * u);
  for (int i = 0; i < p_.n; ++i) s_.x[i] = x(i);
}

std::complex<double> LinearFilter::frequency_response(double omega_rad_s) const {
  DiscreteStateSpace ss;
  ss.a.resize(p_.n, p_.n);
  ss.b.resize(p_.n);
  ss.c.resize(p_.n);
  ss.d = p_.d;
  for (int i = 0; i < p_.n; ++i) {
    ss.b(i) = p_.b[i];
    ss.c(i) = p_.c[i];
    for (int j = 0; j < p_.n; ++j) ss.a(i, j) = p_.a[i * kMaxOrder + j];
  }
  return pdr::control::frequency_response(ss, omega_rad_s, p_.ts_s);
}

}  // namespace pdr::control
