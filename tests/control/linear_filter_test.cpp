// LinearFilter: a Tustin-discretized proper G(s). Expectations: the textbook first-order Tustin
// recursion, the bilinear direct form (support/reference_models.hpp), G at s = (2/Ts)(z-1)/(z+1)
// and, at low frequency, G(jω) itself.
#include "control/linear_filter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "support/construction_error.hpp"
#include "support/alloc_counter.hpp"
#include "support/frequency_probe.hpp"
#include "support/reference_models.hpp"

namespace pdr::control {
namespace {

using cd = std::complex<double>;
using test::GainNear;

constexpr double kTs = 1e-3;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// The paper's blocks.
const TransferFunction kFlp{{1.0}, {0.2, 1.0}};                                  // F_LP = 1/(0.2s+1)
const TransferFunction kCc{{0.8681, 1.0}, {0.3103 * 0.5, 0.0}};                  // C of (c) = 5.595 + 6.445/s
const TransferFunction kInvFlpC{{0.8681, 1.0}, {0.3103 * 0.2, 0.3103}};         // Pm^{-1} F_LP of (c)
const TransferFunction kThird{{1.0, 0.5, 4.0}, multiply({1.0, 1.0}, {1.0, 1.0, 9.0})};  // complex poles

std::string throws_message(const LinearFilter::Params& p) { return pdr::test::construction_error<LinearFilter>(p); }

TEST(LinearFilterTest, InitialOutputIsZero) {
  LinearFilter f(LinearFilter::tustin(kInvFlpC, kTs));
  for (double x : f.state().x) EXPECT_EQ(x, 0.0);
  EXPECT_EQ(f.output(0.0), 0.0);
  for (int k = 0; k < 100; ++k) EXPECT_EQ(f.step(0.0), 0.0);
}

TEST(LinearFilterTest, MatchesDifferenceEquation) {
  const std::uint64_t seed = 20140601;
  SCOPED_TRACE("seed = " + std::to_string(seed));
  RecordProperty("seed", std::to_string(seed));
  std::mt19937_64 rng(seed);

  // F_LP by the textbook Tustin recursion: y(k) = [u(k) + u(k-1) - (1 - 2T/h) y(k-1)]/(1 + 2T/h).
  {
    LinearFilter f(LinearFilter::tustin(kFlp, kTs));
    const double t = 0.2, g = 2.0 * t / kTs;
    double u1 = 0.0, y1 = 0.0, worst = 0.0;
    for (int k = 0; k < 20000; ++k) {
      const double u = test::uniform_pm1(rng);
      const double y = (u + u1 - (1.0 - g) * y1) / (1.0 + g);
      worst = std::max(worst, std::abs(f.step(u) - y));
      u1 = u;
      y1 = y;
    }
    // Two realizations of a pole at 0.995 differ by rounding amplified at most 1/(1 - 0.995) = 200 times.
    EXPECT_LT(worst, 1e-12);
  }
  // The other blocks against the bilinear direct form; scale-relative because C integrates. The
  // third-order case runs at Ts = 50 ms: at 1 ms its three poles crowd z = 1 within 3e-3 and a
  // direct form's coefficients (≈ 1, -3, 3, -1) lose ~eps/(3e-3)² of relative accuracy, which
  // would test the reference, not the block.
  struct Case {
    TransferFunction g;
    double ts_s;
  };
  for (const Case& c : {Case{kCc, kTs}, Case{kInvFlpC, kTs}, Case{kThird, 0.05}}) {
    const TransferFunction& g = c.g;
    LinearFilter f(LinearFilter::tustin(g, c.ts_s));
    test::BilinearDirectForm ref(g.num, g.den, c.ts_s);
    double worst = 0.0, scale = 0.0;
    for (int k = 0; k < 20000; ++k) {
      const double u = test::uniform_pm1(rng);
      const double y = ref.step(u);
      worst = std::max(worst, std::abs(f.step(u) - y));
      scale = std::max(scale, std::abs(y));
    }
    // Direct form vs state space: rounding times the poles' amplification (<= 1e3 here), << 1e-10.
    EXPECT_LT(worst, 1e-10 * scale) << g.to_string();
  }
}

TEST(LinearFilterTest, FrequencyResponseMatchesTransferFunction) {
  // Band for the continuous comparison: Tustin maps ω to ω_w = (2/Ts) tan(ωTs/2) = ω(1 + ε),
  // ε ≈ (ωTs)²/12, so H(e^{jωTs}) = G(jω(1+ε)); for these first-order blocks |d ln G/d ln ω| <= 1
  // in magnitude and in phase (rad), so the error is <= ε: 3.3e-4 at 10 Hz (<< 1 %, 0.02 deg).
  // At 100 Hz ε = 3.3 %, so above 10 Hz only the exact discrete image is asserted.
  const double band_hz = 10.0;
  struct Case {
    const char* name;
    TransferFunction g;
    std::int64_t settle;  // 30 time constants of the slowest pole (integrators: offset only)
  };
  for (const Case& c : {Case{"F_LP", kFlp, 6000}, Case{"C (c)", kCc, 2000}, Case{"Pm^-1 F_LP (c)", kInvFlpC, 6000}}) {
    SCOPED_TRACE(c.name);
    LinearFilter f(LinearFilter::tustin(c.g, kTs));
    for (const auto& p : test::log_probes(0.05, 100.0, 10, kTs)) {
      SCOPED_TRACE(p.label());
      f.reset();
      const test::Measurement m = test::measure([&](double u) { return f.step(u); }, p, c.settle);
      ASSERT_LT(m.window_change, test::kSettledChange);
      const double w = p.omega();
      const cd z = std::polar(1.0, w * kTs);
      const cd exact = c.g((2.0 / kTs) * (z - 1.0) / (z + 1.0));  // the Tustin image, closed form
      EXPECT_TRUE(GainNear(m.gain, exact, test::kExactMag, test::kExactPhaseDeg));
      EXPECT_TRUE(GainNear(f.frequency_response(w), m.gain, test::kExactMag, test::kExactPhaseDeg));
      if (p.hz() <= band_hz) {
        EXPECT_TRUE(GainNear(m.gain, c.g(cd(0.0, w)), test::kReqMag, test::kReqPhaseDeg));
      }
    }
  }
}

TEST(LinearFilterTest, ResetClearsState) {
  const std::uint64_t seed = 7;
  SCOPED_TRACE("seed = " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  LinearFilter f(LinearFilter::tustin(kThird, kTs));
  for (int k = 0; k < 1000; ++k) (void)f.step(test::uniform_pm1(rng));
  f.reset();
  for (double x : f.state().x) EXPECT_EQ(x, 0.0);
  LinearFilter fresh(LinearFilter::tustin(kThird, kTs));
  for (int k = 0; k < 1000; ++k) {
    const double u = test::uniform_pm1(rng);
    ASSERT_EQ(f.step(u), fresh.step(u)) << "k = " << k;
  }
}

TEST(LinearFilterTest, RejectsInvalidParams) {
  const LinearFilter::Params good = LinearFilter::tustin(kThird, kTs);
  auto p = good;
  p.n = -1;
  EXPECT_NE(throws_message(p).find("state dimension"), std::string::npos) << throws_message(p);
  p.n = kMaxOrder + 1;
  EXPECT_NE(throws_message(p).find("state dimension"), std::string::npos) << throws_message(p);
  p = good;
  p.ts_s = 0.0;
  EXPECT_NE(throws_message(p).find("sample time"), std::string::npos) << throws_message(p);
  p.ts_s = kNaN;
  EXPECT_NE(throws_message(p).find("sample time"), std::string::npos) << throws_message(p);
  p = good;
  p.a[1] = kNaN;
  EXPECT_NE(throws_message(p).find("coefficients"), std::string::npos) << throws_message(p);
  p = good;
  p.d = std::numeric_limits<double>::infinity();
  EXPECT_NE(throws_message(p).find("coefficients"), std::string::npos) << throws_message(p);
  EXPECT_THROW((void)LinearFilter::tustin({{1.0, 0.0}, {1.0}}, kTs), std::invalid_argument);   // improper
  EXPECT_THROW((void)LinearFilter::tustin(kFlp, 0.0), std::invalid_argument);
}

TEST(LinearFilterTest, StepDoesNotAllocate) {
  LinearFilter f(LinearFilter::tustin(kThird, kTs));
  double acc = 0.0;
  test::AllocationCounter c;
  for (int k = 0; k < 10000; ++k) acc += f.step(std::sin(0.01 * k));
  EXPECT_EQ(c.allocations(), 0u);
  EXPECT_EQ(c.deallocations(), 0u);
  EXPECT_TRUE(std::isfinite(acc));
}

TEST(LinearFilterTest, SteadyStateGivesTheDcGain) {
  // x = (I - Ad)^{-1} Bd u makes the output G(0) u from the first sample on (Tustin keeps DC).
  for (const TransferFunction& g : {kFlp, kInvFlpC, kThird}) {
    LinearFilter f(LinearFilter::tustin(g, kTs));
    f.set_steady_state(0.7);
    const double dc = g(0.0).real() * 0.7;
    for (int k = 0; k < 100; ++k) EXPECT_NEAR(f.step(0.7), dc, 1e-12 * std::abs(dc)) << g.to_string();
  }
}

TEST(LinearFilterTest, GainIsStaticAndSetParamsKeepsTheState) {
  LinearFilter k(LinearFilter::gain(2.5, kTs));
  EXPECT_EQ(k.step(-0.4), -1.0);
  LinearFilter f(LinearFilter::tustin(kFlp, kTs));
  for (int i = 0; i < 50; ++i) (void)f.step(1.0);
  const auto x = f.state().x;
  f.set_params(LinearFilter::tustin(kInvFlpC, kTs));
  EXPECT_EQ(f.state().x, x);
}

}  // namespace
}  // namespace pdr::control
