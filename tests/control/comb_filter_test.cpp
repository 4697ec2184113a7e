// CombFilter: Q of eq. (29) as one IIR comb with an interpolated delay N = 2σ/Ts. Expectations:
// the direct-form-II recursion on a history kept here, 2a(1 + bE)/(1 - b²E) with
// E = (1-α) z^{-n} + α z^{-n-1}, eq. (29) written out as two terms, and |Q| on and between harmonics.
#include "control/comb_filter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "support/construction_error.hpp"
#include "support/alloc_counter.hpp"
#include "support/frequency_probe.hpp"

namespace pdr::control {
namespace {

using cd = std::complex<double>;
using test::GainNear;
using std::numbers::pi;

constexpr double kTs = 1e-3;
constexpr double kA = 0.25, kB = 0.5;
constexpr double kSigmaC = 2.1739;  // example (c): N = 4347.8 samples (fractional)
constexpr double kSigmaA = 4.5;     // example (a): N = 9000 samples
const double kNaN = std::numeric_limits<double>::quiet_NaN();

CombFilter::Params params(double sigma, double max_sigma = 5.0) { return {kA, kB, sigma, max_sigma, kTs}; }

// Eq. (29) as printed: two terms in e^{-σs}.
cd q29(double a, double b, double sigma, double w) {
  const cd e = std::polar(1.0, -w * sigma);
  return a * (1.0 - e) / (1.0 + b * e) + a * (1.0 + e) / (1.0 - b * e);
}
// The single comb with a given E = "e^{-2σs}".
cd comb(double a, double b, cd e2) { return 2.0 * a * (1.0 + b * e2) / (1.0 - b * b * e2); }
// z^{-N} read with linear interpolation, N = n + α.
cd interpolated_delay(double n_samples, double w) {
  const double n = std::floor(n_samples), alpha = n_samples - n;
  const cd z = std::polar(1.0, w * kTs);
  return (1.0 - alpha) * std::pow(z, -n) + alpha * std::pow(z, -n - 1.0);
}

std::string throws_message(const CombFilter::Params& p) { return pdr::test::construction_error<CombFilter>(p); }

TEST(CombFilterTest, InitialOutputIsZero) {
  CombFilter q(params(kSigmaC));
  EXPECT_EQ(q.state().read(0.0), 0.0);
  for (int k = 0; k < 10000; ++k) ASSERT_EQ(q.step(0.0), 0.0);
}

TEST(CombFilterTest, MatchesDifferenceEquation) {
  const std::uint64_t seed = 29;
  SCOPED_TRACE("seed = " + std::to_string(seed));
  RecordProperty("seed", std::to_string(seed));
  std::mt19937_64 rng(seed);
  for (double sigma : {kSigmaC, kSigmaA, 0.0123 /* N = 24.6 */}) {
    SCOPED_TRACE("sigma = " + std::to_string(sigma));
    CombFilter q(params(sigma));
    const double n_samples = 2.0 * sigma / kTs;
    const double n = std::floor(n_samples), alpha = n_samples - n;
    const long ni = static_cast<long>(n);
    std::vector<double> w;  // w(j) = 0 for j < 0
    auto w_at = [&](long j) { return j >= 0 ? w[static_cast<std::size_t>(j)] : 0.0; };
    double worst = 0.0;
    for (long k = 0; k < 50000; ++k) {
      const double x = test::uniform_pm1(rng);
      const double w_n = (1.0 - alpha) * w_at(k - ni) + alpha * w_at(k - ni - 1);  // w(k - N)
      w.push_back(x + kB * kB * w_n);                                              // w(k) = x(k) + b² w(k-N)
      const double y = 2.0 * kA * (w.back() + kB * w_n);                           // q(k) = 2a(w(k) + b w(k-N))
      worst = std::max(worst, std::abs(q.step(x) - y));
    }
    // Same arithmetic; α may differ by one rounding (n_ - 1 vs N - n), a 1e-13 relative effect.
    EXPECT_LT(worst, 1e-12);
  }
}

TEST(CombFilterTest, FrequencyResponseMatchesTransferFunction) {
  // Continuous band: E differs from e^{-jω2σ} by the interpolation, |δE| <= θ²/8 (θ = ωTs) in
  // magnitude and O(θ³) in phase; |dQ/dE| = 2ab(1+b)/|1 - b²E|² <= 0.67 and |Q| >= 0.2, so
  // |δQ/Q| <= 0.67 θ²/8 / 0.2 = 1.6e-3 at 10 Hz (< 1 %). For σ = 4.5 (N = 9000) E is exact.
  const double band_hz = 10.0;
  for (double sigma : {kSigmaC, kSigmaA}) {
    SCOPED_TRACE("sigma = " + std::to_string(sigma));
    CombFilter q(params(sigma));
    const double n_samples = 2.0 * sigma / kTs;
    const auto settle = static_cast<std::int64_t>(20.0 * n_samples);  // b^{2·20} = 1e-12 left
    for (const auto& p : test::log_probes(0.05, 100.0, 10, kTs)) {
      SCOPED_TRACE(p.label());
      q.reset();
      const test::Measurement m = test::measure([&](double x) { return q.step(x); }, p, settle);
      ASSERT_LT(m.window_change, test::kSettledChange);
      const double w = p.omega();
      EXPECT_TRUE(GainNear(m.gain, comb(kA, kB, interpolated_delay(n_samples, w)), test::kExactMag, test::kExactPhaseDeg));
      EXPECT_TRUE(GainNear(q.frequency_response(w), m.gain, test::kExactMag, test::kExactPhaseDeg));
      if (p.hz() <= band_hz) {
        EXPECT_TRUE(GainNear(m.gain, q29(kA, kB, sigma, w), test::kReqMag, test::kReqPhaseDeg));
      }
    }
  }
}

TEST(CombFilterTest, TwoTermFormEqualsTheSingleComb) {
  // a(1-E)/(1+bE) + a(1+E)/(1-bE) = 2a(1 + bE²)/(1 - b²E²), E = e^{-σs}: an identity.
  for (double sigma : {kSigmaC, kSigmaA}) {
    for (int i = 0; i < 2000; ++i) {
      const double w = 0.001 + i * 0.0123;
      const cd single = comb(kA, kB, std::polar(1.0, -2.0 * w * sigma));
      EXPECT_NEAR(std::abs(q29(kA, kB, sigma, w) - single), 0.0, 1e-14);
      EXPECT_NEAR(std::abs(CombFilter::continuous_response(kA, kB, sigma, w) - single), 0.0, 1e-14);
    }
  }
  // Other admissible (a, b) too.
  for (double b : {0.0, 0.2, 0.9}) {
    const double a = 0.5 * (1.0 - b);
    for (double w : {0.1, 1.0, 3.3})
      EXPECT_NEAR(std::abs(CombFilter::continuous_response(a, b, 1.7, w) - comb(a, b, std::polar(1.0, -3.4 * w))), 0.0,
                  1e-14);
  }
}

TEST(CombFilterTest, UnitGainOnHarmonicsAndTwoTenthsMidway) {
  // Continuous (29): at ω = kπ/σ, e^{-2jωσ} = 1 and Q = 2a/(1-b) = 1 (2a + b = 1); midway
  // e^{-2jωσ} = -1 and Q = 2a(1-b)/(1+b²) = 0.2 for a = 0.25, b = 0.5. Real, so phase 0 too.
  for (double sigma : {kSigmaC, kSigmaA}) {
    for (int k = 0; k <= 20; ++k) {
      EXPECT_NEAR(std::abs(q29(kA, kB, sigma, k * pi / sigma) - 1.0), 0.0, 1e-12) << "k = " << k;
      EXPECT_NEAR(std::abs(q29(kA, kB, sigma, (k + 0.5) * pi / sigma) - 0.2), 0.0, 1e-12) << "k = " << k;
      EXPECT_NEAR(std::abs(CombFilter::continuous_response(kA, kB, sigma, k * pi / sigma) - 1.0), 0.0, 1e-12);
    }
  }
  // The realization: with N = 4347.8 the interpolated E differs from 1 by <= θ²/8 (θ = kπTs/σ),
  // so for k <= 5 (θ <= 7.2e-3) |Q| is 1, and 0.2 midway, to 0.67 θ²/8 / 0.2 < 3e-5.
  for (double sigma : {kSigmaC, kSigmaA}) {
    CombFilter q(params(sigma));
    for (int k = 1; k <= 5; ++k) {
      EXPECT_NEAR(std::abs(q.frequency_response(k * pi / sigma)), 1.0, 3e-5) << "k = " << k;
      EXPECT_NEAR(std::abs(q.frequency_response((k - 0.5) * pi / sigma)), 0.2, 3e-5) << "k = " << k;
    }
  }
  // And by simulation, on windows that hold whole periods: σ = 2.1739 → period 2σ/k = 4347.8/k samples.
  struct Point {
    double sigma;
    std::int64_t cycles, window;
    double expected;
  };
  for (const Point& pt : {Point{kSigmaC, 5, 21739, 1.0},   // k = 1
                          Point{kSigmaC, 10, 21739, 1.0},  // k = 2
                          Point{kSigmaC, 5, 43478, 0.2},   // ω = π/(2σ)
                          Point{kSigmaC, 15, 43478, 0.2},  // ω = 3π/(2σ)
                          Point{kSigmaA, 1, 9000, 1.0},    // k = 1, N = 9000
                          Point{kSigmaA, 1, 18000, 0.2},
                          Point{kSigmaA, 1, 6000, 0.2}}) {  // ω = 1.5π/σ
    CombFilter q(params(pt.sigma));
    const auto p = test::probe(pt.cycles, pt.window, kTs);
    SCOPED_TRACE(p.label());
    const test::Measurement m =
        test::measure([&](double x) { return q.step(x); }, p, static_cast<std::int64_t>(40.0 * pt.sigma / kTs));
    ASSERT_LT(m.window_change, test::kSettledChange);
    EXPECT_NEAR(std::abs(m.gain), pt.expected, 3e-5);
    EXPECT_NEAR(std::arg(m.gain), 0.0, 3e-4);  // phase O(θ) from the interpolation
  }
}

TEST(CombFilterTest, ResetClearsState) {
  CombFilter q(params(kSigmaC));
  for (int k = 0; k < 20000; ++k) (void)q.step(std::sin(0.003 * k));
  q.reset();
  CombFilter fresh(params(kSigmaC));
  for (int k = 0; k < 20000; ++k) {
    const double x = std::cos(0.002 * k);
    ASSERT_EQ(q.step(x), fresh.step(x)) << "k = " << k;
  }
}

TEST(CombFilterTest, RejectsInvalidParams) {
  auto expect_msg = [](const CombFilter::Params& p, const char* what) {
    const std::string msg = throws_message(p);
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
    EXPECT_THROW(CombFilter::validate(p), std::invalid_argument);
  };
  expect_msg({0.3, 0.5, 1.0, 5.0, kTs}, "2a + b");  // 2a + b = 1.1
  expect_msg({0.25, 0.49, 1.0, 5.0, kTs}, "2a + b");
  expect_msg({kNaN, 0.5, 1.0, 5.0, kTs}, "2a + b");
  expect_msg({0.0, 1.0, 1.0, 5.0, kTs}, "b must");     // 2a + b = 1 but a pole on the unit circle
  expect_msg({0.75, -0.5, 1.0, 5.0, kTs}, "b must");
  expect_msg({kA, kB, 0.4 * kTs, 5.0, kTs}, "sigma_s");
  expect_msg({kA, kB, kNaN, 5.0, kTs}, "sigma_s");
  expect_msg({kA, kB, 5.5, 5.0, kTs}, "sigma_s");
  expect_msg({kA, kB, 1.0, -1.0, kTs}, "max_sigma_s");
  expect_msg({kA, kB, 1.0, std::numeric_limits<double>::infinity(), kTs}, "max_sigma_s");
  expect_msg({kA, kB, 1.0, 5.0, 0.0}, "ts_s");
  expect_msg({kA, kB, 1.0, 5.0, kNaN}, "ts_s");
  EXPECT_NO_THROW(CombFilter::validate(params(kSigmaC)));
}

TEST(CombFilterTest, StepDoesNotAllocate) {
  CombFilter q(params(kSigmaC));
  const CombFilter::Params other = params(kSigmaA);
  double acc = 0.0;
  test::AllocationCounter c;
  for (int k = 0; k < 30000; ++k) {
    if (k == 15000) q.set_params(other);  // retuning within the buffer is RT-safe too
    acc += q.step(std::sin(0.01 * k));
  }
  EXPECT_EQ(c.allocations(), 0u);
  EXPECT_EQ(c.deallocations(), 0u);
  EXPECT_TRUE(std::isfinite(acc));
}

TEST(CombFilterTest, PrimeWarmStartsFromAnotherCombsHistory) {
  // A comb primed (oldest first) with another's last ceil(N) + 2 values of w continues exactly as
  // that comb does: the difference equation only reads w(k - n) and w(k - n - 1).
  CombFilter a(params(kSigmaC));
  for (int k = 0; k < 20000; ++k) (void)a.step(std::sin(0.003 * k));
  CombFilter b(params(kSigmaC));
  const auto keep = static_cast<std::size_t>(std::ceil(2.0 * kSigmaC / kTs)) + 2;
  for (std::size_t i = keep; i-- > 0;) b.prime(a.state().tap(i));
  for (int k = 0; k < 20000; ++k) {
    const double x = std::cos(0.002 * k);
    ASSERT_EQ(b.step(x), a.step(x)) << "k = " << k;
  }
}

TEST(CombFilterTest, SetParamsMovesThePeaks) {
  CombFilter q(params(kSigmaC));
  q.set_params(params(kSigmaA));
  EXPECT_EQ(q.params().sigma_s, kSigmaA);
  for (double w : {0.1, pi / kSigmaA, 7.0})
    EXPECT_NEAR(std::abs(q.frequency_response(w) - comb(kA, kB, interpolated_delay(9000.0, w))), 0.0, 1e-12);
}

}  // namespace
}  // namespace pdr::control
