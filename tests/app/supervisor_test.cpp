// Supervisor: each duty on its own, against a real ControlLoop over a FakeBus (not running; the
// tests advance it with run_cycle or feed cycle records), with expectations from the duty's rule:
// a stall is counted from the first beat (the RT setup before it is not a stall); READY at the first
// beat; a tuning reaches the mailbox only through the TuningGate's validation, a refused one raises
// ParamRejected; the retuner runs only for a structure with a U2 path, is fed only controlled
// cycles, and its events are drained.
#include "app/supervisor.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <numbers>
#include <random>

#include "app/supervisor_rig.hpp"
#include "runtime/fault_latch.hpp"

namespace pdr::app {
namespace {

using namespace std::chrono_literals;
using test::SupervisorRig;
const auto t0 = Supervisor::Clock::time_point{} + 1h;

Supervisor::Tuning tuning_for(double f0_hz) {
  const double l = 0.8342, tau = 1.0 / f0_hz - l;
  return Supervisor::Tuning{true, tau, 0.5 * (l + tau), 0.25, 0.5};
}

TEST(SupervisorTest, TheRtSetupBeforeTheFirstBeatIsNotAStall) {
  SupervisorRig rig;
  rig.supervisor->on_heartbeat(t0, true);
  rig.supervisor->on_heartbeat(t0 + 600ms, true);  // rt_setup still running: no beat yet
  EXPECT_FALSE(rig.supervisor->heartbeat_stalled());
  EXPECT_FALSE(rig.supervisor->ready_sent());
  rig.loop.run_cycle(0ns, 0ns);
  rig.supervisor->on_heartbeat(t0 + 650ms, true);
  EXPECT_TRUE(rig.supervisor->ready_sent()) << "READY at the first beat";
  EXPECT_FALSE(rig.supervisor->heartbeat_stalled());
  rig.supervisor->on_heartbeat(t0 + 1100ms, true);
  EXPECT_FALSE(rig.supervisor->heartbeat_stalled()) << "450 ms since the beat";
  rig.supervisor->on_heartbeat(t0 + 1150ms, true);
  EXPECT_TRUE(rig.supervisor->heartbeat_stalled()) << "500 ms since the beat";
}

TEST(SupervisorTest, ATuningReachesTheMailboxOnlyAfterValidation) {
  SupervisorRig rig("proposed", "3.5136");
  rig.supervisor->publish(tuning_for(0.31), "test");
  EXPECT_EQ(rig.supervisor->summary().tunings_published, 1u);
  const runtime::TuningRequest* req = rig.tunings.take();
  ASSERT_NE(req, nullptr);
  EXPECT_EQ(req->serial, 1u);
  EXPECT_EQ(req->tuning.tau_s, tuning_for(0.31).tau_s);
  EXPECT_FALSE(rig.loop.faults().is_raised(runtime::Fault::ParamRejected));

  Supervisor::Tuning beyond = tuning_for(0.31);
  beyond.tau_s = 1e3;  // beyond the e history
  beyond.sigma_s = 0.5 * (0.8342 + beyond.tau_s);
  rig.supervisor->publish(beyond, "test");
  EXPECT_EQ(rig.supervisor->summary().tunings_rejected, 1u);
  EXPECT_TRUE(rig.loop.faults().is_raised(runtime::Fault::ParamRejected));
  EXPECT_EQ(rig.tunings.take(), nullptr) << "nothing new published";
  rig.supervisor->publish(tuning_for(0.27), "test");
  EXPECT_FALSE(rig.loop.faults().is_raised(runtime::Fault::ParamRejected)) << "a valid one clears it";
}

TEST(SupervisorTest, TheRetunerRunsOnlyForAStructureWithAU2Path) {
  EXPECT_NE(SupervisorRig("proposed", "auto").supervisor->retuner(), nullptr);
  EXPECT_NE(SupervisorRig("proposed-lag", "auto").supervisor->retuner(), nullptr);
  EXPECT_EQ(SupervisorRig("astrom", "auto").supervisor->retuner(), nullptr) << "astrom has no U2 path";
  EXPECT_EQ(SupervisorRig("proposed", "3.5136").supervisor->retuner(), nullptr) << "a fixed tau";
}

// e of the gear disturbance (0.23 Hz and a harmonic) in noise, as cycle records at 250 Hz: the
// retuner engages within its first windows, its tuning is published, its events are drained every
// pass, and records in the safe state (not controlled) do not feed it.
TEST(SupervisorTest, FeedsTheRetunerFromControlledCyclesAndPublishesItsTuning) {
  SupervisorRig rig;
  const analysis::Retuner* retuner = rig.supervisor->retuner();
  ASSERT_NE(retuner, nullptr);
  const double ts = 1.0 / 250.0;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n01;
  std::uint64_t k = 0;
  auto push = [&](std::uint64_t cycles, std::uint32_t flags) {
    for (std::uint64_t i = 0; i < cycles; ++i, ++k) {
      runtime::CycleRecord r;
      r.cycle = k;
      r.t_s = static_cast<double>(k) * ts;
      r.e = 0.1 * std::sin(2.0 * std::numbers::pi * 0.23 * r.t_s) + 0.04 * std::sin(2.0 * std::numbers::pi * 0.46 * r.t_s) +
            0.01 * n01(rng);
      r.flags = flags;
      ASSERT_TRUE(rig.telemetry.cycles.try_push(r));
      if (rig.telemetry.cycles.size() > 8000) {
        rig.supervisor->on_cycles();
        rig.supervisor->on_retuner();
        ASSERT_TRUE(retuner->events().empty()) << "drained every pass";
      }
    }
    rig.supervisor->on_cycles();
    rig.supervisor->on_retuner();
  };
  push(250 * 40, runtime::kCycleSafe);  // 40 s in the safe state: nothing to analyse
  EXPECT_EQ(rig.supervisor->summary().tunings_published, 0u);
  EXPECT_EQ(rig.supervisor->summary().records_seen, 250u * 40u);
  push(250 * 90, runtime::kCycleControlled | runtime::kCycleFresh);
  EXPECT_GE(rig.supervisor->summary().tunings_published, 1u);
  const runtime::TuningRequest* req = rig.tunings.take();
  ASSERT_NE(req, nullptr);
  EXPECT_TRUE(req->tuning.compensation);
  EXPECT_NEAR(0.8342 + req->tuning.tau_s, 1.0 / 0.23, 0.01) << "L + tau = 1/f0";
  EXPECT_EQ(rig.supervisor->last_record().cycle, k - 1);
}

}  // namespace
}  // namespace pdr::app
