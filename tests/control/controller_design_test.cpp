// The design of a controller (controller_design.hpp) against the paper's numbers and the loops'
// own stability: C and M of example (c) as printed (eqs. 11, 16), τ and σ of eqs. (26), (32), the
// refusals of what is not internally stable, and validate_tuning() from the design alone.
#include "control/controller_design.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "support/paper_examples.hpp"

namespace pdr::control {
namespace {

using test::example_a;
using test::example_c;

std::string validation_error(const Design& d, const U2Path::Tuning& t) {
  try {
    validate_tuning(d, t);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no exception";
}

// (c): C = 5.595 + 6.445/s (eq. 11 with λ = 0.5), M's R = Pm^{-1}/(s(φs + 1)), τ = 1/0.23 - L,
// σ = (L + τ)/2, the e history sized for τ plus the warm start's comb periods, Q from a, b.
TEST(ControllerDesignTest, DesignsExampleCAsThePaperPrintsIt) {
  const Design d = example_c(ControllerKind::Proposed);
  const ControllerBlocks b = design_controller(d);
  EXPECT_NEAR(b.summary.c_kp, 0.8681 / (0.3103 * 0.5), 1e-9);  // T/(Kλ) = 5.595
  EXPECT_NEAR(b.summary.c_ki, 1.0 / (0.3103 * 0.5), 1e-9);     // 1/(Kλ) = 6.445
  EXPECT_TRUE(b.tuning.compensation);
  EXPECT_DOUBLE_EQ(b.tuning.tau_s, 1.0 / 0.23 - 0.8342);
  EXPECT_NEAR(b.tuning.sigma_s, 0.5 / 0.23, 1e-12);
  EXPECT_EQ(b.tuning.q_a, 0.25);
  EXPECT_EQ(b.tuning.q_b, 0.5);
  EXPECT_TRUE(b.u2.available);
  EXPECT_EQ(b.u2.lead_s, 0.0);
  EXPECT_DOUBLE_EQ(b.u2.preroll_s, 5.0 * 0.2);
  EXPECT_EQ(b.u2.fade_s, d.switch_fade_s);
  EXPECT_DOUBLE_EQ(b.u2.max_sigma_s, 0.5 * (0.8342 + d.max_tau_or_default()) + d.ts_s);
  EXPECT_GE(b.e_history.max_delay_s, d.max_tau_or_default() + U2Path::kWarmTerms * 2.0 * b.u2.max_sigma_s);
  // The loops that were checked are reported.
  ASSERT_EQ(b.summary.checks.size(), 3u);
  EXPECT_NE(b.summary.checks[0].find("C loop"), std::string::npos);
  EXPECT_NE(b.summary.checks[1].find("M loop"), std::string::npos);
  EXPECT_NE(b.summary.checks[2].find("U2 path"), std::string::npos);
}

// Each structure gets the blocks it has: no U2 path without a proposed kind, no M for pi and smith.
TEST(ControllerDesignTest, EachStructureHasItsOwnBlocks) {
  for (ControllerKind k : kAllControllerKinds) {
    const ControllerBlocks b = design_controller(example_c(k));
    EXPECT_EQ(b.u2.available, has_u2_path(k)) << to_string(k);
    EXPECT_EQ(b.tuning.compensation, has_u2_path(k)) << to_string(k);
    EXPECT_EQ(b.summary.m.empty(), !has_stabilizer(k)) << to_string(k);
    EXPECT_EQ(b.summary.inverse.empty(), !inverts_model(k)) << to_string(k);
  }
  // tau_s: auto starts with the compensation off.
  Design automatic = example_c(ControllerKind::Proposed);
  automatic.tau_s = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(design_controller(automatic).tuning.compensation);
}

// The supervisor validates a retuner's tuning with the design only, before the RT loop sees it.
TEST(ControllerDesignTest, ValidateTuningNeedsOnlyTheDesign) {
  const Design d = example_c(ControllerKind::Proposed);
  const double l = d.model.dead_time_s;
  auto tuning = [&](double tau) { return U2Path::Tuning{true, tau, 0.5 * (l + tau), 0.25, 0.5}; };
  EXPECT_EQ(validation_error(d, tuning(1.0 / 0.31 - l)), "no exception");
  EXPECT_NE(validation_error(d, tuning(d.max_tau_or_default() + 0.1)).find("max_tau_s"), std::string::npos);
  EXPECT_NE(validation_error(d, tuning(0.0)).find("tau_s must be >= one sample"), std::string::npos);
  U2Path::Tuning bad_sigma = tuning(2.0);
  bad_sigma.sigma_s += 0.01;
  EXPECT_NE(validation_error(d, bad_sigma).find("eq. 32"), std::string::npos);
  U2Path::Tuning bad_q = tuning(2.0);
  bad_q.q_a = 0.3;
  EXPECT_NE(validation_error(d, bad_q).find("2a + b"), std::string::npos);
  EXPECT_EQ(validation_error(d, U2Path::Tuning{false, std::nan(""), 0.0, 0.25, 0.5}), "no exception")
      << "compensation off needs no valid tau";
  const Design lag = example_c(ControllerKind::ProposedLag);
  EXPECT_NE(validation_error(lag, tuning(0.1)).find("proposed-lag"), std::string::npos);
}

TEST(ControllerDesignTest, RefusesTuningsThatAreNotInternallyStable) {
  auto message_of = [](const Design& d) -> std::string {
    try {
      (void)design_controller(d);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  // Classic Smith predictor with an integrating model.
  EXPECT_NE(message_of(example_a(ControllerKind::Smith)).find("not internally stable"), std::string::npos);
  // A non-minimum-phase model: Pm^{-1} would be unstable.
  Design nmp = example_c(ControllerKind::Proposed);
  nmp.model = {ModelSpec::Kind::Tf, 1.0, 1.0, 0.8342, {-0.5, 1.0}, {1.0, 2.0, 1.0}};
  EXPECT_NE(message_of(nmp).find("right half-plane"), std::string::npos);
  // An unstable model.
  Design unstable = example_c(ControllerKind::Astrom);
  unstable.model = {ModelSpec::Kind::Tf, 1.0, 1.0, 0.8342, {1.0}, {1.0, -1.0}};
  EXPECT_NE(message_of(unstable).find("unstable pole"), std::string::npos);
  // σ not at (L + τ)/2, eq. (32).
  Design sigma = example_c(ControllerKind::Proposed);
  sigma.sigma_s = 1.0;
  EXPECT_NE(message_of(sigma).find("eq. 32"), std::string::npos);
  // 2a + b != 1.
  Design q = example_c(ControllerKind::Proposed);
  q.q_a = 0.3;
  EXPECT_NE(message_of(q).find("2a + b"), std::string::npos);
  // τ beyond the history.
  Design tau = example_c(ControllerKind::Proposed);
  tau.tau_s = 50.0;
  tau.max_tau_s = 20.0;
  EXPECT_NE(message_of(tau).find("max_tau_s"), std::string::npos);
  // λ <= 0.
  Design lambda = example_c(ControllerKind::Proposed);
  lambda.lambda_s = -1.0;
  EXPECT_NE(message_of(lambda).find("lambda"), std::string::npos);
}

// φ = 1e308 overflowed M's coefficients to inf, and the stability check swept a grid up to 1e60 rad/s
// (pdrd --check and pdr-sim never returned). The design is refused, at once.
TEST(ControllerDesignTest, RefusesADesignWhoseNumbersOverflow) {
  for (double phi : {1e308, 1e300}) {
    Design d = example_c(ControllerKind::Proposed);
    d.phi_s = phi;
    EXPECT_THROW((void)design_controller(d), std::invalid_argument) << "phi = " << phi;
  }
}

}  // namespace
}  // namespace pdr::control
