// HeartbeatMonitor: a stall is the heartbeat not moving for stall_after after it moved, reported
// once, and its end once. Before the first beat the RT thread is still in rt_setup (mlockall and
// the stack pre-fault took ~0.5 s on a loaded machine): that must not be a stall — pdrd logged
// "heartbeat stalled" within 2 ms of "RT loop started" in 2 of 10 starts when the timer ran from
// the supervisor's start.
#include "app/heartbeat_monitor.hpp"

#include <gtest/gtest.h>

namespace pdr::app {
namespace {

using namespace std::chrono_literals;
using Change = HeartbeatMonitor::Change;
const auto t0 = HeartbeatMonitor::Clock::time_point{} + 1h;

TEST(HeartbeatMonitorTest, ASlowStartIsNotAStall) {
  HeartbeatMonitor m(500ms);
  for (int ms = 0; ms <= 3000; ms += 20) EXPECT_EQ(m.update(0, t0 + std::chrono::milliseconds(ms)), Change::None) << ms;
  // The loop starts after 3 s of setup: still no stall while it beats.
  std::uint64_t beat = 0;
  for (int ms = 3000; ms <= 5000; ms += 20) EXPECT_EQ(m.update(beat += 20, t0 + std::chrono::milliseconds(ms)), Change::None);
  EXPECT_FALSE(m.stalled());
}

TEST(HeartbeatMonitorTest, AStallIsReportedOnceAndItsEndOnce) {
  HeartbeatMonitor m(500ms);
  EXPECT_EQ(m.update(100, t0), Change::None);
  EXPECT_EQ(m.update(100, t0 + 499ms), Change::None);
  EXPECT_EQ(m.update(100, t0 + 500ms), Change::Stalled);
  EXPECT_TRUE(m.stalled());
  EXPECT_EQ(m.update(100, t0 + 2s), Change::None) << "reported once";
  EXPECT_EQ(m.update(101, t0 + 2100ms), Change::Resumed);
  EXPECT_FALSE(m.stalled());
  EXPECT_EQ(m.update(101, t0 + 2599ms), Change::None);
  EXPECT_EQ(m.update(101, t0 + 2600ms), Change::Stalled) << "a second stall counts from the last beat";
}

}  // namespace
}  // namespace pdr::app
