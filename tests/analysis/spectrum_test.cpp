// RealFft, WelchSpectrum and Periodogram against expectations computed here: a direct O(n²) DFT,
// the Hann window's closed-form sums and DTFT, the statistics of white Gaussian noise and Parseval.
// The Hann window is the periodic one, w_i = 1/2 - 1/2 cos(2π i/n) (as in spectrum.cpp; its DFT
// has exactly three non-zero bins, which makes the on-bin expectations exact).
#include "analysis/spectrum.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <thread>
#include <vector>

#include "analysis/synthetic.hpp"

namespace pdr::analysis {
namespace {

using cd = std::complex<double>;
using test::kTwoPi;

std::vector<double> hann(std::size_t n) {
  std::vector<double> w(n);
  for (std::size_t i = 0; i < n; ++i) w[i] = 0.5 - 0.5 * std::cos(kTwoPi * static_cast<double>(i) / static_cast<double>(n));
  return w;
}

double sum_of(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0); }
double sum_sq(const std::vector<double>& v) { return std::inner_product(v.begin(), v.end(), v.begin(), 0.0); }

TEST(RealFftTest, MatchesTheDirectDft) {
  for (std::size_t n : {std::size_t{2}, std::size_t{12}, std::size_t{64}, std::size_t{375}}) {
    RealFft fft(n);
    ASSERT_EQ(fft.size(), n);
    test::Noise noise(3, 1.0, 1.0);
    std::vector<double> x(n);
    for (std::size_t i = 0; i < n; ++i) x[i] = fft.input()[i] = noise.next();
    const auto X = fft.execute();
    ASSERT_EQ(X.size(), n / 2 + 1);
    for (std::size_t k = 0; k < X.size(); ++k) {
      cd direct = 0.0;
      for (std::size_t i = 0; i < n; ++i)
        direct += x[i] * std::polar(1.0, -kTwoPi * static_cast<double>(k * i % n) / static_cast<double>(n));
      EXPECT_NEAR(std::abs(X[k] - direct), 0.0, 1e-10 * std::sqrt(static_cast<double>(n))) << "seed 3, n " << n << ", bin " << k;
    }
  }
}

// FFTW's planner is not thread-safe (only fftw_execute is): plans made and destroyed from several
// threads at once corrupted its heap ("double free or corruption", or "FFTW could not plan") before
// RealFft serialized them. Every thread plans lengths of its own and of the others (the planner's
// shared twiddle cache is where the corruption was), transforms, and compares with a reference
// computed before the threads start.
TEST(RealFftTest, PlansFromManyThreadsAtOnce) {
  const std::vector<std::size_t> lengths = {64, 96, 128, 250, 256, 375, 512, 1000};
  std::vector<std::vector<cd>> reference;
  for (std::size_t n : lengths) {
    RealFft fft(n);
    for (std::size_t i = 0; i < n; ++i) fft.input()[i] = std::sin(0.37 * static_cast<double>(i)) + 1e-3 * static_cast<double>(i);
    const auto X = fft.execute();
    reference.emplace_back(X.begin(), X.end());
  }
  constexpr int kThreads = 6, kRounds = 150;
  std::vector<int> mismatches(kThreads, 0);
  std::vector<std::string> errors(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      try {
        for (int round = 0; round < kRounds; ++round) {
          const std::size_t which = static_cast<std::size_t>(t + round) % lengths.size();
          const std::size_t n = lengths[which];
          RealFft fft(n);
          for (std::size_t i = 0; i < n; ++i)
            fft.input()[i] = std::sin(0.37 * static_cast<double>(i)) + 1e-3 * static_cast<double>(i);
          const auto X = fft.execute();
          for (std::size_t k = 0; k < X.size(); ++k)
            if (std::abs(X[k] - reference[which][k]) > 1e-9 * static_cast<double>(n)) ++mismatches[t];
        }
      } catch (const std::exception& ex) {
        errors[t] = ex.what();
      }
    });
  }
  for (std::thread& th : threads) th.join();
  for (int t = 0; t < kThreads; ++t) {
    EXPECT_EQ(errors[t], "") << "thread " << t;
    EXPECT_EQ(mismatches[t], 0) << "thread " << t;
  }
}

TEST(RealFftTest, RejectsInvalidLength) {
  EXPECT_THROW(RealFft(0), std::invalid_argument);
  EXPECT_THROW(RealFft(1), std::invalid_argument);
}

// White Gaussian noise of variance σ²: E|FFT(w x)[k]|² = σ² Σ w², so every bin of P averages σ².
// Tolerances from the estimator's statistics: one segment's bin is σ² χ²₂/2 (relative sd 1); K
// segments with 50 % Hann overlap (correlation of adjacent segments' |X|², ρ² = 0.028) give
// relative sd √((1 + 2ρ²)/K) = 2.3 % at K = 2000, so ±10 % is 4.3 sd per bin (P(any of 31 bins
// outside) ≈ 5e-4). The mean over B = 31 interior bins also averages bins: neighbouring Hann bins
// have |X|² correlation 4/9 (next-but-one 1/36), so its relative sd is √(1.94·1.056/(K B)) = 0.57 %;
// ±3 % is 5 sd.
TEST(WelchSpectrumTest, WhiteNoiseHasTheVarianceAsMeanLevelPerBin) {
  constexpr std::uint64_t kSeed = 20140601;
  constexpr std::size_t kN = 64, kSegments = 2000;
  const double sd = 1.7, rate = 25.0;
  WelchSpectrum welch(kN, rate);
  test::Noise noise(kSeed, sd, rate);
  std::vector<double> x(kN + (kSegments - 1) * kN / 2);
  for (double& v : x) v = noise.next();
  std::vector<double> psd;
  ASSERT_EQ(welch.compute(x, psd), kSegments) << test::seed_note(kSeed);
  ASSERT_EQ(psd.size(), welch.bins());
  double mean = 0.0;
  for (std::size_t k = 1; k < kN / 2; ++k) {
    EXPECT_NEAR(psd[k] / (sd * sd), 1.0, 0.10) << test::seed_note(kSeed) << ", bin " << k;
    mean += psd[k];
  }
  mean /= static_cast<double>(kN / 2 - 1);
  EXPECT_NEAR(mean / (sd * sd), 1.0, 0.03) << test::seed_note(kSeed);
}

// A sinusoid on bin k0: the periodic Hann's DFT is N/2 at 0 and -N/4 at ±1, so
//   P[k0] = (A/2 · Σw)² / Σw² = A²/4 · (Σw)²/Σw²,   P[k0 ± 1] = P[k0]/4,   0 elsewhere,
// in every segment, whatever its phase. Exact up to rounding.
TEST(WelchSpectrumTest, OnBinSinusoidHasTheHannPeakPower) {
  constexpr std::size_t kN = 256;
  constexpr std::size_t kK0 = 20;
  const double rate = 25.0, a = 1.3;
  WelchSpectrum welch(kN, rate);
  EXPECT_DOUBLE_EQ(welch.bin_hz(), rate / kN);
  const double f = kK0 * welch.bin_hz();
  // N + 5 hops = 896 samples = 70 periods: the mean removed is zero.
  const auto x = test::make_signal({{f, a, 0.7}}, kN + 5 * kN / 2, rate, nullptr);
  std::vector<double> psd;
  EXPECT_EQ(welch.compute(x, psd), 6u);
  const auto w = hann(kN);
  const double peak = a * a / 4.0 * sum_of(w) * sum_of(w) / sum_sq(w);
  EXPECT_EQ(std::max_element(psd.begin(), psd.end()) - psd.begin(), static_cast<long>(kK0));
  EXPECT_NEAR(psd[kK0] / peak, 1.0, 1e-9);
  EXPECT_NEAR(psd[kK0 - 1] / peak, 0.25, 1e-9);
  EXPECT_NEAR(psd[kK0 + 1] / peak, 0.25, 1e-9);
  for (std::size_t k = 0; k < psd.size(); ++k)
    if (k + 1 < kK0 || k > kK0 + 1) {
      EXPECT_LE(psd[k], 1e-20 * peak) << "bin " << k;
    }
}

// Parseval per segment: Σ_{k=0}^{N-1} |X_k|² = N Σ_i (w_i x_i)², folded onto the one-sided bins:
//   P[0] + P[N/2] + 2 Σ_{k=1}^{N/2-1} P[k] = N/(K Σw²) Σ_segments Σ_i (w_i (x_i - mean))².
// The length N + 3 hops makes the four segments unambiguous.
TEST(WelchSpectrumTest, SatisfiesParsevalPerSegment) {
  constexpr std::size_t kN = 128, kHop = kN / 2;
  WelchSpectrum welch(kN, 10.0);
  test::Noise noise(17, 2.0, 10.0, 1.0);
  std::vector<double> x(kN + 3 * kHop);
  for (double& v : x) v = 0.4 + noise.next();
  std::vector<double> psd;
  ASSERT_EQ(welch.compute(x, psd), 4u);
  double one_sided = psd.front() + psd.back();
  for (std::size_t k = 1; k < kN / 2; ++k) one_sided += 2.0 * psd[k];
  const auto w = hann(kN);
  const double mean = sum_of(x) / static_cast<double>(x.size());
  double energy = 0.0;
  for (std::size_t s = 0; s < 4; ++s)
    for (std::size_t i = 0; i < kN; ++i) energy += std::pow(w[i] * (x[s * kHop + i] - mean), 2);
  EXPECT_NEAR(one_sided / (kN * energy / (4.0 * sum_sq(w))), 1.0, 1e-12) << "seed 17";
}

TEST(WelchSpectrumTest, RemovesTheMean) {
  WelchSpectrum welch(64, 25.0);
  test::Noise noise(23, 1.0, 25.0);
  std::vector<double> x(500), shifted(500);
  for (std::size_t i = 0; i < x.size(); ++i) shifted[i] = (x[i] = noise.next()) + 1e3;
  std::vector<double> a, b;
  ASSERT_EQ(welch.compute(x, a), welch.compute(shifted, b));
  for (std::size_t k = 0; k < a.size(); ++k) EXPECT_NEAR(a[k], b[k], 1e-8) << "seed 23, bin " << k;
}

TEST(WelchSpectrumTest, ShorterInputThanOneSegmentGivesNoSegments) {
  WelchSpectrum welch(64, 25.0);
  std::vector<double> x(63, 1.0), psd{42.0};
  EXPECT_EQ(welch.compute(x, psd), 0u);
  ASSERT_EQ(psd.size(), welch.bins());
  for (double p : psd) EXPECT_EQ(p, 0.0);
}

TEST(WelchSpectrumTest, RejectsInvalidParams) {
  EXPECT_THROW(WelchSpectrum(64, 0.0), std::invalid_argument);
  EXPECT_THROW(WelchSpectrum(64, -25.0), std::invalid_argument);
  EXPECT_THROW(WelchSpectrum(64, std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
  EXPECT_THROW(WelchSpectrum(1, 25.0), std::invalid_argument);
}

/// DTFT of the periodic Hann of length n at ν cycles per sample, summed directly.
cd hann_dtft(std::size_t n, double nu) {
  cd acc = 0.0;
  const auto w = hann(n);
  for (std::size_t i = 0; i < n; ++i) acc += w[i] * std::polar(1.0, -kTwoPi * nu * static_cast<double>(i));
  return acc;
}

// An off-bin sinusoid A sin(2π f t + φ) of n samples (mean removed), Hann-windowed, zero-padded:
//   X(ν) = (A/2j) [e^{jφ} W(ν - f/fs) - e^{-jφ} W(ν + f/fs)] - mean · W(ν)
// with W the window's DTFT. The fine spectrum must equal |X| at ν = k/fft_length and peak at the
// fine bin nearest f (the image and the mean move the maximum by ≪ one fine bin here).
TEST(PeriodogramTest, OffBinSinusoidPeaksAtTheNearestFineBin) {
  const double rate = 25.0, a = 0.8, phi = 1.1;
  constexpr std::size_t kSamples = 1500, kFft = 8192;  // 60 s, padded 5.5x
  Periodogram pg(kFft, rate);
  EXPECT_EQ(pg.size(), kFft);
  EXPECT_DOUBLE_EQ(pg.bin_hz(), rate / kFft);
  for (double f : {1.2335, 0.2317, 3.9861}) {  // 404.2, 75.9, 1306.2 fine bins
    const auto x = test::make_signal({{f, a, phi}}, kSamples, rate, nullptr);
    std::vector<double> mag;
    pg.compute(x, mag);
    ASSERT_EQ(mag.size(), kFft / 2 + 1);
    const long peak = std::max_element(mag.begin(), mag.end()) - mag.begin();
    EXPECT_EQ(peak, std::lround(f / pg.bin_hz())) << "f = " << f;
    const double mean = sum_of(x) / static_cast<double>(x.size());
    for (long k = peak - 3; k <= peak + 3; ++k) {
      const double nu = static_cast<double>(k) / kFft, g = f / rate;
      const cd expected = a / cd(0.0, 2.0) * (std::polar(1.0, phi) * hann_dtft(kSamples, nu - g) -
                                               std::polar(1.0, -phi) * hann_dtft(kSamples, nu + g)) -
                          mean * hann_dtft(kSamples, nu);
      EXPECT_NEAR(mag[k] / std::abs(expected), 1.0, 1e-9) << "f = " << f << ", fine bin " << k;
    }
  }
}

// Parseval with zero padding: Σ_{k=0}^{M-1} |X_k|² = M Σ_i (w_i (x_i - mean))², M = fft_length.
TEST(PeriodogramTest, SatisfiesParseval) {
  constexpr std::size_t kFft = 4096;
  Periodogram pg(kFft, 25.0);
  test::Noise noise(29, 1.0, 25.0, 0.3);
  std::vector<double> x(1000);
  for (double& v : x) v = 2.0 + noise.next();
  std::vector<double> mag;
  pg.compute(x, mag);
  double two_sided = mag.front() * mag.front() + mag.back() * mag.back();
  for (std::size_t k = 1; k < kFft / 2; ++k) two_sided += 2.0 * mag[k] * mag[k];
  const auto w = hann(x.size());
  const double mean = sum_of(x) / static_cast<double>(x.size());
  double energy = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) energy += std::pow(w[i] * (x[i] - mean), 2);
  EXPECT_NEAR(two_sided / (kFft * energy), 1.0, 1e-12) << "seed 29";
}

TEST(PeriodogramTest, RejectsInvalidParams) {
  EXPECT_THROW(Periodogram(4096, 0.0), std::invalid_argument);
  EXPECT_THROW(Periodogram(4096, -1.0), std::invalid_argument);
  EXPECT_THROW(Periodogram(1, 25.0), std::invalid_argument);
}

}  // namespace
}  // namespace pdr::analysis
