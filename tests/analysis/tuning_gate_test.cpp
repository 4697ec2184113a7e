// TuningGate: the policy pdrd's supervisor and pdr-sim share. Expectations from its three rules:
// a refused tuning is counted with the validation's reason and changes nothing; the newest accepted
// proposal replaces an older one; none is handed out while a switch runs.
#include "analysis/tuning_gate.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "support/paper_examples.hpp"

namespace pdr::analysis {
namespace {

using Tuning = TuningGate::Tuning;

Tuning tuning_for(double f0_hz) {
  const double l = 0.8342, tau = 1.0 / f0_hz - l;
  return Tuning{true, tau, 0.5 * (l + tau), 0.25, 0.5};
}

TEST(TuningGateTest, RefusesWithTheValidationReasonAndKeepsWhatIsPending) {
  TuningGate gate(test::example_c(control::ControllerKind::Proposed));
  ASSERT_TRUE(gate.offer(tuning_for(0.31)).accepted);
  Tuning bad = tuning_for(0.25);
  bad.sigma_s += 0.5;
  const TuningGate::Verdict v = gate.offer(bad);
  EXPECT_FALSE(v.accepted);
  EXPECT_EQ(v.serial, 0u);
  EXPECT_NE(v.reason.find("eq. 32"), std::string::npos) << v.reason;
  EXPECT_EQ(gate.refused(), 1u);
  const auto p = gate.take(false);
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->tuning.tau_s, tuning_for(0.31).tau_s) << "the refused one did not replace the accepted one";
}

TEST(TuningGateTest, TheNewestAcceptedProposalWins) {
  TuningGate gate(test::example_c(control::ControllerKind::Proposed));
  EXPECT_EQ(gate.offer(tuning_for(0.31)).serial, 1u);
  EXPECT_EQ(gate.offer(tuning_for(0.27)).serial, 2u);
  const auto p = gate.take(false);
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->serial, 2u);
  EXPECT_EQ(p->tuning.tau_s, tuning_for(0.27).tau_s);
  EXPECT_FALSE(gate.take(false).has_value()) << "taken once";
  EXPECT_EQ(gate.accepted(), 2u);
}

TEST(TuningGateTest, NothingIsHandedOutWhileASwitchRuns) {
  TuningGate gate(test::example_c(control::ControllerKind::Proposed));
  ASSERT_TRUE(gate.offer(tuning_for(0.31)).accepted);
  EXPECT_FALSE(gate.take(true).has_value());
  EXPECT_TRUE(gate.pending());
  EXPECT_TRUE(gate.take(false).has_value());
}

TEST(TuningGateTest, CompensationOffIsAlwaysAccepted) {
  TuningGate gate(test::example_c(control::ControllerKind::Proposed));
  EXPECT_TRUE(gate.offer(Tuning{false, 0.0, 0.0, 0.25, 0.5}).accepted);
}

}  // namespace
}  // namespace pdr::analysis
