#include "runtime/cycle_clock.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <stdexcept>
#include <time.h>

namespace pdr::runtime {
namespace {

using namespace std::chrono_literals;

void sleep_until(MonotonicClock::time_point t) {
  timespec ts{};
  const auto ns = t.time_since_epoch().count();
  ts.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(ns % 1'000'000'000);
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) != 0) {
  }
}

TEST(CycleClockTest, RejectsNonPositivePeriod) {
  EXPECT_THROW(CycleClock(0ns), std::invalid_argument);
  EXPECT_THROW(CycleClock(-1ms), std::invalid_argument);
}

TEST(CycleClockTest, FirstDeadlineIsOnePeriodAfterStart) {
  CycleClock clock(1ms);
  clock.start();
  EXPECT_EQ(clock.next_deadline() - clock.start_time(), 1ms);
}

// Functional checks only, and none that a loaded host can break: where the thread may be
// descheduled (before the call, after the sleep), the checks bracket the clock's decision between
// readings of the same clock taken before and after, instead of assuming it runs on time. The
// loop's timing figures belong to the benchmark (issue 4); the skip arithmetic to the pure
// cycles_to_skip() test below.
TEST(CycleClockTest, LatencyIsWakeMinusDeadline) {
  CycleClock clock(50ms);
  clock.start();
  const auto deadline = clock.next_deadline();
  const auto wake = clock.wait_next();
  const auto after = MonotonicClock::now();
  EXPECT_EQ(wake.deadline, deadline + clock.period() * static_cast<std::int64_t>(wake.skipped));
  EXPECT_GE(wake.latency, 0ns);
  EXPECT_LE(wake.deadline + wake.latency, after) << "the latency is measured when the sleep ends";
}

TEST(CycleClockTest, StallOfFiveAndAHalfPeriodsSkipsThePassedCyclesOnGrid) {
  CycleClock clock(20ms);
  clock.start();
  const auto first = clock.wait_next();
  // Deliberate stall: until 5.5 periods after the deadline just served (at least; a loaded host
  // may add to it, and the clock must then skip what passed, no more and no less).
  sleep_until(first.deadline + 110ms);
  const auto before = MonotonicClock::now();
  const auto wake = clock.wait_next();
  const auto after = MonotonicClock::now();
  EXPECT_GE(wake.skipped, 5u) << "5.5 periods late at least: the 5 passed deadlines are skipped";
  EXPECT_EQ(clock.skipped_total(), first.skipped + wake.skipped);
  EXPECT_EQ(wake.deadline - first.deadline, clock.period() * static_cast<std::int64_t>(1 + wake.skipped));
  // Only passed deadlines are skipped: the one served was still ahead when the clock decided
  // (after `before`), and the one before it had passed by then (before `after`).
  EXPECT_GT(wake.deadline, before);
  EXPECT_LE(wake.deadline - clock.period(), after);
  const auto since_start = clock.next_deadline() - clock.start_time();
  EXPECT_EQ(since_start % clock.period(), 0ns) << since_start.count() << " ns";
}

TEST(CycleClockTest, SkipPolicyDropsOnlyWholePassedPeriods) {
  EXPECT_EQ(cycles_to_skip(-3ms, 1ms), 0u);
  EXPECT_EQ(cycles_to_skip(0ns, 1ms), 0u);
  EXPECT_EQ(cycles_to_skip(1ms, 1ms), 0u);        // at most one period late: run late
  EXPECT_EQ(cycles_to_skip(1001us, 1ms), 2u);
  EXPECT_EQ(cycles_to_skip(4500us, 1ms), 5u);     // the 5.5 ms stall case
  EXPECT_EQ(cycles_to_skip(10ms, 1ms), 11u);
}

}  // namespace
}  // namespace pdr::runtime
