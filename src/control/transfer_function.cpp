#include "control/transfer_function.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace pdr::control {

std::complex<double> evaluate(const Polynomial& p, std::complex<double> s) {
  std::complex<double> acc = 0.0;
  for (double a : p) acc = acc * s + a;
  return acc;
}

Polynomial multiply(const Polynomial& p, const Polynomial& q) {
  if (p.empty() || q.empty()) return {0.0};
  Polynomial r(p.size() + q.size() - 1, 0.0);
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = 0; j < q.size(); ++j) r[i + j] += p[i] * q[j];
  return r;
}

Polynomial add(const Polynomial& p, const Polynomial& q) {
  const std::size_t n = std::max(p.size(), q.size());
  Polynomial r(n, 0.0);
  for (std::size_t i = 0; i < p.size(); ++i) r[n - p.size() + i] += p[i];
  for (std::size_t i = 0; i < q.size(); ++i) r[n - q.size() + i] += q[i];
  return r;
}

Polynomial scale(const Polynomial& p, double k) {
  Polynomial r = p;
  for (double& a : r) a *= k;
  return r;
}

Polynomial trim(const Polynomial& p) {
  auto first = std::find_if(p.begin(), p.end(), [](double a) { return a != 0.0; });
  if (first == p.end()) return {0.0};
  return Polynomial(first, p.end());
}

int degree(const Polynomial& p) { return static_cast<int>(trim(p).size()) - 1; }

std::vector<std::complex<double>> roots(const Polynomial& p) {
  const Polynomial t = trim(p);
  const int n = static_cast<int>(t.size()) - 1;
  std::vector<std::complex<double>> r;
  if (n <= 0) return r;
  // Roots at the origin are exact (trailing zeros); the companion matrix finds the rest.
  int zeros_at_origin = 0;
  while (zeros_at_origin < n && t[t.size() - 1 - zeros_at_origin] == 0.0) ++zeros_at_origin;
  r.assign(zeros_at_origin, 0.0);
  const int m = n - zeros_at_origin;
  if (m == 0) return r;
  Eigen::MatrixXd companion = Eigen::MatrixXd::Zero(m, m);
  for (int j = 0; j < m; ++j) companion(0, j) = -t[j + 1] / t[0];
  for (int i = 1; i < m; ++i) companion(i, i - 1) = 1.0;
  Eigen::EigenSolver<Eigen::MatrixXd> solver(companion, false);
  for (int i = 0; i < m; ++i) r.push_back(solver.eigenvalues()(i));
  return r;
}

Polynomial lag_power(double gamma_s, int n) {
  Polynomial r{1.0};
  for (int i = 0; i < n; ++i) r = multiply(r, {gamma_s, 1.0});
  return r;
}

std::string to_string(const Polynomial& p) {
  const Polynomial t = trim(p);
  std::ostringstream os;
  os.precision(6);
  const int n = static_cast<int>(t.size()) - 1;
  bool first = true;
  for (int i = 0; i <= n; ++i) {
    const double a = t[i];
    const int power = n - i;
    if (a == 0.0 && !(n == 0)) continue;
    if (!first) os << (a < 0 ? " - " : " + ");
    else if (a < 0) os << "-";
    os << std::abs(a);
    if (power >= 1) os << " s";
    if (power >= 2) os << "^" << power;
    first = false;
  }
  return os.str();
}

namespace {
int trailing_zeros(const Polynomial& p) {
  const Polynomial t = trim(p);
  int k = 0;
  while (k + 1 < static_cast<int>(t.size()) && t[t.size() - 1 - k] == 0.0) ++k;
  return k;
}
Polynomial drop_trailing(const Polynomial& p, int k) {
  const Polynomial t = trim(p);
  return Polynomial(t.begin(), t.end() - k);
}
}  // namespace

TransferFunction TransferFunction::cancel_origin() const {
  const int k = std::min(trailing_zeros(num), trailing_zeros(den));
  return {drop_trailing(num, k), drop_trailing(den, k)};
}

int TransferFunction::poles_at_origin() const {
  const TransferFunction c = cancel_origin();
  return trailing_zeros(c.den);
}

std::string TransferFunction::to_string() const {
  std::string out = "(";
  out.append(pdr::control::to_string(num)).append(") / (").append(pdr::control::to_string(den)).append(")");
  return out;
}

TransferFunction operator*(const TransferFunction& g, const TransferFunction& h) {
  return {multiply(g.num, h.num), multiply(g.den, h.den)};
}

IntegratorSplit split_integrator(const TransferFunction& g) {
  const TransferFunction c = g.cancel_origin();
  if (!c.is_proper()) throw std::invalid_argument("split_integrator: " + c.to_string() + " is improper");
  const int k = c.poles_at_origin();
  if (k == 0) return {0.0, {trim(c.num), trim(c.den)}};
  if (k > 1)
    throw std::invalid_argument("split_integrator: " + c.to_string() + " has " + std::to_string(k) +
                                " poles at s = 0; at most one is supported");
  // G = n / (s d'), r0 = n(0)/d'(0), G - r0/s = ((n - r0 d') / s) / d'.
  const Polynomial d1 = drop_trailing(c.den, 1);
  const Polynomial n = trim(c.num);
  const double r0 = n.back() / d1.back();
  Polynomial rest_num = add(n, scale(d1, -r0));
  rest_num.back() = 0.0;  // exactly zero by construction
  rest_num = trim(rest_num);
  if (rest_num.size() > 1) rest_num.pop_back();
  else rest_num = {0.0};
  return {r0, {rest_num, d1}};
}

TransferFunction make_proper(const TransferFunction& g, double gamma_s) {
  const int excess = -g.relative_degree();
  if (excess <= 0) return g;
  if (!(gamma_s > 0.0))
    throw std::invalid_argument("make_proper: " + g.to_string() +
                                " is improper and needs a derivative filter time constant > 0");
  return {g.num, multiply(g.den, lag_power(gamma_s, excess))};
}

}  // namespace pdr::control
