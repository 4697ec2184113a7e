// PeriodEstimator on synthetic windows with known truth (fixed, logged seeds). Expectations come
// from the signal's construction (the true lines, their fundamental, eq. (26)), from the Cramér–Rao
// bound of sinusoidal frequency estimation (Kay, SSP I, §3.11), and from a brute-force evaluation of
// J(τ) = Σ_i P_i |1 - e^{-j2πf_i(L+τ)}|² written here, never from the estimator's own arithmetic.
#include "analysis/period_estimator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "analysis/synthetic.hpp"

namespace pdr::analysis {
namespace {

using test::kTwoPi;
using test::Noise;
using test::Tone;
using Kind = Estimate::Kind;

constexpr double kPi = std::numbers::pi;
constexpr double kLc = 0.8342;  // example (c)'s dead time
constexpr double kLa = 8.0;     // example (a)'s dead time

/// The estimator's knobs and its setup in one place, so a test can change either.
struct Config : PeriodEstimator::Params, PeriodEstimator::Setup {};

Config params(double rate_hz, double dead_time_s) {
  Config p;
  p.rate_hz = rate_hz;
  p.max_frequency_hz = std::min(10.0, 0.45 * rate_hz);
  p.dead_time_s = dead_time_s;
  return p;
}

PeriodEstimator estimator(const Config& c) { return PeriodEstimator(c, c); }

std::size_t samples(double window_s, double rate_hz) { return static_cast<std::size_t>(std::lround(window_s * rate_hz)); }

std::string describe(const Estimate& e) {
  std::string s = std::string(e.kind == Kind::None ? "None" : e.kind == Kind::Harmonic ? "Harmonic" : "Fitted") +
                  " f0 " + std::to_string(e.f0_hz) + " sd " + std::to_string(e.f0_sd_hz) + " tau " +
                  std::to_string(e.tau_s) + " conf " + std::to_string(e.confidence) + " (" + e.reason + "); lines:";
  for (const Line& l : e.lines)
    s += " [" + std::to_string(l.frequency_hz) + " Hz h" + std::to_string(l.harmonic) + " snr " + std::to_string(l.snr) + "]";
  return s;
}

std::vector<int> harmonics_of(const Estimate& e) {
  std::vector<int> h;
  for (const Line& l : e.lines) h.push_back(l.harmonic);
  std::sort(h.begin(), h.end());
  return h;
}

/// Eq. (26): L + τ = k/f0 with the smallest k giving τ > 0.
double tau_eq26(double f0_hz, double dead_time_s, int* k_out = nullptr) {
  const int k = static_cast<int>(std::floor(dead_time_s * f0_hz)) + 1;
  if (k_out) *k_out = k;
  return k / f0_hz - dead_time_s;
}

/// J(τ)/Σ P_i over (f_i, P_i) pairs, straight from the definition.
double j_normalized(const std::vector<std::pair<double, double>>& lines, double dead_time_s, double tau_s) {
  double j = 0.0, p_sum = 0.0;
  for (auto [f, p] : lines) {
    j += p * std::norm(1.0 - std::polar(1.0, -kTwoPi * f * (dead_time_s + tau_s)));
    p_sum += p;
  }
  return j / p_sum;
}

/// Brute-force min of J/ΣP over [tau_min, tau_max] on a 1e-4 s grid: returns {τ, J}.
std::pair<double, double> brute_force_j(const std::vector<std::pair<double, double>>& lines, double dead_time_s,
                                        double tau_min_s, double tau_max_s) {
  std::pair<double, double> best{tau_min_s, std::numeric_limits<double>::infinity()};
  for (double tau = tau_min_s; tau <= tau_max_s; tau += 1e-4) {
    const double j = j_normalized(lines, dead_time_s, tau);
    if (j < best.second) best = {tau, j};
  }
  return best;
}

std::vector<std::pair<double, double>> lines_of(const Estimate& e) {
  std::vector<std::pair<double, double>> v;
  for (const Line& l : e.lines) v.emplace_back(l.frequency_hz, l.power);
  return v;
}

/// Example (a): d = 0.8 sin 2πt + 0.8 sin 8πt - 0.2 sin(8πt/3) - 0.2 sin(16πt/3): lines 1, 4/3, 8/3,
/// 4 Hz, harmonics 3, 4, 8, 12 of the absent f0 = 1/3 Hz.
const std::vector<Tone> kExampleA{{1.0, 0.8, 0.0}, {4.0, 0.8, 0.0}, {4.0 / 3.0, 0.2, kPi}, {8.0 / 3.0, 0.2, kPi}};

// One line, refined by the one-harmonic least-squares fit: unbiased to far below its Cramér–Rao
// sd (≈ 3e-5 Hz for A = 1, σ = 0.1, 60 s at 25 Hz), and eq. (26) gives τ from it.
TEST(PeriodEstimatorTest, FindsASingleLineAndItsTau) {
  constexpr std::uint64_t kSeed = 101;
  const double f = 0.7071, rate = 25.0;
  PeriodEstimator pe = estimator(params(rate, kLc));
  Noise noise(kSeed, 0.1, rate);
  const auto x = test::make_signal({{f, 1.0, 0.3}}, samples(60.0, rate), rate, &noise);
  const Estimate e = pe.analyze(x);
  ASSERT_EQ(e.kind, Kind::Harmonic) << test::seed_note(kSeed) << ": " << describe(e);
  ASSERT_EQ(e.lines.size(), 1u) << describe(e);
  EXPECT_EQ(e.lines[0].harmonic, 1);
  EXPECT_NEAR(e.f0_hz, f, 4.0 * e.f0_sd_hz) << test::seed_note(kSeed);
  EXPECT_LT(std::abs(e.f0_hz - f) / f, 1e-4) << test::seed_note(kSeed);
  EXPECT_EQ(e.k, 1);
  EXPECT_NEAR(e.tau_s, 1.0 / e.f0_hz - kLc, 1e-12);
  EXPECT_NEAR(e.tau_s, tau_eq26(f, kLc), 4.0 * e.f0_sd_hz / (f * f)) << test::seed_note(kSeed);
  EXPECT_NEAR(e.sigma_s, 0.5 * (kLc + e.tau_s), 1e-12);
  // Variance explained: (A²/2)/(A²/2 + σ²) = 0.980; its sampling sd is ≈ 0.001.
  EXPECT_NEAR(e.periodic_fraction, 0.5 / 0.51, 0.006) << test::seed_note(kSeed);
  EXPECT_NEAR(e.lines[0].amplitude, 1.0, 0.02) << test::seed_note(kSeed);
  EXPECT_GT(e.confidence, 0.9) << describe(e);
}

// The paper's example (a): the fundamental 1/3 Hz is absent. docs/derivation.md asks for ≈ 2e-4 relative; the
// brief for 0.05 %. The CRB for these amplitudes and σ = 0.05 is ≈ 7e-6 relative at 50 s, so
// |error| must also stay within 5 reported sd. Harmonics 3, 4, 8, 12; k = 3, τ = 3·3 - 8 = 1 s,
// σ = 4.5 s (eq. 26, 32), with τ's error 9× f0's relative one.
TEST(PeriodEstimatorTest, RecoversTheMissingFundamentalOfExampleA) {
  for (double rate : {25.0, 10.0}) {
    PeriodEstimator pe = estimator(params(rate, kLa));
    for (double window : {45.0, 50.0, 60.0}) {
      const std::uint64_t seed = 200 + static_cast<std::uint64_t>(window) + static_cast<std::uint64_t>(rate);
      Noise noise(seed, 0.05, rate);
      const auto x = test::make_signal(kExampleA, samples(window, rate), rate, &noise);
      const Estimate e = pe.analyze(x);
      const std::string where = test::seed_note(seed) + ", " + std::to_string(rate) + " Hz, " +
                                std::to_string(window) + " s: " + describe(e);
      ASSERT_EQ(e.kind, Kind::Harmonic) << where;
      EXPECT_EQ(harmonics_of(e), (std::vector<int>{3, 4, 8, 12})) << where;
      const double rel = std::abs(e.f0_hz - 1.0 / 3.0) * 3.0;
      EXPECT_LT(rel, 5e-4) << where;
      EXPECT_LT(std::abs(e.f0_hz - 1.0 / 3.0), 5.0 * e.f0_sd_hz) << where;
      EXPECT_LT(e.f0_sd_hz * 3.0, 5e-5) << where;
      EXPECT_EQ(e.k, 3) << where;
      EXPECT_NEAR(e.tau_s, 1.0, 9.0 * 5e-4) << where;
      EXPECT_NEAR(e.sigma_s, 4.5, 4.5 * 5e-4) << where;
      for (const Line& l : e.lines)  // LS amplitude sd ≈ σ √(2/N) ≈ 0.002
        EXPECT_NEAR(l.amplitude, l.harmonic == 3 || l.harmonic == 12 ? 0.8 : 0.2, 0.02) << where;
    }
  }
}

// Lines at 0.46 and 0.69 Hz only: harmonics 2 and 3 of the absent 0.23 Hz (example (c)'s
// fundamental), τ = 1/0.23 - 0.8342 = 3.5136 s as in the paper.
TEST(PeriodEstimatorTest, FindsTheFundamentalOfTwoHarmonicsWithoutIt) {
  for (double rate : {25.0, 10.0}) {
    PeriodEstimator pe = estimator(params(rate, kLc));
    for (double window : {45.0, 60.0}) {
      const std::uint64_t seed = 300 + static_cast<std::uint64_t>(window + rate);
      Noise noise(seed, 0.05, rate);
      const auto x = test::make_signal({{0.46, 1.0, 0.0}, {0.69, 0.7, 1.0}}, samples(window, rate), rate, &noise);
      const Estimate e = pe.analyze(x);
      const std::string where = test::seed_note(seed) + ", " + std::to_string(window) + " s: " + describe(e);
      ASSERT_EQ(e.kind, Kind::Harmonic) << where;
      EXPECT_EQ(harmonics_of(e), (std::vector<int>{2, 3})) << where;
      EXPECT_NEAR(e.f0_hz, 0.23, 5.0 * e.f0_sd_hz) << where;
      EXPECT_LT(std::abs(e.f0_hz - 0.23) / 0.23, 2e-4) << where;
      EXPECT_EQ(e.k, 1) << where;
      EXPECT_NEAR(e.tau_s, 3.5136, 1e-3) << where;
    }
  }
}

/// Harmonics 1..4 of 0.23 Hz (a gear: falling amplitudes, random phases) + noise.
std::vector<double> gear_window(std::uint64_t seed, double f0, double window_s, double rate, double noise_sd,
                                double bandwidth_hz, const std::vector<double>& amplitudes = {1.0, 0.5, 0.3, 0.2}) {
  std::mt19937_64 rng(seed ^ 0x5eedULL);
  std::uniform_real_distribution<double> phase(0.0, kTwoPi);
  std::vector<Tone> tones;
  for (std::size_t h = 0; h < amplitudes.size(); ++h)
    tones.push_back({f0 * static_cast<double>(h + 1), amplitudes[h], phase(rng)});
  Noise noise(seed, noise_sd, rate, bandwidth_hz);
  return test::make_signal(tones, samples(window_s, rate), rate, &noise);
}

// Lines 0.23 Hz apart are 4.7 Welch bins apart: each one's noise-floor neighbourhood holds its
// neighbours' main lobes. With σ = 0.2 white, even the weakest line (A = 0.3) has a Welch SNR of
// A² N_seg/6 / σ² ≈ 190 (≥ 130 after the worst Hann scalloping), far above 2·line_threshold: every
// one must be found and numbered, in every seed.
TEST(PeriodEstimatorTest, FindsEveryLineOfADenseHarmonicComb) {
  PeriodEstimator pe = estimator(params(25.0, kLc));
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    const auto x = gear_window(seed, 0.23, 90.0, 25.0, 0.2, 0.0, {1.0, 0.6, 0.4, 0.3});
    const Estimate e = pe.analyze(x);
    ASSERT_EQ(e.kind, Kind::Harmonic) << test::seed_note(seed) << ": " << describe(e);
    EXPECT_EQ(harmonics_of(e), (std::vector<int>{1, 2, 3, 4})) << test::seed_note(seed) << ": " << describe(e);
    EXPECT_NEAR(e.f0_hz, 0.23, 5.0 * e.f0_sd_hz) << test::seed_note(seed) << ": " << describe(e);
  }
}

// The reported f0_sd_hz must describe the actual error in coloured noise (AR(1), 0.3 Hz corner,
// σ = 0.3: the lines' local SNR falls from ≈ 100 to ≈ 10 with the harmonic number). Over 20 seeds
// (90 s windows): |error| < 3 sd in ≥ 90 % (a calibrated sd gives 99.7 %), and the sd is not absurdly
// pessimistic: median |error|/sd > 0.2 (a calibrated one gives 0.67). No seed may lose the
// fundamental (a gross error is not a statistical one).
TEST(PeriodEstimatorTest, ReportedSdMatchesTheErrorInBandLimitedNoise) {
  PeriodEstimator pe = estimator(params(25.0, kLc));
  std::vector<double> z;
  int within = 0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const auto x = gear_window(seed, 0.23, 90.0, 25.0, 0.3, 0.3);
    const Estimate e = pe.analyze(x);
    ASSERT_EQ(e.kind, Kind::Harmonic) << test::seed_note(seed) << ": " << describe(e);
    ASSERT_NEAR(e.f0_hz, 0.23, 0.01) << test::seed_note(seed) << ": " << describe(e);
    const double r = std::abs(e.f0_hz - 0.23) / e.f0_sd_hz;
    z.push_back(r);
    within += r < 3.0;
    if (r >= 3.0) std::printf("[ sd check ] outside 3 sd (up to 2 of 20 tolerated): seed %llu: %s\n",
                              static_cast<unsigned long long>(seed), describe(e).c_str());
  }
  EXPECT_GE(within, 18) << "seeds 1..20";
  std::sort(z.begin(), z.end());
  const double median = 0.5 * (z[9] + z[10]);
  EXPECT_GT(median, 0.2) << "median |error|/sd over seeds 1..20";
  std::printf("[ sd check ] 0.23 Hz comb in AR(1) noise, 90 s: %d/20 within 3 sd, median |err|/sd %.2f, max %.2f\n",
              within, median, z.back());
}

// Noise alone must not fire the detector (the paper's fixed threshold of eq. (20) would). Long
// windows: ≥ 3 Welch segments, so the floor and the peaks are averages. (Measured over 400 windows
// each: white never; AR(1) leaves a weak-only peak — reported as Harmonic with confidence 0, which
// the retuner cannot act on — in ≈ 2 % at 60 s and 0.25 % at 90 and 120 s; none of these seeds.)
TEST(PeriodEstimatorTest, ReportsNoneForNoiseAlone) {
  PeriodEstimator pe = estimator(params(25.0, kLc));
  for (double bandwidth : {0.0, 0.3}) {
    for (double window : {60.0, 90.0, 120.0}) {
      for (std::uint64_t seed = 1; seed <= 8; ++seed) {
        Noise noise(1000 * seed + static_cast<std::uint64_t>(window), 1.0, 25.0, bandwidth);
        const auto x = test::make_signal({}, samples(window, 25.0), 25.0, &noise);
        const Estimate e = pe.analyze(x);
        EXPECT_EQ(e.kind, Kind::None) << test::seed_note(1000 * seed + static_cast<std::uint64_t>(window)) << ", "
                                      << (bandwidth > 0 ? "AR(1)" : "white") << ", " << window << " s: " << describe(e);
        EXPECT_EQ(e.confidence, 0.0);
      }
    }
  }
}

// 0.3 and 0.3·√2 Hz share no period. (A tolerant GCD matches them as harmonics 5 and 7 of 0.0603 Hz
// to 0.3 bins; their own precision, ≈ 1e-5 Hz, rules that out by ≈ 100 sd.) τ must minimize
// J(τ)/ΣP over the buffer; the minimum found by brute force (1e-4 s grid, J'' ≈ 14 s⁻²: grid error
// ≤ 2e-8) must agree to 1e-6, the estimate's reported J must be J at its τ, and that τ must also
// work for the real lines (J with the true A_i² ≤ j_max).
TEST(PeriodEstimatorTest, FitsTauForLinesWithNoCommonPeriod) {
  constexpr std::uint64_t kSeed = 404;
  const double f1 = 0.3, f2 = 0.3 * std::numbers::sqrt2;
  auto p = params(25.0, kLc);
  p.tau_max_s = 20.0;
  PeriodEstimator pe = estimator(p);
  Noise noise(kSeed, 0.05, 25.0);
  const auto x = test::make_signal({{f1, 1.0, 0.0}, {f2, 0.7, 1.0}}, samples(60.0, 25.0), 25.0, &noise);
  const Estimate e = pe.analyze(x);
  ASSERT_EQ(e.kind, Kind::Fitted) << test::seed_note(kSeed) << ": " << describe(e);
  ASSERT_EQ(e.lines.size(), 2u) << describe(e);
  const auto [tau_bf, j_bf] = brute_force_j(lines_of(e), kLc, p.tau_min_s, p.tau_max_s);
  const double j_est = j_normalized(lines_of(e), kLc, e.tau_s);
  EXPECT_GE(e.tau_s, p.tau_min_s);
  EXPECT_LE(e.tau_s, p.tau_max_s);
  EXPECT_NEAR(j_est, j_bf, 1e-6) << "brute force: tau " << tau_bf << ", J " << j_bf << "; " << describe(e);
  EXPECT_NEAR(e.j_normalized, j_est, 1e-9);
  EXPECT_LE(e.j_normalized, p.j_max);
  EXPECT_NEAR(e.sigma_s, 0.5 * (kLc + e.tau_s), 1e-12);
  EXPECT_LE(j_normalized({{f1, 1.0}, {f2, 0.49}}, kLc, e.tau_s), p.j_max) << describe(e);
  EXPECT_GT(e.confidence, 0.0);
}

// The same lines with a 3 s buffer: no τ in [τ_min, 3] brings J/ΣP under j_max (checked by brute
// force), so there is nothing to engage.
TEST(PeriodEstimatorTest, ReportsNoneWhenNoTauInTheBufferFits) {
  constexpr std::uint64_t kSeed = 405;
  auto p = params(25.0, kLc);
  p.tau_max_s = 3.0;
  PeriodEstimator pe = estimator(p);
  Noise noise(kSeed, 0.05, 25.0);
  const auto x = test::make_signal({{0.3, 1.0, 0.0}, {0.3 * std::numbers::sqrt2, 0.7, 1.0}}, samples(60.0, 25.0),
                                   25.0, &noise);
  const Estimate e = pe.analyze(x);
  ASSERT_EQ(e.lines.size(), 2u) << test::seed_note(kSeed) << ": " << describe(e);
  const auto [tau_bf, j_bf] = brute_force_j(lines_of(e), kLc, p.tau_min_s, p.tau_max_s);
  EXPECT_GT(j_bf, p.j_max) << "a tau fits after all: " << tau_bf;
  EXPECT_EQ(e.kind, Kind::None) << test::seed_note(kSeed) << ": " << describe(e);
  EXPECT_EQ(e.confidence, 0.0);
}

// Harmonics 2 and 3 of 0.23 Hz, the 3rd one weak (A = 0.12, A² ratio 0.0144 ≥ the 1 % "strong"
// limit): eq. (26) wants τ = 3.5136 s, beyond a 2 s buffer. Within it, L + τ = 1/0.46 cancels the
// strong line and doubles the weak one, J/ΣP = 4 P_3/ΣP (≈ 0.06-0.07 with the Welch powers, which
// carry each line's scalloping), and the minimizer can only do better; checked against brute force
// and, for the real signal, with the true A_i². f0 is still reported.
TEST(PeriodEstimatorTest, FallsBackToFittedWhenEq26TauExceedsTheBuffer) {
  constexpr std::uint64_t kSeed = 406;
  auto p = params(25.0, kLc);
  p.tau_max_s = 2.0;
  PeriodEstimator pe = estimator(p);
  Noise noise(kSeed, 0.05, 25.0);
  const auto x = test::make_signal({{0.46, 1.0, 0.0}, {0.69, 0.12, 2.0}}, samples(60.0, 25.0), 25.0, &noise);
  const Estimate e = pe.analyze(x);
  ASSERT_EQ(e.kind, Kind::Fitted) << test::seed_note(kSeed) << ": " << describe(e);
  EXPECT_NE(e.reason.find("eq. (26)"), std::string::npos) << e.reason;
  EXPECT_NEAR(e.f0_hz, 0.23, 5.0 * e.f0_sd_hz) << describe(e);
  const auto [tau_bf, j_bf] = brute_force_j(lines_of(e), kLc, p.tau_min_s, p.tau_max_s);
  EXPECT_NEAR(j_normalized(lines_of(e), kLc, e.tau_s), j_bf, 1e-6) << "brute force tau " << tau_bf << "; " << describe(e);
  EXPECT_NEAR(e.tau_s, tau_bf, 0.01) << describe(e);
  EXPECT_LE(e.tau_s, p.tau_max_s);
  const double tau_cancel = 1.0 / 0.46 - kLc;
  EXPECT_LE(e.j_normalized, j_normalized(lines_of(e), kLc, tau_cancel) + 1e-9) << describe(e);
  EXPECT_LE(e.j_normalized, p.j_max) << describe(e);
  EXPECT_LE(j_normalized({{0.46, 1.0}, {0.69, 0.0144}}, kLc, e.tau_s), p.j_max) << describe(e);
  EXPECT_NEAR(e.sigma_s, 0.5 * (kLc + e.tau_s), 1e-12);
}

// A line between bins: the zero-padded periodogram's parabolic refinement and the least-squares
// f0 must both land within 1 % of a full-window bin (1/W) of the truth. σ = 1e-3 keeps the
// statistical error (CRB ≈ 3e-7 Hz at 60 s) 500x below that, so this measures the bias.
TEST(PeriodEstimatorTest, RefinesALineBetweenBinsFarBelowOneBin) {
  PeriodEstimator pe = estimator(params(25.0, kLc));
  for (double window : {25.0, 60.0, 120.0}) {
    for (double offset : {0.1, 0.25, 0.37, 0.5, 0.73}) {
      const double f = (std::round(0.8 * window) + offset) / window;  // ≈ 0.8 Hz, `offset` bins off
      const std::uint64_t seed = 500 + static_cast<std::uint64_t>(window + 100 * offset);
      Noise noise(seed, 1e-3, 25.0);
      const auto x = test::make_signal({{f, 1.0, 0.9}}, samples(window, 25.0), 25.0, &noise);
      const Estimate e = pe.analyze(x);
      const std::string where = test::seed_note(seed) + ", " + std::to_string(window) + " s, offset " +
                                std::to_string(offset) + " bin: " + describe(e);
      ASSERT_EQ(e.kind, Kind::Harmonic) << where;
      ASSERT_EQ(e.lines.size(), 1u) << where;
      EXPECT_LT(std::abs(e.lines[0].frequency_hz - f) * window, 0.01) << "refined line; " << where;
      EXPECT_LT(std::abs(e.f0_hz - f) * window, 0.01) << "least squares; " << where;
    }
  }
}

// harmonic_residual is the least-squares residual Σ (x - c - Σ_h a_h cos - b_h sin)²: zero for an
// exact harmonic signal at its f0 (to the normal equations' rounding, ≈ 10 ε Σx²), the energy of a
// left-out harmonic (N A²/2, to O(1/N)) otherwise, and large at a wrong f0 (1 % off drifts the
// harmonics by 0.14-0.41 cycles over the 60 s).
TEST(PeriodEstimatorTest, HarmonicResidualIsTheEnergyLeftOutOfTheFit) {
  PeriodEstimator pe = estimator(params(25.0, kLc));
  const std::vector<Tone> tones{{0.23, 1.0, 0.2}, {0.46, 0.5, 1.0}, {0.69, 0.3, 2.0}};
  auto x = test::make_signal(tones, 1500, 25.0, nullptr);
  for (double& v : x) v += 0.7;
  double energy = 0.0;
  for (double v : x) energy += v * v;
  EXPECT_LT(pe.harmonic_residual(x, 0.23, {1, 2, 3}), 1e-13 * energy);
  EXPECT_NEAR(pe.harmonic_residual(x, 0.23, {1, 2}) / (1500 * 0.3 * 0.3 / 2), 1.0, 0.01);
  EXPECT_GT(pe.harmonic_residual(x, 0.23 * 1.01, {1, 2, 3}), 0.1 * 1500 * 0.3 * 0.3 / 2);
}

// The precision the retuner can expect, against the window length (logged for the report):
// example (a)'s set in white noise σ = 0.05 and the 0.23 Hz gear in AR(1) noise σ = 0.3. The
// reported sd must shrink with W (the CRB goes as W^-3/2) and the error stay within 5 sd. At 30 s
// (one Welch segment, 7 periods of 0.23 Hz) the gear's fundamental may fall under 2 line_threshold:
// None is the safe answer there and is counted, not failed; from 45 s on every seed must succeed.
TEST(PeriodEstimatorTest, PrecisionImprovesWithTheWindow) {
  struct Case {
    const char* name;
    double f0, dead_time;
  };
  for (const Case c : {Case{"example (a)", 1.0 / 3.0, kLa}, Case{"0.23 Hz gear, AR(1)", 0.23, kLc}}) {
    PeriodEstimator pe = estimator(params(25.0, c.dead_time));
    double previous_sd = std::numeric_limits<double>::infinity();
    for (double window : {30.0, 45.0, 60.0, 90.0, 120.0}) {
      std::vector<double> rel, sd;
      int none = 0;
      for (std::uint64_t seed = 1; seed <= 10; ++seed) {
        std::vector<double> x;
        if (c.f0 == 0.23) {
          x = gear_window(700 + seed, 0.23, window, 25.0, 0.3, 0.3);
        } else {
          Noise noise(800 + seed, 0.05, 25.0);
          x = test::make_signal(kExampleA, samples(window, 25.0), 25.0, &noise);
        }
        const Estimate e = pe.analyze(x);
        if (e.kind == Kind::None && window < 45.0) {
          ++none;
          continue;
        }
        ASSERT_EQ(e.kind, Kind::Harmonic) << c.name << ", " << window << " s, seed " << seed << ": " << describe(e);
        EXPECT_LT(std::abs(e.f0_hz - c.f0), 5.0 * e.f0_sd_hz) << c.name << ", " << window << " s, seed " << seed;
        rel.push_back(std::abs(e.f0_hz - c.f0) / c.f0);
        sd.push_back(e.f0_sd_hz / c.f0);
      }
      ASSERT_GE(rel.size(), 5u) << c.name << ", " << window << " s: too many None";
      std::sort(rel.begin(), rel.end());
      std::sort(sd.begin(), sd.end());
      const auto median = [](const std::vector<double>& v) {
        return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
      };
      const double median_sd = median(sd);
      std::printf("[ precision ] %-20s W = %5.1f s: |df0|/f0 median %.2e max %.2e, reported sd/f0 median %.2e (%d None)\n",
                  c.name, window, median(rel), rel.back(), median_sd, none);
      EXPECT_LT(median_sd, previous_sd) << c.name << ", " << window << " s";
      previous_sd = median_sd;
    }
  }
}

TEST(PeriodEstimatorTest, RejectsInvalidParams) {
  auto bad = [](auto mutate) {
    auto p = params(25.0, kLc);
    mutate(p);
    return p;
  };
  using P = Config;
  EXPECT_THROW(estimator(bad([](P& p) { p.rate_hz = 0.0; })), std::invalid_argument);
  EXPECT_THROW(estimator(bad([](P& p) { p.segment_s = 0.0; })), std::invalid_argument);
  EXPECT_THROW(estimator(bad([](P& p) { p.max_window_s = 10.0; })), std::invalid_argument);
  EXPECT_THROW(estimator(bad([](P& p) { p.min_frequency_hz = 0.0; })), std::invalid_argument);
  EXPECT_THROW(estimator(bad([](P& p) { p.max_frequency_hz = 0.01; })), std::invalid_argument);
  EXPECT_THROW(estimator(bad([](P& p) { p.max_frequency_hz = 12.0; })), std::invalid_argument);
  EXPECT_THROW(estimator(bad([](P& p) { p.line_threshold = 1.0; })), std::invalid_argument);
  EXPECT_THROW(estimator(bad([](P& p) { p.tau_min_s = 0.0; })), std::invalid_argument);
  EXPECT_THROW(estimator(bad([](P& p) { p.tau_max_s = 1e-3; })), std::invalid_argument);
  EXPECT_THROW(estimator(bad([](P& p) { p.max_harmonic = 0; })), std::invalid_argument);
  EXPECT_NO_THROW(estimator(params(25.0, kLc)));
}

}  // namespace
}  // namespace pdr::analysis
