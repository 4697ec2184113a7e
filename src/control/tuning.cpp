#include "control/tuning.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "common/format.hpp"

namespace pdr::control {

double default_derivative_filter(const TransferFunction& g, double ts_s, double fallback_s) {
  double fastest = 0.0;
  for (const auto& z : g.zeros())
    if (std::abs(z) > 1e-12) fastest = std::max(fastest, std::abs(z));
  const double gamma = fastest > 0.0 ? 0.1 / fastest : fallback_s;
  return std::max(gamma, 2.0 * ts_s);
}

TransferFunction forward_controller(const TransferFunction& pm, double lambda_s, double gamma_s) {
  if (!(lambda_s > 0.0) || !std::isfinite(lambda_s))
    throw std::invalid_argument("lambda must be > 0, got " + format_number(lambda_s));
  const TransferFunction c = TransferFunction{pm.den, multiply(pm.num, {lambda_s, 0.0})}.cancel_origin();
  return make_proper(c, gamma_s);
}

TransferFunction stabilizer_rational(const TransferFunction& pm, double phi_s, double gamma_s) {
  if (!(phi_s >= 0.0) || !std::isfinite(phi_s))
    throw std::invalid_argument("phi must be >= 0, got " + format_number(phi_s));
  const Polynomial den = multiply(multiply(pm.num, {1.0, 0.0}), {phi_s, 1.0});
  return make_proper(TransferFunction{pm.den, den}.cancel_origin(), gamma_s);
}

std::complex<double> stabilizer_response(const TransferFunction& pm, double beta_s, double phi_s,
                                         double dead_time_s, double gamma_s, double omega_rad_s) {
  const std::complex<double> s(0.0, omega_rad_s);
  const TransferFunction r = stabilizer_rational(pm, phi_s, gamma_s);  // includes 1/s and the γ filter
  // R(s) = Pm^{-1}/(s(φs+1)) F_γ,  M = R s / (1 + βs - e^{-Ls}).
  return r(s) * s / (1.0 + beta_s * s - std::exp(-s * dead_time_s));
}

TransferFunction inverse_path(const TransferFunction& pm, double lowpass_time_constant_s, double gamma_s) {
  if (!(lowpass_time_constant_s >= 0.0) || !std::isfinite(lowpass_time_constant_s))
    throw std::invalid_argument("lowpass time constant must be >= 0");
  const TransferFunction f{pm.den, multiply(pm.num, {lowpass_time_constant_s, 1.0})};
  return make_proper(f.cancel_origin(), gamma_s);
}

PiGains simc_pi(const ModelSpec& model, double tau_c_s) {
  // Reduce to k e^{-θs}/(T s + 1) or k' e^{-θs}/s.
  bool integrating = false;
  double k = 0.0, t1 = 0.0, theta = model.dead_time_s;
  std::string reduced;
  switch (model.kind) {
    case ModelSpec::Kind::Fopdt:
      k = model.gain;
      t1 = model.time_constant_s;
      break;
    case ModelSpec::Kind::Ipdt:
      integrating = true;
      k = model.gain / model.time_constant_s;
      break;
    case ModelSpec::Kind::Tf: {
      const TransferFunction g = model.rational().cancel_origin();
      const int origin = g.poles_at_origin();
      if (origin > 1) throw std::invalid_argument("SIMC: a model with a double integrator needs explicit pi gains");
      std::vector<double> lags;
      for (const auto& p : g.poles()) {
        if (std::abs(p) < 1e-12) continue;
        if (p.real() >= 0.0) throw std::invalid_argument("SIMC: the model has an unstable pole; give explicit pi gains");
        lags.push_back(1.0 / std::abs(p));
      }
      std::sort(lags.rbegin(), lags.rend());
      Polynomial d = trim(g.den);
      if (origin == 1) d.pop_back();
      const Polynomial n = trim(g.num);
      k = n.back() / d.back();
      if (origin == 1) {
        integrating = true;
        for (double l : lags) theta += l;
      } else {
        if (lags.empty()) throw std::invalid_argument("SIMC: the model has no lag");
        t1 = lags[0];
        if (lags.size() > 1) {
          t1 += 0.5 * lags[1];
          theta += 0.5 * lags[1];
        }
        for (std::size_t i = 2; i < lags.size(); ++i) theta += lags[i];
      }
      reduced = " (half rule)";
      break;
    }
  }
  if (!(theta > 0.0)) throw std::invalid_argument("SIMC: the effective delay must be > 0");
  const double tc = std::isnan(tau_c_s) ? theta : tau_c_s;
  if (!(tc > 0.0)) throw std::invalid_argument("SIMC: tau_c must be > 0");
  PiGains g;
  if (integrating) {
    g.kp = 1.0 / (k * (tc + theta));
    g.ti_s = 4.0 * (tc + theta);
  } else {
    g.kp = t1 / (k * (tc + theta));
    g.ti_s = std::min(t1, 4.0 * (tc + theta));
  }
  std::ostringstream os;
  os.precision(4);
  os << "SIMC" << reduced << ", tau_c = " << tc << " s: Kp = " << g.kp << ", Ti = " << g.ti_s << " s";
  g.rule = os.str();
  return g;
}

TransferFunction pid_transfer_function(const PiGains& g) {
  if (!std::isfinite(g.kp) || !(g.ti_s > 0.0) || !(g.td_s >= 0.0))
    throw std::invalid_argument("pi: need finite kp, ti_s > 0 and td_s >= 0");
  // Kp (Ti s + 1)/(Ti s) + Kp Td s/(Td/10 s + 1)
  TransferFunction pi{{g.kp * g.ti_s, g.kp}, {g.ti_s, 0.0}};
  if (g.td_s == 0.0) return pi;
  const double tf = g.td_s / 10.0;
  // common denominator Ti s (tf s + 1)
  const Polynomial num = add(multiply(pi.num, {tf, 1.0}), multiply({g.kp * g.td_s, 0.0}, {g.ti_s, 0.0}));
  return {num, multiply(pi.den, {tf, 1.0})};
}

double tau_for_period(double f0_hz, double dead_time_s) {
  if (!(f0_hz > 0.0) || !std::isfinite(f0_hz)) throw std::invalid_argument("f0 must be > 0");
  if (!(dead_time_s >= 0.0) || !std::isfinite(dead_time_s)) throw std::invalid_argument("L must be >= 0 and finite");
  const double period = 1.0 / f0_hz;
  double k = std::floor(dead_time_s / period) + 1.0;
  double tau = k * period - dead_time_s;
  // L a whole number of periods lands on τ = 0 up to rounding (0.6/0.2 = 2.9999999999999996
  // gives τ = 1e-16 s): that is τ = 0, not > 0, so the next period.
  if (!(tau > 1e-9 * period)) tau = (k + 1.0) * period - dead_time_s;
  return tau;
}

}  // namespace pdr::control
