// ReferenceSchedule: r(k) of the daemon's loop and the simulator. Expectations: k_i = ⌈t_i/Ts - 1e-9⌉
// worked out by hand for steps on and between sample instants (0.1 s at Ts = 1 ms is not exact in
// binary, and must still land on sample 100), zero before the first step, skipped samples, reset.
#include "control/reference_schedule.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <string>

#include "support/alloc_counter.hpp"
#include "support/construction_error.hpp"

namespace pdr::control {
namespace {

using Step = ReferenceSchedule::Step;

TEST(ReferenceScheduleTest, InitialOutputIsZero) {
  ReferenceSchedule r({{{1.0, 0.8}}, 1e-3});
  for (std::int64_t k = 0; k < 1000; ++k) ASSERT_EQ(r.at(k), 0.0) << k;
  EXPECT_EQ(r.at(1000), 0.8);
}

TEST(ReferenceScheduleTest, StepsLandOnTheFirstSampleAtOrAfterTheirTime) {
  // 0.1 / 1e-3 = 100.00000000000001 in double: the step is on sample 100, not 101.
  ReferenceSchedule r({{{0.0, 0.5}, {0.1, 0.8}, {0.2505, -0.3}, {0.7, 0.0}}, 1e-3});
  EXPECT_EQ(ReferenceSchedule::first_sample_at(0.1, 1e-3), 100);
  EXPECT_EQ(ReferenceSchedule::first_sample_at(0.2505, 1e-3), 251);  // between samples: the next one
  EXPECT_EQ(ReferenceSchedule::first_sample_at(0.7, 1e-3), 700);
  EXPECT_EQ(r.at(0), 0.5);
  EXPECT_EQ(r.at(99), 0.5);
  EXPECT_EQ(r.at(100), 0.8);
  EXPECT_EQ(r.at(250), 0.8);
  EXPECT_EQ(r.at(251), -0.3);
  EXPECT_EQ(r.at(699), -0.3);
  EXPECT_EQ(r.at(700), 0.0);
  // At 250 Hz (Ts = 4 ms) the same times.
  EXPECT_EQ(ReferenceSchedule::first_sample_at(0.1, 4e-3), 25);
  EXPECT_EQ(ReferenceSchedule::first_sample_at(0.2505, 4e-3), 63);
}

TEST(ReferenceScheduleTest, SkippedSamplesGiveTheStepInForce) {
  // The daemon's skip-on-grid jumps over cycles: r is the value of the last step passed.
  ReferenceSchedule r({{{0.0, 1.0}, {0.010, 2.0}, {0.020, 3.0}, {0.030, 4.0}}, 1e-3});
  EXPECT_EQ(r.at(5), 1.0);
  EXPECT_EQ(r.at(25), 3.0);  // two steps passed at once
  EXPECT_EQ(r.at(26), 3.0);
  EXPECT_EQ(r.at(100000), 4.0);
}

TEST(ReferenceScheduleTest, ValueAtAgreesWithTheSampledProfile) {
  const ReferenceSchedule::Params p{{{0.0, 0.1}, {0.0375, 0.2}, {0.1, 0.3}}, 2.5e-3};
  ReferenceSchedule r(p);
  for (std::int64_t k = 0; k < 80; ++k) EXPECT_EQ(r.at(k), r.value_at(static_cast<double>(k) * 2.5e-3 + 1e-12)) << k;
}

TEST(ReferenceScheduleTest, ResetClearsState) {
  ReferenceSchedule r({{{0.0, 1.0}, {0.5, 2.0}}, 1e-3});
  EXPECT_EQ(r.at(600), 2.0);
  r.reset();
  EXPECT_EQ(r.at(0), 1.0);
  EXPECT_EQ(r.at(499), 1.0);
}

TEST(ReferenceScheduleTest, RejectsInvalidParams) {
  using test::construction_error;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(construction_error<ReferenceSchedule>(ReferenceSchedule::Params{{}, 1e-3}).find("at least one"), std::string::npos);
  EXPECT_NE(construction_error<ReferenceSchedule>(ReferenceSchedule::Params{{{0.0, 1.0}}, 0.0}).find("ts_s"), std::string::npos);
  EXPECT_NE(construction_error<ReferenceSchedule>(ReferenceSchedule::Params{{{0.0, 1.0}, {0.0, 2.0}}, 1e-3}).find("increase"),
            std::string::npos);
  EXPECT_NE(construction_error<ReferenceSchedule>(ReferenceSchedule::Params{{{-1.0, 1.0}}, 1e-3}).find("step 0"), std::string::npos);
  EXPECT_NE(construction_error<ReferenceSchedule>(ReferenceSchedule::Params{{{0.0, nan}}, 1e-3}).find("finite"), std::string::npos);
  // A step whose sample index no int64 holds (1e308 s made the conversion undefined behaviour).
  EXPECT_NE(construction_error<ReferenceSchedule>(ReferenceSchedule::Params{{{0.0, 1.0}, {1e308, 2.0}}, 1e-3}).find("beyond any run"),
            std::string::npos);
  EXPECT_EQ(construction_error<ReferenceSchedule>(ReferenceSchedule::Params{{{0.0, 1.0}, {1e9, 2.0}}, 1e-6}), "no exception");
  EXPECT_EQ(construction_error<ReferenceSchedule>(ReferenceSchedule::Params{{{0.0, 1.0}}, 1e-3}), "no exception");
}

TEST(ReferenceScheduleTest, StepDoesNotAllocate) {
  ReferenceSchedule r({{{0.0, 1.0}, {0.5, 2.0}, {1.0, 3.0}}, 1e-3});
  test::AllocationCounter counter;
  double sum = 0.0;
  for (std::int64_t k = 0; k < 2000; ++k) sum += r.at(k);
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_GT(sum, 0.0);
}

}  // namespace
}  // namespace pdr::control
