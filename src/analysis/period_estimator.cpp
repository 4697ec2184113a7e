#include "analysis/period_estimator.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace pdr::analysis {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

std::size_t next_pow2(std::size_t n) {
  std::size_t p = 1;
  while (p < n) p <<= 1;
  return p;
}

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

// Golden-section minimum of f on [a, b].
template <class F>
double golden_min(F&& f, double a, double b, int iterations) {
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double c = b - g * (b - a), d = a + g * (b - a);
  double fc = f(c), fd = f(d);
  for (int i = 0; i < iterations; ++i) {
    if (fc < fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - g * (b - a);
      fc = f(c);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + g * (b - a);
      fd = f(d);
    }
  }
  return 0.5 * (a + b);
}

}  // namespace

PeriodEstimator::PeriodEstimator(const Params& p)
    : p_(p),
      welch_(next_pow2(static_cast<std::size_t>(std::ceil(p.segment_s * p.rate_hz))), p.rate_hz),
      periodogram_(4 * next_pow2(static_cast<std::size_t>(std::ceil(p.max_window_s * p.rate_hz))), p.rate_hz) {
  if (!(p.rate_hz > 0.0)) throw std::invalid_argument("analysis rate must be > 0");
  if (!(p.segment_s > 0.0) || !(p.max_window_s >= p.segment_s))
    throw std::invalid_argument("analysis: need 0 < segment_s <= max_window_s");
  if (!(p.min_frequency_hz > 0.0) || !(p.max_frequency_hz > p.min_frequency_hz) ||
      !(p.max_frequency_hz <= 0.45 * p.rate_hz))
    throw std::invalid_argument("analysis: need 0 < min_frequency_hz < max_frequency_hz <= 0.45 rate (" +
                                fmt(0.45 * p.rate_hz) + " Hz)");
  if (!(p.line_threshold > 1.0)) throw std::invalid_argument("analysis: line_threshold must be > 1");
  if (!(p.tau_max_s > p.tau_min_s) || !(p.tau_min_s > 0.0))
    throw std::invalid_argument("analysis: need 0 < tau_min_s < tau_max_s");
  if (p.max_harmonic < 1) throw std::invalid_argument("analysis: max_harmonic must be >= 1");
}

std::vector<Line> PeriodEstimator::detect_lines(std::span<const double> x) {
  std::vector<Line> lines;
  if (welch_.compute(x, psd_) == 0) return lines;
  const double bin = welch_.bin_hz();
  const auto nb = static_cast<long>(psd_.size());
  const long k_lo = std::max(1L, static_cast<long>(std::ceil(p_.min_frequency_hz / bin)));
  const long k_hi = std::min(nb - 2, static_cast<long>(std::floor(p_.max_frequency_hz / bin)));
  std::vector<double> neighbourhood;
  neighbourhood.reserve(32);
  // A floor comes from the ±12 bins around a maximum, its own ±2 left out, and also the peak bins
  // (±1) of the lines found so far: harmonics 4.7 bins apart (0.23 Hz at 20 s segments) otherwise
  // fill the neighbourhood with their main lobes and hide each other. What the exclusions leave is
  // lopsided, so on a sloping (coloured) spectrum the floor is the geometric mean of the left and
  // the right medians (≥ 3 bins each), else the median of what is left (≥ 6 bins), else the plain
  // median. The lines are found by iterating from the plain median until they no longer change.
  std::vector<long> maxima;
  for (long k = k_lo; k <= k_hi; ++k)
    if (psd_[k] >= psd_[k - 1] && psd_[k] > psd_[k + 1]) maxima.push_back(k);
  std::vector<int> near_line(static_cast<std::size_t>(nb), 0);
  std::vector<std::pair<long, double>> candidates;
  for (int pass = 0; pass < 4; ++pass) {
    std::vector<std::pair<long, double>> found;
    for (long k : maxima) {
      auto median = [](std::vector<double>& v) {
        std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
        return v[v.size() / 2];
      };
      std::vector<double> left, right;
      for (long j = std::max(1L, k - 12); j <= std::min(nb - 1, k + 12); ++j)
        if (std::abs(j - k) > 2 && near_line[j] == 0) (j < k ? left : right).push_back(psd_[j]);
      double floor;
      if (left.size() >= 3 && right.size() >= 3) {
        floor = std::sqrt(median(left) * median(right));
      } else {
        neighbourhood.clear();
        neighbourhood.insert(neighbourhood.end(), left.begin(), left.end());
        neighbourhood.insert(neighbourhood.end(), right.begin(), right.end());
        if (neighbourhood.size() < 6) {
          neighbourhood.clear();
          for (long j = std::max(1L, k - 12); j <= std::min(nb - 1, k + 12); ++j)
            if (std::abs(j - k) > 2) neighbourhood.push_back(psd_[j]);
        }
        floor = median(neighbourhood);
      }
      floor = std::max(floor, 1e-300);
      if (psd_[k] > p_.line_threshold * floor) found.emplace_back(k, psd_[k] / floor);
    }
    bool same = found.size() == candidates.size();
    for (std::size_t i = 0; same && i < found.size(); ++i) same = found[i].first == candidates[i].first;
    candidates = std::move(found);
    if (same) break;
    std::fill(near_line.begin(), near_line.end(), 0);
    for (auto [k, snr] : candidates)
      for (long j = std::max(0L, k - 1); j <= std::min(nb - 1, k + 1); ++j) ++near_line[j];
  }
  if (candidates.empty()) return lines;
  double largest = 0.0;
  for (auto [k, snr] : candidates) largest = std::max(largest, psd_[k]);
  periodogram_.compute(x, magnitude_);
  const double fine = periodogram_.bin_hz();
  for (auto [k, snr] : candidates) {
    if (psd_[k] < p_.line_relative * largest) continue;
    // The peak of the fine spectrum within ±1.5 Welch bins, then a parabola through log |X|.
    const auto lo = static_cast<long>(std::floor((static_cast<double>(k) - 1.5) * bin / fine));
    const auto hi = static_cast<long>(std::ceil((static_cast<double>(k) + 1.5) * bin / fine));
    long m = std::max(1L, lo);
    for (long j = std::max(1L, lo); j <= std::min(hi, static_cast<long>(magnitude_.size()) - 2); ++j)
      if (magnitude_[j] > magnitude_[m]) m = j;
    double f = static_cast<double>(m) * fine;
    if (m >= 1 && m + 1 < static_cast<long>(magnitude_.size())) {
      const double a = std::log(std::max(magnitude_[m - 1], 1e-300));
      const double b = std::log(std::max(magnitude_[m], 1e-300));
      const double c = std::log(std::max(magnitude_[m + 1], 1e-300));
      const double den = a - 2.0 * b + c;
      if (den < 0.0) f = (static_cast<double>(m) + 0.5 * (a - c) / den) * fine;
    }
    lines.push_back({f, psd_[k], snr, 0, 0.0, std::max(psd_[k] / snr, 1e-300)});
  }
  // Strongest first; two maxima within 2 Welch bins are one line.
  std::sort(lines.begin(), lines.end(), [](const Line& a, const Line& b) { return a.power > b.power; });
  std::vector<Line> unique;
  for (const Line& l : lines) {
    bool close = false;
    for (const Line& u : unique) close = close || std::abs(u.frequency_hz - l.frequency_hz) < 2.0 * bin;
    if (!close) unique.push_back(l);
  }
  return unique;
}

double PeriodEstimator::harmonic_residual(std::span<const double> x, double f0_hz,
                                          const std::vector<int>& harmonics) const {
  return harmonic_fit(x, f0_hz, harmonics, nullptr);
}

double PeriodEstimator::harmonic_fit(std::span<const double> x, double f0_hz, const std::vector<int>& harmonics,
                                     std::vector<double>* amplitudes) const {
  const int h = static_cast<int>(harmonics.size());
  const int p = 1 + 2 * h;
  Eigen::MatrixXd ata = Eigen::MatrixXd::Zero(p, p);
  Eigen::VectorXd atx = Eigen::VectorXd::Zero(p);
  Eigen::VectorXd a(p);
  std::vector<double> c(h, 1.0), s(h, 0.0), cd(h), sd(h);
  for (int i = 0; i < h; ++i) {
    const double d = kTwoPi * harmonics[i] * f0_hz / p_.rate_hz;
    cd[i] = std::cos(d);
    sd[i] = std::sin(d);
  }
  double xtx = 0.0;
  for (double xn : x) {
    a(0) = 1.0;
    for (int i = 0; i < h; ++i) {
      a(1 + 2 * i) = c[i];
      a(2 + 2 * i) = s[i];
      const double cn = c[i] * cd[i] - s[i] * sd[i];
      s[i] = s[i] * cd[i] + c[i] * sd[i];
      c[i] = cn;
    }
    ata.selfadjointView<Eigen::Lower>().rankUpdate(a);
    atx += a * xn;
    xtx += xn * xn;
  }
  ata = ata.selfadjointView<Eigen::Lower>();
  const Eigen::VectorXd coef = ata.ldlt().solve(atx);
  if (amplitudes) {
    amplitudes->resize(h);
    for (int i = 0; i < h; ++i) (*amplitudes)[i] = std::hypot(coef(1 + 2 * i), coef(2 + 2 * i));
  }
  return std::max(0.0, xtx - atx.dot(coef));
}

Estimate PeriodEstimator::analyze(std::span<const double> x) {
  Estimate est;
  const double window_s = static_cast<double>(x.size()) / p_.rate_hz;
  est.lines = detect_lines(x);
  if (est.lines.empty()) {
    est.reason = "no line stands " + fmt(p_.line_threshold) + "x above the noise floor";
    return est;
  }
  const double mean = std::accumulate(x.begin(), x.end(), 0.0) / static_cast<double>(x.size());
  double r0 = 0.0;
  for (double v : x) r0 += (v - mean) * (v - mean);

  // Strong lines (2x the detection threshold and within 20 dB of the largest) decide the period;
  // weaker ones count only where they are harmonics of it (a random peak must not set f0).
  const double largest = est.lines.front().power;
  auto strong = [&](const Line& l) { return l.snr >= 2.0 * p_.line_threshold && l.power >= 0.01 * largest; };
  // Tolerant GCD: the largest f0 = f_strongest / n that explains every strong line as a harmonic.
  const double tol = 0.3 / window_s;
  const double f_s = est.lines.front().frequency_hz;
  if (f_s < 2.5 / window_s) {
    est.reason = "the strongest line (" + fmt(f_s) + " Hz) has fewer than 2.5 periods in the " + fmt(window_s) + " s window";
    return est;
  }
  double f0 = 0.0;
  int n_found = 0;
  for (int n = 1; n <= p_.max_harmonic; ++n) {
    const double f0c = f_s / n;
    if (f0c < 2.5 / window_s) break;
    bool all = true;
    for (const Line& l : est.lines) {
      if (!strong(l)) continue;
      const double h = std::round(l.frequency_hz / f0c);
      all = all && h >= 1.0 && h <= p_.max_harmonic &&
            std::abs(l.frequency_hz - h * f0c) <= tol * (1.0 + h / n);
    }
    if (all) {
      f0 = f0c;
      n_found = n;
      break;
    }
  }
  auto fitted = [&](const std::string& why) {
    // τ minimizing J(τ) = Σ P_i |1 - e^{-j2πf_i(L+τ)}|² over the buffer.
    double p_sum = 0.0, f_max = 0.0;
    for (const Line& l : est.lines) {
      p_sum += l.power;
      f_max = std::max(f_max, l.frequency_hz);
    }
    auto j = [&](double tau) {
      double acc = 0.0;
      for (const Line& l : est.lines)
        acc += l.power * 2.0 * (1.0 - std::cos(kTwoPi * l.frequency_hz * (p_.dead_time_s + tau)));
      return acc / p_sum;
    };
    const double step = 1.0 / (40.0 * f_max);
    double best = p_.tau_min_s, jbest = j(best);
    for (double tau = p_.tau_min_s; tau <= p_.tau_max_s; tau += step) {
      const double v = j(tau);
      if (v < jbest - 1e-12) {
        jbest = v;
        best = tau;
      }
    }
    best = golden_min(j, std::max(p_.tau_min_s, best - step), std::min(p_.tau_max_s, best + step), 60);
    jbest = j(best);
    est.j_normalized = jbest;
    if (jbest > p_.j_max) {
      est.kind = Estimate::Kind::None;
      est.reason = why + "; no tau in [" + fmt(p_.tau_min_s) + ", " + fmt(p_.tau_max_s) + "] s fits: J/sum(P) = " +
                   fmt(jbest) + " > " + fmt(p_.j_max);
      return est;
    }
    // A small J is only as good as the lines' frequencies: an error δf_i leaves 2π δf_i (L + τ) at
    // line i. With each line's own σ (the one-line bound of the f0 fit below; A from the fit, or
    // from its Welch peak A² = 6 P/N_seg), the worst r = 2π (L + τ) 2σ_i counts like the
    // Harmonic estimate's residual.
    const double n3 = std::pow(static_cast<double>(x.size()), 3);
    const double n_seg = static_cast<double>(2 * (welch_.bins() - 1));
    double r_freq = 0.0;
    for (const Line& l : est.lines) {
      const double a2 = l.amplitude > 0.0 ? l.amplitude * l.amplitude : 6.0 * l.power / n_seg;
      const double sd = std::sqrt(24.0 * p_.rate_hz * p_.rate_hz * l.floor / (kTwoPi * kTwoPi * a2 * n3));
      r_freq = std::max(r_freq, kTwoPi * (p_.dead_time_s + best) * 2.0 * sd);
    }
    est.kind = Estimate::Kind::Fitted;
    est.tau_s = best;
    est.sigma_s = 0.5 * (p_.dead_time_s + best);
    est.predicted_residual = std::sqrt(jbest) + r_freq;
    est.confidence =
        std::clamp(std::min(1.0 - jbest / p_.j_max, 1.0 - r_freq / p_.residual_target), 0.0, 1.0);
    est.reason = why + "; tau minimizes J(tau): J/sum(P) = " + fmt(jbest);
    return est;
  };
  if (n_found == 0) return fitted("the lines share no period");

  // Harmonic numbers and the weighted least-squares start f0 = Σ P h f / Σ P h²; weak lines that
  // are not harmonics are dropped.
  std::size_t dropped = 0;
  {
    std::vector<Line> kept;
    for (const Line& l : est.lines) {
      const double h = std::round(l.frequency_hz / f0);
      if (strong(l) || (h >= 1.0 && h <= p_.max_harmonic && std::abs(l.frequency_hz - h * f0) <= tol * (1.0 + h / n_found)))
        kept.push_back(l);
      else
        ++dropped;
    }
    est.lines = kept;
  }
  std::vector<int> harmonics;
  double num = 0.0, den = 0.0;
  for (Line& l : est.lines) {
    l.harmonic = static_cast<int>(std::lround(l.frequency_hz / f0));
    num += l.power * l.harmonic * l.frequency_hz;
    den += l.power * l.harmonic * l.harmonic;
  }
  for (std::size_t i = 0; i < std::min<std::size_t>(est.lines.size(), 12); ++i)
    harmonics.push_back(est.lines[i].harmonic);
  std::sort(harmonics.begin(), harmonics.end());
  harmonics.erase(std::unique(harmonics.begin(), harmonics.end()), harmonics.end());
  const int h_max = harmonics.back();
  const double f0_start = num / den;
  // Joint fit over all lines: the residual's main lobe is ~1/(W h_max) wide.
  const double half = 0.5 / (window_s * h_max);
  auto residual = [&](double f) { return harmonic_residual(x, f, harmonics); };
  f0 = golden_min(residual, f0_start - half, f0_start + half, 40);
  std::vector<double> amplitude;
  const double r_min = harmonic_fit(x, f0, harmonics, &amplitude);
  // σ_f0 of this (unweighted) least-squares estimator in coloured noise: each harmonic carries
  // frequency information h² A_h² N³ (2π)²/(24 fs²) against its own local noise σ_h² (the Welch
  // floor at h f0, ≈ white variance per sample), and the fit weighs harmonics by h² A_h², so
  //   var(f0) = 24 fs² / ((2π)² N³) · Σ_h h² A_h² σ_h² / (Σ_h h² A_h²)².
  // (Kay, Fundamentals of Statistical Signal Processing I, §3.11; equals the Cramér–Rao bound in
  // white noise.)
  double weighted_noise = 0.0, weight = 0.0;
  const double n_samples = static_cast<double>(x.size());
  for (std::size_t i = 0; i < harmonics.size(); ++i) {
    double noise = 0.0;
    for (const Line& l : est.lines)
      if (l.harmonic == harmonics[i]) noise = noise == 0.0 ? l.floor : std::min(noise, l.floor);
    const double h = harmonics[i];
    const double w = h * h * amplitude[i] * amplitude[i];
    weighted_noise += w * noise;
    weight += w;
  }
  const double variance = weight > 0.0 ? 24.0 * p_.rate_hz * p_.rate_hz * weighted_noise /
                                             (kTwoPi * kTwoPi * n_samples * n_samples * n_samples * weight * weight)
                                       : f0 * f0;
  for (Line& l : est.lines)
    for (std::size_t i = 0; i < harmonics.size(); ++i)
      if (l.harmonic == harmonics[i]) l.amplitude = amplitude[i];
  const double f0_sd = std::sqrt(variance);
  // The tolerant GCD matched the strong lines to 0.3/W only. Each one's own refined frequency must
  // agree with h f0 within its precision (the one-line form of the bound above, plus h σ_f0) and
  // the refinement's bias allowance of 0.02/W; else the lines share no period (0.3 and 0.3·√2 Hz
  // are "harmonics 5 and 7 of 0.0603 Hz" to 0.3/W, yet hundreds of σ apart).
  for (const Line& l : est.lines) {
    if (!strong(l) || !(l.amplitude > 0.0)) continue;
    const double sd_line = std::sqrt(24.0 * p_.rate_hz * p_.rate_hz * l.floor /
                                     (kTwoPi * kTwoPi * l.amplitude * l.amplitude * n_samples * n_samples * n_samples));
    const double off = std::abs(l.frequency_hz - l.harmonic * f0);
    if (off > 8.0 * std::hypot(sd_line, l.harmonic * f0_sd) + 0.02 / window_s) {
      const std::string why = "the line at " + fmt(l.frequency_hz) + " Hz is " + fmt(off) + " Hz from harmonic " +
                              std::to_string(l.harmonic) + " of f0 = " + fmt(f0) + " Hz: the lines share no period";
      for (Line& m : est.lines) m.harmonic = 0;
      return fitted(why);
    }
  }
  est.f0_hz = f0;
  est.f0_sd_hz = f0_sd;
  est.periodic_fraction = r0 > 0.0 ? 1.0 - r_min / r0 : 0.0;
  if (est.periodic_fraction < p_.min_periodic_fraction) {
    est.kind = Estimate::Kind::None;
    est.reason = "periodic part explains " + fmt(100.0 * est.periodic_fraction) + " % of e (< " +
                 fmt(100.0 * p_.min_periodic_fraction) + " %)";
    return est;
  }
  // Eq. (26): the smallest k with τ = k/f0 - L > 0 (and at least tau_min).
  int k = static_cast<int>(std::floor(p_.dead_time_s * f0)) + 1;
  double tau = k / f0 - p_.dead_time_s;
  while (tau < p_.tau_min_s) tau = ++k / f0 - p_.dead_time_s;
  if (tau > p_.tau_max_s) return fitted("tau = " + fmt(tau) + " s of eq. (26) exceeds the buffer's " + fmt(p_.tau_max_s) + " s");
  est.kind = Estimate::Kind::Harmonic;
  est.k = k;
  est.tau_s = tau;
  est.sigma_s = 0.5 * (p_.dead_time_s + tau);
  est.predicted_residual = kTwoPi * h_max * k * 2.0 * est.f0_sd_hz / f0;
  est.confidence = std::clamp(1.0 - est.predicted_residual / p_.residual_target, 0.0, 1.0);
  // Weak lines only (none at 2 line_threshold): reported, so that a weak but real line keeps an
  // engaged retuner engaged, but never confident — a random peak must not start or move anything.
  if (std::none_of(est.lines.begin(), est.lines.end(), strong)) {
    est.confidence = 0.0;
    est.reason += "; weak lines only: not confident";
  }
  est.reason = std::to_string(est.lines.size()) + " lines, harmonics of f0 (h_max " + std::to_string(h_max) + ")" +
               (dropped ? ", " + std::to_string(dropped) + " weak non-harmonic peak(s) ignored" : "");
  return est;
}

}  // namespace pdr::analysis
