// RelayFeedback: the relay's two sides, its hysteresis band and its start, by hand.
#include "control/relay_feedback.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "support/alloc_counter.hpp"
#include "support/construction_error.hpp"

namespace pdr::control {
namespace {

TEST(RelayFeedbackTest, SwitchesOnlyOutsideTheHysteresisBandToItsTwoSides) {
  RelayFeedback r({.u0 = 2.0, .d_high = 1.0, .d_low = 0.5, .hysteresis = 0.1, .y_ref = 0.8});
  EXPECT_EQ(r.step(0.7), 3.0);   // below y_r: high
  EXPECT_EQ(r.step(0.85), 3.0);  // inside the band: stays
  EXPECT_EQ(r.step(0.9), 3.0);   // on the edge: stays (e = −ε is not < −ε)
  EXPECT_EQ(r.step(0.91), 1.5);  // beyond: low
  EXPECT_EQ(r.step(0.75), 1.5);  // inside: stays
  EXPECT_EQ(r.step(0.69), 3.0);  // beyond: high
  EXPECT_EQ(r.switches(), 2u);
  r.reset();
  EXPECT_EQ(r.step(0.85), 1.5);  // a new start above y_r: low, not a switch
  EXPECT_EQ(r.switches(), 2u);
}

TEST(RelayFeedbackTest, StepAllocatesNothing) {
  RelayFeedback r({.u0 = 0.0, .d_high = 1.0, .d_low = 1.0, .hysteresis = 0.01, .y_ref = 0.0});
  test::AllocationCounter count;
  double s = 0.0;
  for (int k = 0; k < 1000; ++k) s += r.step(std::sin(0.01 * k));
  EXPECT_EQ(count.allocations(), 0u);
  EXPECT_GT(r.switches(), 0u);
  EXPECT_TRUE(std::isfinite(s));
}

TEST(RelayFeedbackTest, InvalidParamsAreRefusedNamingThem) {
  const auto refused = [](RelayFeedback::Params p, const char* what) {
    EXPECT_NE(test::construction_error<RelayFeedback>(p).find(what), std::string::npos) << what;
  };
  refused({.u0 = 0, .d_high = 0, .d_low = 1, .hysteresis = 0, .y_ref = 0}, "d_high");
  refused({.u0 = 0, .d_high = 1, .d_low = -1, .hysteresis = 0, .y_ref = 0}, "d_low");
  refused({.u0 = 0, .d_high = 1, .d_low = 1, .hysteresis = -0.1, .y_ref = 0}, "hysteresis");
  refused({.u0 = std::nan(""), .d_high = 1, .d_low = 1, .hysteresis = 0, .y_ref = 0}, "finite");
}

}  // namespace
}  // namespace pdr::control
