// MetricsAccumulator: ISE, IAE, ITAE (rectangle rule, half-open window) and the ripple measures on
// signals whose values are known in closed form.
#include "offline_sim/metrics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace {

using pdr::sim::Metrics;
using pdr::sim::MetricsAccumulator;

Metrics run(const MetricsAccumulator::Params& p, double duration_s, auto e_of_t) {
  MetricsAccumulator acc(p);
  const auto n = static_cast<std::int64_t>(std::llround(duration_s / p.ts_s));
  for (std::int64_t k = 0; k < n; ++k) acc.add(k, e_of_t(static_cast<double>(k) * p.ts_s));
  return acc.result();
}

TEST(MetricsAccumulatorTest, ConstantErrorGivesExactRectangleSums) {
  // e = -0.5 on [2, 12): N = 10000 samples; ITAE = |e| Ts² Σ_{j<N} j = |e| Ts² N(N-1)/2.
  const MetricsAccumulator::Params p{1e-3, 2.0, 12.0, 15.0};
  const Metrics m = run(p, 20.0, [](double) { return -0.5; });
  EXPECT_EQ(m.window_samples, 10000u);
  EXPECT_NEAR(m.ise, 0.25 * 10.0, 1e-9);
  EXPECT_NEAR(m.iae, 0.5 * 10.0, 1e-9);
  EXPECT_NEAR(m.itae, 0.5 * 1e-6 * 10000.0 * 9999.0 / 2.0, 1e-9);
  EXPECT_EQ(m.steady_samples, 5000u);
  EXPECT_NEAR(m.ripple_rms, 0.5, 1e-12);    // an offset counts as ripple RMS
  EXPECT_NEAR(m.ripple_mean, -0.5, 1e-12);
  EXPECT_NEAR(m.ripple_halfpp, 0.0, 1e-12);
}

TEST(MetricsAccumulatorTest, ExponentialErrorMatchesIntegrals) {
  // e = exp(-t) on [0, 10): ISE = (1 - e^{-20})/2, IAE = 1 - e^{-10}, ITAE = 1 - 11 e^{-10};
  // the left rectangle rule is high by about Ts/2 (e(0)² - e(10)²) etc.
  const double ts = 1e-4;
  const Metrics m = run(MetricsAccumulator::Params{ts, 0.0, 10.0, 5.0}, 10.0, [](double t) { return std::exp(-t); });
  EXPECT_NEAR(m.ise, 0.5 * (1.0 - std::exp(-20.0)), ts);
  EXPECT_NEAR(m.iae, 1.0 - std::exp(-10.0), ts);
  EXPECT_NEAR(m.itae, 1.0 - 11.0 * std::exp(-10.0), ts);
}

TEST(MetricsAccumulatorTest, ItaeWeightsFromTheWindowStart) {
  // e = 1 on [from, to): ITAE = Ts² N(N-1)/2 = (to - from)²/2 - Ts (to - from)/2, whatever from is.
  const Metrics a = run(MetricsAccumulator::Params{1e-3, 0.0, 4.0, 0.0}, 10.0, [](double) { return 1.0; });
  const Metrics b = run(MetricsAccumulator::Params{1e-3, 5.0, 9.0, 0.0}, 10.0, [](double) { return 1.0; });
  EXPECT_NEAR(a.itae, 8.0 - 0.5e-3 * 4.0, 1e-9);
  EXPECT_NEAR(b.itae, a.itae, 1e-9);
}

TEST(MetricsAccumulatorTest, RippleOfASineIsItsRmsAndAmplitude) {
  // 0.2 sin(2π 0.25 t) + 0.05 over [20, 60): 10 whole periods; the peaks fall on samples.
  const Metrics m = run(MetricsAccumulator::Params{1e-3, 0.0, 1.0, 20.0}, 60.0,
                        [](double t) { return 0.05 + 0.2 * std::sin(2.0 * std::numbers::pi * 0.25 * t); });
  EXPECT_EQ(m.steady_samples, 40000u);
  EXPECT_NEAR(m.ripple_rms, std::sqrt(0.05 * 0.05 + 0.02), 1e-9);
  EXPECT_NEAR(m.ripple_halfpp, 0.2, 1e-9);
  EXPECT_NEAR(m.ripple_mean, 0.05, 1e-9);
}

TEST(MetricsAccumulatorTest, WindowIsHalfOpenAtSampleInstants) {
  MetricsAccumulator acc(MetricsAccumulator::Params{0.1, 0.3, 0.6, 0.0});
  for (std::int64_t k = 0; k < 10; ++k) acc.add(k, 1.0);
  EXPECT_EQ(acc.result().window_samples, 3u);  // t = 0.3, 0.4, 0.5 despite 0.3/0.1 = 2.9999999999999996
  EXPECT_EQ(MetricsAccumulator::first_sample_at(0.3, 0.1), 3);
}

TEST(MetricsAccumulatorTest, EmptySteadyWindowGivesNaN) {
  MetricsAccumulator acc(MetricsAccumulator::Params{1e-3, 0.0, 1.0, 5.0});
  acc.add(0, 1.0);
  EXPECT_TRUE(std::isnan(acc.result().ripple_rms));
}

TEST(MetricsAccumulatorTest, RejectsInvalidParams) {
  EXPECT_THROW(MetricsAccumulator(MetricsAccumulator::Params{0.0, 0.0, 1.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(MetricsAccumulator(MetricsAccumulator::Params{1e-3, 2.0, 1.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(MetricsAccumulator(MetricsAccumulator::Params{1e-3, -1.0, 1.0, 0.0}), std::invalid_argument);
}

}  // namespace
