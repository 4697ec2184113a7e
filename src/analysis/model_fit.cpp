#include "analysis/model_fit.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <stdexcept>

#include "analysis/spectrum.hpp"
#include "common/format.hpp"
#include "control/plant_model.hpp"

namespace pdr::analysis {

namespace {

constexpr int kMinSamples = 20;
constexpr int kAutocorrelationLags = 20;
constexpr double kWhiteBand = 1.96;  ///< the 95 % band of a white sequence's autocorrelation, in 1/√N
constexpr double kChi2_20_95 = 31.410;  ///< χ²(20) at 95 %: the Ljung–Box limit over 20 lags
constexpr int kParams = 4;
/// M of the coloured-residual σ in units of the lag at which the autocorrelation first falls below its band.
constexpr Eigen::Index kSigmaLagFactor = 4;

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
/// Each line adds two columns: the integral of a sinusoid in y (FOPDT: T s' + ∫s, i.e. sin ωt and
/// 1 − cos ωt) or the sinusoid itself (IPDT: cos ωt and sin ωt).
Initial integral_at(ModelStructure s, std::span<const double> u, std::span<const double> y, double u0, double l,
                    double ts, std::span<const double> lines_hz) {
  const std::size_t n = y.size();
  const auto cols = static_cast<Eigen::Index>(3 + 2 * lines_hz.size());
  Initial best;
  Eigen::MatrixXd a(n, cols);
  Eigen::VectorXd b(n);
  Eigen::VectorXd x;
  const auto line_columns = [&](std::size_t k, bool integral) {
    const double t = static_cast<double>(k) * ts;
    for (std::size_t i = 0; i < lines_hz.size(); ++i) {
      const double w = 2.0 * std::numbers::pi * lines_hz[i];
      const auto c = static_cast<Eigen::Index>(3 + 2 * i);
      a(static_cast<Eigen::Index>(k), c) = integral ? std::sin(w * t) : std::cos(w * t);
      a(static_cast<Eigen::Index>(k), c + 1) = integral ? 1.0 - std::cos(w * t) : std::sin(w * t);
    }
  };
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
      line_columns(k, true);
      b[static_cast<Eigen::Index>(k)] = iy;
      iy += 0.5 * (y[k] + (k + 1 < n ? y[k + 1] : y[k])) * ts;
    }
    x = a.colPivHouseholderQr().solve(b);
    best.theta = {x[2], x[0], l, x[1], u0};
  } else {
    // y(t) = y0 + K ∫_0^t u(τ − L) dτ − K u_b t,  u before the fitted part = u_0
    const std::vector<double> ud = delayed_integral(u, u0, l, ts);
    for (std::size_t k = 0; k < n; ++k) {
      const double t = static_cast<double>(k) * ts;
      a(static_cast<Eigen::Index>(k), 0) = ud[k];
      a(static_cast<Eigen::Index>(k), 1) = -t;
      a(static_cast<Eigen::Index>(k), 2) = 1.0;
      line_columns(k, false);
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
                                double ts, const FitSettings& fs, std::span<const double> lines_hz) {
  const double record_s = static_cast<double>(y.size()) * ts;
  const double l_max = fs.max_dead_time_s > 0.0 ? fs.max_dead_time_s : record_s / 3.0;
  const int grid = std::max(2, fs.dead_time_grid);
  Initial best;
  for (int i = 0; i < grid; ++i) {
    const double l = l_max * i / (grid - 1);
    Initial c = integral_at(s, u, y, u0, l, ts, lines_hz);
    if (s == ModelStructure::Fopdt && !(c.theta.t > 0.0)) continue;  // a negative T is no FOPDT
    if (c.cost < best.cost) best = c;
  }
  if (!std::isfinite(best.cost)) best = integral_at(s, u, y, u0, 0.0, ts, lines_hz);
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

using VecX = Eigen::VectorXd;

/// The least-squares problem of step 3. θ = (the model's four | c, the free response, when there is
/// a warm-up and the model is a FOPDT | f_i, a_i, b_i for each line); the residuals count from
/// sample `from` on.
struct Problem {
  ModelStructure s;
  std::span<const double> u, y;
  double u0, ts, l_max;
  std::size_t from = 0;
  bool free_response = false;
  std::vector<std::pair<double, double>> line_bounds;  ///< each line's frequency range

  std::size_t lines() const { return line_bounds.size(); }
  Eigen::Index size() const { return kParams + (free_response ? 1 : 0) + 3 * static_cast<Eigen::Index>(lines()); }
  Eigen::Index line_at(std::size_t i) const {
    return kParams + (free_response ? 1 : 0) + 3 * static_cast<Eigen::Index>(i);
  }
  std::size_t counted() const { return y.size() - from; }
  /// Time from the warm-up's end: the lines' phase and the free response refer to it.
  double time(std::size_t k) const { return (static_cast<double>(k) - static_cast<double>(from)) * ts; }
  Theta theta(const VecX& v) const {
    Vec h;  // element by element: GCC 12 sees a null pointer in Eigen's packet copy of a fixed head()
    for (int i = 0; i < kParams; ++i) h[i] = v[i];
    return unpack(s, h, u0);
  }
  static void set_model(VecX& v, const Vec& h) {
    for (int i = 0; i < kParams; ++i) v[i] = h[i];
  }

  VecX project(VecX v) const {
    set_model(v, pack(s, analysis::project(theta(v), ts, l_max)));
    for (std::size_t i = 0; i < lines(); ++i)
      v[line_at(i)] = std::clamp(v[line_at(i)], line_bounds[i].first, line_bounds[i].second);
    return v;
  }
  std::vector<double> predict(const VecX& v) const {
    const Theta t = theta(v);
    std::vector<double> out = simulate_model(s, t.k, t.t, t.l, t.y0, s == ModelStructure::Fopdt ? u0 : t.ub, u, ts);
    if (free_response)
      for (std::size_t k = from; k < y.size(); ++k) out[k] += v[kParams] * std::exp(-time(k) / t.t);
    for (std::size_t i = 0; i < lines(); ++i) {
      const double w = 2.0 * std::numbers::pi * v[line_at(i)], a = v[line_at(i) + 1], b = v[line_at(i) + 2];
      for (std::size_t k = 0; k < y.size(); ++k) out[k] += a * std::cos(w * time(k)) + b * std::sin(w * time(k));
    }
    return out;
  }
  double cost(const std::vector<double>& yhat) const {
    double c = 0.0;
    for (std::size_t k = from; k < y.size(); ++k) c += (y[k] - yhat[k]) * (y[k] - yhat[k]);
    return c;
  }
  VecX residual(const std::vector<double>& yhat) const {
    VecX r(static_cast<Eigen::Index>(counted()));
    for (std::size_t k = from; k < y.size(); ++k) r[static_cast<Eigen::Index>(k - from)] = y[k] - yhat[k];
    return r;
  }
  /// ∂ŷ/∂θ over the counted samples: the model's parameters by central differences (θ projected the
  /// same way as the steps; at a bound — L = 0, T = Ts/10 — one-sided), the rest analytically.
  Eigen::MatrixXd jacobian(const VecX& v) const {
    Eigen::MatrixXd j(static_cast<Eigen::Index>(counted()), size());
    for (int i = 0; i < kParams; ++i) {
      const double h = step_of(i, v);
      VecX lo = v, hi = v;
      lo[i] -= h;
      hi[i] += h;
      lo = project(lo);
      hi = project(hi);
      const double span = hi[i] - lo[i];
      const std::vector<double> a = predict(lo), b = predict(hi);
      for (std::size_t k = from; k < y.size(); ++k) j(static_cast<Eigen::Index>(k - from), i) = (b[k] - a[k]) / span;
    }
    const double t = theta(v).t;
    for (std::size_t k = from; k < y.size(); ++k) {
      const auto row = static_cast<Eigen::Index>(k - from);
      if (free_response) j(row, kParams) = std::exp(-time(k) / t);
      for (std::size_t i = 0; i < lines(); ++i) {
        const Eigen::Index c = line_at(i);
        const double w = 2.0 * std::numbers::pi * v[c], cs = std::cos(w * time(k)), sn = std::sin(w * time(k));
        j(row, c) = 2.0 * std::numbers::pi * time(k) * (-v[c + 1] * sn + v[c + 2] * cs);
        j(row, c + 1) = cs;
        j(row, c + 2) = sn;
      }
    }
    return j;
  }
  double step_of(int i, const VecX& v) const {
    const bool is_l = (s == ModelStructure::Fopdt && i == 2) || (s == ModelStructure::Ipdt && i == 1);
    if (is_l) return 1e-3 * ts;  // within a sample: the modified z-transform is smooth there
    return 1e-6 * std::max(std::abs(v[i]), 1e-3);
  }
  /// θ from the model's parameters and the lines' frequencies: c, a_i, b_i by linear least squares
  /// on the residual of the model alone.
  VecX start(const Theta& t, std::span<const double> lines_hz) const {
    VecX v = VecX::Zero(size());
    set_model(v, pack(s, t));
    for (std::size_t i = 0; i < lines(); ++i) v[line_at(i)] = lines_hz[i];
    v = project(v);
    if (size() == kParams) return v;
    // The linear columns: c's, and each line's a and b (its f column is 0 while a = b = 0).
    const Eigen::MatrixXd j = jacobian(v);
    std::vector<Eigen::Index> linear;
    if (free_response) linear.push_back(kParams);
    for (std::size_t i = 0; i < lines(); ++i) {
      linear.push_back(line_at(i) + 1);
      linear.push_back(line_at(i) + 2);
    }
    Eigen::MatrixXd a(j.rows(), static_cast<Eigen::Index>(linear.size()));
    for (std::size_t c = 0; c < linear.size(); ++c) a.col(static_cast<Eigen::Index>(c)) = j.col(linear[c]);
    const VecX x = a.colPivHouseholderQr().solve(residual(predict(v)));
    for (std::size_t c = 0; c < linear.size(); ++c) v[linear[c]] = x[static_cast<Eigen::Index>(c)];
    return v;
  }
};

/// Levenberg–Marquardt from v.
struct Solution {
  VecX v;
  std::vector<double> yhat;
  double cost = std::numeric_limits<double>::infinity();
  FitStatus status = FitStatus::MaxIterations;
  int iterations = 0;
};

Solution levenberg_marquardt(const Problem& pr, VecX v, const FitSettings& fs) {
  Solution sol;
  sol.v = pr.project(std::move(v));
  sol.yhat = pr.predict(sol.v);
  sol.cost = pr.cost(sol.yhat);
  double mu = 1e-3;
  const Eigen::Index p = pr.size();
  for (int it = 0; it < fs.max_iterations; ++it) {
    sol.iterations = it + 1;
    const Eigen::MatrixXd j = pr.jacobian(sol.v);
    const VecX r = pr.residual(sol.yhat);
    const Eigen::MatrixXd jtj = j.transpose() * j;
    const VecX jtr = j.transpose() * r;
    bool accepted = false;
    for (int tries = 0; tries < 30 && !accepted; ++tries) {
      Eigen::MatrixXd a = jtj;
      for (Eigen::Index i = 0; i < p; ++i) a(i, i) += mu * std::max(jtj(i, i), 1e-30);
      const VecX next = pr.project(sol.v + a.ldlt().solve(jtr));
      std::vector<double> yn = pr.predict(next);
      const double cn = pr.cost(yn);
      if (cn < sol.cost) {
        const double gain_rel = (sol.cost - cn) / std::max(sol.cost, 1e-300);
        sol.v = next;
        sol.yhat = std::move(yn);
        sol.cost = cn;
        mu = std::max(mu / 3.0, 1e-12);
        accepted = true;
        if (gain_rel < fs.relative_tolerance) sol.status = FitStatus::Converged;
      } else {
        mu *= 4.0;
      }
    }
    if (!accepted || sol.status == FitStatus::Converged) {
      sol.status = FitStatus::Converged;  // no step lowers the cost: a minimum
      break;
    }
  }
  return sol;
}

// ---- step 4 -------------------------------------------------------------------------------

/// The residual's autocorrelation r(l)/r(0) at lag l (mean removed beforehand).
double autocorrelation(const VecX& e, Eigen::Index lag, double r0) {
  const Eigen::Index n = e.size() - lag;
  return r0 > 0.0 ? e.head(n).dot(e.tail(n)) / r0 : 0.0;
}

/// The Newey–West σ of the model's parameters (the file comment's step 4) and its M.
std::pair<Vec, int> coloured_sigma(const Eigen::MatrixXd& j, const Eigen::MatrixXd& jtj_inv, const VecX& e) {
  const Eigen::Index n = e.size();
  const double r0 = e.squaredNorm();
  const double band = kWhiteBand / std::sqrt(static_cast<double>(n));
  Eigen::Index first = 1;
  while (first < n / 4 && std::abs(autocorrelation(e, first, r0)) >= band) ++first;
  const Eigen::Index m = std::min<Eigen::Index>(kSigmaLagFactor * first, n / 4);
  Vec sig = Vec::Zero();
  for (int i = 0; i < kParams; ++i) {
    const VecX z = (j * jtj_inv.row(i).transpose()).cwiseProduct(e);
    double var = z.squaredNorm();
    for (Eigen::Index l = 1; l <= m; ++l)
      var += 2.0 * (1.0 - static_cast<double>(l) / static_cast<double>(m + 1)) * z.head(n - l).dot(z.tail(n - l));
    sig[i] = std::sqrt(std::max(0.0, var));
  }
  return {sig, static_cast<int>(m)};
}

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
  if (fit_from_s > 0.0)
    s += "  warm-up " + format_number(fit_from_s) + " s (the loop's record before the experiment, not counted)" +
         (structure == ModelStructure::Fopdt ? ", free response " + format_number(free_response) : std::string()) + "\n";
  if (fit_from_s > 0.0 && fit_from_s < dead_time.value)
    s += "  warning: the warm-up is shorter than L: the model's start is not exact (a longer "
         "identification.warmup_s, or --warmup)\n";
  for (const FittedLine& l : lines)
    s += "  line " + format_number(l.frequency_hz) + " ± " + format_number(l.frequency_sigma_hz) + " Hz, amplitude " +
         format_number(l.amplitude) + (l.found ? " (found in the residual)\n" : " (given)\n");
  s += "  fit (NRMSE) " + format_number(nrmse_percent) + " %, residual rms " + format_number(residual_rms) + "\n";
  s += "  residuals: Ljung–Box Q(20) = " + format_number(ljung_box_q) + (residuals_white() ? " < " : " >= ") +
       format_number(kChi2_20_95) +
       (residuals_white() ? std::string(" (white at 95 %)\n")
                          : " (coloured: unmodelled dynamics or disturbances; σ above from their autocorrelation over " +
                                std::to_string(sigma_lags) + " lags, up to " + format_number(sigma_factor) +
                                "× the white value)\n");
  return s;
}

std::vector<double> find_lines(std::span<const double> e_in, double ts, double f_lo, double f_hi, int max_lines) {
  std::vector<double> found;
  const std::size_t n = e_in.size();
  if (n < static_cast<std::size_t>(kMinSamples) || max_lines <= 0 || !(ts > 0.0) || !(f_hi > f_lo)) return found;
  std::size_t len = 1;
  while (len < 4 * n) len <<= 1;  // 4× zero padding: a line's peak within a quarter of a resolution width
  Periodogram pg(len, 1.0 / ts);
  const double bin = pg.bin_hz();
  const double df = 1.0 / (static_cast<double>(n) * ts);  // the resolution of the record
  std::vector<double> e(e_in.begin(), e_in.end()), mag, left, right;
  const auto near_found = [&](double f) {
    return std::any_of(found.begin(), found.end(), [&](double g) { return std::abs(f - g) < 3.0 * df; });
  };
  const auto lo = static_cast<std::size_t>(std::ceil(f_lo / bin));
  // White noise's periodogram is exponential: above x times its mean with the chance e^{-x} in each
  // of the M = (f_hi − f_lo)/df independent bins searched; the median is ln 2 times the mean. Without
  // the margin a record would show a false line with the chance kLineFalseAlarm; with it, (α/M)^1.5
  // per bin — room for the neighbourhood's median, itself uncertain by some 20 % (about 44
  // independent bins; fewer near 0 Hz, where the neighbourhood is cut off).
  const double bins = std::max(1.0, (f_hi - f_lo) / df);
  const double threshold = kLineFloorMargin * std::log(bins / kLineFalseAlarm) / std::numbers::ln2;
  for (int round = 0; round < max_lines; ++round) {
    pg.compute(e, mag);
    const std::size_t hi = std::min(static_cast<std::size_t>(std::floor(f_hi / bin)), mag.size() - 2);
    std::size_t peak = 0;
    for (std::size_t k = std::max<std::size_t>(lo, 1); k <= hi; ++k)
      if (!near_found(static_cast<double>(k) * bin) && (peak == 0 || mag[k] > mag[peak])) peak = k;
    if (peak == 0) break;
    const double fp = static_cast<double>(peak) * bin;
    // The floor on each side (±25 df, the peak's ±3 df and the other lines left out), and their
    // geometric mean: on a spectrum that slopes (a residual's slow part, the coloured noise's edge)
    // that is the floor at the peak for a power law, where one median pooled over both sides is
    // the lower side's (the peak's own side decides when the other has fewer than 4 bins).
    left.clear();
    right.clear();
    for (std::size_t k = 1; k + 1 < mag.size(); ++k) {
      const double f = static_cast<double>(k) * bin;
      if (std::abs(f - fp) > 25.0 * df || std::abs(f - fp) < 3.0 * df || near_found(f)) continue;
      (f < fp ? left : right).push_back(mag[k] * mag[k]);
    }
    const auto median = [](std::vector<double>& v) {
      std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
      return v[v.size() / 2];
    };
    constexpr std::size_t kMinSide = 4;
    if (left.size() < kMinSide && right.size() < kMinSide) break;
    const double floor = left.size() < kMinSide    ? median(right)
                         : right.size() < kMinSide ? median(left)
                                                   : std::sqrt(median(left) * median(right));
    if (mag[peak] * mag[peak] < threshold * floor) break;
    // Sub-bin: the parabola through the log magnitudes of the peak and its neighbours.
    const double l0 = std::log(std::max(mag[peak - 1], 1e-300)), l1 = std::log(mag[peak]),
                 l2 = std::log(std::max(mag[peak + 1], 1e-300));
    const double den = l0 - 2.0 * l1 + l2;
    const double f = (static_cast<double>(peak) + (den < 0.0 ? 0.5 * (l0 - l2) / den : 0.0)) * bin;
    // The line out of e before the next one is looked for.
    Eigen::MatrixXd a(static_cast<Eigen::Index>(n), 2);
    Eigen::VectorXd b(static_cast<Eigen::Index>(n));
    const double w = 2.0 * std::numbers::pi * f;
    for (std::size_t k = 0; k < n; ++k) {
      const double t = static_cast<double>(k) * ts;
      a(static_cast<Eigen::Index>(k), 0) = std::cos(w * t);
      a(static_cast<Eigen::Index>(k), 1) = std::sin(w * t);
      b[static_cast<Eigen::Index>(k)] = e[k];
    }
    const Eigen::Vector2d x = a.colPivHouseholderQr().solve(b);
    for (std::size_t k = 0; k < n; ++k) e[k] -= (a.row(static_cast<Eigen::Index>(k)) * x)(0);
    found.push_back(f);
  }
  return found;
}

namespace {

// ---- step 4 (at the final θ, over the counted samples) --------------------------------------

/// The fit's quality: NRMSE, residual rms, the residuals' autocorrelation at lags 1..20 and their
/// Ljung–Box Q.
void quality(const Problem& pr, const Solution& sol, std::span<const double> yf, ModelFit& fit) {
  const VecX e = pr.residual(sol.yhat);
  const auto nf = static_cast<double>(pr.counted());
  const VecX ec = e.array() - e.mean();
  const double r0 = ec.squaredNorm();
  for (int lag = 1; lag <= kAutocorrelationLags && lag < ec.size(); ++lag) {
    fit.autocorrelation.push_back(autocorrelation(ec, lag, r0));
    fit.ljung_box_q += fit.autocorrelation.back() * fit.autocorrelation.back() / (nf - lag);
  }
  fit.ljung_box_q *= nf * (nf + 2.0);
  fit.autocorrelation_band = kWhiteBand / std::sqrt(nf);
  const double mean = std::accumulate(yf.begin(), yf.end(), 0.0) / nf;
  double ss = 0.0;
  for (double v : yf) ss += (v - mean) * (v - mean);
  fit.residual_rms = std::sqrt(sol.cost / nf);
  fit.nrmse_percent = ss > 0.0 ? 100.0 * (1.0 - std::sqrt(sol.cost / ss)) : 0.0;
}

/// σ: s² (JᵀJ)⁻¹ for every parameter (returned: the lines' frequencies use it), and for the
/// model's four in `sig` the larger of that and the Newey–West sandwich when quality() found the
/// residuals coloured. A singular JᵀJ leaves σ 0 and the status Singular.
VecX uncertainty(const Problem& pr, const Solution& sol, ModelFit& fit, Vec& sig) {
  const Eigen::MatrixXd j = pr.jacobian(sol.v);
  const Eigen::Index p = pr.size();
  const double s2 = sol.cost / std::max(1.0, static_cast<double>(pr.counted()) - static_cast<double>(p));
  Eigen::FullPivLU<Eigen::MatrixXd> lu(j.transpose() * j);
  VecX white = VecX::Zero(p);
  if (!lu.isInvertible()) {
    fit.status = FitStatus::Singular;
    return white;
  }
  const Eigen::MatrixXd inv = lu.inverse();
  for (Eigen::Index i = 0; i < p; ++i) white[i] = std::sqrt(std::max(0.0, s2 * inv(i, i)));
  for (int i = 0; i < kParams; ++i) sig[i] = white[i];
  if (fit.residuals_white()) return white;
  const auto [coloured, lags] = coloured_sigma(j, inv, pr.residual(sol.yhat));
  fit.sigma_lags = lags;
  const int model_params = fit.structure == ModelStructure::Fopdt ? 3 : 2;  // K, T, L or K, L
  for (int i = 0; i < kParams; ++i) {
    sig[i] = std::max(white[i], coloured[i]);
    if (i < model_params && white[i] > 0.0) fit.sigma_factor = std::max(fit.sigma_factor, coloured[i] / white[i]);
  }
  return white;
}

}  // namespace

ModelFit fit_model(std::span<const double> u, std::span<const double> y, double ts, const FitSettings& fs) {
  ModelFit fit;
  fit.structure = fs.structure;
  if (!record_ok(u, y, ts)) return fit;  // BadRecord
  const std::size_t n = y.size();
  // No record after the warm-up (compared in double: a huge warm-up must not overflow the cast).
  if (!std::isfinite(fs.fit_from_s) || fs.fit_from_s < 0.0 ||
      std::round(fs.fit_from_s / ts) > static_cast<double>(n) - kMinSamples)
    return fit;
  const auto from = static_cast<std::size_t>(std::round(fs.fit_from_s / ts));
  for (double f : fs.lines_hz)
    if (!(f > 0.0) || !(f < 0.5 / ts)) return fit;  // a line the record cannot hold
  const auto uf = u.subspan(from), yf = y.subspan(from);
  if (!excited(uf) || !excited(yf)) {
    fit.status = FitStatus::NoExcitation;
    return fit;
  }
  // 1. The operating point: the command before the fitted part is its first, or the one given.
  const double u0 = fs.operating_u.value_or(u[from]);
  if (!std::isfinite(u0)) return fit;  // BadRecord
  const double span_s = static_cast<double>(n - from) * ts;
  const double l_max = fs.max_dead_time_s > 0.0 ? fs.max_dead_time_s : span_s / 3.0;
  const double df = 1.0 / span_s;
  const double f_lo = 3.0 * df, f_hi = 0.4 / ts;  // a line has three periods in the record at least

  const auto problem = [&](const std::vector<double>& lines, std::size_t given) {
    Problem pr{fs.structure, u, y, u0, ts, l_max, from, from > 0 && fs.structure == ModelStructure::Fopdt, {}};
    for (std::size_t i = 0; i < lines.size(); ++i) {
      // A given line is known roughly (the drive train, the retuner); a found one within its peak.
      const double w = i < given ? 0.2 * lines[i] : 2.0 * df;
      pr.line_bounds.emplace_back(std::max(lines[i] - w, 0.5 * df), std::min(lines[i] + w, 0.5 / ts));
    }
    return pr;
  };
  // 2.–3. From the integral method (or the start given), and for more lines from the previous θ too.
  const auto solve = [&](const Problem& pr, const std::vector<double>& lines, const std::optional<Theta>& previous) {
    Initial init;
    if (fs.initial) init.theta = {fs.initial->gain, fs.initial->time_constant_s, fs.initial->dead_time_s, yf[0], u0};
    else init = integral_initialisation(fs.structure, uf, yf, u0, ts, fs, lines);
    std::pair<Solution, double> best{levenberg_marquardt(pr, pr.start(init.theta, lines), fs), init.theta.l};
    if (previous) {
      Solution other = levenberg_marquardt(pr, pr.start(*previous, lines), fs);
      if (other.cost < best.first.cost) best = {std::move(other), previous->l};
    }
    return best;
  };
  std::vector<double> lines = fs.lines_hz;
  Problem pr = problem(lines, lines.size());
  auto [sol, initial_l] = solve(pr, lines, std::nullopt);
  std::size_t found_from = lines.size();
  if (fs.find_lines && static_cast<int>(lines.size()) < fs.max_lines) {
    const std::vector<double> more =
        find_lines(std::span<const double>(pr.residual(sol.yhat).data(), pr.counted()), ts, f_lo, f_hi,
                   fs.max_lines - static_cast<int>(lines.size()));
    if (!more.empty()) {
      const Theta previous = pr.theta(sol.v);
      lines.insert(lines.end(), more.begin(), more.end());
      pr = problem(lines, found_from);
      std::tie(sol, initial_l) = solve(pr, lines, previous);
    }
  }
  fit.status = sol.status;
  fit.iterations = sol.iterations;
  fit.initial_dead_time_s = initial_l;
  const Theta theta = pr.theta(sol.v);

  // 4. Quality, then uncertainty, at the final θ, over the counted samples.
  quality(pr, sol, yf, fit);
  Vec sig = Vec::Zero();
  const VecX white = uncertainty(pr, sol, fit, sig);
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
  fit.fit_from_s = static_cast<double>(from) * ts;
  if (pr.free_response) fit.free_response = sol.v[kParams];
  for (std::size_t i = 0; i < pr.lines(); ++i) {
    const Eigen::Index c = pr.line_at(i);
    fit.lines.push_back({.frequency_hz = sol.v[c],
                         .frequency_sigma_hz = white[c],
                         .amplitude = std::hypot(sol.v[c + 1], sol.v[c + 2]),
                         .found = i >= found_from});
  }
  fit.y_fit = std::move(sol.yhat);
  return fit;
}

}  // namespace pdr::analysis
