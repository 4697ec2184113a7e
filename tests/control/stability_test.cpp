// Stability checks: the argument-principle count of RHP zeros of p(s) + q(s) e^{-Ls} on
// quasi-polynomials whose root locations are known analytically, and the grid certificate on
// functions whose maximum is known in closed form.
#include "control/stability.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace pdr::control {
namespace {

using cd = std::complex<double>;
using std::numbers::pi;

TEST(CountRhpZerosTest, PolynomialsWithKnownRoots) {
  // q = 0: the count is the number of roots of p in Re s > 0.
  const Polynomial sp1{1.0, 1.0}, sm1{1.0, -1.0}, sp2{1.0, 2.0}, sm2{1.0, -2.0}, sp3{1.0, 3.0}, sp4{1.0, 4.0};
  EXPECT_EQ(count_rhp_zeros(multiply(multiply(sp1, sp2), sp3), {0.0}, 0.0), 0);
  EXPECT_EQ(count_rhp_zeros(multiply(multiply(sm1, sp2), sp3), {0.0}, 0.0), 1);
  EXPECT_EQ(count_rhp_zeros(multiply(multiply(sm1, sm2), sp3), {0.0}, 0.0), 2);
  EXPECT_EQ(count_rhp_zeros(multiply({1.0, -2.0, 5.0}, sp4), {0.0}, 0.0), 2);           // 1 ± 2j
  EXPECT_EQ(count_rhp_zeros(multiply(multiply({1.0, 2.0, 5.0}, sp4), {1.0, -0.5}), {0.0}, 0.0), 1);
  EXPECT_EQ(count_rhp_zeros(lag_power(0.1, 6), {0.0}, 0.0), 0);                         // (0.1 s + 1)^6
  EXPECT_EQ(count_rhp_zeros(multiply({1.0, -0.2, 100.0}, sp1), {0.0}, 0.0), 2);         // 0.1 ± 10j
  EXPECT_EQ(count_rhp_zeros(multiply({1.0, 0.2, 100.0}, sp1), {0.0}, 0.0), 0);          // -0.1 ± 10j
  // The dead time is irrelevant when q = 0.
  EXPECT_EQ(count_rhp_zeros(multiply(sm1, sp2), {0.0}, 3.0), 1);
}

// Bounded work whatever the numbers: a design with φ = 1e308 gave coefficients of inf, and the count
// doubled ω_max 200 times and then laid a grid of π/(8L) steps up to 1e60 rad/s (pdrd --check never
// returned). Overflowing, non-finite or unsweepable inputs are refused as inconclusive at once.
TEST(CountRhpZerosTest, RefusesWhatItCannotCountInsteadOfSweepingForever) {
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(count_rhp_zeros({inf, 1.0, 1.0}, {0.5}, 1.0), std::invalid_argument);
  EXPECT_THROW(count_rhp_zeros({1.0, 1.0}, {nan}, 1.0), std::invalid_argument);
  EXPECT_THROW(count_rhp_zeros({1.0, 1.0}, {0.5}, inf), std::invalid_argument);
  // Finite but overflowing in f(jω): 1e300 s³ + … with q of degree 2 near 1e300 too.
  EXPECT_THROW(count_rhp_zeros({1e300, 1e300, 1e300, 1.0}, {1e300, 1e300, 1.0}, 0.5), std::invalid_argument);
  // |q/p| stays near 1 up to very high ω (q nearly as large as p's leading term): too far to sweep.
  EXPECT_THROW(count_rhp_zeros({1e-200, 1.0, 2.0}, {1.0, 1.0}, 1000.0), std::invalid_argument);
}

TEST(CountRhpZerosTest, DelayedIntegratorLoopIsStableIffKLBelowHalfPi) {
  // f = s + k e^{-Ls}, k > 0. On s = jω a root needs |jω| = k and ωL = π/2 + 2πm, so roots cross
  // the axis (left to right, as L grows) in pairs at kL = π/2 + 2πm: N = 2 #{m >= 0 : π/2 + 2πm < kL}.
  auto expected = [](double kl) {
    int n = 0;
    for (int m = 0; pi / 2.0 + 2.0 * pi * m < kl; ++m) n += 2;
    return n;
  };
  struct Case {
    double k, l;
  };
  for (const Case c : {Case{1.0, 1.5}, Case{1.0, 1.6}, Case{1.0, 7.8}, Case{1.0, 8.0}, Case{2.0, 0.75},
                       Case{2.0, 0.8}, Case{0.5, 20.0}, Case{3.0, 0.1}, Case{0.2, 30.0}}) {
    SCOPED_TRACE("k = " + std::to_string(c.k) + ", L = " + std::to_string(c.l));
    EXPECT_EQ(count_rhp_zeros({1.0, 0.0}, {c.k}, c.l), expected(c.k * c.l));
  }
  // Exactly on the boundary, kL = π/2, the roots ±j sit on the axis: no count can be given.
  EXPECT_THROW((void)count_rhp_zeros({1.0, 0.0}, {1.0}, pi / 2.0), std::invalid_argument);
}

TEST(CountRhpZerosTest, DelayedFirstOrderLoopCrossesWhereTheAnalysisSays) {
  // f = (T s + 1) + K e^{-Ls}, T = 1, K = 2: roots on the axis need |jωT + 1| = K, ω_c = √(K²-1)/T
  // = √3, and ω_c L = π - atan(ω_c T) + 2πm = 2π/3 + 2πm: L_0 = 1.2092, L_1 = 4.8368.
  const double wc = std::sqrt(3.0);
  const double l0 = (2.0 * pi / 3.0) / wc, l1 = (2.0 * pi / 3.0 + 2.0 * pi) / wc;
  EXPECT_EQ(count_rhp_zeros({1.0, 1.0}, {2.0}, l0 - 0.05), 0);
  EXPECT_EQ(count_rhp_zeros({1.0, 1.0}, {2.0}, l0 + 0.05), 2);
  EXPECT_EQ(count_rhp_zeros({1.0, 1.0}, {2.0}, l1 - 0.05), 2);
  EXPECT_EQ(count_rhp_zeros({1.0, 1.0}, {2.0}, l1 + 0.05), 4);
  // K < 1: |K e^{-jωL}| < |jωT + 1| on the whole axis, so (Rouché) no zero ever crosses.
  for (double l : {0.1, 1.0, 10.0, 40.0}) EXPECT_EQ(count_rhp_zeros({1.0, 1.0}, {0.5}, l), 0) << "L = " << l;
}

TEST(CountRhpZerosTest, StabilizerLoopOfTheExamplesIsStable) {
  // 1 + M Pm e^{-Ls} with R s Pm = 1/(φs + 1) for any Pm: f = (1 + βs)(φs + 1) - φ s e^{-Ls}.
  // |φ jω| < |1 + jβω||1 + jφω| on the axis for β, φ > 0, so f is stable for every L (Rouché):
  // examples (a) (L = 8) and (c) (L = 0.8342), β = 1, φ = 0.5.
  const Polynomial p = multiply({1.0, 1.0}, {0.5, 1.0});
  const Polynomial q{-0.5, 0.0};
  EXPECT_EQ(count_rhp_zeros(p, q, 8.0), 0);
  EXPECT_EQ(count_rhp_zeros(p, q, 0.8342), 0);
}

TEST(CountRhpZerosTest, RejectsWhatItCannotCount) {
  EXPECT_THROW((void)count_rhp_zeros({1.0, 1.0}, {2.0, 0.0}, 1.0), std::invalid_argument);   // neutral: deg p = deg q
  EXPECT_THROW((void)count_rhp_zeros({1.0, 1.0}, {1.0}, -1.0), std::invalid_argument);       // L < 0
  EXPECT_THROW((void)count_rhp_zeros({1.0, 1.0, 0.0}, {0.0}, 0.0), std::invalid_argument);   // zero at s = 0
  EXPECT_THROW((void)count_rhp_zeros({1.0, 1.0, 1.0, 1.0}, {0.0}, 0.0), std::invalid_argument);  // (s+1)(s²+1): ±j
  // 1 + βs - e^{-Ls} itself has its root at s = 0 (why M is factored analytically).
  EXPECT_THROW((void)count_rhp_zeros({1.0, 1.0}, {-1.0}, 8.0), std::invalid_argument);
}

TEST(CertifyTest, FindsTheResonancePeak) {
  // h = 1/(1 - x² + j x/Q), x = ω/ω0: max |h| = Q/√(1 - 1/(4Q²)) at ω0 √(1 - 1/(2Q²)).
  // ω0 = 10, Q = 5: 5.025189 at 9.899495. Grid step 0.01 rad/s (ripple 0): the sampled peak is off
  // by <= 0.005 rad/s, a relative drop <= ½(0.005/(ω0/2Q))² = 1.3e-5.
  const double w0 = 10.0, qf = 5.0;
  auto h = [&](double w) { return 1.0 / (1.0 - (w / w0) * (w / w0) + cd(0.0, w / (w0 * qf))); };
  const RobustnessCertificate c = certify(h, 0.0, 1000.0);
  const double peak = qf / std::sqrt(1.0 - 1.0 / (4.0 * qf * qf));
  EXPECT_LE(c.max_abs_h, peak * (1.0 + 1e-12));
  EXPECT_GE(c.max_abs_h, peak * (1.0 - 1e-4));
  EXPECT_NEAR(c.omega_at_max_rad_s, w0 * std::sqrt(1.0 - 1.0 / (2.0 * qf * qf)), 0.01);
  EXPECT_DOUBLE_EQ(c.admissible_delta, 1.0 / c.max_abs_h);
  EXPECT_GT(c.grid_points, 1000u);
}

TEST(CertifyTest, ResolvesTheRippleOfADelayedLoop) {
  // h = bump(ω)/(1 - b e^{-jωT}): peaks 1/(1-b) = 2 at ω = 2πk/T under a bump centred at 100 rad/s.
  // T = 4.3478 s (L + τ of (c)); ripple = 2π/T and 32 points per ripple period mean a phase error
  // <= π/32 at the best sample, so the found max is >= (1-b)/√((1-b)² + 2b(1 - cos(π/32))) = 0.9906
  // of the true one (found here by brute force on a 1e-5 rad/s grid around the centre).
  const double t = 4.3478, b = 0.5, wc = 100.0, width = 20.0;
  auto h = [&](double w) {
    const double bump = 1.0 / (1.0 + ((w - wc) / width) * ((w - wc) / width));
    return bump / (1.0 - b * std::polar(1.0, -w * t));
  };
  double truth = 0.0;
  for (double w = wc - 5.0; w <= wc + 5.0; w += 1e-5) truth = std::max(truth, std::abs(h(w)));
  const RobustnessCertificate c = certify(h, 2.0 * pi / t, pi / 1e-3);
  EXPECT_LE(c.max_abs_h, truth * (1.0 + 1e-9));
  EXPECT_GE(c.max_abs_h, truth * 0.5 / std::sqrt(0.25 + 2.0 * b * (1.0 - std::cos(pi / 32.0))));
}

}  // namespace
}  // namespace pdr::control
