#include "analysis/model_fit.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "common/format.hpp"
#include "control/plant_model.hpp"

namespace pdr::analysis {

namespace {

constexpr int kMinSamples = 20;
constexpr int kAutocorrelationLags = 20;
constexpr double kWhiteBand = 1.96;  ///< the 95 % band of a white sequence's autocorrelation, in 1/√N
constexpr double kChi2_20_95 = 31.410;  ///< χ²(20) at 95 %: the Ljung–Box limit over 20 lags
constexpr int kParams = 4;

using Vec = Eigen::Matrix<double, kParams, 1>;
using Mat = Eigen::Matrix<double, kParams, kParams>;

/// θ: FOPDT (K, T, L, y0), IPDT (K, L, y0, u_b).
struct Theta {
  double k, t, l, y0, ub;
};

Theta unpack(ModelStructure s, const Vec& v, double u0) {
  if (s == ModelStructure::Fopdt) return {v[0], v[1], v[2], v[3], u0};
  return {v[0], 0.0, v[1], v[2], v[3]};
}

Vec pack(ModelStructure s, const Theta& t) {
  Vec v;
  if (s == ModelStructure::Fopdt) v << t.k, t.t, t.l, t.y0;
  else v << t.k, t.l, t.y0, t.ub;
  return v;
}

/// ∫_0^{t_k} x(τ − L) dτ for x piecewise constant (x(j) held over [j Ts, (j+1) Ts)) and x = `before`
/// before the record: the input as the plant sees it through its dead time,
/// before · min(t_k, L) + ∫_0^{(t_k − L)⁺} x.
std::vector<double> delayed_integral(std::span<const double> x, double before, double lag_s, double ts) {
  const std::size_t n = x.size();
  std::vector<double> cum(n + 1, 0.0);  // cum[j] = ∫_0^{j Ts} x
  for (std::size_t j = 0; j < n; ++j) cum[j + 1] = cum[j] + x[j] * ts;
  std::vector<double> out(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) * ts;
    const double s = t - lag_s;  // the upper limit of the record's part
    if (s <= 0.0) {
      out[k] = before * t;
      continue;
    }
    const auto ji = std::min<std::size_t>(static_cast<std::size_t>(std::floor(s / ts)), n - 1);
    out[k] = before * lag_s + cum[ji] + x[ji] * (s - static_cast<double>(ji) * ts);
  }
  return out;
}

// ---- step 1 -------------------------------------------------------------------------------

bool record_ok(std::span<const double> u, std::span<const double> y, double ts) {
  if (u.size() != y.size() || u.size() < kMinSamples || !(ts > 0.0) || !std::isfinite(ts)) return false;
  for (std::size_t k = 0; k < u.size(); ++k)
    if (!std::isfinite(u[k]) || !std::isfinite(y[k])) return false;
  return true;
}

bool excited(std::span<const double> x) {
  const auto [lo, hi] = std::minmax_element(x.begin(), x.end());
  return *hi - *lo > 1e-12 * std::max(1.0, std::max(std::abs(*hi), std::abs(*lo)));
}

// ---- step 2 -------------------------------------------------------------------------------

struct Initial {
  Theta theta{};
  double cost = std::numeric_limits<double>::infinity();
};

/// The integral equation at one L, solved by least squares; its residual sum of squares.
Initial integral_at(ModelStructure s, std::span<const double> u, std::span<const double> y, double u0, double l,
                    double ts) {
  const std::size_t n = y.size();
  Initial best;
  Eigen::MatrixXd a(n, 3);
  Eigen::VectorXd b(n);
  Eigen::Vector3d x;
  if (s == ModelStructure::Fopdt) {
    // ∫_0^t y = −T (y(t) − y(0)) + y0 t + K ∫_0^{t−L} Δu
    std::vector<double> du(u.begin(), u.end());
    for (double& v : du) v -= u0;
    const std::vector<double> ud = delayed_integral(du, 0.0, l, ts);
    double iy = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      a(static_cast<Eigen::Index>(k), 0) = -(y[k] - y[0]);
      a(static_cast<Eigen::Index>(k), 1) = static_cast<double>(k) * ts;
      a(static_cast<Eigen::Index>(k), 2) = ud[k];
      b[static_cast<Eigen::Index>(k)] = iy;
      iy += 0.5 * (y[k] + (k + 1 < n ? y[k + 1] : y[k])) * ts;
    }
    x = a.colPivHouseholderQr().solve(b);
    best.theta = {x[2], x[0], l, x[1], u0};
  } else {
    // y(t) = y0 + K ∫_0^t u(τ − L) dτ − K u_b t,  u before the record = u(0)
    const std::vector<double> ud = delayed_integral(u, u0, l, ts);
    for (std::size_t k = 0; k < n; ++k) {
      const double t = static_cast<double>(k) * ts;
      a(static_cast<Eigen::Index>(k), 0) = ud[k];
      a(static_cast<Eigen::Index>(k), 1) = -t;
      a(static_cast<Eigen::Index>(k), 2) = 1.0;
      b[static_cast<Eigen::Index>(k)] = y[k];
    }
    x = a.colPivHouseholderQr().solve(b);
    const double k = x[0];
    best.theta = {k, 0.0, l, x[2], k != 0.0 ? x[1] / k : u0};
  }
  best.cost = (a * x - b).squaredNorm();  // the residual of the solution above, not a second QR
  return best;
}

Initial integral_initialisation(ModelStructure s, std::span<const double> u, std::span<const double> y, double u0,
                                double ts, const FitSettings& fs) {
  const double record_s = static_cast<double>(y.size()) * ts;
  const double l_max = fs.max_dead_time_s > 0.0 ? fs.max_dead_time_s : record_s / 3.0;
  const int grid = std::max(2, fs.dead_time_grid);
  Initial best;
  for (int i = 0; i < grid; ++i) {
    const double l = l_max * i / (grid - 1);
    Initial c = integral_at(s, u, y, u0, l, ts);
    if (s == ModelStructure::Fopdt && !(c.theta.t > 0.0)) continue;  // a negative T is no FOPDT
    if (c.cost < best.cost) best = c;
  }
  if (!std::isfinite(best.cost)) best = integral_at(s, u, y, u0, 0.0, ts);
  if (s == ModelStructure::Fopdt) best.theta.t = std::max(best.theta.t, ts);
  return best;
}

// ---- step 3 -------------------------------------------------------------------------------

/// Keeps θ physical: T >= Ts/10, 0 <= L <= l_max.
Theta project(Theta t, double ts, double l_max) {
  t.t = std::max(t.t, 0.1 * ts);
  t.l = std::clamp(t.l, 0.0, l_max);
  return t;
}

struct Problem {
  ModelStructure s;
  std::span<const double> u, y;
  double u0, ts, l_max;

  std::vector<double> predict(const Theta& t) const {
    return simulate_model(s, t.k, t.t, t.l, t.y0, s == ModelStructure::Fopdt ? u0 : t.ub, u, ts);
  }
  double cost(const std::vector<double>& yhat) const {
    double c = 0.0;
    for (std::size_t k = 0; k < y.size(); ++k) c += (y[k] - yhat[k]) * (y[k] - yhat[k]);
    return c;
  }
  /// ∂ŷ/∂θ by central differences (θ projected the same way as the steps).
  Eigen::MatrixXd jacobian(const Vec& v) const {
    Eigen::MatrixXd j(static_cast<Eigen::Index>(y.size()), kParams);
    for (int i = 0; i < kParams; ++i) {
      const double h = step_of(i, v);
      Vec lo = v, hi = v;
      lo[i] -= h;
      hi[i] += h;
      // At a bound (L = 0, T = Ts/10) the difference is one-sided: θ stays physical.
      const Theta tl = project(unpack(s, lo, u0), ts, l_max), th = project(unpack(s, hi, u0), ts, l_max);
      const double span = pack(s, th)[i] - pack(s, tl)[i];
      const std::vector<double> a = predict(tl), b = predict(th);
      for (std::size_t k = 0; k < y.size(); ++k) j(static_cast<Eigen::Index>(k), i) = (b[k] - a[k]) / span;
    }
    return j;
  }
  double step_of(int i, const Vec& v) const {
    const bool is_l = (s == ModelStructure::Fopdt && i == 2) || (s == ModelStructure::Ipdt && i == 1);
    if (is_l) return 1e-3 * ts;  // within a sample: the modified z-transform is smooth there
    return 1e-6 * std::max(std::abs(v[i]), 1e-3);
  }
};

}  // namespace

const char* to_string(ModelStructure s) noexcept {
  switch (s) {
    case ModelStructure::Fopdt: return "fopdt";
    case ModelStructure::Ipdt: return "ipdt";
  }
  return "unknown";
}

const char* to_string(FitStatus s) noexcept {
  switch (s) {
    case FitStatus::Converged: return "converged";
    case FitStatus::MaxIterations: return "max iterations";
    case FitStatus::NoExcitation: return "no excitation";
    case FitStatus::BadRecord: return "bad record";
    case FitStatus::Singular: return "singular";
  }
  return "unknown";
}

std::vector<double> simulate_model(ModelStructure structure, double gain, double time_constant_s, double dead_time_s,
                                   double y0, double u0, std::span<const double> u, double ts_s) {
  control::ModelSpec m;
  m.kind = structure == ModelStructure::Fopdt ? control::ModelSpec::Kind::Fopdt : control::ModelSpec::Kind::Ipdt;
  m.gain = gain;
  m.time_constant_s = structure == ModelStructure::Fopdt ? time_constant_s : 1.0;
  control::PlantModel p(control::PlantModel::zoh(m.rational(), dead_time_s, ts_s));
  std::vector<double> out(u.size());
  // The record starts at the operating point: the model's input history holds u0 (Δu = 0).
  for (std::size_t k = 0; k < u.size(); ++k) {
    out[k] = y0 + p.output();
    p.update(u[k] - u0);
  }
  return out;
}

bool ModelFit::residuals_white() const { return ljung_box_q < kChi2_20_95; }

control::ModelSpec ModelFit::model() const {
  control::ModelSpec m;
  m.kind = structure == ModelStructure::Fopdt ? control::ModelSpec::Kind::Fopdt : control::ModelSpec::Kind::Ipdt;
  m.gain = gain.value;
  m.time_constant_s = structure == ModelStructure::Fopdt ? time_constant.value : 1.0;
  m.dead_time_s = dead_time.value;
  return m;
}

std::string ModelFit::yaml() const {
  const auto n = [](double v) { return format_number(v); };
  std::string s = "model: {kind: " + std::string(to_string(structure)) + ", gain: " + n(gain.value) +
                  ", time_constant_s: " + n(structure == ModelStructure::Fopdt ? time_constant.value : 1.0) +
                  ", dead_time_s: " + n(dead_time.value) + "}";
  s += "  # σ: gain " + n(gain.sigma);
  if (structure == ModelStructure::Fopdt) s += ", time_constant_s " + n(time_constant.sigma);
  s += ", dead_time_s " + n(dead_time.sigma) + "; fit " + n(nrmse_percent) + " %";
  return s;
}

std::string ModelFit::report() const {
  const auto pm = [](const char* name, const Estimated& e, const char* unit) {
    return std::string("  ") + name + " = " + format_number(e.value) + " ± " + format_number(e.sigma) + unit + "\n";
  };
  std::string s = std::string(to_string(structure)) + " fit: " + to_string(status) + " after " +
                  std::to_string(iterations) + " iterations (from L = " + format_number(initial_dead_time_s) +
                  " s)\n";
  s += pm("K", gain, structure == ModelStructure::Fopdt ? "" : " 1/s");
  if (structure == ModelStructure::Fopdt) s += pm("T", time_constant, " s");
  s += pm("L", dead_time, " s");
  s += pm("y0", y0, "");
  if (structure == ModelStructure::Ipdt) s += pm("u_b", u_bias, "");
  s += "  fit (NRMSE) " + format_number(nrmse_percent) + " %, residual rms " + format_number(residual_rms) + "\n";
  s += "  residuals: Ljung–Box Q(20) = " + format_number(ljung_box_q) + (residuals_white() ? " < " : " >= ") +
       format_number(kChi2_20_95) + (residuals_white() ? " (white at 95 %)\n"
                                                       : " (coloured: σ is too small, or the structure misses dynamics)\n");
  return s;
}

ModelFit fit_model(std::span<const double> u, std::span<const double> y, double ts, const FitSettings& fs) {
  ModelFit fit;
  fit.structure = fs.structure;
  if (!record_ok(u, y, ts)) return fit;  // BadRecord
  if (!excited(u) || !excited(y)) {
    fit.status = FitStatus::NoExcitation;
    return fit;
  }
  // 1. The operating point: the command before the record is its first, or the one given.
  const double u0 = fs.operating_u.value_or(u[0]);
  if (!std::isfinite(u0)) return fit;  // BadRecord
  const double l_max = fs.max_dead_time_s > 0.0 ? fs.max_dead_time_s : static_cast<double>(y.size()) * ts / 3.0;

  // 2. Integral initialisation.
  Initial init;
  if (fs.initial) init.theta = {fs.initial->gain, fs.initial->time_constant_s, fs.initial->dead_time_s, y[0], u0};
  else init = integral_initialisation(fs.structure, u, y, u0, ts, fs);
  fit.initial_dead_time_s = init.theta.l;

  // 3. Levenberg–Marquardt on the output error.
  const Problem pr{fs.structure, u, y, u0, ts, l_max};
  Theta theta = project(init.theta, ts, l_max);
  std::vector<double> yhat = pr.predict(theta);
  double cost = pr.cost(yhat);
  double mu = 1e-3;
  fit.status = FitStatus::MaxIterations;
  Eigen::MatrixXd j;
  for (int it = 0; it < fs.max_iterations; ++it) {
    fit.iterations = it + 1;
    const Vec v = pack(fs.structure, theta);
    j = pr.jacobian(v);
    Eigen::VectorXd r(static_cast<Eigen::Index>(y.size()));
    for (std::size_t k = 0; k < y.size(); ++k) r[static_cast<Eigen::Index>(k)] = y[k] - yhat[k];
    const Mat jtj = j.transpose() * j;
    const Vec jtr = j.transpose() * r;
    bool accepted = false;
    for (int tries = 0; tries < 30 && !accepted; ++tries) {
      Mat a = jtj;
      for (int i = 0; i < kParams; ++i) a(i, i) += mu * std::max(jtj(i, i), 1e-30);
      const Vec step = a.ldlt().solve(jtr);
      const Theta next = project(unpack(fs.structure, v + step, u0), ts, l_max);
      std::vector<double> yn = pr.predict(next);
      const double cn = pr.cost(yn);
      if (cn < cost) {
        const double gain_rel = (cost - cn) / std::max(cost, 1e-300);
        theta = next;
        yhat = std::move(yn);
        cost = cn;
        mu = std::max(mu / 3.0, 1e-12);
        accepted = true;
        if (gain_rel < fs.relative_tolerance) fit.status = FitStatus::Converged;
      } else {
        mu *= 4.0;
      }
    }
    if (!accepted || fit.status == FitStatus::Converged) {
      fit.status = FitStatus::Converged;  // no step lowers the cost: a minimum
      break;
    }
  }

  // 4. Uncertainty and quality, at the final θ.
  const Vec v = pack(fs.structure, theta);
  j = pr.jacobian(v);
  const auto n = static_cast<double>(y.size());
  const double s2 = cost / std::max(1.0, n - kParams);
  const Mat jtj = j.transpose() * j;
  Eigen::FullPivLU<Mat> lu(jtj);
  Vec sig = Vec::Zero();
  if (!lu.isInvertible()) {
    fit.status = FitStatus::Singular;
  } else {
    const Mat cov = s2 * lu.inverse();
    for (int i = 0; i < kParams; ++i) sig[i] = std::sqrt(std::max(0.0, cov(i, i)));
  }
  if (fs.structure == ModelStructure::Fopdt) {
    fit.gain = {theta.k, sig[0]};
    fit.time_constant = {theta.t, sig[1]};
    fit.dead_time = {theta.l, sig[2]};
    fit.y0 = {theta.y0, sig[3]};
    fit.u_bias = {u0, 0.0};
  } else {
    fit.gain = {theta.k, sig[0]};
    fit.dead_time = {theta.l, sig[1]};
    fit.y0 = {theta.y0, sig[2]};
    fit.u_bias = {theta.ub, sig[3]};
  }
  const double mean = std::accumulate(y.begin(), y.end(), 0.0) / n;
  double ss = 0.0;
  for (double v2 : y) ss += (v2 - mean) * (v2 - mean);
  fit.residual_rms = std::sqrt(cost / n);
  fit.nrmse_percent = ss > 0.0 ? 100.0 * (1.0 - std::sqrt(cost / ss)) : 0.0;
  std::vector<double> e(y.size());
  for (std::size_t k = 0; k < y.size(); ++k) e[k] = y[k] - yhat[k];
  const double em = std::accumulate(e.begin(), e.end(), 0.0) / n;
  for (double& x : e) x -= em;
  double r0 = 0.0;
  for (double x : e) r0 += x * x;
  for (int lag = 1; lag <= kAutocorrelationLags && static_cast<std::size_t>(lag) < e.size(); ++lag) {
    double r = 0.0;
    for (std::size_t k = static_cast<std::size_t>(lag); k < e.size(); ++k) r += e[k] * e[k - static_cast<std::size_t>(lag)];
    fit.autocorrelation.push_back(r0 > 0.0 ? r / r0 : 0.0);
    fit.ljung_box_q += fit.autocorrelation.back() * fit.autocorrelation.back() / (n - lag);
  }
  fit.ljung_box_q *= n * (n + 2.0);
  fit.autocorrelation_band = kWhiteBand / std::sqrt(n);
  fit.y_fit = std::move(yhat);
  return fit;
}

}  // namespace pdr::analysis
