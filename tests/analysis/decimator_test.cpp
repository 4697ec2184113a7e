// Decimator: Blackman windowed-sinc anti-aliasing FIR, every D-th output. Expectations are
// independent of the taps: a constant and pass-band sines are compared sample by sample with
// A sin(2π f (t - delay)), stop-band sines by their output RMS, and the output schedule by counting.
#include "analysis/decimator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <vector>

#include "analysis/synthetic.hpp"
#include "support/alloc_counter.hpp"

namespace pdr::analysis {
namespace {

using test::kTwoPi;

constexpr double kRateHz = 1000.0;  // the controller's 1 kHz
constexpr int kFactor = 40;         // → 25 Hz, the retuner's default

/// Output samples of x(k) = f(k) for k = 0..n-1, with the index k of the input that produced each.
template <class F>
void run(Decimator& d, std::size_t n, F&& f, std::vector<double>& y, std::vector<std::size_t>& at) {
  y.clear();
  at.clear();
  for (std::size_t k = 0; k < n; ++k) {
    double out = 0.0;
    if (d.push(f(k), out)) {
      y.push_back(out);
      at.push_back(k);
    }
  }
}

TEST(DecimatorTest, DcGainIsOne) {
  for (int factor : {2, 7, kFactor}) {
    Decimator d({factor, kRateHz});
    const auto& h = d.taps();
    EXPECT_NEAR(std::accumulate(h.begin(), h.end(), 0.0), 1.0, 1e-12) << "D = " << factor;
    std::vector<double> y;
    std::vector<std::size_t> at;
    run(d, 40 * h.size(), [](std::size_t) { return 3.7; }, y, at);
    for (std::size_t m = 0; m < y.size(); ++m)
      if (at[m] + 1 >= h.size()) {
        EXPECT_NEAR(y[m], 3.7, 1e-12) << "D = " << factor << ", output " << m;
      }
  }
}

// A pass-band sine comes out as A sin(2π f (t - τ_g)), τ_g = delay_samples() · Ts = (length - 1)/2
// input samples (a symmetric FIR: exactly linear phase). The header promises 0.5 % up to
// 0.3 f_s,out (7.5 Hz at 25 Hz): the sample-wise error must stay within 0.5 % of A.
TEST(DecimatorTest, PassBandSineKeepsItsAmplitudeWithTheStatedGroupDelay) {
  Decimator d({kFactor, kRateHz});
  const double out_rate = d.output_rate_hz();
  EXPECT_DOUBLE_EQ(d.delay_samples(), 0.5 * static_cast<double>(d.taps().size() - 1));
  for (double f : {0.05, 0.23, 1.0, 4.0, 0.3 * out_rate}) {
    d.reset();
    const double a = 1.3;
    std::vector<double> y;
    std::vector<std::size_t> at;
    run(d, static_cast<std::size_t>(20.0 * kRateHz),
        [&](std::size_t k) { return a * std::sin(kTwoPi * f * static_cast<double>(k) / kRateHz + 0.4); }, y, at);
    double worst = 0.0;
    for (std::size_t m = 0; m < y.size(); ++m) {
      if (at[m] + 1 < d.taps().size()) continue;  // filter not yet full
      const double t = (static_cast<double>(at[m]) - d.delay_samples()) / kRateHz;
      worst = std::max(worst, std::abs(y[m] - a * std::sin(kTwoPi * f * t + 0.4)));
    }
    EXPECT_LE(worst, 0.005 * a) << "f = " << f << " Hz";
  }
}

// Anything above f_s,out/2 folds into the analysed band; the header promises ≥ 70 dB there, the
// requirement is ≥ 60 dB (output RMS / input RMS ≤ 1e-3) from f_s,out/2 to the input Nyquist.
TEST(DecimatorTest, AttenuatesSinesAboveTheOutputNyquistBy60Db) {
  for (int factor : {4, kFactor}) {
    Decimator d({factor, kRateHz});
    const double out_rate = d.output_rate_hz();
    for (double r : {0.5, 0.52, 0.55, 0.6, 0.75, 1.0, 1.37, 2.5, 0.49 * factor}) {
      const double f = r * out_rate;
      d.reset();
      std::vector<double> y;
      std::vector<std::size_t> at;
      run(d, static_cast<std::size_t>(20.0 * kRateHz),
          [&](std::size_t k) { return std::sin(kTwoPi * f * static_cast<double>(k) / kRateHz + 0.3); }, y, at);
      double ms = 0.0;
      std::size_t n = 0;
      for (std::size_t m = 0; m < y.size(); ++m)
        if (at[m] + 1 >= d.taps().size()) {
          ms += y[m] * y[m];
          ++n;
        }
      const double gain = std::sqrt(ms / static_cast<double>(n)) / std::sqrt(0.5);
      EXPECT_LE(gain, 1e-3) << "D = " << factor << ", f = " << f << " Hz (" << r << " f_s,out): "
                            << 20.0 * std::log10(gain) << " dB";
    }
  }
}

TEST(DecimatorTest, OutputCountIsInputCountOverFactor) {
  for (int factor : {1, 3, kFactor}) {
    Decimator d({factor, kRateHz});
    EXPECT_DOUBLE_EQ(d.output_rate_hz(), kRateHz / factor);
    for (std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{1000}, std::size_t{12345}}) {
      d.reset();
      std::vector<double> y;
      std::vector<std::size_t> at;
      run(d, n, [](std::size_t k) { return static_cast<double>(k % 7); }, y, at);
      EXPECT_EQ(y.size(), n / static_cast<std::size_t>(factor)) << "D = " << factor << ", n = " << n;
      for (std::size_t m = 0; m < at.size(); ++m)
        EXPECT_EQ(at[m], (m + 1) * static_cast<std::size_t>(factor) - 1) << "every D-th input, D = " << factor;
    }
  }
}

TEST(DecimatorTest, FactorOnePassesThrough) {
  Decimator d({1, kRateHz});
  EXPECT_EQ(d.taps().size(), 1u);
  EXPECT_EQ(d.delay_samples(), 0.0);
  test::Noise noise(11, 1.0, kRateHz);
  for (int k = 0; k < 1000; ++k) {
    const double x = noise.next();
    double y = std::numeric_limits<double>::quiet_NaN();
    ASSERT_TRUE(d.push(x, y)) << "seed 11, sample " << k;
    EXPECT_EQ(y, x) << "seed 11, sample " << k;
  }
}

TEST(DecimatorTest, ResetClearsState) {
  Decimator fresh({kFactor, kRateHz}), used({kFactor, kRateHz});
  test::Noise noise(5, 1.0, kRateHz);
  double y = 0.0;
  for (int k = 0; k < 1017; ++k) (void)used.push(noise.next(), y);  // ends mid-phase
  used.reset();
  for (int k = 0; k < 5000; ++k) {
    const double x = noise.next();
    double a = 0.0, b = 0.0;
    const bool ra = fresh.push(x, a), rb = used.push(x, b);
    ASSERT_EQ(ra, rb) << "seed 5, sample " << k;
    if (ra) {
      EXPECT_EQ(a, b) << "seed 5, sample " << k;
    }
  }
}

TEST(DecimatorTest, PushDoesNotAllocate) {
  Decimator d({kFactor, kRateHz});
  double y = 0.0, sum = 0.0;
  pdr::test::AllocationCounter guard;
  for (int k = 0; k < 10000; ++k)
    if (d.push(std::sin(0.01 * k), y)) sum += y;
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_TRUE(std::isfinite(sum));
}

TEST(DecimatorTest, RejectsInvalidParams) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Decimator({0, kRateHz}), std::invalid_argument);
  EXPECT_THROW(Decimator({-3, kRateHz}), std::invalid_argument);
  EXPECT_THROW(Decimator({kFactor, 0.0}), std::invalid_argument);
  EXPECT_THROW(Decimator({kFactor, -1000.0}), std::invalid_argument);
  EXPECT_THROW(Decimator({kFactor, nan}), std::invalid_argument);
  EXPECT_NO_THROW(Decimator({1, kRateHz}));
}

}  // namespace
}  // namespace pdr::analysis
