#include "canopen/cia408.hpp"

#include <gtest/gtest.h>

#include "support/cia408_valve.hpp"

namespace pdr::canopen {
namespace {

// The status-word nibbles of CiA 408's device state machine (R M H D).
TEST(Cia408Test, StatusNibblesNameTheStates) {
  EXPECT_EQ(valve_state(0x0000), ValveState::NotReady);
  EXPECT_EQ(valve_state(0x0008), ValveState::Init);
  EXPECT_EQ(valve_state(0x0009), ValveState::Disabled);
  EXPECT_EQ(valve_state(0x000B), ValveState::Hold);
  EXPECT_EQ(valve_state(0x000F), ValveState::Active);
  EXPECT_EQ(valve_state(0x0001), ValveState::FaultDisabled);
  EXPECT_EQ(valve_state(0x0003), ValveState::FaultHold);
  EXPECT_EQ(valve_state(0x0007), ValveState::FaultReaction);
  EXPECT_EQ(valve_state(0x060F), ValveState::Active);  // bits above the nibble: ramp running, limit, …
  for (int n : {0x2, 0x4, 0x5, 0x6, 0xA, 0xC, 0xD, 0xE})
    EXPECT_EQ(valve_state(static_cast<std::uint16_t>(n)), ValveState::Invalid) << n;
  EXPECT_TRUE(is_fault(ValveState::FaultHold));
  EXPECT_FALSE(is_fault(ValveState::Hold));
}

using Valve = test::Cia408Valve;

TEST(Cia408Test, EnablerWalksInitToActiveOneConfirmedStepAtATime) {
  ValveEnabler en;
  Valve v;
  std::vector<std::uint16_t> words;
  for (int k = 0; k < 6; ++k) {
    const auto out = en.step(v.status, true);
    words.push_back(out.control_word);
    EXPECT_EQ(out.following, v.status == 0xF) << k;
    v.take(out.control_word);
  }
  EXPECT_EQ(words, (std::vector<std::uint16_t>{0x1, 0x3, 0x7, 0x7, 0x7, 0x7}));
  EXPECT_EQ(v.status, 0xF);
}

TEST(Cia408Test, EnablerNeverSendsActiveBeforeHoldIsConfirmed) {
  ValveEnabler en;
  // The valve does not react (e.g. its enable input is off): stays DISABLED, and so does the word.
  for (int k = 0; k < 5; ++k) EXPECT_EQ(en.step(0x9, true).control_word, 0x3);
  EXPECT_FALSE(en.step(0x9, true).following);
}

TEST(Cia408Test, EnablerGoesToTheConfiguredSafeStateAtOnce) {
  ValveEnabler to_disabled(ValveSafeState::Disabled), to_hold(ValveSafeState::Hold);
  EXPECT_EQ(to_disabled.step(0xF, false).control_word, 0x1);
  EXPECT_EQ(to_hold.step(0xF, false).control_word, 0x3);
  EXPECT_FALSE(to_hold.step(0xF, false).following);
}

TEST(Cia408Test, AFaultIsResetOnlyOnRequestByARisingEdgeOfR) {
  ValveEnabler en;
  Valve v;
  v.status = 0x1;
  v.fault = true;
  v.last_cw = 0x7;
  for (int k = 0; k < 4; ++k) {
    const auto out = en.step(v.status, true);
    EXPECT_EQ(out.control_word & 0x8, 0) << "no reset without a request";
    EXPECT_FALSE(out.following);
    v.take(out.control_word);
  }
  EXPECT_EQ(v.status, 0x1);
  en.request_reset();
  const auto low = en.step(v.status, true);
  EXPECT_EQ(low.control_word, 0x1);
  v.take(low.control_word);
  const auto high = en.step(v.status, true);
  EXPECT_EQ(high.control_word, 0x9);
  v.take(high.control_word);
  EXPECT_EQ(v.status, 0x9) << "the rising edge reset the fault";
  // Up again from DISABLED.
  std::vector<std::uint16_t> words;
  for (int k = 0; k < 3; ++k) {
    const auto out = en.step(v.status, true);
    words.push_back(out.control_word);
    v.take(out.control_word);
  }
  EXPECT_EQ(words, (std::vector<std::uint16_t>{0x3, 0x7, 0x7}));
  EXPECT_EQ(v.status, 0xF);
}

TEST(Cia408Test, AnInvalidStatusWordGetsTheSafeWord) {
  ValveEnabler en(ValveSafeState::Hold);
  const auto out = en.step(0x5, true);
  EXPECT_EQ(out.control_word, 0x3);
  EXPECT_FALSE(out.following);
}

}  // namespace
}  // namespace pdr::canopen
