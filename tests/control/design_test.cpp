// Design values: controller kinds, the model spec of the paper's three examples, defaults.
#include "control/design.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <limits>
#include <stdexcept>
#include <string>

namespace pdr::control {
namespace {

using cd = std::complex<double>;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(ControllerKindTest, NamesRoundTrip) {
  const char* names[] = {"pi", "smith", "astrom", "proposed", "proposed-lag"};
  int i = 0;
  for (ControllerKind k : kAllControllerKinds) {
    EXPECT_EQ(to_string(k), names[i]);
    ASSERT_TRUE(parse_controller_kind(names[i]).has_value());
    EXPECT_EQ(*parse_controller_kind(names[i]), k);
    ++i;
  }
  EXPECT_EQ(i, 5);
  EXPECT_FALSE(parse_controller_kind("Proposed").has_value());
  EXPECT_FALSE(parse_controller_kind("").has_value());
}

TEST(ModelSpecTest, RationalPartsOfThePapersExamples) {
  const cd s(0.0, 1.3);
  // (c) FOPDT 0.3103/(0.8681 s + 1); (a) IPDT 1/s; (b) as a tf 3.648/(s(0.5 s + 10)).
  const ModelSpec c{ModelSpec::Kind::Fopdt, 0.3103, 0.8681, 0.8342};
  EXPECT_NEAR(std::abs(c.rational()(s) - 0.3103 / (0.8681 * s + 1.0)), 0.0, 1e-15);
  const ModelSpec a{ModelSpec::Kind::Ipdt, 1.0, 1.0, 8.0};
  EXPECT_NEAR(std::abs(a.rational()(s) - 1.0 / s), 0.0, 1e-15);
  EXPECT_EQ(a.rational().poles_at_origin(), 1);
  const ModelSpec b{ModelSpec::Kind::Tf, 1.0, 1.0, 0.5, {0.0, 3.648}, {0.5, 10.0, 0.0}};
  EXPECT_NEAR(std::abs(b.rational()(s) - 3.648 / (s * (0.5 * s + 10.0))), 0.0, 1e-15);
  EXPECT_EQ(b.rational().num, (Polynomial{3.648}));  // leading zeros trimmed
}

TEST(ModelSpecTest, RejectsInvalidNumbers) {
  for (double k : {0.0, kNaN}) {
    EXPECT_THROW((void)ModelSpec({ModelSpec::Kind::Fopdt, k, 1.0, 0.1}).rational(), std::invalid_argument);
    EXPECT_THROW((void)ModelSpec({ModelSpec::Kind::Ipdt, k, 1.0, 0.1}).rational(), std::invalid_argument);
  }
  for (double t : {0.0, -1.0, kNaN}) {
    EXPECT_THROW((void)ModelSpec({ModelSpec::Kind::Fopdt, 1.0, t, 0.1}).rational(), std::invalid_argument);
    EXPECT_THROW((void)ModelSpec({ModelSpec::Kind::Ipdt, 1.0, t, 0.1}).rational(), std::invalid_argument);
  }
  EXPECT_THROW((void)ModelSpec({ModelSpec::Kind::Tf, 1.0, 1.0, 0.1, {0.0}, {1.0, 1.0}}).rational(), std::invalid_argument);
  EXPECT_THROW((void)ModelSpec({ModelSpec::Kind::Tf, 1.0, 1.0, 0.1, {1.0}, {0.0, 0.0}}).rational(), std::invalid_argument);
  EXPECT_THROW((void)ModelSpec({ModelSpec::Kind::Tf, 1.0, 1.0, 0.1, {1.0}, {}}).rational(), std::invalid_argument);
  EXPECT_THROW((void)ModelSpec({ModelSpec::Kind::Tf, 1.0, 1.0, 0.1, {kNaN}, {1.0, 1.0}}).rational(), std::invalid_argument);
}

TEST(ModelSpecTest, ToStringShowsTheDelayedModel) {
  const ModelSpec c{ModelSpec::Kind::Fopdt, 0.3103, 0.8681, 0.8342};
  EXPECT_EQ(c.to_string(), "0.3103 e^{-0.8342 s}/(0.8681 s + 1)");
  const ModelSpec a{ModelSpec::Kind::Ipdt, 1.0, 1.0, 8.0};
  EXPECT_EQ(a.to_string(), "1 e^{-8 s}/(1 s)");
}

TEST(DesignTest, SigmaDefaultsToEquation32) {
  Design d;
  d.model = ModelSpec{ModelSpec::Kind::Ipdt, 1.0, 1.0, 8.0};
  d.tau_s = 1.0;
  EXPECT_DOUBLE_EQ(d.sigma_or_default(), 4.5);  // (L + τ)/2 for (a)
  d.sigma_s = 3.0;
  EXPECT_DOUBLE_EQ(d.sigma_or_default(), 3.0);
}

TEST(DesignTest, TauCapacityDefault) {
  Design d;
  d.model = ModelSpec{ModelSpec::Kind::Fopdt, 0.3103, 0.8681, 0.8342};
  d.tau_s = 3.5136;
  EXPECT_DOUBLE_EQ(d.max_tau_or_default(), 10.0);  // max(2(L + τ) = 8.7, 10, τ + 1)
  d.model.dead_time_s = 8.0;
  d.tau_s = 1.0;
  EXPECT_DOUBLE_EQ(d.max_tau_or_default(), 18.0);  // 2(L + τ)
  d.max_tau_s = 6.0;
  EXPECT_DOUBLE_EQ(d.max_tau_or_default(), 6.0);
}

}  // namespace
}  // namespace pdr::control
