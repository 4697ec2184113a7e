#pragma once
/// @file
/// Test-only: measure a block's frequency response by SIMULATION and compare complex gains.
/// Non-RT (test support).
///
/// A block is driven with u(k) = cos(ω k Ts) from rest; after `settle` samples its output is
/// correlated over a window of N samples holding a whole number m of cycles (single-bin DFT):
///   G = (2/N) Σ_k y(k) e^{-jω k Ts},   ω = 2π m / (N Ts).
/// Over whole cycles the bin rejects a constant (an integrator's offset) and the input's image at
/// -ω exactly, so G is the steady-state complex gain up to the transient still present. Two
/// consecutive windows are measured and their relative difference is returned, so every test can
/// assert that the transient has died instead of assuming it.
/// The phase of the input and of the correlation is computed from the integer (m k) mod N, so it
/// does not drift over millions of samples.

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstdint>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

namespace pdr::test {

/// ω = 2π m/(N Ts): m whole cycles in a window of N samples.
struct ProbeFrequency {
  std::int64_t cycles = 1;   ///< m
  std::int64_t window = 1;   ///< N, samples
  double ts_s = 1e-3;        ///< sample time
  double omega() const { return 2.0 * std::numbers::pi * static_cast<double>(cycles) / (static_cast<double>(window) * ts_s); }
  double hz() const { return static_cast<double>(cycles) / (static_cast<double>(window) * ts_s); }
  std::string label() const {
    std::ostringstream os;
    os.precision(6);
    os << "f = " << hz() << " Hz (m = " << cycles << ", N = " << window << ")";
    return os.str();
  }
};

/// A probe of m cycles in N samples.
inline ProbeFrequency probe(std::int64_t cycles, std::int64_t window, double ts_s) {
  return ProbeFrequency{cycles, window, ts_s};
}

/// `count` frequencies log-spaced over [f_lo_hz, f_hi_hz], each snapped to a whole number of
/// cycles in a window of at least `min_window` samples (and at least one period); the end points
/// are hit exactly when 1/(f Ts) divides the window (0.05 Hz and 100 Hz at Ts = 1 ms do).
inline std::vector<ProbeFrequency> log_probes(double f_lo_hz, double f_hi_hz, int count, double ts_s,
                                              std::int64_t min_window = 2000) {
  std::vector<ProbeFrequency> out;
  for (int i = 0; i < count; ++i) {
    const double f = f_lo_hz * std::pow(f_hi_hz / f_lo_hz, static_cast<double>(i) / (count - 1));
    const auto period = static_cast<std::int64_t>(std::ceil(1.0 / (f * ts_s) - 1e-9));
    const std::int64_t n = std::max(min_window, period);
    const auto m = std::max<std::int64_t>(1, std::llround(f * static_cast<double>(n) * ts_s));
    out.push_back(ProbeFrequency{m, n, ts_s});
  }
  return out;
}

/// The gain over the last window and how much it still changed from the window before.
struct Measurement {
  std::complex<double> gain;
  double window_change = 0.0;  ///< |G_last - G_prev| / |G_last|
};

/// Drives step(u) -> y with u(k) = cos(ω k Ts), k = 0, 1, ...; skips `settle` samples, then
/// correlates two consecutive windows of N samples.
template <class Step>
Measurement measure(Step&& step, const ProbeFrequency& f, std::int64_t settle) {
  const std::int64_t n = f.window;
  const double two_pi_over_n = 2.0 * std::numbers::pi / static_cast<double>(n);
  std::int64_t k = 0;
  auto phase = [&](std::int64_t kk) { return two_pi_over_n * static_cast<double>((f.cycles * kk) % n); };
  for (; k < settle; ++k) (void)step(std::cos(phase(k)));
  std::complex<double> g[2];
  for (auto& gi : g) {
    std::complex<double> acc = 0.0;
    for (std::int64_t i = 0; i < n; ++i, ++k) {
      const double th = phase(k);
      const double y = step(std::cos(th));
      acc += y * std::complex<double>(std::cos(th), -std::sin(th));
    }
    gi = acc * (2.0 / static_cast<double>(n));
  }
  return {g[1], std::abs(g[1] - g[0]) / std::abs(g[1])};
}

/// |actual|/|expected| within rel_mag of 1 and arg(actual/expected) within phase_deg degrees.
inline ::testing::AssertionResult GainNear(std::complex<double> actual, std::complex<double> expected,
                                           double rel_mag, double phase_deg) {
  const double mag_err = std::abs(actual) / std::abs(expected) - 1.0;
  const double ph_err = std::arg(actual / expected) * 180.0 / std::numbers::pi;
  if (std::isfinite(mag_err) && std::abs(mag_err) <= rel_mag && std::abs(ph_err) <= phase_deg)
    return ::testing::AssertionSuccess();
  std::ostringstream os;
  os.precision(10);
  os << "actual " << actual << " vs expected " << expected << ": |.| off by " << mag_err * 100.0
     << " % (tolerance " << rel_mag * 100.0 << " %), phase off by " << ph_err << " deg (tolerance " << phase_deg
     << " deg)";
  return ::testing::AssertionFailure() << os.str();
}

/// Uniform doubles in [-1, 1) from a fixed-seed mt19937_64, bit-reproducible on every standard
/// library (std::uniform_real_distribution is not specified exactly).
template <class Engine>
double uniform_pm1(Engine& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-52 - 1.0;
}

/// Tolerances shared by the frequency-response tests (see each test for the band analysis).
/// Measurement vs the exact discrete image: the measurement is exact up to the transient left
/// (each test asserts window_change < kSettledChange) and rounding (~1e-12 over 1e6 samples), so
/// 1e-6 relative / 1e-4 deg is far above measurement noise and 10^4 times tighter than the
/// requirement (1 %, 1 deg).
inline constexpr double kExactMag = 1e-6;
inline constexpr double kExactPhaseDeg = 1e-4;
inline constexpr double kSettledChange = 1e-8;
/// The requirement, for comparisons with the continuous transfer function in the band where the
/// discretization's own error is analysed to be below it.
inline constexpr double kReqMag = 0.01;
inline constexpr double kReqPhaseDeg = 1.0;

}  // namespace pdr::test
