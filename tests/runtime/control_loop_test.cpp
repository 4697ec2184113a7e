// ControlLoop against an in-process plant over FakeBus: the loop's wiring (frames in, frames out,
// staleness, recovery, garbage, link faults, tunings) checked against a twin Controller fed the
// same measurements, against the FOPDT's physics, and against the allocation counter.
#include "runtime/control_loop.hpp"

#include <gtest/gtest.h>
#include <linux/can/error.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <optional>

#include "can/encoder_codec.hpp"
#include "can/fake_bus.hpp"
#include "can/valve_codec.hpp"
#include "control/plant_model.hpp"
#include "support/alloc_counter.hpp"
#include "support/manipulator.hpp"

namespace pdr::runtime {
namespace {

using namespace std::chrono_literals;
constexpr double kTs = 1e-3;

LoopSettings settings() {
  LoopSettings s;
  s.period = 1ms;
  s.reference.steps = {{0.0, 0.8}};
  s.valve_full_scale_units = 10.0;
  s.safe_spool_percent = 0.0;
  s.encoder_timeout = 50ms;
  s.recovery_cycles = 20;
  s.diagnostic_hold = 200ms;
  return s;
}

// The loop, its bus and an emulated plant answering each SYNC with the encoder PDO.
struct Rig {
  explicit Rig(control::ControllerKind kind = control::ControllerKind::Astrom, LoopSettings s = settings())
      : design(test::manipulator_design(kind)),
        bus(can::FakeBus::Config{.rx_capacity = 512, .tx_capacity = 2048, .cycle_period = 1ms}),
        telemetry(1 << 16, 1 << 12),
        tunings(),
        loop(std::make_unique<ControlLoop>(s, design, bus, telemetry, tunings)),
        plant(control::PlantModel::zoh(design.model.rational(), design.model.dead_time_s, kTs)) {}

  // One cycle: the loop runs, then the plant applies the valve frame it sent and, if `answer`,
  // answers the SYNC with the encoder frame of its new output.
  void cycle(bool answer = true) {
    bus.clear_sent();
    loop->run_cycle(std::chrono::nanoseconds(k * 1'000'000), 0ns);
    ++k;
    for (const auto& f : bus.sent()) {
      const can::ValveCommand v = can::decode_valve(f.frame, loop->settings().frames.valve);
      if (v.status == can::CodecStatus::Ok) {
        spool = v.spool_percent;
        control_word = v.control_word;
        ++valve_frames;
      } else if ((f.frame.can_id & CAN_SFF_MASK) == 0x080) {
        ++syncs;
      }
    }
    plant.update(u());  // u = spool/100 · 10 units
    if (answer) push_encoder(plant.output());
  }
  void push_encoder(double v) {
    can_frame f{};
    ASSERT_EQ(can::encode_encoder(0, v, loop->settings().frames.encoder, f), can::CodecStatus::Ok);
    ASSERT_TRUE(bus.push_frame(f));
  }
  double u() const { return spool / 10.0; }  // controller units (±10 = ±100 %)

  control::Design design;
  can::FakeBus bus;
  Telemetry telemetry;
  ParamMailbox<TuningRequest> tunings;
  std::unique_ptr<ControlLoop> loop;
  control::PlantModel plant;
  std::int64_t k = 0;
  double spool = 0.0;
  std::uint16_t control_word = 0xFFFF;
  int valve_frames = 0, syncs = 0;
};

std::size_t count_events(Telemetry& t, EventCode code, std::optional<Fault> fault = std::nullopt) {
  std::size_t n = 0;
  while (const EventRecord* e = t.events.front()) {
    if (e->code == code && (!fault || e->a == static_cast<std::uint32_t>(*fault))) ++n;
    t.events.pop();
  }
  return n;
}

TEST(ControlLoopTest, EveryCycleSendsOneValveFrameAndOneSync) {
  Rig rig;
  for (int i = 0; i < 100; ++i) rig.cycle();
  EXPECT_EQ(rig.valve_frames, 100);
  EXPECT_EQ(rig.syncs, 100);
  EXPECT_EQ(rig.loop->stats().valve_sent, 100u);
  EXPECT_EQ(rig.loop->stats().sync_sent, 100u);
  EXPECT_EQ(rig.loop->heartbeat(), 100u);
}

TEST(ControlLoopTest, WaitsForTheEncoderInTheSafeStateThenTracksTheReferenceStep) {
  Rig rig;
  // The valve gets the safe command until recovery_cycles fresh frames have come in.
  for (int i = 0; i < 20; ++i) {
    rig.cycle();
    EXPECT_EQ(rig.spool, 0.0);
    EXPECT_EQ(rig.control_word, 0x0000);
  }
  EXPECT_TRUE(rig.loop->in_safe_state()) << "the 20th fresh frame is read in the next cycle";
  for (int i = 0; i < 30000; ++i) rig.cycle();
  EXPECT_FALSE(rig.loop->in_safe_state());
  EXPECT_EQ(rig.control_word, 0x000F);
  // Physics: a step to 0.8 rad/s through K = 0.3103 settles at u = 0.8/K = 2.578 units.
  EXPECT_NEAR(rig.plant.output(), 0.8, 1e-3);
  EXPECT_NEAR(rig.u(), 0.8 / 0.3103, 5e-3);
  EXPECT_EQ(rig.loop->faults().bits(), 0u);
}

TEST(ControlLoopTest, CommandsEqualATwinControllerFedTheSameMeasurements) {
  // The loop adds nothing to the controller but the encoder's quantization: a twin Controller given
  // the decoded y of every cycle (and hold() while the loop is safe) computes the same u.
  Rig rig(control::ControllerKind::Proposed);
  control::Controller twin(rig.design);
  double y_seen = 0.0;
  for (int i = 0; i < 20000; ++i) {
    rig.cycle();
    const CycleRecord* rec = rig.telemetry.cycles.front();
    ASSERT_NE(rec, nullptr);
    if (rec->flags & kCycleSafe) {
      twin.hold(0.0);
    } else {
      y_seen = rec->y;
      const double u = twin.step(0.8, y_seen).u;
      ASSERT_NEAR(rec->u, u, 1e-12) << "cycle " << i;
      ASSERT_NEAR(rig.u(), u, 100.0 / 16384.0 / 10.0) << "spool quantization only";
    }
    rig.telemetry.cycles.pop();
  }
  EXPECT_NEAR(y_seen, 0.8, 0.01);
}

TEST(ControlLoopTest, StaleEncoderGivesTheSafeCommandWithinTheTimeoutAndRecoversBumplessly) {
  Rig rig;
  for (int i = 0; i < 20000; ++i) rig.cycle();
  ASSERT_FALSE(rig.loop->in_safe_state());
  (void)count_events(rig.telemetry, EventCode::LoopStarted);
  const double u_before = rig.u();
  ASSERT_GT(std::abs(u_before), 1.0);
  // The plant dies: no more encoder frames. The last one answered cycle 19999's SYNC: it reached the
  // bus after cycle 19999 (t = 19.999 s) and is read in the first cycle below, i = 0 (t = 20.000 s).
  int safe_at = -1;
  for (int i = 0; i < 200; ++i) {
    rig.cycle(false);
    if (safe_at < 0 && rig.spool == 0.0 && rig.control_word == 0x0000) safe_at = i;
  }
  // Counted from the earliest moment the frame can have arrived (19.999 s), the silence would pass
  // 50 ms after the cycle at 20.049 s: the safe command goes out there, i = 49, within the timeout
  // of the last frame on the bus — not at 20.050 s, 50 ms after it was read.
  EXPECT_EQ(safe_at, 49);
  const double frame_on_bus_s = 19.999, safe_on_bus_s = 20.0 + 1e-3 * safe_at;
  EXPECT_LE(safe_on_bus_s - frame_on_bus_s, 0.050 + 1e-12);
  EXPECT_TRUE(rig.loop->faults().is_raised(Fault::EncoderStale));
  EXPECT_EQ(count_events(rig.telemetry, EventCode::FaultRaised, Fault::EncoderStale), 1u);
  EXPECT_EQ(rig.loop->stats().stale_events, 1u);
  // It comes back: 20 fresh frames, then control resumes from the safe command without a jump.
  for (int i = 0; i < 21; ++i) {
    rig.cycle();
    EXPECT_EQ(rig.spool, 0.0) << i;
  }
  rig.cycle();
  EXPECT_FALSE(rig.loop->faults().is_raised(Fault::EncoderStale));
  EXPECT_EQ(rig.control_word, 0x000F);
  EXPECT_LT(std::abs(rig.u()), 0.05) << "bumpless: the first command continues from the safe 0";
  EXPECT_EQ(count_events(rig.telemetry, EventCode::FaultCleared, Fault::EncoderStale), 1u);
  for (int i = 0; i < 30000; ++i) rig.cycle();
  EXPECT_NEAR(rig.plant.output(), 0.8, 2e-3);
}

// The promise of the docs, on the bus: the safe command follows the last valid encoder frame by at
// most encoder_timeout — whatever the ratio of timeout to period, and also when the socket was not
// drained (the read budget ran out) so that the frame read may be older than one period. The frame
// goes on the bus between two cycles (it answers the SYNC of the cycle before it is read); the
// loop's cycles are at k · 4 ms (250 Hz).
TEST(ControlLoopTest, SafeCommandFollowsTheLastFrameOnTheBusWithinTheTimeout) {
  using std::chrono::nanoseconds;
  struct Case {
    std::chrono::milliseconds timeout;
    int burst;  // frames of another id queued before the last encoder frame; > max_rx: not drained
  };
  for (const Case c : {Case{50ms, 0}, Case{48ms, 0}, Case{100ms, 0}, Case{8ms, 0}, Case{50ms, 60}}) {
    LoopSettings s = settings();
    s.period = 4ms;
    s.encoder_timeout = c.timeout;
    s.recovery_cycles = 5;
    s.max_rx_per_cycle = 32;
    const control::Design design = test::manipulator_design(control::ControllerKind::Astrom, 4e-3);
    can::FakeBus bus(can::FakeBus::Config{.rx_capacity = 8192, .tx_capacity = 8192, .cycle_period = 4ms});
    Telemetry telemetry(1 << 12, 1 << 10);
    ParamMailbox<TuningRequest> tunings;
    ControlLoop loop(s, design, bus, telemetry, tunings);
    can_frame enc{}, foreign{};
    ASSERT_EQ(can::encode_encoder(0, 0.0, s.frames.encoder, enc), can::CodecStatus::Ok);
    foreign.can_id = 0x123;
    foreign.len = 8;
    constexpr std::int64_t kPeriodNs = 4'000'000;
    double last_frame_on_bus_s = 0.0;
    int k = 0;
    for (; k < 100; ++k) {
      // Pushed before cycle k runs: it went on the bus after cycle k - 1 (t = (k - 1) · 4 ms).
      if (k == 99) {
        for (int i = 0; i < c.burst; ++i) ASSERT_TRUE(bus.push_frame(foreign));
      }
      ASSERT_TRUE(bus.push_frame(enc));
      last_frame_on_bus_s = 1e-9 * static_cast<double>((k - 1) * kPeriodNs) + 1e-6;
      loop.run_cycle(nanoseconds(k * kPeriodNs), 0ns);
    }
    ASSERT_FALSE(loop.in_safe_state()) << c.timeout.count() << " ms";
    double safe_at_s = -1.0;
    for (; k < 200 && safe_at_s < 0.0; ++k) {
      loop.run_cycle(nanoseconds(k * kPeriodNs), 0ns);
      if (loop.in_safe_state()) safe_at_s = 1e-9 * static_cast<double>(k * kPeriodNs);
    }
    ASSERT_GT(safe_at_s, 0.0) << c.timeout.count() << " ms";
    const double gap = safe_at_s - last_frame_on_bus_s, timeout = 1e-3 * static_cast<double>(c.timeout.count());
    EXPECT_LE(gap, timeout) << c.timeout.count() << " ms timeout, a burst of " << c.burst;
    // Not early either: it waits as long as the timeout allows, give or take a period.
    EXPECT_GT(gap, timeout - 4e-3) << c.timeout.count() << " ms timeout, a burst of " << c.burst;
  }
}

TEST(ControlLoopTest, GarbageFramesAreRejectedCountedAndDoNotDisturbControl) {
  Rig rig;
  for (int i = 0; i < 20000; ++i) rig.cycle();
  const double y_before = rig.plant.output();
  const auto& enc = rig.loop->settings().frames.encoder;
  for (int i = 0; i < 40; ++i) {
    can_frame bad{};
    ASSERT_EQ(can::encode_encoder(0, 0.5, enc, bad), can::CodecStatus::Ok);
    switch (i % 5) {
      case 0: bad.len = 5; break;                                      // DLC does not cover velocity
      case 1: bad.data[4] = 0xFF; bad.data[5] = 0xFF; bad.data[6] = 0xFF; bad.data[7] = 0x7F; break;  // 214748 rad/s
      case 2: bad.can_id |= CAN_RTR_FLAG; break;                       // remote request
      case 3: bad.len = 12; break;                                     // DLC > 8
      case 4: bad.can_id = 0x191; break;                               // someone else's id
    }
    ASSERT_TRUE(rig.bus.push_frame(bad));
    ASSERT_TRUE(rig.bus.push_error_frame(i == 7 ? CAN_ERR_BUSOFF : CAN_ERR_CRTL, CAN_ERR_CRTL_RX_WARNING));
    rig.cycle();
  }
  const LoopStats& st = rig.loop->stats();
  EXPECT_EQ(st.encoder_rejected, 32u);
  EXPECT_EQ(st.foreign_frames, 8u);
  EXPECT_EQ(st.error_frames, 40u);
  EXPECT_GE(st.fault_raised[static_cast<std::size_t>(Fault::EncoderRejected)], 1u);
  EXPECT_EQ(st.fault_raised[static_cast<std::size_t>(Fault::BusOff)], 1u);
  EXPECT_FALSE(rig.loop->in_safe_state()) << "valid frames kept coming";
  EXPECT_NEAR(rig.plant.output(), y_before, 2e-3);
  // Diagnostic faults clear after diagnostic_hold (200 ms) without recurrence, with traffic.
  for (int i = 0; i < 250; ++i) rig.cycle();
  EXPECT_EQ(rig.loop->faults().bits(), 0u);
}

TEST(ControlLoopTest, LinkDownIsCountedTheEncoderGoesStaleAndARebindRecovers) {
  Rig rig;
  for (int i = 0; i < 20000; ++i) rig.cycle();
  rig.bus.set_link(can::FakeBus::Link::Down);
  for (int i = 0; i < 100; ++i) rig.cycle();
  EXPECT_TRUE(rig.loop->faults().is_raised(Fault::LinkDown));
  EXPECT_TRUE(rig.loop->faults().is_raised(Fault::EncoderStale));
  EXPECT_GT(rig.loop->stats().tx_faults, 0u);
  rig.bus.set_link(can::FakeBus::Link::Up);
  (void)rig.bus.service();
  for (int i = 0; i < 300; ++i) rig.cycle();
  EXPECT_FALSE(rig.loop->in_safe_state());
  EXPECT_FALSE(rig.loop->faults().is_raised(Fault::LinkDown));
  for (int i = 0; i < 30000; ++i) rig.cycle();
  EXPECT_NEAR(rig.plant.output(), 0.8, 2e-3);
}

TEST(ControlLoopTest, PublishedTuningStartsABumplessSwitch) {
  Rig rig(control::ControllerKind::Proposed);
  for (int i = 0; i < 5000; ++i) rig.cycle();
  TuningRequest req;
  req.tuning = rig.loop->controller().tuning();
  req.tuning.tau_s = 2.0 / 0.23 - 0.8342;  // k = 2 of eq. (26)
  req.tuning.sigma_s = 0.5 * (0.8342 + req.tuning.tau_s);
  req.serial = 7;
  rig.tunings.publish(std::make_unique<TuningRequest>(req));
  rig.cycle();
  EXPECT_EQ(rig.loop->stats().tunings_started, 1u);
  // Warm start (17 cycles), pre-roll 5 T_F = 1 s and the design's 2 s cross-fade.
  for (int i = 0; i < 3100; ++i) rig.cycle();
  EXPECT_FALSE(rig.loop->controller().transition_active());
  EXPECT_NEAR(rig.loop->controller().tuning().tau_s, req.tuning.tau_s, 1e-12);
  EXPECT_EQ(count_events(rig.telemetry, EventCode::TuningStarted), 1u);
}

TEST(ControlLoopTest, CyclesDoNotAllocateThroughStalenessGarbageFaultsAndASwitch) {
  Rig rig(control::ControllerKind::Proposed);
  for (int i = 0; i < 3000; ++i) rig.cycle();
  TuningRequest req;
  req.tuning = rig.loop->controller().tuning();
  req.tuning.tau_s += 0.01;
  req.tuning.sigma_s = 0.5 * (0.8342 + req.tuning.tau_s);
  rig.tunings.publish(std::make_unique<TuningRequest>(req));  // allocates here, outside the count
  // The plant side of the rig is computed before and after; only run_cycle() is counted.
  std::size_t allocations = 0;
  can_frame bad{};
  ASSERT_EQ(can::encode_encoder(0, 0.1, rig.loop->settings().frames.encoder, bad), can::CodecStatus::Ok);
  bad.len = 3;
  for (int i = 0; i < 6000; ++i) {
    if (i % 100 == 0) {
      ASSERT_TRUE(rig.bus.push_frame(bad));
    }
    if (i % 777 == 0) {
      ASSERT_TRUE(rig.bus.push_error_frame(CAN_ERR_CRTL));
    }
    if (i == 4000) rig.bus.fail_sends(can::TxStatus::QueueFull, 3);
    const bool answer = i < 2000 || i > 2300;  // 300 ms of silence: stale, then recovery
    rig.bus.clear_sent();
    {
      test::AllocationCounter count;
      rig.loop->run_cycle(std::chrono::nanoseconds(rig.k * 1'000'000), 0ns);
      allocations += count.allocations() + count.deallocations();
    }
    ++rig.k;
    for (const auto& f : rig.bus.sent()) {
      const can::ValveCommand v = can::decode_valve(f.frame, rig.loop->settings().frames.valve);
      if (v.status == can::CodecStatus::Ok) rig.spool = v.spool_percent;
    }
    rig.plant.update(rig.u());
    if (answer) rig.push_encoder(rig.plant.output());
    while (rig.telemetry.cycles.front()) rig.telemetry.cycles.pop();
    while (rig.telemetry.events.front()) rig.telemetry.events.pop();
  }
  EXPECT_EQ(rig.loop->stats().stale_events, 1u);
  EXPECT_EQ(rig.loop->stats().recoveries, 1u);
  EXPECT_EQ(rig.loop->stats().tunings_started, 1u);
  EXPECT_GT(rig.loop->stats().tx_faults, 0u);
  EXPECT_EQ(allocations, 0u);
}

TEST(ControlLoopTest, FullTelemetryRingsAreCountedNotWaitedOn) {
  Rig rig;
  Telemetry small(8, 2);
  ParamMailbox<TuningRequest> mb;
  ControlLoop loop(settings(), rig.design, rig.bus, small, mb);
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(rig.bus.push_error_frame(CAN_ERR_CRTL));  // five events
  for (int i = 0; i < 20; ++i) loop.run_cycle(std::chrono::nanoseconds(i * 1'000'000), 0ns);
  EXPECT_EQ(loop.stats().records_dropped, 12u);
  EXPECT_EQ(loop.stats().events_dropped, 3u);
  EXPECT_EQ(loop.stats().error_frames, 5u);
}

TEST(ControlLoopTest, RefusesSettingsItCannotHonour) {
  can::FakeBus bus;
  Telemetry t(8, 8);
  ParamMailbox<TuningRequest> mb;
  auto design = test::manipulator_design(control::ControllerKind::Astrom);
  auto s = settings();
  s.valve_full_scale_units = 5.0;  // limits ±10 would need 200 % spool
  try {
    ControlLoop loop(s, design, bus, t, mb);
    FAIL() << "accepted output limits beyond the valve's full scale";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("full scale"), std::string::npos) << e.what();
  }
  s = settings();
  s.period = 2ms;  // design Ts is 1 ms
  EXPECT_THROW(ControlLoop(s, design, bus, t, mb), std::invalid_argument);
  s = settings();
  s.encoder_timeout = 500us;
  EXPECT_THROW(ControlLoop(s, design, bus, t, mb), std::invalid_argument);
}

TEST(ControlLoopTest, RunKeepsTheRateStopsOnRequestAndLeavesTheValveSafe) {
  Rig rig;
  std::atomic<bool> stop{false};
  rig.loop->run(stop, 300);
  const LoopStats& st = rig.loop->stats();
  EXPECT_EQ(st.cycles, 300u);
  EXPECT_EQ(st.wake_latency.count(), 300u);
  EXPECT_EQ(st.exec_time.count(), 300u);
  // The last frame sent is the safe command.
  ASSERT_FALSE(rig.bus.sent().empty());
  const can::ValveCommand last = can::decode_valve(rig.bus.sent().back().frame, rig.loop->settings().frames.valve);
  ASSERT_EQ(last.status, can::CodecStatus::Ok);
  EXPECT_EQ(last.spool_percent, 0.0);
  EXPECT_EQ(last.control_word, 0x0000);
}

}  // namespace
}  // namespace pdr::runtime
