// IntegralFilter: G(s) = k_i/s + G_rest(s) with a trapezoidal integrator and anti-windup.
// Expectations: the header's difference equations written out here (rest by the bilinear direct
// form), G at s = (2/Ts)(z-1)/(z+1), G(jω) at low frequency, and the anti-windup equilibria.
#include "control/integral_filter.hpp"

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

// C of (c) = Pm^{-1}/(λs), λ = 0.5: (0.8681 s + 1)/(0.15515 s) = 5.5952 + 6.4454/s.
const TransferFunction kCc{{0.8681, 1.0}, {0.3103 * 0.5, 0.0}};
constexpr double kKp = 0.8681 / 0.15515, kKi = 1.0 / 0.15515;
// R of (c) = Pm^{-1}/(s(0.5s+1)) = (1/0.3103)/s + (0.3681/0.3103)/(0.5 s + 1).
const TransferFunction kRc{{0.8681, 1.0}, {0.3103 * 0.5, 0.3103, 0.0}};
const TransferFunction kRcRest{{0.3681 / 0.3103}, {0.5, 1.0}};
constexpr double kKiR = 1.0 / 0.3103;

double step_filter(IntegralFilter& f, double v, double deficit = 0.0) {
  const double y = f.output(v);
  f.update(v, deficit);
  return y;
}

std::string throws_message(const IntegralFilter::Params& p) { return pdr::test::construction_error<IntegralFilter>(p); }

// The header's equations: I(k) = ι(k) + (k_i h/2) v(k); y = I + rest(v);
// ι(k+1) = ι(k) + k_i h v(k) + (h/T_t) Δu(k)   (T_t > 0), or, for T_t = 0,
// ι(k+1) = ι(k) + k_i h v(k) unless Δu and k_i h v push in opposite directions (then ι holds).
struct Reference {
  double k_i, t_t;
  test::BilinearDirectForm rest;
  double iota = 0.0;
  double step(double v, double du) {
    const double y = iota + 0.5 * k_i * kTs * v + rest.step(v);
    const double d_iota = k_i * kTs * v;
    if (t_t > 0.0) iota += d_iota + (kTs / t_t) * du;
    else if (!((du < 0.0 && d_iota > 0.0) || (du > 0.0 && d_iota < 0.0))) iota += d_iota;
    return y;
  }
};

TEST(IntegralFilterTest, InitialOutputIsZero) {
  IntegralFilter f(IntegralFilter::design(kRc, kTs, 0.0));
  EXPECT_EQ(f.state().iota, 0.0);
  for (int k = 0; k < 100; ++k) EXPECT_EQ(step_filter(f, 0.0), 0.0);
}

TEST(IntegralFilterTest, MatchesDifferenceEquation) {
  const std::uint64_t seed = 6445;
  SCOPED_TRACE("seed = " + std::to_string(seed));
  RecordProperty("seed", std::to_string(seed));
  std::mt19937_64 rng(seed);
  // Without a deficit: the Tustin PI recursion of (c), y(k) = y(k-1) + kp (v(k) - v(k-1))
  // + (k_i h/2)(v(k) + v(k-1)), and the whole R of (c) in bilinear direct form.
  {
    IntegralFilter f(IntegralFilter::design(kCc, kTs, kKp / kKi));
    double v1 = 0.0, y1 = 0.0, worst = 0.0, scale = 0.0;
    for (int k = 0; k < 20000; ++k) {
      const double v = test::uniform_pm1(rng);
      const double y = y1 + kKp * (v - v1) + 0.5 * kKi * kTs * (v + v1);
      worst = std::max(worst, std::abs(step_filter(f, v) - y));
      scale = std::max(scale, std::abs(y));
      v1 = v;
      y1 = y;
    }
    EXPECT_LT(worst, 1e-12 * scale);  // two summation orders of the same recursion
  }
  {
    IntegralFilter f(IntegralFilter::design(kRc, kTs, 0.0));
    test::BilinearDirectForm ref(kRc.num, kRc.den, kTs);
    double worst = 0.0, scale = 0.0;
    for (int k = 0; k < 20000; ++k) {
      const double v = test::uniform_pm1(rng);
      const double y = ref.step(v);
      worst = std::max(worst, std::abs(step_filter(f, v) - y));
      scale = std::max(scale, std::abs(y));
    }
    // Integrator + rest vs one second-order direct form with a pole at z = 1: a few hundred eps.
    EXPECT_LT(worst, 1e-10 * scale);
  }
  // With random deficits: back-calculation (T_t = 0.1 s) and conditional integration (T_t = 0).
  for (double t_t : {0.1, 0.0}) {
    SCOPED_TRACE("T_t = " + std::to_string(t_t));
    IntegralFilter f(IntegralFilter::design(kRc, kTs, t_t));
    Reference ref{kKiR, t_t, test::BilinearDirectForm(kRcRest.num, kRcRest.den, kTs)};
    double worst = 0.0, scale = 0.0;
    for (int k = 0; k < 20000; ++k) {
      const double v = test::uniform_pm1(rng);
      const double r = test::uniform_pm1(rng);
      const double du = r > 0.3 ? 0.5 * r : (r < -0.3 ? 0.5 * r : 0.0);  // a third of the samples each way
      const double y = ref.step(v, du);
      worst = std::max(worst, std::abs(step_filter(f, v, du) - y));
      scale = std::max(scale, std::abs(y));
    }
    EXPECT_LT(worst, 1e-11 * std::max(scale, 1.0));
  }
}

TEST(IntegralFilterTest, FrequencyResponseMatchesTransferFunction) {
  // Exact image: G((2/Ts)(z-1)/(z+1)), i.e. k_i (Ts/2)(z+1)/(z-1) + the rest's Tustin image.
  // Continuous band: Tustin's integrator is (1/(jω)) (ωh/2)/tan(ωh/2), an error (ωh)²/12 with no
  // phase error, and the first-order rest warps by the same ε: 3.3e-4 at 10 Hz (<< 1 %, 1 deg).
  const double band_hz = 10.0;
  struct Case {
    const char* name;
    TransferFunction g;
    double t_t;
    std::int64_t settle;  // the rest's pole (0.5 s) for 30 time constants
  };
  for (const Case& c : {Case{"C (c)", kCc, kKp / kKi, 2000}, Case{"R (c)", kRc, 0.0, 15000}}) {
    SCOPED_TRACE(c.name);
    IntegralFilter f(IntegralFilter::design(c.g, kTs, c.t_t));
    for (const auto& p : test::log_probes(0.05, 100.0, 10, kTs)) {
      SCOPED_TRACE(p.label());
      f.reset();
      const test::Measurement m = test::measure([&](double v) { return step_filter(f, v); }, p, c.settle);
      ASSERT_LT(m.window_change, test::kSettledChange);
      const double w = p.omega();
      const cd z = std::polar(1.0, w * kTs);
      const cd exact = c.g((2.0 / kTs) * (z - 1.0) / (z + 1.0));
      EXPECT_TRUE(GainNear(m.gain, exact, test::kExactMag, test::kExactPhaseDeg));
      EXPECT_TRUE(GainNear(f.frequency_response(w), m.gain, test::kExactMag, test::kExactPhaseDeg));
      if (p.hz() <= band_hz) {
        EXPECT_TRUE(GainNear(m.gain, c.g(cd(0.0, w)), test::kReqMag, test::kReqPhaseDeg));
      }
    }
  }
}

TEST(IntegralFilterTest, ResetClearsState) {
  IntegralFilter f(IntegralFilter::design(kRc, kTs, 0.0));
  for (int k = 0; k < 1000; ++k) (void)step_filter(f, 1.0);
  EXPECT_NE(f.state().iota, 0.0);
  f.reset();
  EXPECT_EQ(f.state().iota, 0.0);
  IntegralFilter fresh(IntegralFilter::design(kRc, kTs, 0.0));
  for (int k = 0; k < 1000; ++k) {
    const double v = std::sin(0.01 * k);
    ASSERT_EQ(step_filter(f, v), step_filter(fresh, v)) << "k = " << k;
  }
}

TEST(IntegralFilterTest, RejectsInvalidParams) {
  const IntegralFilter::Params good = IntegralFilter::design(kCc, kTs, 0.5);
  auto expect_msg = [](const IntegralFilter::Params& p, const char* what) {
    const std::string msg = throws_message(p);
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  };
  auto p = good;
  p.k_i = kNaN;
  expect_msg(p, "k_i");
  p.k_i = std::numeric_limits<double>::infinity();
  expect_msg(p, "k_i");
  p = good;
  p.tracking_time_s = -1.0;
  expect_msg(p, "tracking time");
  p.tracking_time_s = kNaN;
  expect_msg(p, "tracking time");
  p = good;
  p.ts_s = 0.0;
  expect_msg(p, "sample time");
  EXPECT_THROW((void)IntegralFilter::design({{1.0}, {1.0, 0.0, 0.0}}, kTs, 0.0), std::invalid_argument);  // 1/s^2
  EXPECT_THROW((void)IntegralFilter::design({{1.0, 0.0, 0.0}, {1.0, 0.0}}, kTs, 0.0), std::invalid_argument);
}

TEST(IntegralFilterTest, StepDoesNotAllocate) {
  IntegralFilter f(IntegralFilter::design(kRc, kTs, 0.2));
  double acc = 0.0;
  test::AllocationCounter c;
  for (int k = 0; k < 20000; ++k) acc += step_filter(f, std::sin(0.01 * k), k % 3 == 0 ? -0.1 : 0.0);
  EXPECT_EQ(c.allocations(), 0u);
  EXPECT_EQ(c.deallocations(), 0u);
  EXPECT_TRUE(std::isfinite(acc));
}

TEST(IntegralFilterTest, BackCalculationSettlesAtTheTrackingEquilibrium) {
  // Loop: u = min(y, u_max), Δu = u - y. At equilibrium ι stops: k_i h v + (h/T_t)(u_max - y) = 0,
  // so y → u_max + T_t k_i v (independent of the rest), with time constant T_t.
  const double t_t = kKp / kKi, u_max = 1.0, v = 1.0;
  IntegralFilter f(IntegralFilter::design(kCc, kTs, t_t));
  double y = 0.0;
  for (int k = 0; k < 30000; ++k) {  // 30 s = 35 T_t
    y = f.output(v);
    const double u = std::min(y, u_max);
    f.update(v, u - y);
  }
  EXPECT_NEAR(y, u_max + t_t * kKi * v, 1e-9);
  // Without the deficit the same integrator winds up at k_i v per second.
  IntegralFilter wound(IntegralFilter::design(kCc, kTs, t_t));
  for (int k = 0; k < 30000; ++k) y = step_filter(wound, v);
  EXPECT_NEAR(y, kKp * v + kKi * v * (30000 - 0.5) * kTs, 1e-9);
}

TEST(IntegralFilterTest, ConditionalIntegrationStopsWindingAgainstTheLimit) {
  IntegralFilter f(IntegralFilter::design(kCc, kTs, 0.0));  // T_t = 0, k_i > 0
  for (int k = 0; k < 100; ++k) (void)step_filter(f, 1.0);
  const double held = f.state().iota;
  // Upper limit hit (Δu < 0) and v > 0 pushes further out: ι holds exactly.
  for (int k = 0; k < 100; ++k) (void)step_filter(f, 1.0, -0.5);
  EXPECT_EQ(f.state().iota, held);
  // Still saturated, but v < 0 pulls back: it integrates (unwinds) at k_i h v per sample.
  (void)step_filter(f, -1.0, -0.5);
  EXPECT_DOUBLE_EQ(f.state().iota, held - kKi * kTs);
  // Lower limit (Δu > 0) with v < 0: holds; with v > 0: integrates.
  const double held2 = f.state().iota;
  for (int k = 0; k < 10; ++k) (void)step_filter(f, -1.0, 0.5);
  EXPECT_EQ(f.state().iota, held2);
  (void)step_filter(f, 1.0, 0.5);
  EXPECT_DOUBLE_EQ(f.state().iota, held2 + kKi * kTs);
  // The direction is that of k_i h v, not of v: with k_i < 0, v > 0 at the lower limit holds.
  IntegralFilter::Params p = IntegralFilter::design(kCc, kTs, 0.0);
  p.k_i = -kKi;
  IntegralFilter neg(p);
  (void)step_filter(neg, 1.0, 0.5);
  EXPECT_EQ(neg.state().iota, 0.0);
  (void)step_filter(neg, 1.0, -0.5);
  EXPECT_DOUBLE_EQ(neg.state().iota, -kKi * kTs);
}

TEST(IntegralFilterTest, PresetGivesTheRequestedOutput) {
  IntegralFilter f(IntegralFilter::design(kRc, kTs, 0.0));
  f.preset(0.3, 2.0);
  EXPECT_NEAR(f.output(0.3), 2.0, 1e-12);
  // The rest sits in its steady state: with v = 0.3 held the output only ramps by k_i v per second.
  double y = 0.0;
  for (int k = 0; k < 1000; ++k) y = step_filter(f, 0.3);
  EXPECT_NEAR(y, 2.0 + kKiR * 0.3 * 999 * kTs, 1e-10);
}

}  // namespace
}  // namespace pdr::control
