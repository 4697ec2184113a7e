// WatchdogGate: WATCHDOG=1 at half the interval, and only while the RT heartbeat advances.
#include "app/watchdog_gate.hpp"

#include <gtest/gtest.h>

namespace pdr::app {
namespace {

using namespace std::chrono_literals;

TEST(WatchdogGateTest, PingsAtHalfTheIntervalWhileTheHeartbeatAdvances) {
  WatchdogGate gate(400ms);
  const auto t0 = WatchdogGate::Clock::time_point{} + 1h;
  std::uint64_t beat = 0;
  int pings = 0;
  for (int ms = 0; ms <= 2000; ms += 20) {
    beat += 20;  // 1 kHz loop
    pings += gate.should_ping(beat, t0 + std::chrono::milliseconds(ms)) ? 1 : 0;
  }
  EXPECT_EQ(pings, 11);  // at 0, 200, ..., 2000 ms
  EXPECT_FALSE(gate.stalled());
}

TEST(WatchdogGateTest, WithholdsPingsWhileTheHeartbeatStallsAndResumesAfter) {
  WatchdogGate gate(400ms);
  const auto t0 = WatchdogGate::Clock::time_point{} + 1h;
  EXPECT_TRUE(gate.should_ping(10, t0));
  EXPECT_FALSE(gate.should_ping(10, t0 + 200ms)) << "no cycle since the last ping";
  EXPECT_TRUE(gate.stalled());
  EXPECT_FALSE(gate.should_ping(10, t0 + 400ms));
  EXPECT_TRUE(gate.should_ping(11, t0 + 600ms));
  EXPECT_FALSE(gate.stalled());
}

TEST(WatchdogGateTest, NeverPingsWithoutAWatchdog) {
  WatchdogGate gate(0us);
  for (std::uint64_t b = 1; b < 100; ++b) EXPECT_FALSE(gate.should_ping(b, WatchdogGate::Clock::now()));
}

}  // namespace
}  // namespace pdr::app
