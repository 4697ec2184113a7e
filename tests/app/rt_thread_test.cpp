// RtThread: the RT thread as an object — it starts on construction, reports its state, stops on
// request and is joined by its destructor; the loop's safe command goes out at the end either way.
// A refused real-time setup (require_realtime) is reported and the loop never runs.
#include "app/rt_thread.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "can/fake_bus.hpp"
#include "can/valve_codec.hpp"
#include "runtime/control_loop.hpp"
#include "support/manipulator.hpp"

namespace pdr::app {
namespace {

using namespace std::chrono_literals;

struct Loop {
  Loop()
      : bus(can::FakeBus::Config{.rx_capacity = 64, .tx_capacity = 1 << 16, .cycle_period = 1ms}),
        telemetry(1 << 14, 1 << 10),
        loop(settings(), test::manipulator_design(control::ControllerKind::Astrom), bus, telemetry, tunings) {}
  static runtime::LoopSettings settings() {
    runtime::LoopSettings s;
    s.period = 1ms;
    s.reference.steps = {{0.0, 0.8}};
    return s;
  }
  can::FakeBus bus;
  runtime::Telemetry telemetry;
  runtime::ParamMailbox<runtime::TuningRequest> tunings;
  runtime::ControlLoop loop;
};

runtime::RtSettings no_realtime() {
  runtime::RtSettings s;
  s.enabled = false;
  return s;
}

// Waits (bounded by the work, not a deadline a loaded machine could miss: the loop runs until the
// condition holds, and a broken RtThread fails the test by the suite's timeout).
template <class F>
void wait_until(F&& done) {
  while (!done()) std::this_thread::sleep_for(1ms);
}

TEST(RtThreadTest, RunsTheLoopUntilStoppedAndLeavesTheValveSafe) {
  Loop l;
  const runtime::RtSettings rt = no_realtime();
  RtThread thread(l.loop, rt, 0);
  wait_until([&] { return l.loop.heartbeat() >= 50; });
  EXPECT_EQ(thread.state(), RtThread::State::Running);
  EXPECT_TRUE(thread.report().complete());
  thread.stop();
  thread.join();
  EXPECT_EQ(thread.state(), RtThread::State::Finished);
  EXPECT_TRUE(l.loop.stats().safe_sent_at_stop);
  ASSERT_FALSE(l.bus.sent().empty());
  const can::ValveCommand last = can::decode_valve(l.bus.sent().back().frame, l.loop.settings().frames.valve);
  EXPECT_EQ(last.status, can::CodecStatus::Ok);
  EXPECT_EQ(last.control_word, l.loop.settings().control_word_safe);
}

TEST(RtThreadTest, StopsAfterMaxCycles) {
  Loop l;
  const runtime::RtSettings rt = no_realtime();
  RtThread thread(l.loop, rt, 30);
  wait_until([&] { return thread.state() == RtThread::State::Finished; });
  EXPECT_EQ(l.loop.stats().cycles, 30u);
}

TEST(RtThreadTest, TheDestructorStopsAndJoinsARunningLoop) {
  Loop l;
  const runtime::RtSettings rt = no_realtime();
  {
    RtThread thread(l.loop, rt, 0);
    wait_until([&] { return l.loop.heartbeat() >= 5; });
  }  // no stop(): the destructor must stop and join, not std::terminate
  EXPECT_TRUE(l.loop.stats().safe_sent_at_stop);
}

TEST(RtThreadTest, ARefusedSetupIsReportedAndTheLoopNeverRuns) {
  Loop l;
  runtime::RtSettings rt;
  rt.enabled = true;
  rt.require_realtime = true;
  rt.lock_memory = false;
  rt.cpus = {1023};  // no such CPU: sched_setaffinity fails, and require_realtime refuses
  RtThread thread(l.loop, rt, 0);
  wait_until([&] { return thread.state() != RtThread::State::Starting; });
  EXPECT_EQ(thread.state(), RtThread::State::Refused);
  EXPECT_FALSE(thread.error().empty());
  thread.join();
  EXPECT_EQ(l.loop.stats().cycles, 0u);
}

}  // namespace
}  // namespace pdr::app
