#include "analysis/relay_estimate.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <utility>
#include <limits>
#include <vector>

#include "common/format.hpp"

namespace pdr::analysis {

namespace {

constexpr double kPeakWindow = 0.05;  ///< the corner fit around an extreme spans ±this share of the period

struct Cycle {
  std::size_t rise, fall, next_rise;  ///< sample indices of the switches low→high, high→low, low→high
};

// ---- step 2 ----

/// The switches of u: indices where it goes high (rises) and low (falls). A side is u beyond half of
/// its step from u0, so a command that merely wanders about u0 (before the relay) is no switch.
std::vector<Cycle> find_cycles(std::span<const double> u, const RelaySettings& rs, std::size_t first) {
  std::vector<std::size_t> rises, falls;
  bool high = u[first] > rs.u0;
  for (std::size_t k = first + 1; k < u.size(); ++k) {
    if (!high && u[k] > rs.u0 + 0.5 * rs.d_high) {
      high = true;
      rises.push_back(k);
    } else if (high && u[k] < rs.u0 - 0.5 * rs.d_low) {
      high = false;
      falls.push_back(k);
    }
  }
  std::vector<Cycle> out;
  for (std::size_t i = 0; i + 1 < rises.size(); ++i) {
    const auto f = std::upper_bound(falls.begin(), falls.end(), rises[i]);
    if (f == falls.end() || *f >= rises[i + 1]) continue;
    out.push_back({rises[i], *f, rises[i + 1]});
  }
  return out;
}

/// Two arcs meeting at t0 (y = c + a1 t + b1 t² before, c + a2 t + b2 t² after, t relative to t0),
/// fitted by least squares over [lo, hi): their residual and the corner value c.
std::pair<double, double> corner_fit(std::span<const double> y, std::size_t lo, std::size_t hi, double t0) {
  Eigen::MatrixXd a(static_cast<Eigen::Index>(hi - lo), 5);
  Eigen::VectorXd b(static_cast<Eigen::Index>(hi - lo));
  for (std::size_t k = lo; k < hi; ++k) {
    const double t = static_cast<double>(k) - t0, l = std::min(t, 0.0), r = std::max(t, 0.0);
    a.row(static_cast<Eigen::Index>(k - lo)) << 1.0, l, l * l, r, r * r;
    b[static_cast<Eigen::Index>(k - lo)] = y[k];
  }
  const Eigen::VectorXd c = a.colPivHouseholderQr().solve(b);
  return {(a * c - b).squaredNorm(), c[0]};
}

/// The extreme of y over [from, to) (a maximum when `max`). A FOPDT's output turns with a corner
/// (its input switched at once, L earlier), not a smooth peak: two arcs meeting at t0 are fitted
/// over ±w samples, t0 on a whole-sample grid near the extreme sample and then a quarter-sample one
/// near the best, and the corner of the best fit is the extreme — not the noisiest sample.
double extreme(std::span<const double> y, std::size_t from, std::size_t to, std::size_t w, bool max) {
  std::size_t at = from;
  for (std::size_t k = from; k < to; ++k)
    if (max ? y[k] > y[at] : y[k] < y[at]) at = k;
  const std::size_t lo = at > from + w ? at - w : from, hi = std::min(to, at + w + 1);
  if (hi - lo < 8) return y[at];
  const auto search = [&](double from_t0, double to_t0, double step, double& best_t0) {
    double best_rss = std::numeric_limits<double>::infinity(), best_c = y[at];
    for (double t0 = from_t0; t0 <= to_t0; t0 += step) {
      const auto [rss, c] = corner_fit(y, lo, hi, t0);
      if (rss < best_rss) {
        best_rss = rss;
        best_c = c;
        best_t0 = t0;
      }
    }
    return best_c;
  };
  const double half = static_cast<double>(w) / 2.0, a = static_cast<double>(at);
  double t0 = a;
  (void)search(std::max(static_cast<double>(lo) + 2, a - half), std::min(static_cast<double>(hi) - 3, a + half), 1.0, t0);
  return search(t0 - 1.0, t0 + 1.0, 0.25, t0);
}

}  // namespace

const char* to_string(RelayStatus s) noexcept {
  switch (s) {
    case RelayStatus::Ok: return "ok";
    case RelayStatus::TooFewCycles: return "too few cycles";
    case RelayStatus::Symmetric: return "symmetric relay (no gain)";
    case RelayStatus::NotFopdt: return "not a FOPDT's limit cycle";
    case RelayStatus::BadRecord: return "bad record";
    case RelayStatus::NoOperatingPoint: return "no still stretch at u0 before the relay";
  }
  return "unknown";
}

std::string RelayEstimate::report() const {
  const auto n = [](double v) { return format_number(v); };
  return std::string("relay: ") + to_string(status) + ", " + std::to_string(cycles) + " periods of " + n(period_s) +
         " s (on " + n(t_on_s) + " s, off " + n(t_off_s) + " s), Δy " + n(y_min) + " .. " + n(y_max) +
         ": K = " + n(gain) + ", T = " + n(time_constant_s) + " s, L = " + n(dead_time_s) + " s";
}

RelayEstimate estimate_relay(std::span<const double> u, std::span<const double> y, double ts,
                             const RelaySettings& rs) {
  RelayEstimate r;
  if (u.size() != y.size() || !(ts > 0.0) || !std::isfinite(ts)) return r;
  for (std::size_t k = 0; k < u.size(); ++k)
    if (!std::isfinite(u[k]) || !std::isfinite(y[k])) return r;
  if (std::abs(rs.d_high - rs.d_low) <= 1e-9 * std::max(rs.d_high, rs.d_low)) {
    r.status = RelayStatus::Symmetric;
    return r;
  }

  // 1. Operating point: the mean of y while u is still at u0, before the relay's first side.
  std::size_t first = 0;
  const double half = 0.5 * std::min(rs.d_high, rs.d_low);
  while (first < u.size() && std::abs(u[first] - rs.u0) < half) ++first;
  if (first < 10 || first >= u.size()) {
    r.status = RelayStatus::NoOperatingPoint;
    return r;
  }
  double y0 = 0.0;
  for (std::size_t k = 0; k < first; ++k) y0 += y[k] / static_cast<double>(first);
  r.y0 = y0;
  const double h = rs.d_high, l = rs.d_low;
  const double y_up = rs.y_ref - y0 + rs.hysteresis, y_dn = rs.y_ref - y0 - rs.hysteresis;

  // 2. Cycles after the transient.
  std::vector<Cycle> cycles = find_cycles(u, rs, first);
  if (static_cast<int>(cycles.size()) < rs.skip_cycles + 2) {
    r.status = RelayStatus::TooFewCycles;
    return r;
  }
  cycles.erase(cycles.begin(), cycles.begin() + rs.skip_cycles);
  // A period counts only with its dip (in the next high phase, as long as this one) inside the record.
  while (!cycles.empty() && cycles.back().next_rise + (cycles.back().fall - cycles.back().rise) > y.size())
    cycles.pop_back();
  if (cycles.size() < 2) {
    r.status = RelayStatus::TooFewCycles;
    return r;
  }
  r.cycles = static_cast<int>(cycles.size());
  double sum_u = 0.0, sum_y = 0.0, n = 0.0;
  for (const Cycle& c : cycles) {
    const double period = static_cast<double>(c.next_rise - c.rise) * ts;
    r.period_s += period / r.cycles;
    r.t_on_s += static_cast<double>(c.fall - c.rise) * ts / r.cycles;
    r.t_off_s += static_cast<double>(c.next_rise - c.fall) * ts / r.cycles;
    const auto w = static_cast<std::size_t>(std::max(2.0, kPeakWindow * static_cast<double>(c.next_rise - c.rise)));
    // The output peaks in the low phase (L after the fall) and dips in the next high phase.
    r.y_max += (extreme(y, c.fall, c.next_rise, w, true) - y0) / r.cycles;
    const std::size_t dip_end = c.next_rise + (c.fall - c.rise);
    r.y_min += (extreme(y, c.next_rise, dip_end, w, false) - y0) / r.cycles;
    for (std::size_t k = c.rise; k < c.next_rise; ++k) {
      sum_u += u[k] - rs.u0;
      sum_y += y[k] - y0;
      n += 1.0;
    }
  }

  // 3. K from the means over whole periods.
  const double k = (sum_y / n) / (sum_u / n);
  r.gain = k;

  // 4. T and L from the exact relations.
  const double x_hi = (k * h - r.y_max) / (k * h - y_up);
  const double x_lo = (r.y_min + k * l) / (y_dn + k * l);
  const double x = 0.5 * (x_hi + x_lo);
  if (!(k > 0.0) || !(x > 0.0 && x < 1.0) || !(k * h > r.y_max) || !(r.y_min > -k * l)) {
    r.status = RelayStatus::NotFopdt;
    return r;
  }
  const double den_on = std::log((k * h - r.y_min) / (k * h - y_up)) - std::log(x);
  const double den_off = std::log((r.y_max + k * l) / (y_dn + k * l)) - std::log(x);
  const double t = 0.5 * (r.t_on_s / den_on + r.t_off_s / den_off);
  if (!(t > 0.0) || !std::isfinite(t)) {
    r.status = RelayStatus::NotFopdt;
    return r;
  }
  r.time_constant_s = t;
  r.dead_time_s = -t * std::log(x);
  r.status = RelayStatus::Ok;
  return r;
}

}  // namespace pdr::analysis
