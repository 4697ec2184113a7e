// Saturation: output and rate limits of the valve command. Expectations: the window/clamp
// written out here, the identity in the linear range and the describing function of a clipped
// sinusoid.
#include "control/saturation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>

#include "support/construction_error.hpp"
#include "support/alloc_counter.hpp"
#include "support/frequency_probe.hpp"

namespace pdr::control {
namespace {

constexpr double kTs = 1e-3;
const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

std::string throws_message(const Saturation::Params& p) { return pdr::test::construction_error<Saturation>(p); }

TEST(SaturationTest, InitialOutputIsZero) {
  Saturation s(Saturation::Params{-10.0, 10.0, 50.0, kTs});
  EXPECT_EQ(s.last(), 0.0);
  EXPECT_EQ(s.apply(0.0), 0.0);
  // With 0 outside the limits, the initial command is the nearest limit.
  Saturation above(Saturation::Params{1.0, 2.0, kInf, kTs});
  EXPECT_EQ(above.last(), 1.0);
  Saturation below(Saturation::Params{-2.0, -1.0, kInf, kTs});
  EXPECT_EQ(below.last(), -1.0);
}

TEST(SaturationTest, MatchesDifferenceEquation) {
  const std::uint64_t seed = 100;
  SCOPED_TRACE("seed = " + std::to_string(seed));
  RecordProperty("seed", std::to_string(seed));
  std::mt19937_64 rng(seed);
  const double u_min = -3.0, u_max = 5.0, r = 2000.0;  // r Ts = 2 per sample
  Saturation s(Saturation::Params{u_min, u_max, r, kTs});
  double u_prev = 0.0;
  int limited = 0, rate_limited = 0;
  for (int k = 0; k < 100000; ++k) {
    const double u_c = 8.0 * test::uniform_pm1(rng);
    // window(k) = [max(u_min, u(k-1) - r Ts), min(u_max, u(k-1) + r Ts)];  u(k) = clamp(u_c, window)
    const double lo = std::max(u_min, u_prev - r * kTs), hi = std::min(u_max, u_prev + r * kTs);
    const double u = std::min(std::max(u_c, lo), hi);
    ASSERT_EQ(s.apply(u_c), u) << "k = " << k;
    limited += (u == u_min || u == u_max) ? 1 : 0;
    rate_limited += (u != u_c && u != u_min && u != u_max) ? 1 : 0;
    u_prev = u;
  }
  EXPECT_GT(limited, 1000);  // both kinds of limit were exercised
  EXPECT_GT(rate_limited, 1000);
}

TEST(SaturationTest, FrequencyResponseMatchesTransferFunction) {
  // Inside its limits (|u| <= u_max, |du/dt| = Aω <= r) the block is the identity, H = 1 exactly.
  Saturation s(Saturation::Params{-2.0, 2.0, 1e4, kTs});
  for (const auto& p : test::log_probes(0.05, 100.0, 10, kTs)) {
    SCOPED_TRACE(p.label());
    s.reset();
    const test::Measurement m = test::measure([&](double u) { return s.apply(u); }, p, 0);
    EXPECT_TRUE(test::GainNear(m.gain, 1.0, 1e-12, 1e-10));
  }
  // Clipped at a < A: the fundamental is the describing function
  //   N(A) = (2/π)[asin(a/A) + (a/A) sqrt(1 - (a/A)²)],
  // exact for the continuous wave; sampling 1000 points per period aliases harmonics that decay
  // like 1/k², an error O(1/1000²) = 1e-6.
  for (double amplitude : {1.5, 3.0, 10.0}) {
    Saturation c(Saturation::Params{-1.0, 1.0, kInf, kTs});
    const auto p = test::probe(1, 1000, kTs);
    const test::Measurement m = test::measure([&](double u) { return c.apply(amplitude * u); }, p, 0);
    const double x = 1.0 / amplitude;
    const double n = (2.0 / std::numbers::pi) * (std::asin(x) + x * std::sqrt(1.0 - x * x));
    EXPECT_TRUE(test::GainNear(m.gain / amplitude, n, 1e-5, 1e-6)) << "A = " << amplitude;
  }
}

TEST(SaturationTest, ResetClearsState) {
  Saturation s(Saturation::Params{-10.0, 10.0, 1.0, kTs});
  for (int k = 0; k < 5000; ++k) (void)s.apply(10.0);
  EXPECT_NEAR(s.last(), 5.0, 1e-9);
  s.reset();
  EXPECT_EQ(s.last(), 0.0);
  EXPECT_NEAR(s.apply(10.0), 1e-3, 1e-15);  // the rate limit counts from the reset value
  s.reset(4.0);  // bumpless start from a known command
  EXPECT_EQ(s.last(), 4.0);
  EXPECT_NEAR(s.apply(-10.0), 4.0 - 1e-3, 1e-15);
}

TEST(SaturationTest, RejectsInvalidParams) {
  auto expect_msg = [](const Saturation::Params& p, const char* what) {
    const std::string msg = throws_message(p);
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  };
  expect_msg({1.0, 1.0, 1.0, kTs}, "u_min < u_max");
  expect_msg({2.0, 1.0, 1.0, kTs}, "u_min < u_max");
  expect_msg({kNaN, 1.0, 1.0, kTs}, "u_min < u_max");
  expect_msg({0.0, kNaN, 1.0, kTs}, "u_min < u_max");
  expect_msg({-1.0, 1.0, 0.0, kTs}, "rate limit");
  expect_msg({-1.0, 1.0, -5.0, kTs}, "rate limit");
  expect_msg({-1.0, 1.0, kNaN, kTs}, "rate limit");
  expect_msg({-1.0, 1.0, 1.0, 0.0}, "ts_s");
  expect_msg({-1.0, 1.0, 1.0, kNaN}, "ts_s");
  EXPECT_EQ(throws_message({-kInf, kInf, kInf, kTs}), "no exception");  // unlimited is allowed
}

TEST(SaturationTest, StepDoesNotAllocate) {
  Saturation s(Saturation::Params{-1.0, 1.0, 100.0, kTs});
  double acc = 0.0;
  test::AllocationCounter c;
  for (int k = 0; k < 20000; ++k) acc += s.apply(3.0 * std::sin(0.01 * k));
  EXPECT_EQ(c.allocations(), 0u);
  EXPECT_EQ(c.deallocations(), 0u);
  EXPECT_TRUE(std::isfinite(acc));
}

TEST(SaturationTest, OutputLimitsClamp) {
  Saturation s(Saturation::Params{-3.0, 5.0, kInf, kTs});
  EXPECT_EQ(s.apply(7.0), 5.0);
  EXPECT_EQ(s.apply(-7.0), -3.0);
  EXPECT_EQ(s.apply(2.5), 2.5);
  EXPECT_EQ(s.apply(kInf), 5.0);
  EXPECT_EQ(s.apply(-kInf), -3.0);
  const Saturation::Window w = s.window();
  EXPECT_EQ(w.lo, -3.0);
  EXPECT_EQ(w.hi, 5.0);
}

TEST(SaturationTest, RateLimitSlewsAtTheGivenRate) {
  // r = 2 /s, Ts = 1 ms: a step to 1 ramps by 2e-3 per sample and arrives after 500 samples.
  Saturation s(Saturation::Params{-10.0, 10.0, 2.0, kTs});
  for (int k = 1; k <= 500; ++k) ASSERT_NEAR(s.apply(1.0), 2e-3 * k, 1e-12) << "k = " << k;
  EXPECT_EQ(s.apply(1.0), 1.0);
  const Saturation::Window w = s.window();
  EXPECT_NEAR(w.lo, 1.0 - 2e-3, 1e-15);
  EXPECT_NEAR(w.hi, 1.0 + 2e-3, 1e-15);
  // Near a limit the window is cut by it.
  Saturation t(Saturation::Params{-10.0, 1.001, 2.0, kTs});
  t.reset(1.0);
  EXPECT_EQ(t.window().hi, 1.001);
}

TEST(SaturationTest, OutputStaysWithinLimitsAfterAnyReset) {
  // reset(u_prev) with a command outside the limits (e.g. carried over from another limit set):
  // the output limits are hard, they win over the rate limit.
  Saturation s(Saturation::Params{-1.0, 1.0, 1.0, kTs});
  s.reset(10.0);
  const Saturation::Window w = s.window();
  EXPECT_EQ(w.lo, 1.0);
  EXPECT_EQ(w.hi, 1.0);
  const double u = s.apply(0.0);
  EXPECT_LE(u, 1.0);
  EXPECT_GE(u, -1.0);
  s.reset(-10.0);
  const double v = s.apply(0.0);
  EXPECT_LE(v, 1.0);
  EXPECT_GE(v, -1.0);
}

TEST(SaturationTest, NanCommandDoesNotDisableTheLimits) {
  // A NaN command must not open the window for the next sample: the output limits still hold.
  Saturation s(Saturation::Params{-1.0, 1.0, 10.0, kTs});
  for (int k = 0; k < 50; ++k) (void)s.apply(1.0);  // u = 0.5 after 50 samples at 10 /s
  const double held = s.last();
  // The NaN holds u(k-1): it does not reach the valve and the rate limit still counts from u(k-1).
  EXPECT_EQ(s.apply(kNaN), held);
  const double u = s.apply(1e9);
  EXPECT_LE(u, 1.0);
  EXPECT_NEAR(u, held + 10.0 * kTs, 1e-15);
  const double v = s.apply(-1e9);
  EXPECT_GE(v, -1.0);
  EXPECT_NEAR(v, u - 10.0 * kTs, 1e-15);
  // reset(NaN) is no known command: start as the constructor does.
  s.reset(kNaN);
  EXPECT_EQ(s.last(), 0.0);
  EXPECT_NEAR(s.apply(1e9), 10.0 * kTs, 1e-15);
  Saturation above(Saturation::Params{1.0, 2.0, 10.0, kTs});
  above.reset(kNaN);
  EXPECT_EQ(above.last(), 1.0);
}

}  // namespace
}  // namespace pdr::control
