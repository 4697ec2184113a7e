// ControlLoop with CANopen (settings.canopen): the safe command until the master has booted both
// nodes and the CiA 408 valve has been walked up to ACTIVE, then control from r = y; a lost
// heartbeat, a node's reset and a valve fault each give the safe command within the time the
// docs promise; reset-faults resets the valve with a rising edge of R; pdrd's heartbeat on its
// grid; no allocation in any cycle. The valve here is written from CiA 408's state table.
#include <gtest/gtest.h>

#include <chrono>
#include <limits>
#include <memory>

#include "can/encoder_codec.hpp"
#include "can/fake_bus.hpp"
#include "can/valve_codec.hpp"
#include "canopen/cia408.hpp"
#include "canopen/emcy.hpp"
#include "canopen/nmt.hpp"
#include "control/plant_model.hpp"
#include "runtime/control_loop.hpp"
#include "support/alloc_counter.hpp"
#include "support/cia408_valve.hpp"
#include "support/manipulator.hpp"

namespace pdr::runtime {
namespace {

using namespace std::chrono_literals;
constexpr double kTs = 1e-3;

LoopSettings settings() {
  LoopSettings s;
  s.period = 1ms;
  s.reference.steps = {{0.0, 0.8}};
  s.reference.rate_limit_per_s = 0.5;  // r leaves y at 0.5 rad/s when control starts
  s.encoder_timeout = 50ms;
  s.recovery_cycles = 20;
  s.frames.valve_status = can::FrameLayout::default_valve_status();
  s.canopen = CanopenLinkSettings{};
  return s;
}

using Valve = test::Cia408Valve;

struct Rig {
  Rig()
      : design(test::manipulator_design(control::ControllerKind::Astrom)),
        bus(can::FakeBus::Config{.rx_capacity = 512, .tx_capacity = 2048, .cycle_period = 1ms}),
        telemetry(1 << 16, 1 << 12),
        loop(std::make_unique<ControlLoop>(settings(), design, bus, telemetry, tunings, &commands, &queues)),
        plant(control::PlantModel::zoh(design.model.rational(), design.model.dead_time_s, kTs)) {}

  /// One cycle of the loop, then the bus side: the valve takes pdrd's command, the plant moves, the
  /// encoder answers SYNC (if `encoder_pdo`), the valve sends its status, the nodes their heartbeats
  /// every 50 ms (unless silenced).
  void cycle(bool count_allocations = false) {
    bus.clear_sent();
    {
      test::AllocationCounter count;
      loop->run_cycle(std::chrono::nanoseconds(k * 1'000'000), 0ns);
      if (count_allocations) allocations += count.allocations() + count.deallocations();
    }
    for (const auto& f : bus.sent()) {
      const canid_t id = f.frame.can_id & CAN_SFF_MASK;
      if (id == 0x220) {
        const can::ValveCommand v = can::decode_valve(f.frame, loop->settings().frames.valve);
        ASSERT_EQ(v.status, can::CodecStatus::Ok);
        valve.take(v.control_word, v.spool_percent);
        last_cw = v.control_word;
        last_spool_cmd = v.spool_percent;
      } else if (id == 0x701) {
        pdrd_heartbeats.push_back(k);
      }
    }
    plant.update(valve.spool / 10.0);
    if (encoder_pdo) {
      can_frame f{};
      ASSERT_EQ(can::encode_encoder(0, plant.output(), loop->settings().frames.encoder, f), can::CodecStatus::Ok);
      ASSERT_TRUE(bus.push_frame(f));
    }
    if (valve_status_pdo) {
      can_frame st{};
      ASSERT_EQ(can::encode_valve(0.0, valve.status, *loop->settings().frames.valve_status, st), can::CodecStatus::Ok);
      ASSERT_TRUE(bus.push_frame(st));
    }
    if (k % 50 == 0) {
      if (encoder_heartbeat) {
        ASSERT_TRUE(bus.push_frame(canopen::make_heartbeat(0x10, canopen::NmtState::Operational)));
      }
      if (valve_heartbeat) {
        ASSERT_TRUE(bus.push_frame(canopen::make_heartbeat(0x20, canopen::NmtState::Operational)));
      }
    }
    while (const ServiceFrame* sf = rx.front()) {  // the master's inbox, drained as the supervisor would
      ++forwarded;
      rx.pop();
      (void)sf;
    }
    ++k;
  }
  void command(OperatorCommand::Kind kind, double value = 0.0) {
    ASSERT_TRUE(commands.try_push(OperatorCommand{kind, value, ++serial}));
  }
  void boot_both() {
    command(OperatorCommand::Kind::NodeBooted, static_cast<double>(CanopenNode::Encoder));
    command(OperatorCommand::Kind::NodeBooted, static_cast<double>(CanopenNode::Valve));
  }
  bool safe() const { return loop->in_safe_state(); }
  std::size_t events(EventCode code) {
    std::size_t n = 0;
    while (const EventRecord* e = telemetry.events.front()) {
      n += e->code == code;
      telemetry.events.pop();
    }
    return n;
  }

  control::Design design;
  can::FakeBus bus;
  Telemetry telemetry;
  ParamMailbox<TuningRequest> tunings;
  SpscQueue<OperatorCommand> commands{64};
  SpscQueue<can_frame> tx{64};
  SpscQueue<ServiceFrame> rx{256};
  CanopenQueues queues{tx, rx};
  std::unique_ptr<ControlLoop> loop;
  control::PlantModel plant;
  Valve valve;
  std::int64_t k = 0;
  std::uint64_t serial = 0;
  std::uint16_t last_cw = 0xFFFF;
  double last_spool_cmd = 0.0;
  bool encoder_pdo = true, encoder_heartbeat = true, valve_heartbeat = true, valve_status_pdo = true;
  std::vector<std::int64_t> pdrd_heartbeats;
  std::size_t forwarded = 0, allocations = 0;
};

TEST(ControlLoopCanopenTest, SafeUntilBothNodesAreBootedAndTheValveIsActiveThenControlFromRIsY) {
  Rig rig;
  for (int i = 0; i < 200; ++i) {
    rig.cycle();
    EXPECT_TRUE(rig.safe()) << "not booted yet, cycle " << i;
    EXPECT_EQ(rig.last_cw, canopen::control_word::kDisabled) << "the safe word of the state machine";
    EXPECT_EQ(rig.last_spool_cmd, 0.0);
  }
  EXPECT_GT(rig.forwarded, 0U) << "the heartbeats went on to the master";
  rig.boot_both();
  std::vector<std::uint16_t> words = {rig.last_cw};
  int controlled_at = -1;
  for (int i = 0; i < 60; ++i) {
    rig.cycle();
    if (words.empty() || words.back() != rig.last_cw) words.push_back(rig.last_cw);
    const CycleRecord* rec = nullptr;
    while (const CycleRecord* c = rig.telemetry.cycles.front()) {
      rec = c;
      if ((c->flags & kCycleControlled) && controlled_at < 0) {
        controlled_at = i;
        EXPECT_NEAR(c->r, c->y, 0.5 * kTs + 1e-12) << "the first controlled cycle starts from r = y (bumpless)";
      }
      rig.telemetry.cycles.pop();
    }
    (void)rec;
  }
  EXPECT_EQ(words, (std::vector<std::uint16_t>{0x1, 0x3, 0x7})) << "DISABLED → HOLD → ACTIVE, one per cycle";
  EXPECT_GE(controlled_at, 0);
  EXPECT_FALSE(rig.safe());
  EXPECT_EQ(rig.valve.status, 0xF);
  EXPECT_EQ(rig.events(EventCode::CanopenReady), 1U);
}

TEST(ControlLoopCanopenTest, AHeartbeatLossGivesTheSafeCommandWithinTheConsumerTimePlusOneCycle) {
  Rig rig;
  rig.boot_both();
  for (int i = 0; i < 1000; ++i) rig.cycle();
  ASSERT_FALSE(rig.safe());
  // The last encoder heartbeat goes out at the next multiple of 50 ms; then silence.
  while (rig.k % 50 != 0) rig.cycle();
  const std::int64_t last = rig.k;  // its heartbeat is pushed at the end of this cycle
  rig.cycle();
  rig.encoder_heartbeat = false;
  std::int64_t safe_at = -1;
  for (int i = 0; i < 300 && safe_at < 0; ++i) {
    rig.cycle();
    if (rig.safe()) safe_at = rig.k - 1;
  }
  ASSERT_GT(safe_at, 0);
  // Read in cycle last + 1 (credited to cycle last), lost in the first cycle past last + 150.
  EXPECT_LE(safe_at - last, 150 + 1) << "consumer time 150 ms + one 1 ms cycle";
  EXPECT_GE(safe_at - last, 150);
  EXPECT_TRUE(rig.loop->faults().is_raised(Fault::NodeLost));
  EXPECT_EQ(rig.last_cw, canopen::control_word::kDisabled);
  EXPECT_EQ(rig.last_spool_cmd, 0.0);
  // Back: heartbeats again and the master's new boot; the loss clears and control resumes.
  rig.encoder_heartbeat = true;
  for (int i = 0; i < 60; ++i) rig.cycle();
  EXPECT_TRUE(rig.safe()) << "heard again, but not booted again";
  rig.command(OperatorCommand::Kind::NodeBooted, static_cast<double>(CanopenNode::Encoder));
  for (int i = 0; i < 60; ++i) rig.cycle();
  EXPECT_FALSE(rig.safe());
  EXPECT_FALSE(rig.loop->faults().is_raised(Fault::NodeLost));
}

TEST(ControlLoopCanopenTest, AValveResetIsTheSafeCommandInTheCycleThatReadsItsBootUp) {
  Rig rig;
  rig.boot_both();
  for (int i = 0; i < 500; ++i) rig.cycle();
  ASSERT_FALSE(rig.safe());
  ASSERT_TRUE(rig.bus.push_frame(canopen::make_heartbeat(0x20, canopen::NmtState::BootUp)));
  rig.valve.status = 0x8;  // it came back in INIT
  rig.cycle();
  EXPECT_TRUE(rig.safe());
  EXPECT_TRUE(rig.loop->faults().is_raised(Fault::NodeReset));
  EXPECT_EQ(rig.last_spool_cmd, 0.0);
  EXPECT_EQ(rig.events(EventCode::NodeReset), 1U);
}

TEST(ControlLoopCanopenTest, AValveFaultIsSafeUntilResetFaultsSendsTheRisingEdgeOfR) {
  Rig rig;
  rig.boot_both();
  for (int i = 0; i < 500; ++i) rig.cycle();
  ASSERT_FALSE(rig.safe());
  rig.valve.enter_fault();
  rig.cycle();  // the status PDO with FAULT_HOLD is read in the next cycle
  rig.cycle();
  EXPECT_TRUE(rig.safe());
  EXPECT_TRUE(rig.loop->faults().is_raised(Fault::ValveFault));
  for (int i = 0; i < 100; ++i) rig.cycle();
  EXPECT_TRUE(rig.safe()) << "no reset without reset-faults";
  EXPECT_TRUE(rig.valve.fault);
  rig.command(OperatorCommand::Kind::ResetFaults);
  for (int i = 0; i < 20; ++i) rig.cycle();
  EXPECT_FALSE(rig.valve.fault) << "the rising edge of R reset it";
  for (int i = 0; i < 40; ++i) rig.cycle();
  EXPECT_FALSE(rig.loop->faults().is_raised(Fault::ValveFault));
  EXPECT_FALSE(rig.safe()) << "walked up again and controlling";
  EXPECT_EQ(rig.valve.status, 0xF);
}

TEST(ControlLoopCanopenTest, EmergenciesLatchUntilResetFaultsAndDoNotStopControl) {
  Rig rig;
  rig.boot_both();
  for (int i = 0; i < 300; ++i) rig.cycle();
  ASSERT_TRUE(rig.bus.push_frame(canopen::make_emcy(0x10, {0x4210, 0x09, {}})));
  for (int i = 0; i < 1500; ++i) rig.cycle();
  EXPECT_TRUE(rig.loop->faults().is_raised(Fault::NodeEmergency)) << "latched, not cleared by time";
  EXPECT_FALSE(rig.safe());
  rig.command(OperatorCommand::Kind::ResetFaults);
  rig.cycle();
  EXPECT_FALSE(rig.loop->faults().is_raised(Fault::NodeEmergency));
}

TEST(ControlLoopCanopenTest, PdrdsHeartbeatGoesOutEvery50msAndNoCycleAllocates) {
  Rig rig;
  rig.boot_both();
  for (int i = 0; i < 3000; ++i) {
    if (i == 1000) rig.encoder_heartbeat = false;
    if (i == 1400) rig.encoder_heartbeat = true;
    if (i == 1500) rig.command(OperatorCommand::Kind::NodeBooted, 0.0);
    if (i == 2000) {
        ASSERT_TRUE(rig.bus.push_frame(canopen::make_emcy(0x20, {0x8210, 0x11, {}})));
      }
    if (i % 100 == 0) {
        ASSERT_TRUE(rig.tx.try_push(canopen::make_nmt(canopen::NmtCommand::Start, 0x10)));
      }
    rig.cycle(/*count_allocations=*/i > 10);
  }
  EXPECT_EQ(rig.allocations, 0U);
  ASSERT_EQ(rig.pdrd_heartbeats.size(), 60U);
  for (std::size_t i = 0; i < rig.pdrd_heartbeats.size(); ++i) EXPECT_EQ(rig.pdrd_heartbeats[i], 50 * static_cast<std::int64_t>(i));
  EXPECT_EQ(rig.loop->canopen()->stats().master_frames_sent, 30U);
}

TEST(ControlLoopCanopenTest, ACia408ValveWithoutAStatusFrameIsRefused) {
  LoopSettings s = settings();
  s.frames.valve_status.reset();
  can::FakeBus bus;
  Telemetry t(64, 64);
  ParamMailbox<TuningRequest> m;
  SpscQueue<can_frame> tx{4};
  SpscQueue<ServiceFrame> rx{4};
  CanopenQueues q{tx, rx};
  EXPECT_THROW(ControlLoop(s, test::manipulator_design(control::ControllerKind::Astrom), bus, t, m, nullptr, &q),
               std::invalid_argument);
  EXPECT_THROW(ControlLoop(settings(), test::manipulator_design(control::ControllerKind::Astrom), bus, t, m),
               std::invalid_argument)
      << "CANopen without the master's queues";
}

}  // namespace
}  // namespace pdr::runtime

namespace pdr::runtime {
namespace {

TEST(ControlLoopCanopenTest, NodeCommandsOutsideTheNodesAreRefusedNotCast) {
  Rig rig;
  for (double v : {-1.0, 2.0, 1e300, std::numeric_limits<double>::quiet_NaN()})
    rig.command(OperatorCommand::Kind::NodeBooted, v);
  rig.cycle();
  std::size_t refused = 0;
  while (const EventRecord* e = rig.telemetry.events.front()) {
    refused += e->code == EventCode::CommandRefused;
    rig.telemetry.events.pop();
  }
  EXPECT_EQ(refused, 4U);
}

TEST(ControlLoopCanopenTest, AfterAValveResetOnlyAStatusSentSinceItsNewBootCounts) {
  Rig rig;
  rig.boot_both();
  for (int i = 0; i < 500; ++i) rig.cycle();
  ASSERT_FALSE(rig.safe());
  // The valve resets; its status PDOs stop (pre-operational); the master boots it again at once.
  ASSERT_TRUE(rig.bus.push_frame(canopen::make_heartbeat(0x20, canopen::NmtState::BootUp)));
  rig.valve_status_pdo = false;
  rig.cycle();
  rig.command(OperatorCommand::Kind::NodeBooted, static_cast<double>(CanopenNode::Valve));
  for (int i = 0; i < 100; ++i) {
    rig.cycle();
    EXPECT_TRUE(rig.safe()) << "no status since the new boot: not ready, cycle " << i;
    EXPECT_NE(rig.last_cw, canopen::control_word::kActive) << "never ACTIVE on the word from before the reset";
  }
  rig.valve.status = 0x8;  // it came back in INIT
  rig.valve_status_pdo = true;
  for (int i = 0; i < 60; ++i) rig.cycle();
  EXPECT_FALSE(rig.safe()) << "walked up again from its fresh status";
}

TEST(ControlLoopCanopenTest, AnAutomaticFaultResetComesAfterItsDelayAndStopsAfterItsMaximum) {
  LoopSettings s = settings();
  s.canopen->auto_fault_reset = true;
  s.canopen->fault_reset_delay = 200ms;
  s.canopen->fault_reset_max = 2;
  // The rig with these settings: rebuild its loop.
  Rig rig;
  rig.loop = std::make_unique<ControlLoop>(s, rig.design, rig.bus, rig.telemetry, rig.tunings, &rig.commands, &rig.queues);
  rig.boot_both();
  for (int i = 0; i < 500; ++i) rig.cycle();
  ASSERT_FALSE(rig.safe());
  rig.valve.enter_fault();
  std::int64_t fault_at = rig.k, out_at = -1;
  for (int i = 0; i < 400 && out_at < 0; ++i) {
    rig.cycle();
    if (!rig.valve.fault) out_at = rig.k;
  }
  ASSERT_GT(out_at, 0) << "reset automatically";
  EXPECT_GE(out_at - fault_at, 200) << "not before the delay";
  EXPECT_LE(out_at - fault_at, 205);
  for (int i = 0; i < 100; ++i) rig.cycle();
  EXPECT_FALSE(rig.safe()) << "controlling again";
  // A valve that keeps faulting: two automatic resets, then it waits for the operator.
  int resets = 0;
  for (int round = 0; round < 4; ++round) {
    rig.valve.enter_fault();
    for (int i = 0; i < 300; ++i) rig.cycle();
    resets += !rig.valve.fault;
  }
  EXPECT_EQ(resets, 1) << "the first of these faults used the second automatic reset; the rest wait";
  EXPECT_TRUE(rig.valve.fault);
  EXPECT_TRUE(rig.safe());
  rig.command(OperatorCommand::Kind::ResetFaults);
  for (int i = 0; i < 100; ++i) rig.cycle();
  EXPECT_FALSE(rig.valve.fault) << "reset-faults resets it, and gives the automatic resets back";
}

}  // namespace
}  // namespace pdr::runtime
