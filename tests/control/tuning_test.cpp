// Tuning rules against the paper's own numbers (the table of the three examples, docs/derivation.md) and the
// formulas (9), (11), (13), (16), (26), (32), SIMC.
#include "control/tuning.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

namespace pdr::control {
namespace {

using cd = std::complex<double>;

constexpr double kTs = 1e-3;
const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

// The examples' models Pm (dead time separate).
const TransferFunction kPmA{{1.0}, {1.0, 0.0}};                  // (a) e^{-8s}/s
const TransferFunction kPmB{{3.648}, {0.5, 10.0, 0.0}};          // (b) 3.648 e^{-0.5s}/(s(0.5s+10))
const TransferFunction kPmC{{0.3103}, {0.8681, 1.0}};            // (c) 0.3103 e^{-0.8342s}/(0.8681s+1)

// "to 4 significant digits": |x - printed| <= half a unit of the 4th digit.
void expect_4_digits(double x, double printed) {
  const double unit = std::pow(10.0, std::floor(std::log10(std::abs(printed))) - 3.0);
  EXPECT_LE(std::abs(x - printed), 0.5 * unit) << x << " vs the paper's " << printed;
}

std::string message_of(auto&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no exception";
}

TEST(TuningTest, ForwardControllerOfExampleCIsThePapersPi) {
  // Eq. (11): C = T/(Kλ) + 1/(Kλ s) = 5.595 + 6.445/s for λ = 0.5.
  const TransferFunction c = forward_controller(kPmC, 0.5, 0.01);
  const IntegratorSplit split = split_integrator(c);
  expect_4_digits(split.k_i, 6.445);
  expect_4_digits(split.rest(0.0).real(), 5.595);
  EXPECT_NEAR(split.k_i, 1.0 / (0.3103 * 0.5), 1e-12);
  EXPECT_NEAR(split.rest(0.0).real(), 0.8681 / (0.3103 * 0.5), 1e-12);
  EXPECT_EQ(c.relative_degree(), 0);  // already proper: no derivative filter added
}

TEST(TuningTest, ModelInverseOfExampleCIsThePapers) {
  // Pm^{-1} = 3.223 + 2.798 s: R with φ = 0 is Pm^{-1}/s = 3.223/s + 2.798.
  const IntegratorSplit split = split_integrator(stabilizer_rational(kPmC, 0.0, 0.01));
  expect_4_digits(split.k_i, 3.223);
  expect_4_digits(split.rest(0.0).real(), 2.798);
}

TEST(TuningTest, ForwardControllerOfExampleAIsAGainOfTwo) {
  // Eq. (13): IPDT C = T/(Kλ) = 1/(1·0.5) = 2, a pure gain.
  const TransferFunction c = forward_controller(kPmA, 0.5, 0.01);
  EXPECT_EQ(c.relative_degree(), 0);
  EXPECT_EQ(c.poles_at_origin(), 0);
  for (cd s : {cd(0.0), cd(0.0, 1.0), cd(0.0, 100.0)}) EXPECT_NEAR(std::abs(c(s) - 2.0), 0.0, 1e-15);
}

TEST(TuningTest, ForwardControllerOfExampleBBeforeTheDerivativeFilter) {
  // Eq. (9) with λ = 0.8: s(0.5s + 10)/(3.648 · 0.8 s) = (0.5 s + 10)/2.9184, improper by one, so
  // it comes out divided by (γ s + 1); γ = 0.1/20 = 5 ms (a tenth of the zero's time constant).
  const TransferFunction raw{kPmB.den, multiply(kPmB.num, {0.8, 0.0})};
  const double gamma = default_derivative_filter(raw.cancel_origin(), kTs, 0.08);
  EXPECT_NEAR(gamma, 0.1 / 20.0, 1e-15);
  const TransferFunction c = forward_controller(kPmB, 0.8, gamma);
  EXPECT_EQ(c.relative_degree(), 0);
  for (cd s : {cd(0.0), cd(0.0, 1.0), cd(0.0, 50.0), cd(-3.0, 7.0)}) {
    const cd before_filter = c(s) * (gamma * s + 1.0);
    EXPECT_NEAR(std::abs(before_filter - (0.5 * s + 10.0) / 2.9184), 0.0, 1e-12 * std::abs(before_filter));
  }
  expect_4_digits(0.8 * 3.648, 2.918);
  EXPECT_THROW((void)forward_controller(kPmB, 0.8, 0.0), std::invalid_argument);  // improper, no filter
}

TEST(TuningTest, ForwardControllerRejectsNonPositiveLambda) {
  for (double lambda : {0.0, -0.5, kNaN, kInf})
    EXPECT_NE(message_of([&] { (void)forward_controller(kPmC, lambda, 0.01); }).find("lambda"), std::string::npos);
}

TEST(TuningTest, StabilizerResponseIsEquation16) {
  // M of (c) with β = 1 as the text says (the paper prints 0.8 s): (3.223 + 2.798 s)/((1 + s - e^{-0.8342 s})(0.5 s + 1));
  // the printed coefficients are rounded to 4 digits (relative 1.8e-4), the exact ones are
  // (0.8681 s + 1)/0.3103. M of (a): s/((1 + s - e^{-8s})(0.5 s + 1)).
  for (double w : {0.01, 0.1, 0.7, 1.0, 3.0, 10.0, 100.0}) {
    const cd s(0.0, w);
    const cd mc = stabilizer_response(kPmC, 1.0, 0.5, 0.8342, 0.01, w);
    const cd printed = (3.223 + 2.798 * s) / ((1.0 + s - std::exp(-0.8342 * s)) * (0.5 * s + 1.0));
    const cd exact = ((0.8681 * s + 1.0) / 0.3103) / ((1.0 + s - std::exp(-0.8342 * s)) * (0.5 * s + 1.0));
    EXPECT_NEAR(std::abs(mc / printed - 1.0), 0.0, 5e-4) << "w = " << w;
    EXPECT_NEAR(std::abs(mc / exact - 1.0), 0.0, 1e-12) << "w = " << w;
    const cd ma = stabilizer_response(kPmA, 1.0, 0.5, 8.0, 0.01, w);
    EXPECT_NEAR(std::abs(ma / (s / ((1.0 + s - std::exp(-8.0 * s)) * (0.5 * s + 1.0))) - 1.0), 0.0, 1e-12)
        << "w = " << w;
  }
  EXPECT_NE(message_of([] { (void)stabilizer_rational(kPmC, -0.1, 0.01); }).find("phi"), std::string::npos);
}

TEST(TuningTest, StabilizerRationalCancelsTheIntegrator) {
  // R = Pm^{-1}/(s(φs+1)): for (a) s/(s(0.5s+1)) = 1/(0.5s+1), no pole at 0 left; for (c) a
  // simple pole at 0 with residue 1/K.
  const TransferFunction ra = stabilizer_rational(kPmA, 0.5, 0.01);
  EXPECT_EQ(ra.poles_at_origin(), 0);
  EXPECT_NEAR(ra(0.0).real(), 1.0, 1e-15);
  const IntegratorSplit rc = split_integrator(stabilizer_rational(kPmC, 0.5, 0.01));
  EXPECT_NEAR(rc.k_i, 1.0 / 0.3103, 1e-12);
}

TEST(TuningTest, InversePathIsLowPassTimesModelInverse) {
  // F_LP Pm^{-1} = (0.8681 s + 1)/(0.3103 (0.2 s + 1)) for (c): proper, no γ needed.
  const TransferFunction f = inverse_path(kPmC, 0.2, 0.0);
  for (cd s : {cd(0.0), cd(0.0, 1.0), cd(0.0, 300.0)})
    EXPECT_NEAR(std::abs(f(s) - (0.8681 * s + 1.0) / (0.3103 * (0.2 * s + 1.0))), 0.0, 1e-12);
  // (b): s(0.5 s + 10)/(3.648 (0.2 s + 1)) is improper by one: divided by (γ s + 1).
  const TransferFunction fb = inverse_path(kPmB, 0.2, 0.005);
  EXPECT_EQ(fb.relative_degree(), 0);
  const cd s(0.0, 2.0);
  EXPECT_NEAR(std::abs(fb(s) - s * (0.5 * s + 10.0) / (3.648 * (0.2 * s + 1.0) * (0.005 * s + 1.0))), 0.0, 1e-12);
  EXPECT_NE(message_of([] { (void)inverse_path(kPmC, -0.2, 0.0); }).find("lowpass time constant"), std::string::npos);
}

TEST(TuningTest, TauAndSigmaOfThePapersExamples) {
  // (a): f0 = 1/3 Hz (T0 = 3 s, lines 1, 4/3, 8/3, 4 Hz), L = 8: k = 3, τ = 9 - 8 = 1, σ = 4.5.
  EXPECT_NEAR(tau_for_period(1.0 / 3.0, 8.0), 1.0, 1e-12);
  EXPECT_NEAR(sigma_for(8.0, tau_for_period(1.0 / 3.0, 8.0)), 4.5, 1e-12);
  // (c): f0 = 0.2300 Hz, L = 0.8342: k = 1, τ = 4.3478 - 0.8342 = 3.5136, σ = 2.1739.
  const double tau_c = tau_for_period(0.23, 0.8342);
  EXPECT_NEAR(tau_c, 3.5136, 5e-5);
  EXPECT_NEAR(sigma_for(0.8342, tau_c), 2.1739, 5e-5);
  // (b): f0 = 0.2 Hz, L = 0.5: τ = 4.5, σ = 2.5.
  EXPECT_NEAR(tau_for_period(0.2, 0.5), 4.5, 1e-12);
  EXPECT_NEAR(sigma_for(0.5, 4.5), 2.5, 1e-15);
}

TEST(TuningTest, TauIsTheSmallestPositiveMultiple) {
  // τ = k T0 - L with the smallest k ∈ ℕ giving τ > 0: so 0 < τ <= T0 and (L + τ)/T0 is whole.
  const std::uint64_t seed = 26;
  SCOPED_TRACE("seed = " + std::to_string(seed));
  RecordProperty("seed", std::to_string(seed));
  std::mt19937_64 rng(seed);
  for (int i = 0; i < 10000; ++i) {
    const double f0 = 0.05 + 5.0 * (static_cast<double>(rng() >> 11) * 0x1.0p-53);
    const double l = 20.0 * (static_cast<double>(rng() >> 11) * 0x1.0p-53);
    const double tau = tau_for_period(f0, l);
    const double t0 = 1.0 / f0;
    ASSERT_GT(tau, 0.0) << "f0 = " << f0 << ", L = " << l;
    ASSERT_LE(tau, t0 * (1.0 + 1e-12)) << "f0 = " << f0 << ", L = " << l;
    const double k = (l + tau) * f0;
    ASSERT_NEAR(k, std::round(k), 1e-9) << "f0 = " << f0 << ", L = " << l;
  }
}

TEST(TuningTest, TauWhenTheDeadTimeIsAWholeNumberOfPeriods) {
  // τ = 0 is not > 0, so τ is a whole period, also when L/T0 rounds just below an integer in
  // floating point (0.6/0.2 = 2.9999999999999996): a τ of 1e-16 s would be 0 in disguise.
  EXPECT_NEAR(tau_for_period(0.25, 8.0), 4.0, 1e-12);
  EXPECT_NEAR(tau_for_period(1.0 / 3.0, 6.0), 3.0, 1e-12);
  EXPECT_NEAR(tau_for_period(5.0, 0.6), 0.2, 1e-12);
  EXPECT_NEAR(tau_for_period(10.0, 0.3), 0.1, 1e-12);
  EXPECT_NEAR(tau_for_period(1.0 / 0.3, 2.1), 0.3, 1e-12);
  EXPECT_NEAR(tau_for_period(0.2, 0.0), 5.0, 1e-12);  // no dead time: one period
}

TEST(TuningTest, TauRejectsInvalidFrequencyAndDeadTime) {
  for (double f0 : {0.0, -0.2, kNaN, kInf})
    EXPECT_NE(message_of([&] { (void)tau_for_period(f0, 1.0); }).find("f0"), std::string::npos) << f0;
  for (double l : {-0.1, kNaN, kInf})
    EXPECT_NE(message_of([&] { (void)tau_for_period(0.2, l); }).find("L must"), std::string::npos) << l;
}

TEST(TuningTest, SimcPiFollowsSkogestad) {
  // FOPDT (c), τc = θ = L: Kp = T/(K(τc + θ)), Ti = min(T, 4(τc + θ)).
  ModelSpec c{ModelSpec::Kind::Fopdt, 0.3103, 0.8681, 0.8342};
  const PiGains gc = simc_pi(c, kNaN);
  EXPECT_NEAR(gc.kp, 0.8681 / (0.3103 * 2.0 * 0.8342), 1e-12);
  EXPECT_NEAR(gc.ti_s, 0.8681, 1e-15);
  EXPECT_FALSE(gc.rule.empty());
  // IPDT (a), K' = K/T = 1, τc = 2: Kp = 1/(K'(τc + θ)) = 0.1, Ti = 4(τc + θ) = 40.
  ModelSpec a{ModelSpec::Kind::Ipdt, 1.0, 1.0, 8.0};
  const PiGains ga = simc_pi(a, 2.0);
  EXPECT_NEAR(ga.kp, 0.1, 1e-15);
  EXPECT_NEAR(ga.ti_s, 40.0, 1e-12);
  // Half rule: 2 e^{-0.2s}/((s+1)(0.5s+1)(0.1s+1)): T1 = 1 + 0.25, θ = 0.2 + 0.25 + 0.1 = 0.55.
  ModelSpec t{ModelSpec::Kind::Tf, 1.0, 1.0, 0.2, {2.0}, multiply(multiply({1.0, 1.0}, {0.5, 1.0}), {0.1, 1.0})};
  const PiGains gt = simc_pi(t, kNaN);
  EXPECT_NEAR(gt.kp, 1.25 / (2.0 * 2.0 * 0.55), 1e-9);
  EXPECT_NEAR(gt.ti_s, std::min(1.25, 4.0 * 1.1), 1e-9);
  // Double integrator and unstable poles are refused.
  EXPECT_THROW((void)simc_pi(ModelSpec{ModelSpec::Kind::Tf, 1.0, 1.0, 0.1, {1.0}, {1.0, 0.0, 0.0}}, kNaN),
               std::invalid_argument);
  EXPECT_THROW((void)simc_pi(ModelSpec{ModelSpec::Kind::Tf, 1.0, 1.0, 0.1, {1.0}, {1.0, -1.0}}, kNaN),
               std::invalid_argument);
}

TEST(TuningTest, PidTransferFunctionIsTheParallelForm) {
  // Kp (1 + 1/(Ti s) + Td s/((Td/10) s + 1)).
  PiGains g;
  g.kp = 1.7;
  g.ti_s = 0.9;
  g.td_s = 0.2;
  const TransferFunction c = pid_transfer_function(g);
  for (cd s : {cd(0.0, 0.1), cd(0.0, 5.0), cd(-1.0, 30.0)}) {
    const cd expected = 1.7 * (1.0 + 1.0 / (0.9 * s) + 0.2 * s / (0.02 * s + 1.0));
    EXPECT_NEAR(std::abs(c(s) - expected), 0.0, 1e-12 * std::abs(expected));
  }
  g.td_s = 0.0;
  const TransferFunction pi = pid_transfer_function(g);
  EXPECT_EQ(degree(pi.den), 1);
  g.ti_s = 0.0;
  EXPECT_THROW((void)pid_transfer_function(g), std::invalid_argument);
}

TEST(TuningTest, DefaultDerivativeFilterIsATenthOfTheFastestZero) {
  EXPECT_NEAR(default_derivative_filter({{0.5, 10.0}, {2.9184}}, kTs, 1.0), 0.005, 1e-15);  // zero at -20
  EXPECT_EQ(default_derivative_filter({{1.0, 1000.0}, {1.0}}, kTs, 1.0), 2.0 * kTs);       // floored at 2 Ts
  EXPECT_EQ(default_derivative_filter({{1.0}, {1.0, 1.0}}, kTs, 0.05), 0.05);              // no zero: fallback
}

}  // namespace
}  // namespace pdr::control
