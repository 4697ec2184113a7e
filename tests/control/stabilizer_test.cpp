// Stabilizer: M(s) = R(s)/(β + Z(s)), Z = (1 - e^{-Ls})/s by the trapezoid rule (eq. 16 factored).
// Expectations: the recursion w(k) = (v(k) - Ts Σ_{i>=1} c_i w(k-i))/(β + Ts/2) with the whole
// sum recomputed every sample here, R by the bilinear direct form, R(z)/(β + Z_d(z)) with Z_d
// summed term by term, the paper's continuous M(jω), and the DC behaviour of examples (a), (c).
#include "control/stabilizer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "control/tuning.hpp"
#include "support/construction_error.hpp"
#include "support/alloc_counter.hpp"
#include "support/frequency_probe.hpp"
#include "support/reference_models.hpp"

namespace pdr::control {
namespace {

using cd = std::complex<double>;
using test::GainNear;

constexpr double kTs = 1e-3;
constexpr double kBeta = 1.0, kPhi = 0.5;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// Example (c): Pm = 0.3103/(0.8681 s + 1), L = 0.8342; R = Pm^{-1}/(s(φs+1)), written by hand.
constexpr double kKc = 0.3103, kTc = 0.8681, kLc = 0.8342;
const TransferFunction kPmC{{kKc}, {kTc, 1.0}};
const TransferFunction kRc{{kTc, 1.0}, {kKc * kPhi, kKc, 0.0}};
// Example (a): Pm = 1/s, L = 8; R = s/(s(0.5s+1)) = 1/(0.5 s + 1).
constexpr double kLa = 8.0;
const TransferFunction kPmA{{1.0}, {1.0, 0.0}};
const TransferFunction kRa{{1.0}, {kPhi, 1.0}};

Stabilizer::Params params(const TransferFunction& r, double l, double beta = kBeta) {
  return {beta, l, IntegralFilter::design(r, kTs, 0.0), kTs};
}

double step_m(Stabilizer& m, double v) {
  const double u = m.output(v);
  m.update(0.0);
  return u;
}

// The trapezoid weights of stabilizer.hpp for L = (n + f) Ts: c_0 = 1/2, c_1..c_{n-1} = 1,
// c_n = 1/2 + f - f²/2, c_{n+1} = f²/2.
std::vector<double> trapezoid_weights(double l) {
  const double samples = l / kTs;
  const double n = std::floor(samples + 1e-9);
  const double f = std::max(0.0, samples - n);
  const auto ni = static_cast<std::size_t>(n);  // >= 2: L >= 2 Ts
  std::vector<double> c{0.5};
  for (std::size_t i = 1; i < ni; ++i) c.push_back(1.0);
  c.push_back(0.5 + f - 0.5 * f * f);
  c.push_back(0.5 * f * f);
  return c;
}

// M by brute force: the whole weighted sum each sample, then R (bilinear direct form).
struct Reference {
  double beta;
  std::vector<double> c;
  std::vector<double> w;
  test::BilinearDirectForm r;
  Reference(const TransferFunction& r_tf, double l, double b)
      : beta(b), c(trapezoid_weights(l)), r(r_tf.num, r_tf.den, kTs) {}
  double step(double v) {
    const long k = static_cast<long>(w.size());
    double past = 0.0;
    for (std::size_t i = 1; i < c.size(); ++i) {
      const long j = k - static_cast<long>(i);
      if (j >= 0) past += c[i] * w[static_cast<std::size_t>(j)];
    }
    w.push_back((v - kTs * past) / (beta + kTs * c[0]));
    return r.step(w.back());
  }
};

// R(z)/(β + Z_d(z)), Z_d = Ts Σ_i c_i z^{-i} summed term by term, R at s = (2/Ts)(z-1)/(z+1).
cd exact_image(const TransferFunction& r_tf, double l, double beta, double w) {
  const std::vector<double> c = trapezoid_weights(l);
  const cd q = std::polar(1.0, -w * kTs);
  cd zd = 0.0, qi = 1.0;
  for (double ci : c) {
    zd += ci * qi;
    qi *= q;
  }
  const cd z = 1.0 / q;
  return r_tf((2.0 / kTs) * (z - 1.0) / (z + 1.0)) / (beta + kTs * zd);
}

std::string throws_message(const Stabilizer::Params& p) { return pdr::test::construction_error<Stabilizer>(p); }

TEST(StabilizerTest, InitialOutputIsZero) {
  Stabilizer m(params(kRc, kLc));
  EXPECT_EQ(m.state().interior_sum, 0.0);
  EXPECT_EQ(m.state().w, 0.0);
  for (int k = 0; k < 2000; ++k) ASSERT_EQ(step_m(m, 0.0), 0.0);
}

TEST(StabilizerTest, MatchesDifferenceEquation) {
  const std::uint64_t seed = 16;
  SCOPED_TRACE("seed = " + std::to_string(seed));
  RecordProperty("seed", std::to_string(seed));
  std::mt19937_64 rng(seed);
  struct Case {
    const char* name;
    TransferFunction r;
    double l;
    int steps;  // several times n + 2, so the running sum is rebuilt many times
  };
  for (const Case& c : {Case{"(c), L = 834.2 samples", kRc, kLc, 50000}, Case{"(a), L = 8000 samples", kRa, kLa, 25000},
                        Case{"L = 2.5 samples", kRa, 0.0025, 5000}}) {
    SCOPED_TRACE(c.name);
    Stabilizer m(params(c.r, c.l));
    Reference ref(c.r, c.l, kBeta);
    double worst = 0.0, scale = 0.0;
    for (int k = 0; k < c.steps; ++k) {
      const double v = test::uniform_pm1(rng);
      const double y = ref.step(v);
      worst = std::max(worst, std::abs(step_m(m, v) - y));
      scale = std::max(scale, std::abs(y));
    }
    // Running vs recomputed sum: each differs from the exact sum by ~n eps max|w|; it enters w
    // multiplied by Ts/(β + Ts/2), then M's dynamics (resonant gain < 1e3): << 1e-10 of the scale.
    EXPECT_LT(worst, 1e-10 * scale);
  }
}

TEST(StabilizerTest, FrequencyResponseMatchesTransferFunction) {
  // Continuous band: the trapezoid sum is Tustin's 1/s applied to (1 - z^{-N}), so
  // Z_d(e^{jωh}) = Z(jω)(ωh/2)cot(ωh/2) ≈ Z(jω)(1 - (ωh)²/12) (the fractional tail adds an
  // O((ωh)²) term too); 1/(β + Z) then errs by |Z/(β+Z)| (ωh)²/12, and Tustin's R by at most
  // 2(ωh)²/12: below 1e-3 up to 10 Hz, where |Z| <= 2/ω is small. Asserted at 1 %, 1 deg.
  const double band_hz = 10.0;
  struct Case {
    const char* name;
    TransferFunction pm, r;
    double l;
    std::int64_t settle;  // slowest mode: (c) Re s = -2.05 /s, (a) Re s = -0.0234 /s (root of 1 + s - e^{-8s})
  };
  for (const Case& c : {Case{"(c)", kPmC, kRc, kLc, 20000}, Case{"(a)", kPmA, kRa, kLa, 1200000}}) {
    SCOPED_TRACE(c.name);
    Stabilizer m(params(c.r, c.l));
    for (const auto& p : test::log_probes(0.05, 100.0, 10, kTs)) {
      SCOPED_TRACE(p.label());
      m.reset();
      const test::Measurement meas = test::measure([&](double v) { return step_m(m, v); }, p, c.settle);
      ASSERT_LT(meas.window_change, test::kSettledChange);
      const double w = p.omega();
      EXPECT_TRUE(GainNear(meas.gain, exact_image(c.r, c.l, kBeta, w), test::kExactMag, test::kExactPhaseDeg));
      EXPECT_TRUE(GainNear(m.frequency_response(w), meas.gain, test::kExactMag, test::kExactPhaseDeg));
      if (p.hz() <= band_hz) {
        // The paper's M (eq. 16), written here: Pm^{-1}/((1 + βs - e^{-Ls})(φs + 1)).
        const cd s(0.0, w);
        const cd paper = (1.0 / c.pm(s)) / ((1.0 + kBeta * s - std::exp(-c.l * s)) * (kPhi * s + 1.0));
        EXPECT_TRUE(GainNear(meas.gain, paper, test::kReqMag, test::kReqPhaseDeg));
        EXPECT_TRUE(GainNear(meas.gain, stabilizer_response(c.pm, kBeta, kPhi, c.l, 0.01, w), test::kReqMag,
                             test::kReqPhaseDeg));
      }
    }
  }
}

TEST(StabilizerTest, ResetClearsState) {
  const std::uint64_t seed = 5;
  SCOPED_TRACE("seed = " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  Stabilizer m(params(kRc, kLc));
  for (int k = 0; k < 3000; ++k) (void)step_m(m, test::uniform_pm1(rng));
  m.reset();
  EXPECT_EQ(m.state().interior_sum, 0.0);
  EXPECT_EQ(m.state().shadow_sum, 0.0);
  EXPECT_EQ(m.state().shadow_count, 0u);
  EXPECT_EQ(m.state().w, 0.0);
  Stabilizer fresh(params(kRc, kLc));
  for (int k = 0; k < 3000; ++k) {  // longer than L: the w history was cleared too
    const double v = test::uniform_pm1(rng);
    ASSERT_EQ(step_m(m, v), step_m(fresh, v)) << "k = " << k;
  }
}

TEST(StabilizerTest, RejectsInvalidParams) {
  auto expect_msg = [](const Stabilizer::Params& p, const char* what) {
    const std::string msg = throws_message(p);
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  };
  const Stabilizer::Params good = params(kRc, kLc);
  auto p = good;
  for (double beta : {0.5 * kTs, 0.0, -1.0, kNaN}) {
    p.beta_s = beta;
    expect_msg(p, "beta");
  }
  p = good;
  for (double l : {1.5 * kTs, 0.0, -1.0, kNaN, std::numeric_limits<double>::infinity()}) {
    p.dead_time_s = l;
    expect_msg(p, "dead time");
  }
  p = good;
  p.ts_s = 0.0;
  expect_msg(p, "ts_s");
  EXPECT_EQ(throws_message(params(kRc, 2.0 * kTs)), "no exception");
}

TEST(StabilizerTest, StepDoesNotAllocate) {
  Stabilizer m(params(kRc, kLc));
  double acc = 0.0;
  test::AllocationCounter c;
  for (int k = 0; k < 20000; ++k) {
    acc += m.output(std::sin(0.01 * k));
    m.update(k % 7 == 0 ? -0.01 : 0.0);
  }
  EXPECT_EQ(c.allocations(), 0u);
  EXPECT_EQ(c.deallocations(), 0u);
  EXPECT_TRUE(std::isfinite(acc));
}

TEST(StabilizerTest, InteriorSumDoesNotDrift) {
  // 10^6 steps: a burst of 1e6 (the running sum then carries rounding errors of ~1e-7), then a
  // constant input. The interior sum Σ_{i=1}^{n-1} w(k-i) must equal a freshly computed sum of
  // the w's seen here, to the rounding of the <= n-1 updates since the last rebuild:
  // |error| <= 4 (n-1) eps Σ|w| (running updates, the rebuild's sum and ours; Σ over the last 2n). Without the
  // rebuild every n-1 samples the burst's rounding would stay in the sum for good.
  Stabilizer m(params(kRc, kLc));
  const std::size_t n = 834;  // floor(834.2)
  std::vector<double> w_seen;
  w_seen.reserve(1000000);
  double worst_ratio = 0.0;
  for (int k = 0; k < 1000000; ++k) {
    const double v = k < 5000 ? 1e6 * std::sin(0.37 * k) : 0.1;
    (void)m.output(v);
    m.update(0.0);
    w_seen.push_back(m.state().w);
    ASSERT_LT(m.state().shadow_count, n - 1);
    if ((k % 997 == 0 || k == 999999) && w_seen.size() >= n) {
      // After this update the interior is Σ_{i=1}^{n-1} w(k+1-i) = w(k-n+2) .. w(k).
      double fresh = 0.0, abs_sum = 0.0;
      for (std::size_t j = w_seen.size() - (n - 1); j < w_seen.size(); ++j) fresh += w_seen[j];
      // Σ|w| over the last 2n samples covers every window summed since the last rebuild.
      for (std::size_t j = w_seen.size() - std::min(w_seen.size(), 2 * n); j < w_seen.size(); ++j)
        abs_sum += std::abs(w_seen[j]);
      const double bound = 4.0 * (n - 1) * std::numeric_limits<double>::epsilon() * abs_sum;
      worst_ratio = std::max(worst_ratio, std::abs(m.state().interior_sum - fresh) / bound);
    }
  }
  EXPECT_LE(worst_ratio, 1.0);
  // And the constant input left w at v/(β + L), the DC of 1/(β + Z_d): Z_d(1) = L exactly.
  EXPECT_NEAR(m.state().w, 0.1 / (kBeta + kLc), 1e-14);
}

TEST(StabilizerTest, ConstantInputOfExampleCRampsAtTheIntegratorRate) {
  // Pm of (c) is stable, so R = Pm^{-1}/(s(φs+1)) integrates: k_i = 1/K. With w → v/(β + L),
  // u_M ramps at v/(K(β + L)) per second. After 30 s the modes (Re s <= -2 /s) are e^{-60} gone.
  Stabilizer m(params(kRc, kLc));
  const double v = 0.1;
  double u1 = 0.0, u2 = 0.0;
  for (int k = 0; k < 40000; ++k) {
    const double u = step_m(m, v);
    if (k == 30000) u1 = u;
    if (k == 39999) u2 = u;
  }
  const double rate = (u2 - u1) / (9999 * kTs);
  EXPECT_NEAR(rate, v / (kKc * (kBeta + kLc)), 1e-9 * rate);
}

TEST(StabilizerTest, ConstantInputOfExampleAGivesTheFiniteDcGain) {
  // Pm = 1/s: the s of Pm^{-1} cancels the root at s = 0 analytically, so M(0) = R(0)/(β + L)
  // = T/(K(β + L)) = 1/9 and the output settles (no ramp). Slowest mode Re s = -0.0234 /s:
  // after 1500 s it is e^{-35} gone.
  Stabilizer m(params(kRa, kLa));
  const double v = 0.1;
  double u = 0.0;
  for (int k = 0; k < 1500000; ++k) u = step_m(m, v);
  const double r0 = stabilizer_rational(kPmA, kPhi, 0.01)(0.0).real();
  EXPECT_DOUBLE_EQ(r0, 1.0);
  EXPECT_NEAR(u, v * r0 / (kBeta + kLa), 1e-12);
  EXPECT_NEAR(u, v / 9.0, 1e-12);
  EXPECT_NEAR(std::abs(m.frequency_response(0.0) - 1.0 / 9.0), 0.0, 1e-12);
}

}  // namespace
}  // namespace pdr::control
