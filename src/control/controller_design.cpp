#include "control/controller_design.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "common/format.hpp"
#include "control/comb_filter.hpp"
#include "control/linear_filter.hpp"
#include "control/stability.hpp"
#include "control/tuning.hpp"

namespace pdr::control {

namespace {

const auto num = format_number;

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}

double spectral_radius(const Eigen::MatrixXd& a) {
  if (a.rows() == 0) return 0.0;
  return Eigen::EigenSolver<Eigen::MatrixXd>(a, false).eigenvalues().cwiseAbs().maxCoeff();
}

Eigen::MatrixXd matrix_of(const LinearFilter::Params& p) {
  Eigen::MatrixXd a(p.n, p.n);
  for (int i = 0; i < p.n; ++i)
    for (int j = 0; j < p.n; ++j) a(i, j) = p.a[i * kMaxOrder + j];
  return a;
}

// Closed loop of C_d (integrator + Tustin rest) around the undelayed ZOH model Pm_d, v = -y_m.
double c_loop_spectral_radius(const IntegralFilter::Params& c, const PlantModel::Params& pm) {
  const int nr = c.rest.n, nm = pm.n, ni = c.k_i != 0.0 ? 1 : 0;
  const int nc = ni + nr, n = nc + nm;
  Eigen::MatrixXd ac = Eigen::MatrixXd::Zero(nc, nc);
  Eigen::VectorXd bc = Eigen::VectorXd::Zero(nc);
  Eigen::RowVectorXd cc = Eigen::RowVectorXd::Zero(nc);
  double dc = c.rest.d + 0.5 * c.k_i * c.ts_s;
  if (ni) {
    ac(0, 0) = 1.0;
    bc(0) = c.k_i * c.ts_s;
    cc(0) = 1.0;
  }
  for (int i = 0; i < nr; ++i) {
    bc(ni + i) = c.rest.b[i];
    cc(ni + i) = c.rest.c[i];
    for (int j = 0; j < nr; ++j) ac(ni + i, ni + j) = c.rest.a[i * kMaxOrder + j];
  }
  Eigen::MatrixXd phi(nm, nm);
  Eigen::VectorXd gamma(nm);
  Eigen::RowVectorXd cm(nm);
  for (int i = 0; i < nm; ++i) {
    gamma(i) = pm.gamma0[i] + pm.gamma1[i];  // no delay in this model
    cm(i) = pm.c[i];
    for (int j = 0; j < nm; ++j) phi(i, j) = pm.phi[i * kMaxOrder + j];
  }
  Eigen::MatrixXd a(n, n);
  a.topLeftCorner(nm, nm) = phi - gamma * dc * cm;
  a.topRightCorner(nm, nc) = gamma * cc;
  a.bottomLeftCorner(nc, nm) = -bc * cm;
  a.bottomRightCorner(nc, nc) = ac;
  return spectral_radius(a);
}

// Pm^{-1} appears in C, M and the U2 path: it must be stable, so Pm may have no zero in the closed
// right half-plane, no unstable pole, and at most one integrator (which C and M cancel analytically).
void check_model(const Design& d, const TransferFunction& pm) {
  if (!inverts_model(d.kind)) return;
  for (const auto& z : pm.zeros())
    require(z.real() < 0.0, "not internally stable: the model has a zero at s = " + num(z.real()) +
                                (z.imag() != 0.0 ? " + " + num(z.imag()) + "j" : "") +
                                " in the closed right half-plane, so Pm^{-1} in C, M and the U2 path "
                                "would be unstable (use kind: pi)");
  int origin = 0;
  for (const auto& p : pm.poles()) {
    if (std::abs(p) < 1e-12) {
      ++origin;
      continue;
    }
    require(p.real() < 0.0, "not internally stable: the model has an unstable pole at s = " + num(p.real()) +
                                "; a Smith-predictor internal model would diverge");
  }
  require(origin <= 1, "not internally stable: the model has " + std::to_string(origin) +
                           " poles at s = 0; at most one (an integrator) is supported");
  require(!(d.kind == ControllerKind::Smith && origin == 1),
          "not internally stable: the classic Smith predictor with an integrating model lets the internal "
          "model ramp under a load disturbance (use kind: astrom or proposed)");
}

void check_knobs(const Design& d) {
  const double ts = d.ts_s, l = d.model.dead_time_s;
  if (has_stabilizer(d.kind)) {
    require(l >= 2.0 * ts, "model dead time " + num(l) + " s is shorter than 2 samples (" + num(2.0 * ts) +
                               " s); M(s) of eq. (16) needs it");
    require(d.beta_s > 0.5 * ts && std::isfinite(d.beta_s), "beta must be > Ts/2 = " + num(0.5 * ts) + " s, got " + num(d.beta_s));
    require(d.phi_s >= 0.0 && std::isfinite(d.phi_s), "phi must be >= 0, got " + num(d.phi_s));
  }
  require(d.lowpass_time_constant_s >= 0.0 && std::isfinite(d.lowpass_time_constant_s),
          "lowpass_time_constant_s must be >= 0, got " + num(d.lowpass_time_constant_s));
  require(std::isnan(d.derivative_filter_s) || d.derivative_filter_s > 0.0,
          "derivative_filter_s must be > 0, got " + num(d.derivative_filter_s));
}

// C(s): the pi baseline's PI(D), or Pm^{-1}/(λs) (eq. 9). Returns γ, the derivative filter of the
// improper inverses (0 for pi).
double design_c(const Design& d, const TransferFunction& pm, ControllerBlocks& b) {
  double gamma_s = 0.0;
  if (d.kind == ControllerKind::Pi) {
    PiGains g;
    if (std::isnan(d.pi.kp) || std::isnan(d.pi.ti_s)) {
      g = simc_pi(d.model, d.pi.tau_c_s);
      if (!std::isnan(d.pi.kp)) g.kp = d.pi.kp;
      if (!std::isnan(d.pi.ti_s)) g.ti_s = d.pi.ti_s;
    } else {
      g.kp = d.pi.kp;
      g.ti_s = d.pi.ti_s;
      g.rule = "given: Kp = " + num(g.kp) + ", Ti = " + num(g.ti_s) + " s";
    }
    g.td_s = d.pi.td_s;
    b.c_tf = pid_transfer_function(g);
    b.summary.c_rule = g.rule;
    b.summary.checks.push_back("pi: " + g.rule + (g.td_s > 0.0 ? ", Td = " + num(g.td_s) + " s" : ""));
  } else {
    require(d.lambda_s > 0.0 && std::isfinite(d.lambda_s), "lambda must be > 0, got " + num(d.lambda_s));
    const TransferFunction raw = TransferFunction{pm.den, multiply(pm.num, {d.lambda_s, 0.0})}.cancel_origin();
    gamma_s = std::isnan(d.derivative_filter_s) ? default_derivative_filter(raw, d.ts_s, 0.1 * d.lambda_s)
                                                : d.derivative_filter_s;
    b.c_tf = forward_controller(pm, d.lambda_s, gamma_s);
  }
  const IntegratorSplit split = split_integrator(b.c_tf);
  const double kp = std::real(split.rest(0.0));
  const double tracking = (split.k_i > 0.0 && kp > 0.0) ? kp / split.k_i : 0.0;
  b.c = IntegralFilter::design(b.c_tf, d.ts_s, tracking);
  b.summary.c = b.c_tf.to_string();
  b.summary.c_kp = kp;
  b.summary.c_ki = split.k_i;
  return gamma_s;
}

// M(s) = R(s)/(β + Z(s)), or a zero R for the structures without M.
void design_m(const Design& d, const TransferFunction& pm, double gamma_s, ControllerBlocks& b) {
  const double ts = d.ts_s;
  if (has_stabilizer(d.kind)) {
    b.r_tf = stabilizer_rational(pm, d.phi_s, gamma_s > 0.0 ? gamma_s : 0.1 * d.lambda_s);
    b.m = Stabilizer::Params{d.beta_s, d.model.dead_time_s, IntegralFilter::design(b.r_tf, ts, 0.0), ts};
    b.summary.m = b.r_tf.to_string() + " / (beta + (1 - e^{-Ls})/s)";
  } else {
    b.m = Stabilizer::Params{1.0, 2.0 * ts, IntegralFilter::Params{0.0, LinearFilter::gain(0.0, ts), 0.0, ts}, ts};
  }
}

// e's history, Q and Pm^{-1} F_LP; the starting tuning (validated by the caller).
void design_u2(const Design& d, const TransferFunction& pm, double gamma_s, ControllerBlocks& b) {
  const double ts = d.ts_s;
  const double max_tau = d.max_tau_or_default();
  require(max_tau > 0.0 && std::isfinite(max_tau), "max_tau_s must be > 0, got " + num(max_tau));
  const double max_sigma = max_sigma_s(d);
  b.e_history = DelayLine::Params{U2Path::history_s(max_tau, max_sigma, ts), ts};
  U2Path::Params& u2 = b.u2;
  u2.available = has_u2_path(d.kind);
  u2.ts_s = ts;
  u2.max_sigma_s = max_sigma;
  u2.lead_s = d.kind == ControllerKind::ProposedLag ? d.lowpass_time_constant_s : 0.0;
  u2.preroll_s = U2Path::kPrerollLowpassConstants * d.lowpass_time_constant_s;
  u2.fade_s = d.switch_fade_s;
  u2.inverse = LinearFilter::gain(0.0, ts);
  if (inverts_model(d.kind)) {
    const TransferFunction inv = inverse_path(pm, d.lowpass_time_constant_s, gamma_s > 0.0 ? gamma_s : 2.0 * ts);
    b.summary.inverse = inv.to_string();
    u2.inverse = LinearFilter::tustin(inv, ts);
  }
  if (!has_u2_path(d.kind)) {
    b.tuning = U2Path::Tuning{false, 0.0, 0.0, 0.25, 0.5};
  } else if (std::isnan(d.tau_s)) {
    b.tuning = U2Path::Tuning{false, 0.0, 0.0, d.q_a, d.q_b};  // auto: off until identified
  } else {
    b.tuning = U2Path::Tuning{true, d.tau_s, d.sigma_or_default(), d.q_a, d.q_b};
  }
}

void check_internal_stability(const Design& d, const TransferFunction& pm, ControllerBlocks& b) {
  const double l = d.model.dead_time_s;
  if (d.kind == ControllerKind::Pi) {
    // The PI loop around the delayed model: den_C den_P + num_C num_P e^{-Ls}.
    const int n = count_rhp_zeros(multiply(b.c_tf.den, pm.den), multiply(b.c_tf.num, pm.num), l);
    require(n == 0, "not internally stable: the pi loop 1 + C P e^{-Ls} with the model as the plant has " +
                        std::to_string(n) + " zeros in Re s > 0 (lower kp or raise ti_s)");
    b.summary.checks.push_back("pi loop: 0 zeros of 1 + C Pm e^{-Ls} in Re s > 0 (argument principle)");
  } else {
    const double rho = c_loop_spectral_radius(b.c, b.model);
    require(rho < 1.0 - 1e-12, "not internally stable: the C loop 1 + C Pm has a discrete pole of modulus " +
                                   num(rho) + " (raise lambda)");
    b.summary.checks.push_back("C loop: discrete closed-loop spectral radius " + num(rho) + " < 1");
  }
  const double rho_rest = spectral_radius(matrix_of(b.c.rest));
  require(rho_rest < 1.0, "not internally stable: C's filter has a pole of modulus " + num(rho_rest));
  if (has_stabilizer(d.kind)) {
    // 1 + M Pm e^{-Ls}: with M = R/(β + Z), R s Pm = G = n_G/d_G,
    // (1 + βs - e^{-Ls}) d_G + n_G e^{-Ls} = p + q e^{-Ls}, p = (1 + βs) d_G, q = n_G - d_G.
    const TransferFunction g =
        TransferFunction{multiply(multiply(b.r_tf.num, {1.0, 0.0}), pm.num), multiply(b.r_tf.den, pm.den)}.cancel_origin();
    const Polynomial p = multiply({d.beta_s, 1.0}, g.den);
    const Polynomial q = add(g.num, scale(g.den, -1.0));
    const int n = count_rhp_zeros(p, q, l);
    require(n == 0, "not internally stable: the M loop 1 + M Pm e^{-Ls} has " + std::to_string(n) +
                        " zeros in Re s > 0 for beta = " + num(d.beta_s) + " s, phi = " + num(d.phi_s) +
                        " s, L = " + num(l) + " s (raise beta or lower phi)");
    b.summary.checks.push_back("M loop: 0 zeros of 1 + M Pm e^{-Ls} in Re s > 0 (argument principle)");
    const double rho_m = spectral_radius(matrix_of(b.m.r.rest));
    require(rho_m < 1.0, "not internally stable: M's rational part has a pole of modulus " + num(rho_m));
  }
  if (inverts_model(d.kind)) {
    const double rho_inv = spectral_radius(matrix_of(b.u2.inverse));
    require(rho_inv < 1.0, "not internally stable: Pm^{-1} F_LP has a pole of modulus " + num(rho_inv));
    if (has_u2_path(d.kind))
      b.summary.checks.push_back("U2 path: Q (b = " + num(b.tuning.q_b) + " < 1) and Pm^{-1} F_LP (spectral radius " +
                                 num(rho_inv) + ") stable; with P = Pm e^{-Ls}, e does not depend on u_1, u_2, so "
                                 "y_3 closes no new loop");
  }
}

}  // namespace

double max_sigma_s(const Design& design) {
  return 0.5 * (design.model.dead_time_s + design.max_tau_or_default()) + design.ts_s;
}

ControllerBlocks design_controller(const Design& d) {
  const double ts = d.ts_s;
  require(ts > 0.0 && std::isfinite(ts), "sample time must be > 0, got " + num(ts));
  const double l = d.model.dead_time_s;
  require(l >= 0.0 && std::isfinite(l), "model dead time must be >= 0, got " + num(l));
  const TransferFunction pm = d.model.rational();
  require(pm.is_strictly_proper(), "model " + pm.to_string() + " must be strictly proper");
  ControllerBlocks b;
  b.summary.kind = std::string(to_string(d.kind));
  b.summary.model = d.model.to_string();
  check_model(d, pm);
  check_knobs(d);

  // Internal models: ZOH + modified z-transform.
  b.model = PlantModel::zoh(pm, 0.0, ts);
  b.delayed_model = PlantModel::zoh(pm, l, ts);
  const double gamma_s = design_c(d, pm, b);
  design_m(d, pm, gamma_s, b);
  design_u2(d, pm, gamma_s, b);
  b.limits = Saturation::Params{d.limits.u_min, d.limits.u_max, d.limits.rate_max_per_s, ts};
  (void)Saturation(b.limits);  // refuses inconsistent limits before the (costlier) loop checks
  validate_tuning(d, b.tuning);
  check_internal_stability(d, pm, b);
  return b;
}

void validate_tuning(const Design& d, const U2Path::Tuning& t) {
  if (!t.compensation) return;  // "off" (astrom behaviour) needs no valid τ or σ
  const double ts = d.ts_s;
  const double l = d.model.dead_time_s;
  require(std::isfinite(t.tau_s) && t.tau_s >= ts, "tau_s must be >= one sample (" + num(ts) + " s), got " + num(t.tau_s));
  require(t.tau_s <= d.max_tau_or_default(), "tau_s " + num(t.tau_s) + " exceeds max_tau_s = " +
                                                 num(d.max_tau_or_default()) +
                                                 " s, the size of the e history (raise max_tau_s)");
  if (d.kind == ControllerKind::ProposedLag)
    require(t.tau_s - d.lowpass_time_constant_s >= 0.0, "proposed-lag needs tau_s >= lowpass_time_constant_s (" +
                                                            num(d.lowpass_time_constant_s) + " s), got " + num(t.tau_s));
  CombFilter::validate(CombFilter::Params{t.q_a, t.q_b, t.sigma_s, max_sigma_s(d), ts});
  // Q's peaks must sit on the harmonics e^{-(L+τ)s} cancels, eq. (32), to within one sample.
  require(std::abs(2.0 * t.sigma_s - (l + t.tau_s)) <= ts + 1e-12,
          "sigma_s " + num(t.sigma_s) + " must equal (L + tau)/2 = " + num(0.5 * (l + t.tau_s)) + " (eq. 32)");
}

}  // namespace pdr::control
