#include "control/plant_model.hpp"

#include <cmath>
#include <stdexcept>

namespace pdr::control {

PlantModel::Params PlantModel::zoh(const TransferFunction& g, double dead_time_s, double ts_s) {
  const ZohDelayed z = discretize_zoh(g, dead_time_s, ts_s);
  Params p;
  p.n = static_cast<int>(z.phi.rows());
  p.d = z.d;
  p.theta_s = z.theta_s;
  p.ts_s = ts_s;
  for (int i = 0; i < p.n; ++i) {
    p.gamma0[i] = z.gamma0(i);
    p.gamma1[i] = z.gamma1(i);
    p.c[i] = z.c(i);
    for (int j = 0; j < p.n; ++j) p.phi[i * kMaxOrder + j] = z.phi(i, j);
  }
  return p;
}

namespace {
// Checked before the input history is sized from d, so that errors name these parameters.
const PlantModel::Params& checked(const PlantModel::Params& p) {
  if (p.n < 1 || p.n > kMaxOrder) throw std::invalid_argument("PlantModel: state dimension out of range");
  if (!(p.ts_s > 0.0)) throw std::invalid_argument("PlantModel: sample time must be > 0");
  if (p.d < 0 || !(p.theta_s >= 0.0) || !(p.theta_s < p.ts_s))
    throw std::invalid_argument("PlantModel: dead time split d, theta out of range");
  bool finite = true;
  for (double v : p.phi) finite = finite && std::isfinite(v);
  for (double v : p.gamma0) finite = finite && std::isfinite(v);
  for (double v : p.gamma1) finite = finite && std::isfinite(v);
  for (double v : p.c) finite = finite && std::isfinite(v);
  if (!finite) throw std::invalid_argument("PlantModel: coefficients must be finite");
  return p;
}
}  // namespace

PlantModel::PlantModel(const Params& params)
    : p_(checked(params)), u_(DelayLine::Params{(params.d + 1.0) * params.ts_s, params.ts_s}) {}

std::complex<double> PlantModel::frequency_response(double omega_rad_s) const {
  const std::complex<double> z = std::polar(1.0, omega_rad_s * p_.ts_s);
  Eigen::MatrixXcd m(p_.n, p_.n);
  Eigen::VectorXcd g(p_.n);
  Eigen::RowVectorXcd c(p_.n);
  for (int i = 0; i < p_.n; ++i) {
    g(i) = p_.gamma0[i] + p_.gamma1[i] / z;
    c(i) = p_.c[i];
    for (int j = 0; j < p_.n; ++j) m(i, j) = (i == j ? z : 0.0) - p_.phi[i * kMaxOrder + j];
  }
  const Eigen::VectorXcd x = m.partialPivLu().solve(g);
  return (c * x)(0) * std::pow(z, -p_.d);
}

}  // namespace pdr::control
