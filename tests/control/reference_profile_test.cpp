// ReferenceProfile: the rate and acceleration limit on r. Expectations from the kinematics of a
// time-optimal move, worked out independently of the implementation: a ramp of v_max h per sample;
// a trapezoid (or triangle) whose duration is D/v_max + v_max/a_max (or 2√(D/a_max)) and whose peak
// speed is min(v_max, √(a_max D)); speeds and their changes never beyond the limits; no overshoot
// from rest; a target that jumps is followed without a jump of r or of its speed.
#include "control/reference_profile.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "support/alloc_counter.hpp"
#include "support/construction_error.hpp"

namespace pdr::control {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// The continuous time-optimal duration of a rest-to-rest move of length D.
double optimal_time(double d, double vmax, double a) {
  if (std::isinf(vmax) || d > vmax * vmax / a) return std::isinf(vmax) ? 2.0 * std::sqrt(d / a) : d / vmax + vmax / a;
  return 2.0 * std::sqrt(d / a);
}

TEST(ReferenceProfileTest, WithoutLimitsRIsTheTarget) {
  ReferenceProfile p({kInf, kInf, 1e-3});
  EXPECT_TRUE(p.unlimited());
  p.reset(0.3);
  for (double t : {0.8, -5.0, 1e6, 0.0}) EXPECT_EQ(p.step(t), t);
}

TEST(ReferenceProfileTest, RateLimitAloneIsARampOfVmaxHPerSample) {
  const double h = 4e-3, vmax = 0.5;
  ReferenceProfile p({vmax, kInf, h});
  p.reset(0.0);
  // 0.8 rad/s at 0.5 rad/s² per s: 1.6 s = 400 samples; sample k is at k·0.002 until then.
  for (int k = 1; k <= 399; ++k) ASSERT_NEAR(p.step(0.8), k * vmax * h, 1e-12) << k;
  EXPECT_EQ(p.step(0.8), 0.8);
  EXPECT_EQ(p.step(0.8), 0.8);
  EXPECT_EQ(p.rate(), 0.0);
}

TEST(ReferenceProfileTest, TrapezoidHasTheOptimalDurationAndPeakSpeed) {
  const double h = 1e-3, vmax = 0.5, a = 2.0, d = 0.8;
  ReferenceProfile p({vmax, a, h});
  p.reset(0.0);
  int k = 0;
  double peak = 0.0;
  while (p.value() != d && k < 100000) {
    p.step(d);
    peak = std::max(peak, p.rate());
    ++k;
  }
  const double t = k * h;
  const double t_opt = optimal_time(d, vmax, a);  // 0.8/0.5 + 0.5/2 = 1.85 s
  EXPECT_NEAR(t_opt, 1.85, 1e-12);
  EXPECT_GE(t, t_opt - 2 * h);
  EXPECT_LE(t, t_opt + 3 * h);
  EXPECT_NEAR(peak, vmax, 1e-12);
}

TEST(ReferenceProfileTest, TriangleWhenTheMoveIsTooShortToReachVmax) {
  const double h = 1e-3, vmax = 2.0, a = 1.0, d = 0.25;  // √(a d) = 0.5 < vmax
  ReferenceProfile p({vmax, a, h});
  p.reset(1.0);
  int k = 0;
  double peak = 0.0;
  while (p.value() != 1.0 + d && k < 100000) {
    p.step(1.0 + d);
    peak = std::max(peak, p.rate());
    ++k;
  }
  EXPECT_NEAR(k * h, 2.0 * std::sqrt(d / a), 3 * h);  // 1 s
  EXPECT_NEAR(peak, std::sqrt(a * d), a * h);
}

TEST(ReferenceProfileTest, RandomMovesRespectBothLimitsAndLandWithoutOvershoot) {
  std::mt19937_64 rng(20261218);
  std::uniform_real_distribution<double> pos(-2.0, 2.0), vm(0.05, 5.0), am(0.05, 50.0), u01(0.0, 1.0);
  const double hs[] = {1e-3, 4e-3, 0.05};
  double worst_accel = 0.0;
  for (int trial = 0; trial < 2000; ++trial) {
    const double h = hs[trial % 3];
    const double vmax = u01(rng) < 0.2 ? kInf : vm(rng);
    const double a = am(rng);
    const double r0 = pos(rng), target = pos(rng);
    ReferenceProfile p({vmax, a, h});
    p.reset(r0);
    const double dir = target > r0 ? 1.0 : -1.0;
    const int n = static_cast<int>((optimal_time(std::abs(target - r0), vmax, a) + 3 * h) / h) + 1;
    double v_prev = 0.0;
    for (int k = 0; k <= n; ++k) {
      p.step(target);
      ASSERT_LE(std::abs(p.rate()), vmax * (1 + 1e-9)) << trial;
      worst_accel = std::max(worst_accel, std::abs(p.rate() - v_prev) / (a * h));
      v_prev = p.rate();
      ASSERT_LE((p.value() - target) * dir, 0.0) << "overshoot, trial " << trial << " k " << k;
    }
    ASSERT_EQ(p.value(), target) << "trial " << trial << ": not on the target within the optimal time + 3 h";
    p.step(target);
    ASSERT_EQ(p.rate(), 0.0) << trial;
  }
  EXPECT_LE(worst_accel, 1.0 + 1e-9);
}

TEST(ReferenceProfileTest, ATargetThatReversesIsFollowedWithoutAJump) {
  const double h = 1e-3, vmax = 1.0, a = 4.0;
  ReferenceProfile p({vmax, a, h});
  p.reset(0.0);
  double r_prev = 0.0, v_prev = 0.0;
  for (int k = 0; k < 4000; ++k) {
    const double target = k < 300 ? 1.0 : -0.5;  // reversed while at speed
    p.step(target);
    ASSERT_LE(std::abs(p.value() - r_prev), vmax * h * (1 + 1e-9)) << k;
    ASSERT_LE(std::abs(p.rate() - v_prev), a * h * (1 + 1e-9)) << k;
    r_prev = p.value();
    v_prev = p.rate();
  }
  EXPECT_EQ(p.value(), -0.5);
}

TEST(ReferenceProfileTest, ResetIsABumplessStartAtRest) {
  const double h = 1e-3, a = 2.0;
  ReferenceProfile p({0.5, a, h});
  p.reset(0.0);
  for (int k = 0; k < 500; ++k) p.step(1.0);
  ASSERT_GT(p.rate(), 0.4);
  p.reset(0.37);  // the measured speed at an enable
  EXPECT_EQ(p.value(), 0.37);
  EXPECT_EQ(p.rate(), 0.0);
  p.step(1.0);
  EXPECT_NEAR(p.value(), 0.37 + a * h * h, 1e-15);  // from rest: one sample at a_max h
}

TEST(ReferenceProfileTest, RefusesLimitsThatAreNotPositive) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  using P = ReferenceProfile::Params;
  EXPECT_EQ(test::construction_error<ReferenceProfile>(P{1.0, 1.0, 1e-3}), "no exception");
  EXPECT_NE(test::construction_error<ReferenceProfile>(P{0.0, 1.0, 1e-3}).find("rate limit must be > 0"), std::string::npos);
  EXPECT_NE(test::construction_error<ReferenceProfile>(P{-1.0, 1.0, 1e-3}).find("rate limit"), std::string::npos);
  EXPECT_NE(test::construction_error<ReferenceProfile>(P{nan, 1.0, 1e-3}).find("rate limit"), std::string::npos);
  EXPECT_NE(test::construction_error<ReferenceProfile>(P{1.0, 0.0, 1e-3}).find("acceleration limit"), std::string::npos);
  EXPECT_NE(test::construction_error<ReferenceProfile>(P{1.0, nan, 1e-3}).find("acceleration limit"), std::string::npos);
  EXPECT_NE(test::construction_error<ReferenceProfile>(P{1.0, 1.0, 0.0}).find("ts_s"), std::string::npos);
  EXPECT_NE(test::construction_error<ReferenceProfile>(P{1.0, 1.0, kInf}).find("ts_s"), std::string::npos);
}

TEST(ReferenceProfileTest, StepDoesNotAllocate) {
  ReferenceProfile p({0.5, 2.0, 1e-3});
  p.reset(0.0);
  test::AllocationCounter counter;
  double sum = 0.0;
  for (int k = 0; k < 5000; ++k) sum += p.step(k < 2500 ? 1.0 : -1.0);
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_NE(sum, 0.0);
}

}  // namespace
}  // namespace pdr::control
