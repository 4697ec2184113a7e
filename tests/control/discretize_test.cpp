// Realization, ZOH with a fractional delay and Tustin, each against a closed form computed here:
// G(s) itself, the first-order ZOH formulas, partial fractions, the analytic step response and
// G at s = (2/h)(z-1)/(z+1).
#include "control/discretize.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <stdexcept>
#include <string>
#include <limits>
#include <vector>

namespace pdr::control {
namespace {

using cd = std::complex<double>;
const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

// C (sI - A)^{-1} B + D, evaluated here.
cd eval_ss(const ContinuousStateSpace& ss, cd s) {
  const auto n = ss.a.rows();
  if (n == 0) return ss.d;
  const Eigen::MatrixXcd m = s * Eigen::MatrixXcd::Identity(n, n) - ss.a.cast<cd>();
  return (ss.c.cast<cd>() * m.partialPivLu().solve(ss.b.cast<cd>()))(0) + ss.d;
}

// H(z) = C (zI - Φ)^{-1} (Γ0 + Γ1 z^{-1}) z^{-d} of the matrices discretize_zoh() returned.
cd eval_zoh(const ZohDelayed& z, double w, double h) {
  const cd zz = std::polar(1.0, w * h);
  const auto n = z.phi.rows();
  const Eigen::MatrixXcd m = zz * Eigen::MatrixXcd::Identity(n, n) - z.phi.cast<cd>();
  const Eigen::VectorXcd g = z.gamma0.cast<cd>() + z.gamma1.cast<cd>() / zz;
  return (z.c.cast<cd>() * m.partialPivLu().solve(g))(0) * std::pow(zz, -z.d);
}

// The ZOH image of K e^{-Ls}/(T s + 1), L = d h + θ (modified z-transform), in closed form:
//   y(k+1) = a y(k) + K(1 - e^{-(h-θ)/T}) u(k-d) + K(e^{-(h-θ)/T} - e^{-h/T}) u(k-d-1).
cd fopdt_zoh(double k, double t, int d, double theta, double w, double h) {
  const double a = std::exp(-h / t);
  const double b0 = k * (1.0 - std::exp(-(h - theta) / t));
  const double b1 = k * (std::exp(-(h - theta) / t) - a);
  const cd z = std::polar(1.0, w * h);
  return (b0 + b1 / z) * std::pow(z, -d) / (z - a);
}

const std::vector<TransferFunction>& tustin_cases() {
  static const std::vector<TransferFunction> cases{
      {{1.0}, {0.2, 1.0}},                                    // F_LP
      {{0.8681 / 0.15515, 1.0 / 0.15515}, {1.0, 0.0}},        // C of (c), 5.595 + 6.445/s
      {{0.8681, 1.0}, {0.3103 * 0.5, 0.3103, 0.0}},           // R of (c), Pm^{-1}/(s(0.5s+1))
      {{0.8681, 1.0}, {0.3103 * 0.2, 0.3103}},                // Pm^{-1} F_LP of (c)
      {{1.0, 0.5, 4.0}, multiply({1.0, 1.0}, {1.0, 1.0, 9.0})},  // complex poles, third order
      {{3.0}, {1.0}},                                         // a static gain
  };
  return cases;
}

TEST(DiscretizeTest, RealizationReproducesTheTransferFunction) {
  for (const auto& g : tustin_cases()) {
    const ContinuousStateSpace ss = realize(g);
    for (cd s : {cd(0.0, 0.1), cd(0.0, 3.0), cd(-0.3, 20.0), cd(2.0, 0.0)})
      EXPECT_NEAR(std::abs(eval_ss(ss, s) - g(s)), 0.0, 1e-11 * std::abs(g(s))) << g.to_string() << " at " << s;
  }
}

TEST(DiscretizeTest, RealizeRejectsImproperAndTooHighOrder) {
  EXPECT_THROW((void)realize({{1.0, 0.0, 0.0}, {1.0, 1.0}}), std::invalid_argument);
  EXPECT_THROW((void)realize({{1.0}, lag_power(0.1, kMaxOrder + 1)}), std::invalid_argument);
  EXPECT_NO_THROW((void)realize({{1.0}, lag_power(0.1, kMaxOrder)}));
}

TEST(DiscretizeTest, ZohOfFopdtMatchesTheClosedForm) {
  // Example (c): 0.3103 e^{-0.8342 s}/(0.8681 s + 1) at 1 ms: d = 834, θ = 0.2 ms.
  const double k = 0.3103, t = 0.8681, l = 0.8342, h = 1e-3;
  const ZohDelayed z = discretize_zoh({{k}, {t, 1.0}}, l, h);
  EXPECT_EQ(z.d, 834);
  EXPECT_NEAR(z.theta_s, 2e-4, 1e-12);
  ASSERT_EQ(z.phi.rows(), 1);
  // Expm (Padé) and the θ split are accurate to a few ulps of these O(1e-3) coefficients.
  EXPECT_NEAR(z.phi(0, 0), std::exp(-h / t), 1e-15);
  EXPECT_NEAR(z.c(0) * z.gamma0(0), k * (1.0 - std::exp(-(h - z.theta_s) / t)), 1e-15);
  EXPECT_NEAR(z.c(0) * z.gamma1(0), k * (std::exp(-(h - z.theta_s) / t) - std::exp(-h / t)), 1e-15);
  for (double w : {0.1, 1.0, 10.0, 100.0, 600.0}) {
    const cd expected = fopdt_zoh(k, t, z.d, z.theta_s, w, h);
    EXPECT_NEAR(std::abs(eval_zoh(z, w, h) - expected), 0.0, 1e-12 * std::abs(expected)) << "w = " << w;
  }
}

TEST(DiscretizeTest, ZohSnapsWholeSampleDelays) {
  // 0.003/0.001 = 2.9999999999999996 in floating point: it is three samples, θ = 0.
  const ZohDelayed z = discretize_zoh({{1.0}, {1.0, 1.0}}, 0.003, 0.001);
  EXPECT_EQ(z.d, 3);
  EXPECT_EQ(z.theta_s, 0.0);
  EXPECT_EQ(z.gamma1(0), 0.0);
  const ZohDelayed z0 = discretize_zoh({{1.0}, {1.0, 1.0}}, 0.0, 0.001);
  EXPECT_EQ(z0.d, 0);
  EXPECT_EQ(z0.theta_s, 0.0);
}

TEST(DiscretizeTest, ZohOfIpdtIsTheTrapezoidFreeIntegrator) {
  // K/(T s) with K/T = 2.5, L = 0.8342: y(k+1) = y(k) + 2.5 (h - θ) u(k-d) + 2.5 θ u(k-d-1).
  const double h = 1e-3;
  const ZohDelayed z = discretize_zoh({{2.5}, {1.0, 0.0}}, 0.8342, h);
  EXPECT_EQ(z.d, 834);
  EXPECT_DOUBLE_EQ(z.phi(0, 0), 1.0);
  EXPECT_NEAR(z.c(0) * z.gamma0(0), 2.5 * (h - z.theta_s), 1e-15);
  EXPECT_NEAR(z.c(0) * z.gamma1(0), 2.5 * z.theta_s, 1e-15);
}

TEST(DiscretizeTest, ZohOfSecondOrderMatchesPartialFractions) {
  // 1/((s+1)(s+2)) = 1/(s+1) - 1/(s+2) = 1·1/(s+1) - 0.5·1/(0.5 s + 1): the ZOH image is linear in G,
  // so it is the sum of the two first-order closed forms. h = 10 ms, L = 2.5 h.
  const double h = 0.01, l = 0.025;
  const ZohDelayed z = discretize_zoh({{1.0}, {1.0, 3.0, 2.0}}, l, h);
  EXPECT_EQ(z.d, 2);
  EXPECT_NEAR(z.theta_s, 0.005, 1e-15);
  for (double w : {0.05, 0.5, 2.0, 20.0, 150.0}) {
    const cd t1 = fopdt_zoh(1.0, 1.0, 2, 0.005, w, h), t2 = fopdt_zoh(-0.5, 0.5, 2, 0.005, w, h);
    // Relative to the terms: at high ω they nearly cancel (|t1 + t2| << |t1|).
    EXPECT_NEAR(std::abs(eval_zoh(z, w, h) - (t1 + t2)), 0.0, 1e-12 * (std::abs(t1) + std::abs(t2))) << "w = " << w;
  }
}

TEST(DiscretizeTest, ZohStepResponseIsExactAtTheSamples) {
  // Step of 1/((s+1)(s+2)) e^{-Ls}: y(t) = 1/2 - e^{-(t-L)} + e^{-2(t-L)}/2 for t >= L, at t = k h.
  const double h = 0.01, l = 0.0237;
  const ZohDelayed z = discretize_zoh({{1.0}, {1.0, 3.0, 2.0}}, l, h);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(2);
  std::vector<double> u_hist;
  double worst = 0.0;
  for (int k = 0; k < 800; ++k) {
    const double y = z.c.dot(x);
    const double t = k * h - l;
    const double expected = t > 0.0 ? 0.5 - std::exp(-t) + 0.5 * std::exp(-2.0 * t) : 0.0;
    worst = std::max(worst, std::abs(y - expected));
    u_hist.push_back(1.0);
    auto u_at = [&](int i) { return i >= 0 ? u_hist[static_cast<std::size_t>(i)] : 0.0; };
    x = z.phi * x + z.gamma0 * u_at(k - z.d) + z.gamma1 * u_at(k - z.d - 1);
  }
  // 800 steps of a stable recursion: rounding ~ 800 eps, far below 1e-12.
  EXPECT_LT(worst, 1e-12);
}

TEST(DiscretizeTest, ZohRejectsInvalidArguments) {
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  const TransferFunction g{{1.0}, {1.0, 1.0}};
  EXPECT_NE(message([&] { (void)discretize_zoh(g, 0.1, 0.0); }).find("sample time"), std::string::npos);
  EXPECT_NE(message([&] { (void)discretize_zoh(g, 0.1, kNaN); }).find("sample time"), std::string::npos);
  EXPECT_NE(message([&] { (void)discretize_zoh(g, -0.1, 1e-3); }).find("dead time"), std::string::npos);
  EXPECT_NE(message([&] { (void)discretize_zoh(g, kInf, 1e-3); }).find("dead time"), std::string::npos);
  EXPECT_NE(message([&] { (void)discretize_zoh({{2.0, 1.0}, {1.0, 1.0}}, 0.1, 1e-3); }).find("strictly proper"),
            std::string::npos);
  EXPECT_NE(message([&] { (void)discretize_tustin(g, -1e-3); }).find("sample time"), std::string::npos);
  // More whole samples than an int holds: refused (was a double -> int conversion out of range,
  // undefined behaviour, that UBSan caught from a config with dead_time_s: 1e19).
  for (double l : {1e19 * 1e-3, 1e308, 4294967296.0 * 1e-3})
    EXPECT_NE(message([&] { (void)discretize_zoh(g, l, 1e-3); }).find("samples; it must be fewer than 2147483647"),
              std::string::npos) << l;
  // At the boundary, with whole numbers (Ts = 1 s): INT_MAX samples is refused, one less is not.
  EXPECT_NE(message([&] { (void)discretize_zoh(g, 2147483647.0, 1.0); }).find("must be fewer than"), std::string::npos);
  EXPECT_EQ(discretize_zoh(g, 2147483646.0, 1.0).d, 2147483646);
}

TEST(DiscretizeTest, TustinMatchesTheBilinearSubstitution) {
  // H(e^{jωh}) = G(s_w), s_w = (2/h)(z - 1)/(z + 1), for every case, up to 0.8 Nyquist.
  const double h = 1e-3;
  for (const auto& g : tustin_cases()) {
    const DiscreteStateSpace dss = discretize_tustin(g, h);
    for (double w : {0.0, 0.3, 3.0, 30.0, 300.0, 2500.0}) {
      const cd z = std::polar(1.0, w * h);
      const cd expected = g((2.0 / h) * (z - 1.0) / (z + 1.0));
      if (!std::isfinite(std::abs(expected))) continue;  // the integrator at w = 0
      EXPECT_NEAR(std::abs(frequency_response(dss, w, h) - expected), 0.0, 1e-10 * std::abs(expected))
          << g.to_string() << " at w = " << w;
    }
  }
}

TEST(DiscretizeTest, TustinOfAStaticGainIsTheGain) {
  const DiscreteStateSpace dss = discretize_tustin({{3.0}, {1.5}}, 1e-3);
  EXPECT_EQ(dss.a.rows(), 0);
  EXPECT_DOUBLE_EQ(dss.d, 2.0);
  EXPECT_DOUBLE_EQ(frequency_response(dss, 10.0, 1e-3).real(), 2.0);
}

TEST(DiscretizeTest, TustinFirstOrderCoefficientsAreTheTextbookOnes) {
  // 1/(T s + 1): y(k) = [u(k) + u(k-1) - (1 - 2T/h) y(k-1)]/(1 + 2T/h); its state-space form has
  // pole (1 - h/(2T))/(1 + h/(2T)) and feedthrough 1/(1 + 2T/h).
  const double t = 0.2, h = 1e-3;
  const DiscreteStateSpace dss = discretize_tustin({{1.0}, {t, 1.0}}, h);
  EXPECT_NEAR(dss.a(0, 0), (1.0 - h / (2.0 * t)) / (1.0 + h / (2.0 * t)), 1e-15);
  EXPECT_NEAR(dss.d, 1.0 / (1.0 + 2.0 * t / h), 1e-15);
}

}  // namespace
}  // namespace pdr::control
