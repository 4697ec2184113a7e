// Polynomials and rational transfer functions (design time): every expectation is computed here
// by hand (expanded products, known roots, partial fractions), not by the library.
#include "control/transfer_function.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <complex>
#include <stdexcept>

namespace pdr::control {
namespace {

using cd = std::complex<double>;

// Sorts roots by (real, imag) for comparison with a known list.
std::vector<cd> sorted(std::vector<cd> r) {
  std::sort(r.begin(), r.end(), [](cd a, cd b) { return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag(); });
  return r;
}

TEST(PolynomialTest, EvaluateUsesDescendingPowers) {
  // 2 s^2 - 3 s + 5 at s = 2 and at s = 1 + 2j, by hand.
  const Polynomial p{2.0, -3.0, 5.0};
  EXPECT_DOUBLE_EQ(evaluate(p, 2.0).real(), 8.0 - 6.0 + 5.0);
  const cd s(1.0, 2.0);
  const cd expected = 2.0 * s * s - 3.0 * s + 5.0;
  EXPECT_NEAR(std::abs(evaluate(p, s) - expected), 0.0, 1e-14);
}

TEST(PolynomialTest, MultiplyAddScaleTrimDegree) {
  // (s + 1)(s - 2) = s^2 - s - 2; (2s + 3)(s^2 + 1) = 2s^3 + 3s^2 + 2s + 3.
  EXPECT_EQ(multiply({1.0, 1.0}, {1.0, -2.0}), (Polynomial{1.0, -1.0, -2.0}));
  EXPECT_EQ(multiply({2.0, 3.0}, {1.0, 0.0, 1.0}), (Polynomial{2.0, 3.0, 2.0, 3.0}));
  // Aligned at the constant term: (s^2 + 2s + 3) + (4s + 5) = s^2 + 6s + 8.
  EXPECT_EQ(add({1.0, 2.0, 3.0}, {4.0, 5.0}), (Polynomial{1.0, 6.0, 8.0}));
  EXPECT_EQ(scale({1.0, -2.0}, -0.5), (Polynomial{-0.5, 1.0}));
  EXPECT_EQ(trim({0.0, 0.0, 3.0, 0.0}), (Polynomial{3.0, 0.0}));
  EXPECT_EQ(trim({0.0, 0.0}), (Polynomial{0.0}));
  EXPECT_EQ(degree({0.0, 0.0, 3.0, 0.0}), 1);
  EXPECT_EQ(degree({7.0}), 0);
  EXPECT_EQ(degree({0.0}), 0);
}

TEST(PolynomialTest, RootsAreTheKnownOnes) {
  // (s + 1)(s - 2)(s + 3) = s^3 + 2 s^2 - 5 s - 6.
  auto r = sorted(roots({1.0, 2.0, -5.0, -6.0}));
  ASSERT_EQ(r.size(), 3u);
  EXPECT_NEAR(std::abs(r[0] - cd(-3.0)), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(r[1] - cd(-1.0)), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(r[2] - cd(2.0)), 0.0, 1e-12);
  // s^2 + 2 s + 5: -1 +- 2j; scaled by 3 and with a leading zero, same roots.
  r = sorted(roots({0.0, 3.0, 6.0, 15.0}));
  ASSERT_EQ(r.size(), 2u);
  EXPECT_NEAR(std::abs(r[0] - cd(-1.0, -2.0)), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(r[1] - cd(-1.0, 2.0)), 0.0, 1e-12);
  // s^2 (s + 4): the two roots at the origin are exact.
  r = sorted(roots({1.0, 4.0, 0.0, 0.0}));
  ASSERT_EQ(r.size(), 3u);
  EXPECT_EQ(r[0], cd(-4.0));
  EXPECT_EQ(r[1], cd(0.0));
  EXPECT_EQ(r[2], cd(0.0));
  EXPECT_TRUE(roots({5.0}).empty());
}

TEST(PolynomialTest, LagPowerIsTheBinomialExpansion) {
  // (0.5 s + 1)^3 = 0.125 s^3 + 0.75 s^2 + 1.5 s + 1.
  EXPECT_EQ(lag_power(0.5, 3), (Polynomial{0.125, 0.75, 1.5, 1.0}));
  EXPECT_EQ(lag_power(0.5, 0), (Polynomial{1.0}));
}

TEST(PolynomialTest, ToStringReadsLikeThePaper) {
  EXPECT_EQ(to_string({0.5, 10.0, 0.0}), "0.5 s^2 + 10 s");
  EXPECT_EQ(to_string({-1.0, 2.0}), "-1 s + 2");
  EXPECT_EQ(to_string({2.798, -3.223}), "2.798 s - 3.223");
  EXPECT_EQ(to_string({0.0}), "0");
}

TEST(TransferFunctionTest, EvaluatesAndReportsProperness) {
  const TransferFunction g{{1.0, 2.0}, {1.0, 3.0, 2.0}};  // (s + 2)/((s + 1)(s + 2)) = 1/(s + 1)
  const cd s(0.0, 2.0);
  EXPECT_NEAR(std::abs(g(s) - 1.0 / (s + 1.0)), 0.0, 1e-14);
  EXPECT_EQ(g.relative_degree(), 1);
  EXPECT_TRUE(g.is_proper());
  EXPECT_TRUE(g.is_strictly_proper());
  const TransferFunction biproper{{2.0, 1.0}, {1.0, 1.0}};
  EXPECT_TRUE(biproper.is_proper());
  EXPECT_FALSE(biproper.is_strictly_proper());
  EXPECT_FALSE(biproper.inverse().is_strictly_proper());
  const TransferFunction improper{{1.0, 0.0, 0.0}, {1.0, 1.0}};
  EXPECT_FALSE(improper.is_proper());
  EXPECT_EQ(improper.relative_degree(), -1);
}

TEST(TransferFunctionTest, PolesZerosInverseAndProduct) {
  const TransferFunction g{{1.0, 3.0}, {1.0, 3.0, 2.0}};  // (s + 3)/((s + 1)(s + 2))
  const auto p = sorted(g.poles());
  ASSERT_EQ(p.size(), 2u);
  EXPECT_NEAR(std::abs(p[0] - cd(-2.0)), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(p[1] - cd(-1.0)), 0.0, 1e-12);
  const auto z = g.zeros();
  ASSERT_EQ(z.size(), 1u);
  EXPECT_NEAR(std::abs(z[0] - cd(-3.0)), 0.0, 1e-12);
  const cd s(0.3, 1.7);
  EXPECT_NEAR(std::abs(g.inverse()(s) - 1.0 / g(s)), 0.0, 1e-13);
  const TransferFunction h{{2.0}, {1.0, 5.0}};
  EXPECT_NEAR(std::abs((g * h)(s) - g(s) * h(s)), 0.0, 1e-13);
}

TEST(TransferFunctionTest, CancelOriginRemovesCommonFactorsOfS) {
  // Pm^{-1}/(λ s) for the IPDT of example (a), Pm = 1/s: s/(0.5 s) = 2, the paper's C = 2 (eq. 13).
  const TransferFunction c{{1.0, 0.0}, {0.5, 0.0}};
  const TransferFunction cc = c.cancel_origin();
  EXPECT_EQ(cc.num, (Polynomial{1.0}));
  EXPECT_EQ(cc.den, (Polynomial{0.5}));
  EXPECT_EQ(cc.poles_at_origin(), 0);
  // s/(s^3 (s + 1)) has two poles at the origin after cancelling one s.
  const TransferFunction g{{1.0, 0.0}, {1.0, 1.0, 0.0, 0.0, 0.0}};
  EXPECT_EQ(g.poles_at_origin(), 2);
  EXPECT_EQ(g.cancel_origin().den, (Polynomial{1.0, 1.0, 0.0, 0.0}));
}

TEST(TransferFunctionTest, ToStringShowsNumeratorAndDenominator) {
  EXPECT_EQ((TransferFunction{{2.798, 3.223}, {1.0}}).to_string(), "(2.798 s + 3.223) / (1)");
}

TEST(SplitIntegratorTest, ResidueAndRestByPartialFractions) {
  // (s + 2)/(s (s + 1)) = 2/s - 1/(s + 1): residue 2 at s = 0, rest -1/(s + 1).
  const IntegratorSplit a = split_integrator({{1.0, 2.0}, {1.0, 1.0, 0.0}});
  EXPECT_DOUBLE_EQ(a.k_i, 2.0);
  EXPECT_EQ(a.rest.poles_at_origin(), 0);
  for (double w : {0.0, 0.1, 1.0, 10.0}) {
    const cd s(0.0, w);
    EXPECT_NEAR(std::abs(a.rest(s) - (-1.0 / (s + 1.0))), 0.0, 1e-14) << "w = " << w;
  }
  // The PI of example (c): (0.8681 s + 1)/(0.15515 s) = 5.5952 + 6.4454/s.
  const IntegratorSplit pi = split_integrator({{0.8681, 1.0}, {0.15515, 0.0}});
  EXPECT_NEAR(pi.k_i, 1.0 / 0.15515, 1e-12);
  EXPECT_NEAR(pi.rest(0.0).real(), 0.8681 / 0.15515, 1e-12);
  EXPECT_EQ(pi.rest.relative_degree(), 0);
  // Leading and trailing coefficients differ: (s + 3)/(s (2 s + 1)) = 3/s - 5/(2 s + 1).
  const IntegratorSplit b = split_integrator({{1.0, 3.0}, {2.0, 1.0, 0.0}});
  EXPECT_DOUBLE_EQ(b.k_i, 3.0);
  for (double w : {0.0, 0.5, 4.0}) {
    const cd s(0.0, w);
    EXPECT_NEAR(std::abs(b.rest(s) - (-5.0 / (2.0 * s + 1.0))), 0.0, 1e-14) << "w = " << w;
  }
  // A pure integrator 5/s: residue 5, rest exactly 0.
  const IntegratorSplit i = split_integrator({{5.0}, {1.0, 0.0}});
  EXPECT_DOUBLE_EQ(i.k_i, 5.0);
  EXPECT_EQ(std::abs(i.rest(cd(0.0, 3.0))), 0.0);
  // No pole at the origin: k_i = 0 and the rest is G itself.
  const IntegratorSplit none = split_integrator({{1.0}, {0.2, 1.0}});
  EXPECT_EQ(none.k_i, 0.0);
  EXPECT_NEAR(std::abs(none.rest(cd(0.0, 2.0)) - 1.0 / (cd(0.0, 0.4) + 1.0)), 0.0, 1e-15);
  // A common s is cancelled first: s (s + 2)/(s^2 (s + 1)) is case (a) again.
  const IntegratorSplit cancelled = split_integrator({{1.0, 2.0, 0.0}, {1.0, 1.0, 0.0, 0.0}});
  EXPECT_DOUBLE_EQ(cancelled.k_i, 2.0);
}

TEST(SplitIntegratorTest, RejectsImproperAndDoubleIntegrators) {
  EXPECT_THROW((void)split_integrator({{1.0, 0.0, 1.0}, {1.0, 0.0}}), std::invalid_argument);
  try {
    (void)split_integrator({{1.0}, {1.0, 0.0, 0.0}});
    ADD_FAILURE() << "1/s^2 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("poles at s = 0"), std::string::npos) << e.what();
  }
}

TEST(MakeProperTest, AddsTheSmallestLagPower) {
  // Example (b): C = (0.5 s + 10)/2.9184 is improper by one: /(γ s + 1).
  const TransferFunction c{{0.5, 10.0}, {2.9184}};
  const TransferFunction p = make_proper(c, 0.005);
  EXPECT_EQ(p.relative_degree(), 0);
  for (double w : {0.0, 1.0, 30.0}) {
    const cd s(0.0, w);
    EXPECT_NEAR(std::abs(p(s) - c(s) / (0.005 * s + 1.0)), 0.0, 1e-13);
  }
  // Improper by two: (γ s + 1)^2.
  const TransferFunction q = make_proper({{1.0, 0.0, 0.0}, {1.0}}, 0.1);
  ASSERT_EQ(q.den.size(), 3u);
  EXPECT_DOUBLE_EQ(q.den[0], 0.01);  // 0.1 · 0.1 rounds to 0.010000000000000002
  EXPECT_DOUBLE_EQ(q.den[1], 0.2);
  EXPECT_DOUBLE_EQ(q.den[2], 1.0);
  // Already proper: unchanged, and γ is not needed.
  const TransferFunction f{{1.0}, {0.2, 1.0}};
  EXPECT_EQ(make_proper(f, 0.0).den, f.den);
  EXPECT_THROW((void)make_proper(c, 0.0), std::invalid_argument);
  EXPECT_THROW((void)make_proper(c, -1.0), std::invalid_argument);
}

}  // namespace
}  // namespace pdr::control
