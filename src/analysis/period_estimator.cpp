#include "analysis/period_estimator.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <stdexcept>

#include "common/format.hpp"

namespace pdr::analysis {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
const auto fmt = format_number;

// Step 1: the local noise floor around a maximum.
constexpr long kFloorHalfWidthBins = 12;   // the neighbourhood: ±12 Welch bins
constexpr long kFloorOwnBins = 2;          // the maximum's own ±2 bins are left out
constexpr long kFloorLineBins = 1;         // and the peak bins ±1 of the other lines found
constexpr std::size_t kFloorMinSideBins = 3;     // bins per side for the geometric mean of two medians
constexpr std::size_t kFloorMinBins = 6;         // else the median of what is left, if that many
constexpr int kFloorPasses = 4;                  // iterations until the lines no longer change
constexpr double kFloorMin = 1e-300;
// Step 2: refinement.
constexpr std::size_t kZeroPadding = 4;          // periodogram length / longest window
constexpr double kRefineHalfWidthBins = 1.5;     // the fine peak is searched within ±1.5 Welch bins
constexpr double kSameLineBins = 2.0;            // maxima closer than this are one line
// Step 3: the fundamental.
constexpr double kStrongThresholdFactor = 2.0;   // a strong line: 2 line_threshold ...
constexpr double kStrongRelativePower = 0.01;    // ... and within 20 dB of the largest
constexpr double kGcdTolerance = 0.3;            // harmonics match to 0.3/W (× (1 + h/n))
constexpr double kMinPeriodsInWindow = 2.5;      // f0 below 2.5/W cannot be told from drift
constexpr std::size_t kMaxFitHarmonics = 12;     // harmonics in the joint fit (the strongest lines)
constexpr double kFitHalfWidth = 0.5;            // golden search over ±0.5/(W h_max): the main lobe
constexpr int kFitIterations = 40;
constexpr double kConsistencySigmas = 8.0;       // a strong line must sit within 8 σ of h f0 ...
constexpr double kRefinementBias = 0.02;         // ... plus 0.02/W of refinement bias
// Step 4: J(τ).
constexpr double kTauScanPerPeriod = 40.0;       // scan steps per period of the highest line
constexpr int kTauIterations = 60;
constexpr double kTauScanImprovement = 1e-12;

std::size_t next_pow2(std::size_t n) {
  std::size_t p = 1;
  while (p < n) p <<= 1;
  return p;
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

double median(std::vector<double>& v) {
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// The one-line form of the fit's σ: 24 fs² σ² / ((2π)² A² N³), for a line of amplitude² a2 over a
// floor (Kay, Fundamentals of Statistical Signal Processing I, §3.11).
double one_line_sd(double rate_hz, double floor, double a2, double n3) {
  return std::sqrt(24.0 * rate_hz * rate_hz * floor / (kTwoPi * kTwoPi * a2 * n3));
}

}  // namespace

PeriodEstimator::PeriodEstimator(const Params& p, const Setup& s)
    : p_(p),
      s_(s),
      max_frequency_hz_(p.max_frequency_hz > 0.0 ? p.max_frequency_hz : 0.4 * s.rate_hz),
      welch_(next_pow2(static_cast<std::size_t>(std::ceil(p.segment_s * s.rate_hz))), s.rate_hz),
      periodogram_(kZeroPadding * next_pow2(static_cast<std::size_t>(std::ceil(s.max_window_s * s.rate_hz))), s.rate_hz) {
  if (!(s.rate_hz > 0.0)) throw std::invalid_argument("analysis rate must be > 0");
  if (!(p.segment_s > 0.0) || !(s.max_window_s >= p.segment_s))
    throw std::invalid_argument("analysis: need 0 < segment_s <= max_window_s");
  if (!(p.min_frequency_hz > 0.0) || !(max_frequency_hz_ > p.min_frequency_hz) ||
      !(max_frequency_hz_ <= 0.45 * s.rate_hz))
    throw std::invalid_argument("analysis: need 0 < min_frequency_hz < max_frequency_hz <= 0.45 rate (" +
                                fmt(0.45 * s.rate_hz) + " Hz)");
  if (!(p.line_threshold > 1.0)) throw std::invalid_argument("analysis: line_threshold must be > 1");
  if (!(s.tau_max_s > s.tau_min_s) || !(s.tau_min_s > 0.0))
    throw std::invalid_argument("analysis: need 0 < tau_min_s < tau_max_s");
  if (p.max_harmonic < 1) throw std::invalid_argument("analysis: max_harmonic must be >= 1");
}

bool PeriodEstimator::strong(const Line& l, double largest_power) const noexcept {
  return l.snr >= kStrongThresholdFactor * p_.line_threshold && l.power >= kStrongRelativePower * largest_power;
}

// Step 1. A floor comes from the ±12 bins around a maximum, its own ±2 left out, and also the peak
// bins (±1) of the lines found so far: harmonics 4.7 bins apart (0.23 Hz at 20 s segments) otherwise
// fill the neighbourhood with their main lobes and hide each other. What the exclusions leave is
// lopsided, so on a sloping (coloured) spectrum the floor is the geometric mean of the left and the
// right medians (>= 3 bins each), else the median of what is left (>= 6 bins), else the plain
// median. The lines are found by iterating from the plain median until they no longer change.
std::vector<Line> PeriodEstimator::detect_lines(std::span<const double> x) {
  if (welch_.compute(x, psd_) == 0) return {};
  const double bin = welch_.bin_hz();
  const auto nb = static_cast<long>(psd_.size());
  const long k_lo = std::max(1L, static_cast<long>(std::ceil(p_.min_frequency_hz / bin)));
  const long k_hi = std::min(nb - 2, static_cast<long>(std::floor(max_frequency_hz_ / bin)));
  std::vector<long> maxima;
  for (long k = k_lo; k <= k_hi; ++k)
    if (psd_[k] >= psd_[k - 1] && psd_[k] > psd_[k + 1]) maxima.push_back(k);
  std::vector<int> near_line(static_cast<std::size_t>(nb), 0);
  std::vector<std::pair<long, double>> candidates;
  std::vector<double> left, right, neighbourhood;
  for (int pass = 0; pass < kFloorPasses; ++pass) {
    std::vector<std::pair<long, double>> found;
    for (long k : maxima) {
      left.clear();
      right.clear();
      const long j_lo = std::max(1L, k - kFloorHalfWidthBins), j_hi = std::min(nb - 1, k + kFloorHalfWidthBins);
      for (long j = j_lo; j <= j_hi; ++j)
        if (std::abs(j - k) > kFloorOwnBins && near_line[j] == 0) (j < k ? left : right).push_back(psd_[j]);
      double floor;
      if (left.size() >= kFloorMinSideBins && right.size() >= kFloorMinSideBins) {
        floor = std::sqrt(median(left) * median(right));
      } else {
        neighbourhood.assign(left.begin(), left.end());
        neighbourhood.insert(neighbourhood.end(), right.begin(), right.end());
        if (neighbourhood.size() < kFloorMinBins) {
          neighbourhood.clear();
          for (long j = j_lo; j <= j_hi; ++j)
            if (std::abs(j - k) > kFloorOwnBins) neighbourhood.push_back(psd_[j]);
        }
        floor = median(neighbourhood);
      }
      floor = std::max(floor, kFloorMin);
      if (psd_[k] > p_.line_threshold * floor) found.emplace_back(k, psd_[k] / floor);
    }
    bool same = found.size() == candidates.size();
    for (std::size_t i = 0; same && i < found.size(); ++i) same = found[i].first == candidates[i].first;
    candidates = std::move(found);
    if (same) break;
    std::fill(near_line.begin(), near_line.end(), 0);
    for (auto [k, snr] : candidates)
      for (long j = std::max(0L, k - kFloorLineBins); j <= std::min(nb - 1, k + kFloorLineBins); ++j) ++near_line[j];
  }
  if (candidates.empty()) return {};
  return refine_lines(x, candidates);
}

// Step 2. The peak of the fine spectrum within ±1.5 Welch bins of each candidate, then a parabola
// through log |X|; strongest first, and two maxima within 2 Welch bins are one line.
std::vector<Line> PeriodEstimator::refine_lines(std::span<const double> x,
                                                const std::vector<std::pair<long, double>>& candidates) {
  double largest = 0.0;
  for (auto [k, snr] : candidates) largest = std::max(largest, psd_[k]);
  periodogram_.compute(x, magnitude_);
  const double bin = welch_.bin_hz(), fine = periodogram_.bin_hz();
  std::vector<Line> lines;
  for (auto [k, snr] : candidates) {
    if (psd_[k] < p_.line_relative * largest) continue;
    const auto lo = static_cast<long>(std::floor((static_cast<double>(k) - kRefineHalfWidthBins) * bin / fine));
    const auto hi = static_cast<long>(std::ceil((static_cast<double>(k) + kRefineHalfWidthBins) * bin / fine));
    long m = std::max(1L, lo);
    for (long j = std::max(1L, lo); j <= std::min(hi, static_cast<long>(magnitude_.size()) - 2); ++j)
      if (magnitude_[j] > magnitude_[m]) m = j;
    double f = static_cast<double>(m) * fine;
    if (m >= 1 && m + 1 < static_cast<long>(magnitude_.size())) {
      const double a = std::log(std::max(magnitude_[m - 1], kFloorMin));
      const double b = std::log(std::max(magnitude_[m], kFloorMin));
      const double c = std::log(std::max(magnitude_[m + 1], kFloorMin));
      const double den = a - 2.0 * b + c;
      if (den < 0.0) f = (static_cast<double>(m) + 0.5 * (a - c) / den) * fine;
    }
    lines.push_back({f, psd_[k], snr, 0, 0.0, std::max(psd_[k] / snr, kFloorMin)});
  }
  std::sort(lines.begin(), lines.end(), [](const Line& a, const Line& b) { return a.power > b.power; });
  std::vector<Line> unique;
  for (const Line& l : lines) {
    bool close = false;
    for (const Line& u : unique) close = close || std::abs(u.frequency_hz - l.frequency_hz) < kSameLineBins * bin;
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
    const double d = kTwoPi * harmonics[i] * f0_hz / s_.rate_hz;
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

// Step 3a. The largest f0 = f_strongest / n that explains every strong line as a harmonic; 0 (and
// divisor 0) when none does.
double PeriodEstimator::tolerant_gcd(const std::vector<Line>& lines, double window_s, int& divisor) const {
  const double tol = kGcdTolerance / window_s;
  const double largest = lines.front().power;
  const double f_s = lines.front().frequency_hz;
  divisor = 0;
  for (int n = 1; n <= p_.max_harmonic; ++n) {
    const double f0c = f_s / n;
    if (f0c < kMinPeriodsInWindow / window_s) break;
    bool all = true;
    for (const Line& l : lines) {
      if (!strong(l, largest)) continue;
      const double h = std::round(l.frequency_hz / f0c);
      all = all && h >= 1.0 && h <= p_.max_harmonic && std::abs(l.frequency_hz - h * f0c) <= tol * (1.0 + h / n);
    }
    if (all) {
      divisor = n;
      return f0c;
    }
  }
  return 0.0;
}

// Step 3b. With the lines numbered as harmonics of the GCD's f0: the weighted least-squares start
// f0 = Σ P h f / Σ P h², then the joint fit over (up to 12) harmonics, whose residual's main lobe is
// ~1/(W h_max) wide. σ_f0 of this (unweighted) least-squares estimator in coloured noise: each
// harmonic carries frequency information h² A_h² N³ (2π)²/(24 fs²) against its own local noise σ_h²
// (the Welch floor at h f0, ≈ white variance per sample), and the fit weighs harmonics by h² A_h², so
//   var(f0) = 24 fs² / ((2π)² N³) · Σ_h h² A_h² σ_h² / (Σ_h h² A_h²)².
// (Kay, Fundamentals of Statistical Signal Processing I, §3.11; equals the Cramér–Rao bound in
// white noise.) Fills each line's amplitude.
PeriodEstimator::Fundamental PeriodEstimator::fit_fundamental(std::span<const double> x, std::vector<Line>& lines) const {
  const double window_s = static_cast<double>(x.size()) / s_.rate_hz;
  std::vector<int> harmonics;
  double num = 0.0, den = 0.0;
  for (const Line& l : lines) {
    num += l.power * l.harmonic * l.frequency_hz;
    den += l.power * l.harmonic * l.harmonic;
  }
  for (std::size_t i = 0; i < std::min(lines.size(), kMaxFitHarmonics); ++i) harmonics.push_back(lines[i].harmonic);
  std::sort(harmonics.begin(), harmonics.end());
  harmonics.erase(std::unique(harmonics.begin(), harmonics.end()), harmonics.end());
  Fundamental fit;
  fit.h_max = harmonics.back();
  const double f0_start = num / den;
  const double half = kFitHalfWidth / (window_s * fit.h_max);
  auto residual = [&](double f) { return harmonic_residual(x, f, harmonics); };
  fit.f0_hz = golden_min(residual, f0_start - half, f0_start + half, kFitIterations);
  std::vector<double> amplitude;
  fit.residual = harmonic_fit(x, fit.f0_hz, harmonics, &amplitude);
  double weighted_noise = 0.0, weight = 0.0;
  const double n_samples = static_cast<double>(x.size());
  for (std::size_t i = 0; i < harmonics.size(); ++i) {
    double noise = 0.0;
    for (const Line& l : lines)
      if (l.harmonic == harmonics[i]) noise = noise == 0.0 ? l.floor : std::min(noise, l.floor);
    const double h = harmonics[i];
    const double w = h * h * amplitude[i] * amplitude[i];
    weighted_noise += w * noise;
    weight += w;
  }
  const double variance = weight > 0.0 ? 24.0 * s_.rate_hz * s_.rate_hz * weighted_noise /
                                             (kTwoPi * kTwoPi * n_samples * n_samples * n_samples * weight * weight)
                                       : fit.f0_hz * fit.f0_hz;
  for (Line& l : lines)
    for (std::size_t i = 0; i < harmonics.size(); ++i)
      if (l.harmonic == harmonics[i]) l.amplitude = amplitude[i];
  fit.sd_hz = std::sqrt(variance);
  return fit;
}

// Step 4 (no common period, or τ of eq. (26) beyond the buffer): τ minimizing
// J(τ) = Σ P_i |1 - e^{-j2πf_i(L+τ)}|² over the buffer.
Estimate& PeriodEstimator::fit_tau(Estimate& est, std::span<const double> x, const std::string& why) const {
  double p_sum = 0.0, f_max = 0.0;
  for (const Line& l : est.lines) {
    p_sum += l.power;
    f_max = std::max(f_max, l.frequency_hz);
  }
  auto j = [&](double tau) {
    double acc = 0.0;
    for (const Line& l : est.lines) acc += l.power * 2.0 * (1.0 - std::cos(kTwoPi * l.frequency_hz * (s_.dead_time_s + tau)));
    return acc / p_sum;
  };
  const double step = 1.0 / (kTauScanPerPeriod * f_max);
  double best = s_.tau_min_s, jbest = j(best);
  for (double tau = s_.tau_min_s; tau <= s_.tau_max_s; tau += step) {
    const double v = j(tau);
    if (v < jbest - kTauScanImprovement) {
      jbest = v;
      best = tau;
    }
  }
  best = golden_min(j, std::max(s_.tau_min_s, best - step), std::min(s_.tau_max_s, best + step), kTauIterations);
  jbest = j(best);
  est.j_normalized = jbest;
  if (jbest > p_.j_max) {
    est.kind = Estimate::Kind::None;
    est.reason = why + "; no tau in [" + fmt(s_.tau_min_s) + ", " + fmt(s_.tau_max_s) + "] s fits: J/sum(P) = " +
                 fmt(jbest) + " > " + fmt(p_.j_max);
    return est;
  }
  // A small J is only as good as the lines' frequencies: an error δf_i leaves 2π δf_i (L + τ) at
  // line i. With each line's own σ (the one-line bound of step 3; A from the fit, or from its Welch
  // peak A² = 6 P/N_seg), the worst r = 2π (L + τ) 2σ_i counts like the Harmonic estimate's residual.
  const double n3 = std::pow(static_cast<double>(x.size()), 3);
  const double n_seg = static_cast<double>(2 * (welch_.bins() - 1));
  double r_freq = 0.0;
  for (const Line& l : est.lines) {
    const double a2 = l.amplitude > 0.0 ? l.amplitude * l.amplitude : 6.0 * l.power / n_seg;
    r_freq = std::max(r_freq, kTwoPi * (s_.dead_time_s + best) * 2.0 * one_line_sd(s_.rate_hz, l.floor, a2, n3));
  }
  est.kind = Estimate::Kind::Fitted;
  est.tau_s = best;
  est.sigma_s = 0.5 * (s_.dead_time_s + best);
  est.predicted_residual = std::sqrt(jbest) + r_freq;
  est.confidence = std::clamp(std::min(1.0 - jbest / p_.j_max, 1.0 - r_freq / p_.residual_target), 0.0, 1.0);
  est.reason = why + "; tau minimizes J(tau): J/sum(P) = " + fmt(jbest);
  return est;
}

Estimate PeriodEstimator::analyze(std::span<const double> x) {
  Estimate est;
  const double window_s = static_cast<double>(x.size()) / s_.rate_hz;

  // 1-2. Lines against the local noise floor, refined.
  est.lines = detect_lines(x);
  if (est.lines.empty()) {
    est.reason = "no line stands " + fmt(p_.line_threshold) + "x above the noise floor";
    return est;
  }
  const double mean = std::accumulate(x.begin(), x.end(), 0.0) / static_cast<double>(x.size());
  double r0 = 0.0;
  for (double v : x) r0 += (v - mean) * (v - mean);

  // 3. The fundamental. Strong lines decide the period; weaker ones count only where they are
  //    harmonics of it (a random peak must not set f0).
  const double largest = est.lines.front().power;
  const double f_s = est.lines.front().frequency_hz;
  if (f_s < kMinPeriodsInWindow / window_s) {
    est.reason = "the strongest line (" + fmt(f_s) + " Hz) has fewer than 2.5 periods in the " + fmt(window_s) + " s window";
    return est;
  }
  int divisor = 0;
  const double f0_gcd = tolerant_gcd(est.lines, window_s, divisor);
  if (divisor == 0) return fit_tau(est, x, "the lines share no period");
  // Number the lines as harmonics; weak lines that are not harmonics are dropped.
  const double tol = kGcdTolerance / window_s;
  std::size_t dropped = 0;
  {
    std::vector<Line> kept;
    for (const Line& l : est.lines) {
      const double h = std::round(l.frequency_hz / f0_gcd);
      if (strong(l, largest) ||
          (h >= 1.0 && h <= p_.max_harmonic && std::abs(l.frequency_hz - h * f0_gcd) <= tol * (1.0 + h / divisor)))
        kept.push_back(l);
      else
        ++dropped;
    }
    est.lines = kept;
  }
  for (Line& l : est.lines) l.harmonic = static_cast<int>(std::lround(l.frequency_hz / f0_gcd));
  const Fundamental fit = fit_fundamental(x, est.lines);
  // The tolerant GCD matched the strong lines to 0.3/W only. Each one's own refined frequency must
  // agree with h f0 within its precision (the one-line bound, plus h σ_f0) and the refinement's bias
  // allowance of 0.02/W; else the lines share no period (0.3 and 0.3·√2 Hz are "harmonics 5 and 7 of
  // 0.0603 Hz" to 0.3/W, yet hundreds of σ apart).
  const double n3 = std::pow(static_cast<double>(x.size()), 3);
  for (const Line& l : est.lines) {
    if (!strong(l, largest) || !(l.amplitude > 0.0)) continue;
    const double sd_line = one_line_sd(s_.rate_hz, l.floor, l.amplitude * l.amplitude, n3);
    const double off = std::abs(l.frequency_hz - l.harmonic * fit.f0_hz);
    if (off > kConsistencySigmas * std::hypot(sd_line, l.harmonic * fit.sd_hz) + kRefinementBias / window_s) {
      const std::string why = "the line at " + fmt(l.frequency_hz) + " Hz is " + fmt(off) + " Hz from harmonic " +
                              std::to_string(l.harmonic) + " of f0 = " + fmt(fit.f0_hz) + " Hz: the lines share no period";
      for (Line& m : est.lines) m.harmonic = 0;
      return fit_tau(est, x, why);
    }
  }
  est.f0_hz = fit.f0_hz;
  est.f0_sd_hz = fit.sd_hz;
  est.periodic_fraction = r0 > 0.0 ? 1.0 - fit.residual / r0 : 0.0;
  if (est.periodic_fraction < p_.min_periodic_fraction) {
    est.kind = Estimate::Kind::None;
    est.reason = "periodic part explains " + fmt(100.0 * est.periodic_fraction) + " % of e (< " +
                 fmt(100.0 * p_.min_periodic_fraction) + " %)";
    return est;
  }

  // 4. Eq. (26): the smallest k with τ = k/f0 - L > 0 (and at least tau_min).
  int k = static_cast<int>(std::floor(s_.dead_time_s * fit.f0_hz)) + 1;
  double tau = k / fit.f0_hz - s_.dead_time_s;
  while (tau < s_.tau_min_s) tau = ++k / fit.f0_hz - s_.dead_time_s;
  if (tau > s_.tau_max_s)
    return fit_tau(est, x, "tau = " + fmt(tau) + " s of eq. (26) exceeds the buffer's " + fmt(s_.tau_max_s) + " s");
  est.kind = Estimate::Kind::Harmonic;
  est.k = k;
  est.tau_s = tau;
  est.sigma_s = 0.5 * (s_.dead_time_s + tau);

  // 5. Confidence from the residual the period's uncertainty leaves at the highest harmonic.
  est.predicted_residual = kTwoPi * fit.h_max * k * 2.0 * est.f0_sd_hz / fit.f0_hz;
  est.confidence = std::clamp(1.0 - est.predicted_residual / p_.residual_target, 0.0, 1.0);
  est.reason = std::to_string(est.lines.size()) + " lines, harmonics of f0 (h_max " + std::to_string(fit.h_max) + ")" +
               (dropped ? ", " + std::to_string(dropped) + " weak non-harmonic peak(s) ignored" : "");
  // Weak lines only (none strong): reported, so that a weak but real line keeps an engaged retuner
  // engaged, but never confident — a random peak must not start or move anything.
  if (std::none_of(est.lines.begin(), est.lines.end(), [&](const Line& l) { return strong(l, largest); })) {
    est.confidence = 0.0;
    est.reason += "; weak lines only: not confident";
  }
  return est;
}

}  // namespace pdr::analysis
