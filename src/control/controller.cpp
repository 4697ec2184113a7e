#include "control/controller.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "control/tuning.hpp"

namespace pdr::control {

namespace {

std::string num(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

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

}  // namespace

bool Controller::uses_model_inverse() const noexcept { return kind_ != ControllerKind::Pi; }

bool Controller::compensating() const noexcept {
  return (kind_ == ControllerKind::Proposed || kind_ == ControllerKind::ProposedLag) &&
         branch_[active_].tuning.compensation;
}

Controller::Controller(const Design& design) : design_(design), kind_(design.kind) {
  const double ts = design.ts_s;
  require(ts > 0.0 && std::isfinite(ts), "sample time must be > 0, got " + num(ts));
  const double l = design.model.dead_time_s;
  require(l >= 0.0 && std::isfinite(l), "model dead time must be >= 0, got " + num(l));
  const TransferFunction pm = design.model.rational();
  require(pm.is_strictly_proper(), "model " + pm.to_string() + " must be strictly proper");
  with_m_ = kind_ == ControllerKind::Astrom || kind_ == ControllerKind::Proposed ||
            kind_ == ControllerKind::ProposedLag;
  const bool with_m = with_m_;
  summary_.kind = std::string(to_string(kind_));
  summary_.model = design.model.to_string();

  if (uses_model_inverse()) {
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
    require(!(kind_ == ControllerKind::Smith && origin == 1),
            "not internally stable: the classic Smith predictor with an integrating model lets the internal "
            "model ramp under a load disturbance (use kind: astrom or proposed)");
  }
  if (with_m) {
    require(l >= 2.0 * ts, "model dead time " + num(l) + " s is shorter than 2 samples (" + num(2.0 * ts) +
                               " s); M(s) of eq. (16) needs it");
    require(design.beta_s > 0.5 * ts && std::isfinite(design.beta_s),
            "beta must be > Ts/2 = " + num(0.5 * ts) + " s, got " + num(design.beta_s));
    require(design.phi_s >= 0.0 && std::isfinite(design.phi_s), "phi must be >= 0, got " + num(design.phi_s));
  }
  require(design.lowpass_time_constant_s >= 0.0 && std::isfinite(design.lowpass_time_constant_s),
          "lowpass_time_constant_s must be >= 0, got " + num(design.lowpass_time_constant_s));
  require(std::isnan(design.derivative_filter_s) || design.derivative_filter_s > 0.0,
          "derivative_filter_s must be > 0, got " + num(design.derivative_filter_s));

  // Internal models: ZOH + modified z-transform.
  y_m_ = PlantModel(PlantModel::zoh(pm, 0.0, ts));
  y_1_ = PlantModel(PlantModel::zoh(pm, l, ts));

  // C.
  TransferFunction c_tf;
  if (kind_ == ControllerKind::Pi) {
    PiGains g;
    if (std::isnan(design.pi.kp) || std::isnan(design.pi.ti_s)) {
      g = simc_pi(design.model, design.pi.tau_c_s);
      if (!std::isnan(design.pi.kp)) g.kp = design.pi.kp;
      if (!std::isnan(design.pi.ti_s)) g.ti_s = design.pi.ti_s;
    } else {
      g.kp = design.pi.kp;
      g.ti_s = design.pi.ti_s;
      g.rule = "given: Kp = " + num(g.kp) + ", Ti = " + num(g.ti_s) + " s";
    }
    g.td_s = design.pi.td_s;
    c_tf = pid_transfer_function(g);
    summary_.c_rule = g.rule;
    summary_.checks.push_back("pi: " + g.rule + (g.td_s > 0.0 ? ", Td = " + num(g.td_s) + " s" : ""));
  } else {
    require(design.lambda_s > 0.0 && std::isfinite(design.lambda_s),
            "lambda must be > 0, got " + num(design.lambda_s));
    const TransferFunction raw = TransferFunction{pm.den, multiply(pm.num, {design.lambda_s, 0.0})}.cancel_origin();
    gamma_s_ = std::isnan(design.derivative_filter_s)
                   ? default_derivative_filter(raw, ts, 0.1 * design.lambda_s)
                   : design.derivative_filter_s;
    c_tf = forward_controller(pm, design.lambda_s, gamma_s_);
  }
  {
    const IntegratorSplit split = split_integrator(c_tf);
    const double kp = std::real(split.rest(0.0));
    const double tracking = (split.k_i > 0.0 && kp > 0.0) ? kp / split.k_i : 0.0;
    c_ = IntegralFilter(IntegralFilter::design(c_tf, ts, tracking));
    c_tf_ = c_tf;
    summary_.c = c_tf.to_string();
    summary_.c_kp = kp;
    summary_.c_ki = split.k_i;
  }

  // M.
  if (with_m) {
    m_tf_ = stabilizer_rational(pm, design.phi_s, gamma_s_ > 0.0 ? gamma_s_ : 0.1 * design.lambda_s);
    const TransferFunction& r_tf = m_tf_;
    m_ = Stabilizer(Stabilizer::Params{design.beta_s, l, IntegralFilter::design(r_tf, ts, 0.0), ts});
    summary_.m = r_tf.to_string() + " / (beta + (1 - e^{-Ls})/s)";
  } else {
    m_ = Stabilizer(Stabilizer::Params{1.0, 2.0 * ts, IntegralFilter::Params{0.0, LinearFilter::gain(0.0, ts), 0.0, ts}, ts});
  }

  // e history, Q and the U2 path.
  const double max_tau = design.max_tau_or_default();
  require(max_tau > 0.0 && std::isfinite(max_tau), "max_tau_s must be > 0, got " + num(max_tau));
  const double max_sigma = 0.5 * (l + max_tau) + ts;
  // e's history also feeds the warm start: τ plus kWarmTerms comb periods 2σ, plus a chunk.
  e_history_ = DelayLine(DelayLine::Params{max_tau + kWarmTerms * 2.0 * max_sigma + (kWarmChunk + 4) * ts, ts});
  const double sigma = design.sigma_or_default();
  const bool proposed = kind_ == ControllerKind::Proposed || kind_ == ControllerKind::ProposedLag;
  // Built with a placeholder σ; the real one is checked by validate_tuning() below, which names τ.
  const LinearFilter::Params inverse_params = [&] {
    if (!uses_model_inverse()) return LinearFilter::gain(0.0, ts);
    const TransferFunction inv = inverse_path(pm, design.lowpass_time_constant_s, gamma_s_ > 0.0 ? gamma_s_ : 2.0 * ts);
    summary_.inverse = inv.to_string();
    return LinearFilter::tustin(inv, ts);
  }();
  for (Branch& b : branch_) {
    b.q = CombFilter(CombFilter::Params{0.25, 0.5, max_sigma, max_sigma, ts});
    b.inverse = LinearFilter(inverse_params);
  }
  sat_ = Saturation(Saturation::Params{design.limits.u_min, design.limits.u_max, design.limits.rate_max_per_s, ts});

  Tuning t{proposed, design.tau_s, sigma, design.q_a, design.q_b};
  if (proposed && std::isnan(design.tau_s)) t = Tuning{false, 0.0, 0.0, design.q_a, design.q_b};  // auto: off until identified
  else if (proposed) validate_tuning(t);
  else t = Tuning{false, 0.0, 0.0, 0.25, 0.5};
  set_tuning(t);
  check_internal_stability();
  reset();
}

void Controller::validate_tuning(const Tuning& t) const {
  if (!t.compensation) return;  // "off" (astrom behaviour) needs no valid τ or σ
  const double ts = design_.ts_s;
  const double l = design_.model.dead_time_s;
  require(std::isfinite(t.tau_s) && t.tau_s >= ts,
          "tau_s must be >= one sample (" + num(ts) + " s), got " + num(t.tau_s));
  require(t.tau_s <= design_.max_tau_or_default(),
          "tau_s " + num(t.tau_s) + " exceeds max_tau_s = " + num(design_.max_tau_or_default()) +
              " s, the size of the e history (raise max_tau_s)");
  if (kind_ == ControllerKind::ProposedLag)
    require(t.tau_s - design_.lowpass_time_constant_s >= 0.0,
            "proposed-lag needs tau_s >= lowpass_time_constant_s (" + num(design_.lowpass_time_constant_s) +
                " s), got " + num(t.tau_s));
  CombFilter::validate(CombFilter::Params{t.q_a, t.q_b, t.sigma_s, branch_[0].q.params().max_sigma_s, ts});
  // Q's peaks must sit on the harmonics e^{-(L+τ)s} cancels, eq. (32), to within one sample.
  require(std::abs(2.0 * t.sigma_s - (l + t.tau_s)) <= ts + 1e-12,
          "sigma_s " + num(t.sigma_s) + " must equal (L + tau)/2 = " + num(0.5 * (l + t.tau_s)) + " (eq. 32)");
}

void Controller::configure(Branch& b, const Tuning& t) noexcept {
  const double ts = design_.ts_s;
  b.tuning = t;
  b.tau_samples = t.tau_s / ts;
  b.tau_u2_samples =
      kind_ == ControllerKind::ProposedLag ? (t.tau_s - design_.lowpass_time_constant_s) / ts : b.tau_samples;
  if (t.compensation || t.sigma_s > 0.0) {
    CombFilter::Params qp = b.q.params();
    qp.a = t.q_a;
    qp.b = t.q_b;
    qp.sigma_s = t.sigma_s;
    b.q.set_params(qp);
  }
  b.q.reset();
  b.inverse.reset();
}

void Controller::set_tuning(const Tuning& t) noexcept {
  phase_ = Phase::Steady;
  configure(branch_[active_], t);
  summary_.tau_s = t.tau_s;
  summary_.sigma_s = t.sigma_s;
}

bool Controller::request_tuning(const Tuning& t, double fade_s) noexcept {
  if (phase_ != Phase::Steady) return false;
  if (!(kind_ == ControllerKind::Proposed || kind_ == ControllerKind::ProposedLag)) return false;
  Branch& shadow = branch_[1 - active_];
  configure(shadow, t);
  const double ts = design_.ts_s;
  const auto fade_samples = std::max(1.0, std::round(fade_s / ts));
  fade_step_ = 1.0 / fade_samples;
  fade_alpha_ = 0.0;
  if (t.compensation) {
    const double n = 2.0 * t.sigma_s / ts;
    fill_behind_ = static_cast<long>(std::ceil(n)) + 2;  // the history the comb reads, and a spare
    preroll_left_ = static_cast<long>(std::ceil(5.0 * design_.lowpass_time_constant_s / ts));
    phase_ = Phase::Filling;
  } else {
    phase_ = Phase::Fading;  // the shadow is "off": nothing to warm up
  }
  return true;
}

bool Controller::fill_shadow() noexcept {
  // w(j) = Σ_{m<M} b^{2m} x(j - mN), x(j') = e(j' - τ_U2): the comb's state as if it had always
  // run with the new σ (truncation error b^{2M}).
  Branch& s = branch_[1 - active_];
  const double n = 2.0 * s.tuning.sigma_s / design_.ts_s;
  const double b2 = s.tuning.q_b * s.tuning.q_b;
  ++fill_behind_;  // one sample has passed since the last call
  for (int done = 0; done < kWarmChunk && fill_behind_ > 0; ++done) {
    --fill_behind_;
    double w = 0.0, weight = 1.0;
    for (int m = 0; m < kWarmTerms && weight > 1e-12; ++m) {
      w += weight * e_history_.read(static_cast<double>(fill_behind_) + m * n + s.tau_u2_samples);
      weight *= b2;
    }
    s.q.prime(w);
  }
  return fill_behind_ == 0;
}

void Controller::check_internal_stability() {
  const double l = design_.model.dead_time_s;
  const TransferFunction pm = design_.model.rational();
  if (kind_ == ControllerKind::Pi) {
    // The PI loop around the delayed model: den_C den_P + num_C num_P e^{-Ls}.
    const int n = count_rhp_zeros(multiply(c_tf_.den, pm.den), multiply(c_tf_.num, pm.num), l);
    require(n == 0, "not internally stable: the pi loop 1 + C P e^{-Ls} with the model as the plant has " +
                        std::to_string(n) + " zeros in Re s > 0 (lower kp or raise ti_s)");
    summary_.checks.push_back("pi loop: 0 zeros of 1 + C Pm e^{-Ls} in Re s > 0 (argument principle)");
  }
  if (kind_ != ControllerKind::Pi) {
    const double rho = c_loop_spectral_radius(c_.params(), y_m_.params());
    require(rho < 1.0 - 1e-12, "not internally stable: the C loop 1 + C Pm has a discrete pole of modulus " +
                                   num(rho) + " (raise lambda)");
    summary_.checks.push_back("C loop: discrete closed-loop spectral radius " + num(rho) + " < 1");
  }
  const double rho_rest = spectral_radius(matrix_of(c_.params().rest));
  require(rho_rest < 1.0, "not internally stable: C's filter has a pole of modulus " + num(rho_rest));
  if (kind_ == ControllerKind::Astrom || kind_ == ControllerKind::Proposed || kind_ == ControllerKind::ProposedLag) {
    // 1 + M Pm e^{-Ls}: with M = R/(β + Z), R s Pm = G = n_G/d_G,
    // (1 + βs - e^{-Ls}) d_G + n_G e^{-Ls} = p + q e^{-Ls}, p = (1 + βs) d_G, q = n_G - d_G.
    const TransferFunction& r_tf = m_tf_;
    const TransferFunction g =
        TransferFunction{multiply(multiply(r_tf.num, {1.0, 0.0}), pm.num), multiply(r_tf.den, pm.den)}.cancel_origin();
    const Polynomial p = multiply({design_.beta_s, 1.0}, g.den);
    const Polynomial q = add(g.num, scale(g.den, -1.0));
    const int n = count_rhp_zeros(p, q, l);
    require(n == 0, "not internally stable: the M loop 1 + M Pm e^{-Ls} has " + std::to_string(n) +
                        " zeros in Re s > 0 for beta = " + num(design_.beta_s) + " s, phi = " + num(design_.phi_s) +
                        " s, L = " + num(l) + " s (raise beta or lower phi)");
    summary_.checks.push_back("M loop: 0 zeros of 1 + M Pm e^{-Ls} in Re s > 0 (argument principle)");
    const double rho_m = spectral_radius(matrix_of(m_.params().r.rest));
    require(rho_m < 1.0, "not internally stable: M's rational part has a pole of modulus " + num(rho_m));
  }
  if (uses_model_inverse()) {
    const double rho_inv = spectral_radius(matrix_of(branch_[0].inverse.params()));
    require(rho_inv < 1.0, "not internally stable: Pm^{-1} F_LP has a pole of modulus " + num(rho_inv));
    if (kind_ == ControllerKind::Proposed || kind_ == ControllerKind::ProposedLag)
      summary_.checks.push_back("U2 path: Q (b = " + num(tuning().q_b) + " < 1) and Pm^{-1} F_LP (spectral radius " +
                                num(rho_inv) + ") stable; with P = Pm e^{-Ls}, e does not depend on u_1, u_2, so "
                                "y_3 closes no new loop");
  }
}

void Controller::reset() noexcept {
  y_m_.reset();
  y_1_.reset();
  e_history_.reset();
  c_.reset();
  m_.reset();
  for (Branch& b : branch_) {
    b.q.reset();
    b.inverse.reset();
  }
  phase_ = Phase::Steady;
  sat_.reset(std::clamp(0.0, design_.limits.u_min, design_.limits.u_max));
  sig_ = Signals{};
  resume_pending_ = false;
}

void Controller::hold(double u_applied) noexcept {
  Signals& s = sig_;
  if (!std::isfinite(u_applied)) u_applied = sat_.last();
  s.input_rejected = true;
  s.u_1 = u_applied;
  s.u_m = 0.0;
  s.q = 0.0;
  s.u_2 = 0.0;
  s.u_requested = u_applied;
  s.u = u_applied;
  s.saturated = false;
  sat_.reset(u_applied);
  y_m_.update(u_applied);
  y_1_.update(u_applied);
  e_history_.push(s.e);
  // The U2 path keeps its step with e's history (one push, one comb step), so that after the hold
  // the compensation is still in phase with the disturbance; its output is not applied.
  double y_3 = 0.0, q = 0.0, u_2 = 0.0;
  advance_u2(y_3, q, u_2);
  s.y_3 = y_3;
  resume_pending_ = true;
}

void Controller::advance_u2(double& y_3, double& q, double& u_2) noexcept {
  // The U2 path: the active branch, and during a switch the shadow branch cross-faded in.
  Branch& a = branch_[active_];
  const bool proposed = kind_ == ControllerKind::Proposed || kind_ == ControllerKind::ProposedLag;
  y_3 = q = u_2 = 0.0;
  if (proposed && a.tuning.compensation) {
    y_3 = e_history_.read(a.tau_samples);
    q = a.q.step(kind_ == ControllerKind::ProposedLag ? e_history_.read(a.tau_u2_samples) : y_3);
    u_2 = a.inverse.step(q);
  }
  if (phase_ != Phase::Steady) {
    Branch& b = branch_[1 - active_];
    if (phase_ == Phase::Filling) {
      if (fill_shadow()) phase_ = preroll_left_ > 0 ? Phase::Preroll : Phase::Fading;
    } else {
      double y_3s = 0.0, u_2s = 0.0, qs = 0.0;
      if (b.tuning.compensation) {
        y_3s = e_history_.read(b.tau_samples);
        qs = b.q.step(kind_ == ControllerKind::ProposedLag ? e_history_.read(b.tau_u2_samples) : y_3s);
        u_2s = b.inverse.step(qs);
      }
      if (phase_ == Phase::Preroll) {
        if (--preroll_left_ <= 0) phase_ = Phase::Fading;
      } else {
        fade_alpha_ = std::min(1.0, fade_alpha_ + fade_step_);
        y_3 = (1.0 - fade_alpha_) * y_3 + fade_alpha_ * y_3s;
        q = (1.0 - fade_alpha_) * q + fade_alpha_ * qs;
        u_2 = (1.0 - fade_alpha_) * u_2 + fade_alpha_ * u_2s;
        if (fade_alpha_ >= 1.0) {
          active_ = 1 - active_;
          phase_ = Phase::Steady;
          summary_.tau_s = b.tuning.tau_s;
          summary_.sigma_s = b.tuning.sigma_s;
        }
      }
    }
  }
}

const Controller::Signals& Controller::step(double r, double y) noexcept {
  Signals& s = sig_;
  if (!std::isfinite(r) || !std::isfinite(y)) [[unlikely]] {
    // A non-finite input must not poison any state: hold the applied command, keep the models
    // and e's history running on what the plant is getting, and report it.
    s.input_rejected = true;
    const double u_model = kind_ == ControllerKind::Pi ? s.u : s.u - s.u_m;
    y_m_.update(u_model);
    y_1_.update(u_model);
    e_history_.push(s.e);
    double y_3 = 0.0, q = 0.0, u_2 = 0.0;
    advance_u2(y_3, q, u_2);  // the comb keeps its step with e's history; the held u stays
    return s;
  }
  s.input_rejected = false;
  s.r = r;
  s.y = y;
  s.y_m = y_m_.output();
  s.y_1 = y_1_.output();
  s.e = s.y_1 - y;
  e_history_.push(s.e);
  double y_3 = 0.0, q = 0.0, u_2 = 0.0;
  advance_u2(y_3, q, u_2);
  s.y_3 = y_3;

  double v_c = 0.0;  // C's input
  switch (kind_) {
    case ControllerKind::Pi: v_c = r - y; break;
    case ControllerKind::Smith: v_c = r - s.y_m + s.e; break;
    case ControllerKind::Astrom: v_c = r - s.y_m; break;
    case ControllerKind::Proposed:
    case ControllerKind::ProposedLag: v_c = r - s.y_m + s.y_3; break;
  }
  s.u_m = with_m_ ? m_.output(s.e) : 0.0;
  if (resume_pending_) [[unlikely]] {
    // Bumpless resume after hold(): C continues from what the plant was getting.
    c_.align_output(v_c, sat_.last() - s.u_m - u_2);
    resume_pending_ = false;
  }
  s.u_1 = c_.output(v_c);
  s.q = q;
  s.u_2 = u_2;
  s.u_requested = s.u_1 + s.u_m + s.u_2;

  // Limits: u_1 + u_m first, u_2 in the headroom that is left (NOTES.md, anti-windup).
  const Saturation::Window win = sat_.window();
  const double u_13 = s.u_1 + s.u_m;
  const double u_13_applied = std::clamp(u_13, win.lo, win.hi);
  const double deficit = u_13_applied - u_13;
  const double u_2_applied = std::clamp(s.u_2, win.lo - u_13_applied, win.hi - u_13_applied);
  s.u = sat_.apply(u_13_applied + u_2_applied);
  s.saturated = deficit != 0.0 || u_2_applied != s.u_2;

  c_.update(v_c, deficit);
  if (with_m_) m_.update(deficit);
  // The internal model gets what was applied minus M's part, so a saturation deficit does not
  // appear in e as a fake disturbance.
  const double u_model = kind_ == ControllerKind::Pi ? s.u : s.u - s.u_m;
  y_m_.update(u_model);
  y_1_.update(u_model);
  return s;
}

std::complex<double> Controller::m_response(double w) const { return m_.frequency_response(w); }

std::complex<double> Controller::tau_response(double w) const {
  return DelayLine::frequency_response(branch_[active_].tau_samples, w, design_.ts_s);
}

std::complex<double> Controller::u2_tap_response(double w) const {
  return DelayLine::frequency_response(branch_[active_].tau_u2_samples, w, design_.ts_s);
}

std::complex<double> Controller::uncertainty_loop(double w) const {
  const std::complex<double> p0 = delayed_model_response(w);
  const std::complex<double> c = c_response(w);
  switch (kind_) {
    case ControllerKind::Pi: return -p0 * c / (1.0 + p0 * c);
    case ControllerKind::Smith: return -p0 * c / (1.0 + c * model_response(w));
    case ControllerKind::Astrom: {
      const std::complex<double> m = m_response(w);
      return -p0 * m / (1.0 + p0 * m);
    }
    case ControllerKind::Proposed:
    case ControllerKind::ProposedLag: {
      const std::complex<double> m = m_response(w);
      if (!tuning().compensation) return -p0 * m / (1.0 + p0 * m);
      const std::complex<double> forward =
          (tau_response(w) * c + u2_tap_response(w) * q_response(w) * inverse_response(w)) /
          (1.0 + c * model_response(w));
      return -p0 * (forward + m) / (1.0 + p0 * m);
    }
  }
  return 0.0;
}

RobustnessCertificate Controller::certificate() const {
  const double l = design_.model.dead_time_s;
  const double period = compensating() ? l + tuning().tau_s : std::max(l, design_.ts_s);
  return certify([this](double w) { return uncertainty_loop(w); }, 2.0 * std::numbers::pi / period,
                 std::numbers::pi / design_.ts_s);
}

}  // namespace pdr::control
