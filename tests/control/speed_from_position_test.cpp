// SpeedFromPosition: expectations from the kinematics of a turning shaft, worked out independently of
// the implementation — a constant speed gives its counts per sample back exactly, across the
// counter's wrap and in both directions; a speed step gives the first-order response
// v1 + (v0 − v1) e^{−kTs/T_f}; a sinusoidal position gives the amplitude and phase of
// (1 − z⁻¹)/(jωTs) · (1 − α)/(1 − αz⁻¹), whose low-frequency phase is a lag of Ts/2 + αTs/(1 − α);
// rounding to counts gives about the noise that independent rounding errors predict.
#include "control/speed_from_position.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <string>

#include "support/alloc_counter.hpp"
#include "support/construction_error.hpp"

namespace pdr::control {
namespace {

using Status = SpeedFromPosition::Status;
constexpr double kPi = std::numbers::pi;

SpeedFromPosition::Params params(double tf_s = 0.0) {
  return {.resolution = 4096, .range_counts = 4096u * 4096u, .filter_time_constant_s = tf_s,
          .max_speed_rad_s = 20.0, .max_gap_samples = 25, .ts_s = 2e-3};
}

/// counts per sample of a speed, for the resolution and Ts of params().
double counts_per_sample(double w_rad_s) { return w_rad_s * 2e-3 * 4096 / (2.0 * kPi); }

TEST(SpeedFromPositionTest, TheFirstPositionOnlyStartsTheDifference) {
  SpeedFromPosition s(params());
  EXPECT_EQ(s.step(100, 7).status, Status::Started);
  const auto r = s.step(103, 8);
  ASSERT_EQ(r.status, Status::Speed);
  EXPECT_DOUBLE_EQ(r.speed_rad_s, 3.0 * 2.0 * kPi / 4096 / 2e-3);
}

TEST(SpeedFromPositionTest, AConstantSpeedComesBackExactlyAcrossTheWrapInBothDirections) {
  const std::int64_t range = 4096 * 4096;
  for (std::int64_t step : {7, -7, 25, -25}) {  // 25 counts per sample: 19.2 rad/s
    SpeedFromPosition s(params(0.05));
    const double expected = static_cast<double>(step) * 2.0 * kPi / 4096 / 2e-3;
    const std::uint64_t w = s.warmup_samples();  // 25: T_f/Ts
    ASSERT_EQ(w, 25u);
    // The counter wraps 5 samples after the warm-up (4 going down).
    std::int64_t p = step > 0 ? range - static_cast<std::int64_t>(w + 5) * step : static_cast<std::int64_t>(w + 4) * -step;
    (void)s.step(p, 0);
    for (std::uint64_t k = 1; k <= w + 12; ++k) {
      p = ((p + step) % range + range) % range;
      const auto r = s.step(p, k);
      ASSERT_EQ(r.status, k < w ? Status::Started : Status::Speed) << "step " << step << " sample " << k;
      if (k >= w) {
        EXPECT_NEAR(r.speed_rad_s, expected, 1e-12 * std::abs(expected)) << "step " << step << " sample " << k;
      }
    }
  }
}

TEST(SpeedFromPositionTest, ASignedFieldIsTheSameResidueAsTheUnsignedCounter) {
  // A 32-bit field read as signed: 0x7FFFFFFF → −2^31 is one count forward.
  SpeedFromPosition::Params p = params();
  p.range_counts = std::uint64_t{1} << 32;
  SpeedFromPosition s(p);
  (void)s.step(2147483647, 0);
  const auto r = s.step(-2147483648LL, 1);
  ASSERT_EQ(r.status, Status::Speed);
  EXPECT_DOUBLE_EQ(r.speed_rad_s, 2.0 * kPi / 4096 / 2e-3);
}

TEST(SpeedFromPositionTest, AfterTheWarmUpYIsTheMeanSpeedNotOneRoundedDifference) {
  // 4096 counts per turn at 1 kHz: one count per sample is 1.53 rad/s. A shaft at 0.8 rad/s moves
  // 0.52 counts per sample, so single differences are 0 or 1 count (0 or 1.53 rad/s); the warm-up's
  // mean over T_f = 20 ms (20 samples) is within one count over 20 samples (0.077 rad/s) of the truth,
  // and it stays so.
  SpeedFromPosition::Params p = params(0.02);
  p.ts_s = 1e-3;
  SpeedFromPosition s(p);
  ASSERT_EQ(s.warmup_samples(), 20u);
  const double w = 0.8, counts_per_rad = 4096 / (2.0 * kPi);
  double worst = 0.0;
  for (std::uint64_t k = 0; k < 400; ++k) {
    const auto c = static_cast<std::int64_t>(std::floor(0.3 + w * static_cast<double>(k) * 1e-3 * counts_per_rad));
    const auto r = s.step(c, k);
    if (k < 20) {
      EXPECT_EQ(r.status, Status::Started) << k;
      continue;
    }
    ASSERT_EQ(r.status, Status::Speed) << k;
    worst = std::max(worst, std::abs(r.speed_rad_s - w));
  }
  EXPECT_LT(worst, 2.0 * kPi / 4096 / (20 * 1e-3)) << "within one count over the filter's time constant";
}

TEST(SpeedFromPositionTest, ASignedFieldIsTakenBackToTheUnsignedCounterForAnyRange) {
  // R = 3600 · 2^20 counts (more than 2^31, not a divisor of 2^32), read from an int32 field: the
  // counter's values from 2^31 on arrive negative. Crossing 2^31 and the wrap at R are one step.
  SpeedFromPosition::Params p = params();
  p.resolution = 3600;
  p.range_counts = std::uint64_t{3600} << 20;
  SpeedFromPosition s(p);
  const auto as_int32 = [](std::uint64_t v) { return static_cast<std::int64_t>(static_cast<std::int32_t>(static_cast<std::uint32_t>(v))); };
  const double one = 2.0 * kPi / 3600 / 2e-3;
  std::uint64_t k = 0;
  for (std::uint64_t start : {(std::uint64_t{1} << 31) - 3, p.range_counts - 3}) {
    s.reset();
    for (std::uint64_t i = 0; i < 7; ++i, ++k) {
      const auto r = s.step(as_int32((start + i) % p.range_counts), k);
      if (i == 0) continue;
      ASSERT_EQ(r.status, Status::Speed) << "from " << start << " + " << i;
      EXPECT_NEAR(r.speed_rad_s, one, 1e-9) << "from " << start << " + " << i;
    }
  }
}

TEST(SpeedFromPositionTest, ASpeedStepGivesTheFirstOrderResponse) {
  const double tf = 0.02, ts = 2e-3;
  SpeedFromPosition s(params(tf));
  const double v0 = 10.0 * 2.0 * kPi / 4096 / ts, v1 = 20.0 * 2.0 * kPi / 4096 / ts;
  std::int64_t p = 0;
  std::uint64_t k = 0;
  (void)s.step(p, k);
  while (k < s.warmup_samples()) (void)s.step(p += 10, ++k);  // the warm-up: y starts at its mean, v0
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(s.step(p += 10, ++k).speed_rad_s, v0, 1e-9);
  for (int i = 1; i <= 60; ++i) {
    const auto r = s.step(p += 20, ++k);
    ASSERT_EQ(r.status, Status::Speed);
    EXPECT_NEAR(r.speed_rad_s, v1 + (v0 - v1) * std::exp(-i * ts / tf), 1e-9) << "sample " << i;
  }
}

TEST(SpeedFromPositionTest, AMissedSampleIsAnIntervalOfTwoPeriods) {
  const double tf = 0.02, ts = 2e-3;
  SpeedFromPosition s(params(tf));
  const double v0 = 10.0 * 2.0 * kPi / 4096 / ts;
  // A warm-up of 10 samples with one missed: its mean is still v0.
  (void)s.step(0, 0);
  for (std::int64_t k = 1; k <= 10; ++k) {
    if (k != 4) (void)s.step(10 * k, static_cast<std::uint64_t>(k));
  }
  EXPECT_NEAR(s.step(110, 11).speed_rad_s, v0, 1e-9);
  // Two samples late, at the same speed: the speed is still v0 (not twice it).
  EXPECT_NEAR(s.step(130, 13).speed_rad_s, v0, 1e-9);
  // Three samples at speed 2·v0 since: the filter decays by e^{−3Ts/T_f} at once.
  const auto r = s.step(190, 16);
  EXPECT_NEAR(r.speed_rad_s, 2.0 * v0 + (v0 - 2.0 * v0) * std::exp(-3.0 * ts / tf), 1e-9);
}

TEST(SpeedFromPositionTest, AGapLongerThanTheLimitStartsAgain) {
  SpeedFromPosition s(params());
  (void)s.step(0, 0);
  EXPECT_EQ(s.step(10, 1).status, Status::Speed);
  EXPECT_EQ(s.step(20, 1 + 25).status, Status::Speed);         // 25 samples: still within the limit
  EXPECT_EQ(s.step(30, 1 + 25 + 26).status, Status::Started);  // 26: the encoder was away
  EXPECT_EQ(s.step(40, 1 + 25 + 27).status, Status::Speed);
  s.reset();
  EXPECT_EQ(s.step(50, 1 + 25 + 28).status, Status::Started);
  EXPECT_EQ(s.step(50, 1 + 25 + 28).status, Status::Started);  // the same sample twice: no interval
}

TEST(SpeedFromPositionTest, AnImplausibleSpeedIsRefusedAndAGlitchCostsTwoSamples) {
  SpeedFromPosition s(params(0.02));
  std::int64_t p = 1000;
  std::uint64_t k = 0;
  (void)s.step(p, k);
  double y = 0.0;
  for (int i = 0; i < 15; ++i) y = s.step(p += 10, ++k).speed_rad_s;  // past the warm-up of 10
  // 20 rad/s is 26.1 counts per sample: a corrupt position 5000 counts off is refused ...
  EXPECT_EQ(s.step(p + 5000, ++k).status, Status::Implausible);
  // ... and so is the good one after it (relative to the glitch); the next one is a speed again.
  EXPECT_EQ(s.step(p += 20, ++k).status, Status::Implausible);
  const auto r = s.step(p += 10, ++k);
  ASSERT_EQ(r.status, Status::Speed);
  EXPECT_NEAR(r.speed_rad_s, y, 1e-9);  // the filter kept its speed: no spike, no warm-up
  // A preset (the position jumps for good) costs one sample.
  p = 9'000'000;
  EXPECT_EQ(s.step(p, ++k).status, Status::Implausible);
  EXPECT_EQ(s.step(p += 10, ++k).status, Status::Speed);
  EXPECT_NEAR(counts_per_sample(20.0), 26.08, 0.01);
}

TEST(SpeedFromPositionTest, ASinusoidalPositionGivesTheAnalyticResponse) {
  // 2^31 counts per turn: rounding is far below the tolerance. Position A sin(ωt) → y ≈ Aω|G| cos(ωt + arg G).
  SpeedFromPosition::Params p = params(0.01);
  p.resolution = 1u << 31;
  p.range_counts = std::uint64_t{1} << 32;
  p.max_speed_rad_s = 1.0;
  for (double w : {2.0, 20.0, 120.0}) {
    SpeedFromPosition s(p);
    const double a = 0.005, ts = p.ts_s;
    const std::complex<double> g = s.frequency_response(w);
    double max_err = 0.0;
    for (std::uint64_t k = 0; k < 4000; ++k) {
      const double t = static_cast<double>(k) * ts;
      const double theta = a * std::sin(w * t);
      const auto counts = static_cast<std::int64_t>(std::llround(theta * p.resolution / (2.0 * kPi)));
      const auto r = s.step(counts, k);
      if (k < 2000) continue;  // the start's transient (e^{−kTs/T_f}) is gone
      const double expected = a * w * std::abs(g) * std::cos(w * t + std::arg(g));
      max_err = std::max(max_err, std::abs(r.speed_rad_s - expected));
    }
    EXPECT_LT(max_err, 1e-4 * a * w) << "ω = " << w;
  }
  // The low-frequency lag: −arg G/ω → Ts/2 + αTs/(1 − α), about T_f.
  SpeedFromPosition s(p);
  const double alpha = std::exp(-p.ts_s / p.filter_time_constant_s);
  EXPECT_NEAR(-std::arg(s.frequency_response(1e-3)) / 1e-3, 0.5 * p.ts_s + alpha * p.ts_s / (1.0 - alpha), 1e-9);
  EXPECT_NEAR(s.lag_s(), 0.5 * p.ts_s + alpha * p.ts_s / (1.0 - alpha), 1e-15);
  // 1/(e^a − 1) = 1/a − 1/2 + a/12 − a³/720 + …, a = Ts/T_f: the lag is T_f + Ts·(a/12 − a³/720) up to a⁵.
  const double tf = p.filter_time_constant_s, a = p.ts_s / tf;
  EXPECT_NEAR(s.lag_s(), tf + p.ts_s * (a / 12.0 - a * a * a / 720.0), 1e-10);
}

TEST(SpeedFromPositionTest, RoundingToCountsGivesThePredictedNoise) {
  // A shaft whose position has a random jitter of many counts: its rounding errors are independent.
  // The speed is constant and the jitter's own difference filtered is subtracted: what remains is
  // the noise of the rounding alone.
  for (double tf : {0.0, 0.004, 0.02}) {
    SpeedFromPosition::Params coarse = params(tf);
    coarse.max_speed_rad_s = 200.0;  // the jitter's differences are up to 100 counts per sample
    SpeedFromPosition quantized(coarse);
    SpeedFromPosition::Params fine = coarse;
    fine.resolution = 1u << 30;
    fine.range_counts = std::uint64_t{1} << 32;
    SpeedFromPosition exact(fine);
    std::mt19937_64 rng(42);
    std::uniform_real_distribution<double> jitter(-50.0, 50.0);
    double sum2 = 0.0;
    int n = 0;
    for (std::uint64_t k = 0; k < 40000; ++k) {
      const double counts = 1000.0 + 3.3 * static_cast<double>(k) + jitter(rng);  // counts of the 4096 encoder
      const auto rq = quantized.step(std::llround(counts), k);
      const auto re = exact.step(std::llround(counts * (1 << 18)) % (std::int64_t{1} << 32), k);  // the same angle at 2^30 per turn
      if (k < 1000) continue;
      const double e = rq.speed_rad_s - re.speed_rad_s;
      sum2 += e * e;
      ++n;
    }
    const double rms = std::sqrt(sum2 / n);
    const double predicted = quantized.quantization_noise_rad_s();
    EXPECT_NEAR(rms, predicted, 0.05 * predicted) << "T_f = " << tf;
  }
}

TEST(SpeedFromPositionTest, StepAllocatesNothing) {
  SpeedFromPosition s(params(0.01));
  (void)s.step(0, 0);
  test::AllocationCounter counter;
  double sum = 0.0;
  for (std::uint64_t k = 1; k < 1000; ++k) sum += s.step(static_cast<std::int64_t>(k) * 7, k).speed_rad_s;
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_GT(sum, 0.0);
}

TEST(SpeedFromPositionTest, InvalidParamsAreRefusedNamingThem) {
  const auto refused = [](SpeedFromPosition::Params p, const char* what) {
    EXPECT_NE(test::construction_error<SpeedFromPosition>(p).find(what), std::string::npos) << what;
  };
  SpeedFromPosition::Params p = params();
  p.resolution = 0;
  refused(p, "resolution");
  p = params();
  p.range_counts = 1;
  refused(p, "total measuring range");
  p.range_counts = (std::uint64_t{1} << 32) + 1;
  refused(p, "total measuring range");
  p = params();
  p.ts_s = 0.0;
  refused(p, "ts_s");
  p = params();
  p.filter_time_constant_s = -1e-3;
  refused(p, "filter time constant");
  p = params();
  p.max_speed_rad_s = 0.0;
  refused(p, "max speed");
  p = params();
  p.max_gap_samples = 0;
  refused(p, "max gap");
  p = params();
  p.field_bits = 24;
  refused(p, "8, 16 or 32 bits");
  p = params();
  p.field_bits = 16;
  refused(p, "2^16");  // R = 2^24 does not fit a 16-bit field
  // A single-turn encoder (R = c = 4096) at 20 rad/s over 25 samples: 326 counts, fine; over 200
  // samples 2608 counts > 2048: a wrap would be ambiguous.
  p = params();
  p.range_counts = 4096;
  EXPECT_NO_THROW(SpeedFromPosition{p});
  p.max_gap_samples = 200;
  refused(p, "wrap would be ambiguous");
}

}  // namespace
}  // namespace pdr::control
