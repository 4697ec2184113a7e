#include "control/stability.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <limits>
#include <stdexcept>
#include <vector>

#include "common/format.hpp"

namespace pdr::control {

namespace {

std::complex<double> quasi(const Polynomial& p, const Polynomial& q, double l, double w) {
  const std::complex<double> s(0.0, w);
  return evaluate(p, s) + evaluate(q, s) * std::exp(-s * l);
}

// Work limits that keep every count bounded, whatever the coefficients: a count that would need more
// is refused as inconclusive (the design is then refused with the reason), never run for minutes.
constexpr int kMaxDepth = 40;                  // bisections of one grid step
constexpr long kMaxEvaluations = 4'000'000;    // f(jω) evaluations of one count
constexpr double kMaxGridPoints = 2e6;         // linear grid steps of π/(8L) up to ω_max
constexpr int kMaxOctaves = 200;               // doublings of ω_max while |q/p| is not yet small

struct ArgWalk {
  const Polynomial& p;
  const Polynomial& q;
  double l;
  double floor_abs;
  long evaluations = 0;

  std::complex<double> at(double w) {
    if (++evaluations > kMaxEvaluations)
      throw std::invalid_argument("count_rhp_zeros: inconclusive: more than " + std::to_string(kMaxEvaluations) +
                                  " evaluations of f(jω)");
    const std::complex<double> f = quasi(p, q, l, w);
    if (!std::isfinite(f.real()) || !std::isfinite(f.imag()))
      throw std::invalid_argument("count_rhp_zeros: f(jω) overflows at ω = " + format_number(w) + " rad/s");
    if (std::abs(f) < floor_abs)
      throw std::invalid_argument("count_rhp_zeros: f(jω) vanishes near ω = " + format_number(w) + " rad/s");
    return f;
  }

  // The change of arg f between w0 and w1, subdividing until each step turns < 0.3 rad.
  double change(double w0, double w1, std::complex<double> f0, std::complex<double> f1, int depth) {
    const double d = std::arg(f1 / f0);
    if (std::abs(d) < 0.3 && depth > 2) return d;
    if (depth > kMaxDepth) throw std::invalid_argument("count_rhp_zeros: no convergence (zero near the imaginary axis)");
    const double wm = 0.5 * (w0 + w1);
    const std::complex<double> fm = at(wm);
    return change(w0, wm, f0, fm, depth + 1) + change(wm, w1, fm, f1, depth + 1);
  }
};

bool all_finite(const Polynomial& p) {
  return std::all_of(p.begin(), p.end(), [](double c) { return std::isfinite(c); });
}

}  // namespace

int count_rhp_zeros(const Polynomial& p_in, const Polynomial& q_in, double l) {
  if (!all_finite(p_in) || !all_finite(q_in))
    throw std::invalid_argument("count_rhp_zeros: a coefficient is not finite (the design's numbers overflow)");
  if (!(l >= 0.0) || !std::isfinite(l)) throw std::invalid_argument("count_rhp_zeros: L must be finite and >= 0");
  const Polynomial p = trim(p_in), q = trim(q_in);
  const int n = degree(p);
  const bool q_zero = q.size() == 1 && q[0] == 0.0;
  if (!q_zero && n <= degree(q))
    throw std::invalid_argument("count_rhp_zeros: deg p must exceed deg q (retarded type)");
  const double scale = std::max(std::abs(evaluate(p, 0.0) + evaluate(q, 0.0)), 1e-300);
  const double floor_abs = 1e-10 * scale;
  if (std::abs(evaluate(p, 0.0) + evaluate(q, 0.0)) < 1e-12)
    throw std::invalid_argument("count_rhp_zeros: f(0) = 0 (a zero at s = 0)");
  // ω_max: beyond it |q/p| < 0.2 for good (checked over four octaves).
  double w_max = 1.0;
  auto ratio = [&](double w) {
    const std::complex<double> s(0.0, w);
    return std::abs(evaluate(q, s) / evaluate(p, s));
  };
  bool bounded = false;
  for (int i = 0; i < kMaxOctaves && !bounded; ++i) {
    bounded = true;
    for (double m : {1.0, 2.0, 4.0, 8.0, 16.0}) bounded = bounded && ratio(w_max * m) < 0.2;
    if (!bounded) w_max *= 2.0;
  }
  if (!bounded)
    throw std::invalid_argument("count_rhp_zeros: inconclusive: |q/p| does not fall below 0.2 up to ω = " +
                                format_number(w_max) + " rad/s");
  if (l > 0.0 && w_max * 8.0 * l / std::numbers::pi > kMaxGridPoints)
    throw std::invalid_argument("count_rhp_zeros: inconclusive: the delay term stays significant up to ω = " +
                                format_number(w_max) + " rad/s, too far to sweep for L = " + format_number(l) + " s");
  // Grid on [0, ω_max]: steps of at most π/(8L) (the delay's rotation) and log-spaced from 1e-6.
  std::vector<double> grid{0.0};
  for (double w = 1e-6; w < w_max; w *= 1.05) grid.push_back(w);
  if (l > 0.0)
    for (double w = 0.0; w < w_max; w += std::numbers::pi / (8.0 * l)) grid.push_back(w);
  grid.push_back(w_max);
  std::sort(grid.begin(), grid.end());
  grid.erase(std::unique(grid.begin(), grid.end()), grid.end());
  ArgWalk walk{p, q, l, floor_abs};
  double total = 0.0;
  std::complex<double> prev = walk.at(grid[0]);
  for (std::size_t i = 1; i < grid.size(); ++i) {
    const std::complex<double> cur = walk.at(grid[i]);
    total += walk.change(grid[i - 1], grid[i], prev, cur, 0);
    prev = cur;
  }
  // Tail ω_max -> ∞: f = p (1 + q e^{-Ls}/p) with |q/p| < 0.2, so the second factor's arg ends at 0.
  double tail_p = 0.0;
  std::complex<double> pp = evaluate(p, std::complex<double>(0.0, w_max));
  for (double w = w_max * 1.01; w < w_max * 1e9; w *= 1.01) {
    const std::complex<double> pc = evaluate(p, std::complex<double>(0.0, w));
    tail_p += std::arg(pc / pp);
    pp = pc;
  }
  const std::complex<double> s(0.0, w_max);
  const std::complex<double> x = q_zero ? 0.0 : evaluate(q, s) * std::exp(-s * l) / evaluate(p, s);
  total += tail_p - std::arg(1.0 + x);
  // Remaining arg change of p beyond 1e9 ω_max is negligible for the degrees used here.
  const double count = 0.5 * n - total / std::numbers::pi;
  if (!std::isfinite(count)) throw std::invalid_argument("count_rhp_zeros: inconclusive: the count is not finite");
  const double rounded = std::round(count);
  if (std::abs(count - rounded) > 0.1)
    throw std::invalid_argument("count_rhp_zeros: inconclusive count " + format_number(count));
  return static_cast<int>(rounded);
}

RobustnessCertificate certify(const std::function<std::complex<double>(double)>& h, double ripple_rad_s,
                              double omega_max_rad_s) {
  // A coarse scan (8 points per ripple period from 1 rad/s to Nyquist, log-spaced below) finds
  // every local maximum; each one within 80 % of the largest is then refined by golden section
  // inside its bracket, so a peak between two grid points is not missed.
  if (!(omega_max_rad_s > 0.0) || !std::isfinite(omega_max_rad_s))
    throw std::invalid_argument("certify: the Nyquist frequency must be finite and > 0");
  RobustnessCertificate c;
  std::vector<double> w, a;
  auto visit = [&](double x) {
    w.push_back(x);
    a.push_back(std::abs(h(x)));
  };
  for (double x = 1e-4; x < std::min(1.0, omega_max_rad_s); x *= 1.02) visit(x);
  const double step = ripple_rad_s > 0.0 ? ripple_rad_s / 8.0 : 0.01;
  const double linear_end = std::min(omega_max_rad_s, std::max(1.0, step * 1e6));
  for (double x = 1.0; x < linear_end; x += step) visit(x);
  for (double x = linear_end; x <= omega_max_rad_s; x *= 1.002) visit(x);
  visit(omega_max_rad_s);
  c.grid_points = w.size();
  const double coarse_max = *std::max_element(a.begin(), a.end());
  c.max_abs_h = coarse_max;
  c.omega_at_max_rad_s = w[static_cast<std::size_t>(std::max_element(a.begin(), a.end()) - a.begin())];
  for (std::size_t i = 1; i + 1 < w.size(); ++i) {
    if (!(a[i] >= a[i - 1] && a[i] >= a[i + 1]) || a[i] < 0.8 * coarse_max) continue;
    double lo = w[i - 1], hi = w[i + 1];
    const double g = 0.5 * (std::sqrt(5.0) - 1.0);
    double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
    double f1 = std::abs(h(x1)), f2 = std::abs(h(x2));
    for (int it = 0; it < 40; ++it) {
      if (f1 > f2) {
        hi = x2;
        x2 = x1;
        f2 = f1;
        x1 = hi - g * (hi - lo);
        f1 = std::abs(h(x1));
      } else {
        lo = x1;
        x1 = x2;
        f1 = f2;
        x2 = lo + g * (hi - lo);
        f2 = std::abs(h(x2));
      }
      c.grid_points += 1;
    }
    const double x = 0.5 * (lo + hi), v = std::abs(h(x));
    if (v > c.max_abs_h) {
      c.max_abs_h = v;
      c.omega_at_max_rad_s = x;
    }
  }
  c.admissible_delta = c.max_abs_h > 0.0 ? 1.0 / c.max_abs_h : std::numeric_limits<double>::infinity();
  return c;
}

}  // namespace pdr::control
