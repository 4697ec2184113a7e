// Disturbance: harmonics exact in amplitude and phase (recursive oscillators vs std::sin), steps
// on their sample, AR(1) noise with the configured RMS and pole, reproducible from its seed.
// Statistical tests use fixed seeds (printed on failure) and tolerances of about 4 standard errors.
#include "plant/disturbance.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "support/alloc_counter.hpp"

namespace {

using pdr::plant::Disturbance;

Disturbance::Params noise_only(double rms, double bandwidth_hz, std::uint64_t seed, double ts_s = 1e-3) {
  Disturbance::Params p;
  p.noise = Disturbance::Noise{rms, bandwidth_hz, seed};
  p.ts_s = ts_s;
  return p;
}

TEST(DisturbanceTest, InitialOutputIsZero) {
  Disturbance d(Disturbance::Params{});
  for (int k = 0; k < 100; ++k) EXPECT_EQ(d.step(), 0.0);
}

TEST(DisturbanceTest, HarmonicsMatchSinOverManyReseeds) {
  Disturbance::Params p;
  p.ts_s = 1e-3;
  p.harmonics = {{0.8, 1.0, 0.0}, {0.8, 4.0, 0.0}, {0.2, 4.0 / 3.0, std::numbers::pi}, {0.2, 8.0 / 3.0, std::numbers::pi}};
  Disturbance d(p);
  double worst = 0.0;
  for (std::int64_t k = 0; k < 2'000'000; ++k) {
    const double got = d.step();
    const double want = Disturbance::periodic_reference(p, static_cast<double>(k) * p.ts_s);
    worst = std::max(worst, std::abs(got - want));
  }
  EXPECT_LT(worst, 1e-9);  // 2e6 samples = 488 re-seeds; std::sin's own argument error is ~1e-12 here
}

TEST(DisturbanceTest, HarmonicAmplitudeAndRmsAreExact) {
  Disturbance::Params p;
  p.ts_s = 1e-3;
  p.harmonics = {{0.5, 0.25, 0.3}};
  Disturbance d(p);
  double peak = 0.0, sum2 = 0.0;
  const int n = 40000;  // 10 whole periods of 4 s
  for (int k = 0; k < n; ++k) {
    const double v = d.step();
    peak = std::max(peak, std::abs(v));
    sum2 += v * v;
  }
  EXPECT_NEAR(peak, 0.5, 0.5 * (1.0 - std::cos(std::numbers::pi * 0.25e-3)) + 1e-12);
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.5 / std::sqrt(2.0), 1e-12);
}

TEST(DisturbanceTest, StepsStartOnTheirSampleAndAddUp) {
  Disturbance::Params p;
  p.ts_s = 1e-3;
  p.steps = {{0.5, 2.0}, {0.1, 1.0}};  // unsorted on purpose
  Disturbance d(p);
  std::vector<double> v;
  for (int k = 0; k < 600; ++k) v.push_back(d.step());
  EXPECT_EQ(v[99], 0.0);
  EXPECT_EQ(v[100], 1.0);
  EXPECT_EQ(v[499], 1.0);
  EXPECT_EQ(v[500], 3.0);
}

TEST(DisturbanceTest, NoiseRmsMatchesConfiguredRms) {
  for (const std::uint64_t seed : {1u, 7u, 12345u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    // Wide band (a = 0.73): the RMS estimate over 1e6 samples has a relative standard error of ~0.14 %.
    Disturbance d(noise_only(0.1, 50.0, seed));
    double sum = 0.0, sum2 = 0.0;
    const int n = 1'000'000;
    for (int k = 0; k < n; ++k) {
      const double v = d.step();
      sum += v;
      sum2 += v * v;
    }
    EXPECT_NEAR(std::sqrt(sum2 / n), 0.1, 0.1 * 0.006);
    EXPECT_NEAR(sum / n, 0.0, 0.1 * 0.02);
  }
}

TEST(DisturbanceTest, NarrowBandNoiseKeepsRmsAndPole) {
  // f_b = 0.3 Hz at 1 kHz: correlation time ~530 samples, so 4e6 samples give ~1.2 % standard error.
  const auto p = noise_only(0.1, 0.3, 1);
  Disturbance d(p);
  EXPECT_NEAR(d.noise_pole(), std::exp(-2.0 * std::numbers::pi * 0.3e-3), 1e-15);
  double sum2 = 0.0, lag1 = 0.0, prev = 0.0;
  const int n = 4'000'000;
  for (int k = 0; k < n; ++k) {
    const double v = d.step();
    sum2 += v * v;
    lag1 += v * prev;
    prev = v;
  }
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.1, 0.1 * 0.05);
  EXPECT_NEAR(lag1 / sum2, d.noise_pole(), 1e-3);
}

TEST(DisturbanceTest, NoiseIsStationaryFromTheFirstSample) {
  // x(0) = rms n(0): across many seeds the first sample already has variance rms².
  double sum2 = 0.0;
  const int seeds = 20000;
  for (int s = 0; s < seeds; ++s) {
    Disturbance d(noise_only(2.0, 0.3, static_cast<std::uint64_t>(s)));
    const double v = d.step();
    sum2 += v * v;
  }
  EXPECT_NEAR(std::sqrt(sum2 / seeds), 2.0, 2.0 * 0.03);  // standard error 0.5 %
}

TEST(DisturbanceTest, SameSeedRepeatsAndResetRestarts) {
  Disturbance a(noise_only(1.0, 5.0, 42)), b(noise_only(1.0, 5.0, 42)), c(noise_only(1.0, 5.0, 43));
  std::vector<double> first;
  bool differs = false;
  for (int k = 0; k < 1000; ++k) {
    const double va = a.step();
    first.push_back(va);
    EXPECT_EQ(va, b.step());
    differs = differs || va != c.step();
  }
  EXPECT_TRUE(differs);
  a.reset();
  for (int k = 0; k < 1000; ++k) EXPECT_EQ(a.step(), first[static_cast<std::size_t>(k)]);
}

TEST(DisturbanceTest, PartsAddUpToTheOutput) {
  Disturbance::Params p = noise_only(0.1, 1.0, 3);
  p.harmonics = {{1.0, 2.0, 0.0}};
  p.steps = {{0.01, 0.5}};
  Disturbance d(p);
  for (int k = 0; k < 100; ++k) {
    const double v = d.step();
    EXPECT_DOUBLE_EQ(v, d.parts().periodic + d.parts().steps + d.parts().noise);
  }
  EXPECT_EQ(d.sample(), 100);
}

TEST(DisturbanceTest, RejectsInvalidParams) {
  auto make = [](auto edit) {
    Disturbance::Params p;
    p.ts_s = 1e-3;
    edit(p);
    return Disturbance(p);
  };
  EXPECT_THROW(make([](Disturbance::Params& p) { p.ts_s = 0.0; }), std::invalid_argument);
  EXPECT_THROW(make([](Disturbance::Params& p) { p.harmonics = {{-1.0, 1.0, 0.0}}; }), std::invalid_argument);
  EXPECT_THROW(make([](Disturbance::Params& p) { p.harmonics = {{1.0, 500.0, 0.0}}; }), std::invalid_argument);
  EXPECT_THROW(make([](Disturbance::Params& p) { p.harmonics = {{1.0, 0.0, 0.0}}; }), std::invalid_argument);
  EXPECT_THROW(make([](Disturbance::Params& p) { p.steps = {{-1.0, 1.0}}; }), std::invalid_argument);
  EXPECT_THROW(make([](Disturbance::Params& p) { p.noise.rms = -0.1; }), std::invalid_argument);
  EXPECT_THROW(make([](Disturbance::Params& p) { p.noise.bandwidth_hz = 0.0; }), std::invalid_argument);
}

TEST(DisturbanceTest, StepDoesNotAllocate) {
  Disturbance::Params p = noise_only(0.1, 0.3, 1);
  p.harmonics = {{1.0, 0.23, 0.0}, {0.5, 0.46, 0.0}};
  p.steps = {{0.5, 1.0}};
  Disturbance d(p);
  pdr::test::AllocationCounter counter;
  double acc = 0.0;
  for (int k = 0; k < 10000; ++k) acc += d.step();  // crosses re-seeds and the step
  d.reset();
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_TRUE(std::isfinite(acc));
}

}  // namespace
