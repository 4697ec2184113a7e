// DelayLine: e^{-Ds}, D = (n + α) Ts, read with linear interpolation. Expectations: the
// interpolated difference equation on a history kept here, (1-α) z^{-n} + α z^{-n-1}, and e^{-jωD}.
#include "control/delay_line.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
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

constexpr double kTs = 1e-3;
const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

std::string throws_message(const DelayLine::Params& p) { return pdr::test::construction_error<DelayLine>(p); }

TEST(DelayLineTest, InitialOutputIsZero) {
  DelayLine d(DelayLine::Params{4.0, kTs});
  for (double delay : {0.0, 0.5, 1.0, 834.2, 3513.6, d.max_delay_samples()}) EXPECT_EQ(d.read(delay), 0.0);
  for (std::size_t i = 0; i < 4000; ++i) EXPECT_EQ(d.tap(i), 0.0);
}

TEST(DelayLineTest, MatchesDifferenceEquation) {
  const std::uint64_t seed = 834;
  SCOPED_TRACE("seed = " + std::to_string(seed));
  RecordProperty("seed", std::to_string(seed));
  std::mt19937_64 rng(seed);
  DelayLine d(DelayLine::Params{4.0, kTs});
  const std::vector<double> delays{0.0, 1.0, 0.25, 834.2, 3513.6, 4000.0, d.max_delay_samples()};
  std::vector<double> x;  // the whole input history; x(j) = 0 for j < 0
  auto x_at = [&](long j) { return j >= 0 ? x[static_cast<std::size_t>(j)] : 0.0; };
  double worst = 0.0;
  for (long k = 0; k < 20000; ++k) {  // > 4 times the ring's capacity: wraps around
    x.push_back(test::uniform_pm1(rng));
    d.push(x.back());
    for (double delay : delays) {
      // y(k) = (1 - α) x(k - n) + α x(k - n - 1)
      const double n = std::floor(delay);
      const double alpha = delay - n;
      const long ni = static_cast<long>(n);
      const double y = (1.0 - alpha) * x_at(k - ni) + alpha * x_at(k - ni - 1);
      worst = std::max(worst, std::abs(d.read(delay) - y));
    }
  }
  EXPECT_LT(worst, 1e-15);  // the same two products: equal up to one rounding
}

TEST(DelayLineTest, FrequencyResponseMatchesTransferFunction) {
  // Continuous comparison band: |(1-α) + α e^{-jθ}|² = 1 - 2α(1-α)(1 - cos θ), θ = ωTs, so the
  // magnitude error is <= α(1-α)θ²/2 <= θ²/8 (2e-3 at 20 Hz) and the phase error vs -αθ is
  // α(1-α)(1-2α)θ³/6 <= θ³/60 rad (2e-3 deg at 20 Hz): both far below 1 %, 1 deg. (At 100 Hz the magnitude error
  // reaches 5 %: linear interpolation is a low-pass.)
  const double band_hz = 20.0;
  for (double delay : {834.2, 3513.6}) {  // L of (c); τ of (c) = 3.5136 s
    SCOPED_TRACE("delay = " + std::to_string(delay) + " samples");
    DelayLine d(DelayLine::Params{4.0, kTs});
    const double n = std::floor(delay), alpha = delay - n;
    for (const auto& p : test::log_probes(0.05, 100.0, 10, kTs)) {
      SCOPED_TRACE(p.label());
      d.reset();
      const auto settle = static_cast<std::int64_t>(delay) + 2;  // an FIR: exact once filled
      const test::Measurement m = test::measure(
          [&](double u) {
            d.push(u);
            return d.read(delay);
          },
          p, settle);
      ASSERT_LT(m.window_change, test::kSettledChange);
      const double w = p.omega();
      const cd z = std::polar(1.0, w * kTs);
      const cd exact = (1.0 - alpha) * std::pow(z, -n) + alpha * std::pow(z, -n - 1.0);
      EXPECT_TRUE(GainNear(m.gain, exact, test::kExactMag, test::kExactPhaseDeg));
      EXPECT_TRUE(GainNear(DelayLine::frequency_response(delay, w, kTs), m.gain, test::kExactMag, test::kExactPhaseDeg));
      if (p.hz() <= band_hz) {
        EXPECT_TRUE(GainNear(m.gain, std::polar(1.0, -w * delay * kTs), test::kReqMag, test::kReqPhaseDeg));
      }
    }
  }
}

TEST(DelayLineTest, ResetClearsState) {
  DelayLine d(DelayLine::Params{1.0, kTs});
  for (int k = 0; k < 3000; ++k) d.push(1.0 + k);
  d.reset();
  for (double delay : {0.0, 0.5, 500.0, d.max_delay_samples()}) EXPECT_EQ(d.read(delay), 0.0);
  d.push(2.0);
  EXPECT_EQ(d.read(0.0), 2.0);
  EXPECT_EQ(d.read(0.5), 1.0);  // half of x(k) = 2 and half of the cleared x(k-1) = 0
  EXPECT_EQ(d.read(1.0), 0.0);
}

TEST(DelayLineTest, RejectsInvalidParams) {
  for (double ts : {0.0, -1e-3, kNaN, kInf}) {
    const std::string msg = throws_message(DelayLine::Params{1.0, ts});
    EXPECT_NE(msg.find("ts_s"), std::string::npos) << msg;
  }
  for (double max_delay : {-1e-3, kNaN, kInf, 1e6 /* 1e9 samples > 2^26 */}) {
    const std::string msg = throws_message(DelayLine::Params{max_delay, kTs});
    EXPECT_NE(msg.find("max_delay_s"), std::string::npos) << msg;
  }
  EXPECT_EQ(throws_message(DelayLine::Params{0.0, kTs}), "no exception");
}

TEST(DelayLineTest, StepDoesNotAllocate) {
  DelayLine d(DelayLine::Params{4.0, kTs});
  double acc = 0.0;
  test::AllocationCounter c;
  for (int k = 0; k < 20000; ++k) {
    d.push(std::sin(0.01 * k));
    acc += d.read(3513.6) + d.read(834.2);
  }
  EXPECT_EQ(c.allocations(), 0u);
  EXPECT_EQ(c.deallocations(), 0u);
  EXPECT_TRUE(std::isfinite(acc));
}

TEST(DelayLineTest, CapacityCoversTheLargestDelay) {
  // Sized for 3.5136 s: reads at 3513.6 samples (interpolating up to x(k - 3514)) must be valid.
  DelayLine d(DelayLine::Params{3.5136, kTs});
  EXPECT_GE(d.max_delay_samples(), 3513.6);
  EXPECT_EQ(d.ts_s(), kTs);
  for (int k = 0; k < 10000; ++k) d.push(static_cast<double>(k));
  // x(j) = j: x(k - 3513.6) = k - 3513.6, exactly linear.
  EXPECT_NEAR(d.read(3513.6), 9999.0 - 3513.6, 1e-9);
  EXPECT_EQ(d.tap(3514), 9999.0 - 3514.0);
}

}  // namespace
}  // namespace pdr::control
