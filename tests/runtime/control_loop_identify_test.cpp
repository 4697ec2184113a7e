// ControlLoop running an identification experiment (identify, abort): the experiment watches the
// controlled loop settle, then drives u itself; its record is flagged kCycleExperiment; a fault, a
// disable, the operator's abort and its excursion guard end it, the last two with one cycle of the
// safe command; the controller resumes bumplessly from r = y. Expectations from the plant's physics
// (the manipulator's FOPDT: y = K u in steady state) and from the experiment's settings.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <vector>

#include "can/encoder_codec.hpp"
#include "can/fake_bus.hpp"
#include "can/valve_codec.hpp"
#include "control/plant_model.hpp"
#include "runtime/control_loop.hpp"
#include "support/alloc_counter.hpp"
#include "support/manipulator.hpp"

namespace pdr::runtime {
namespace {

using namespace std::chrono_literals;
using Exp = control::IdentificationExperiment;
constexpr double kTs = 1e-3;
constexpr double kSafeSpool = 6.25;  // % (exact in the valve frame): told apart from any command here
constexpr double kR = 0.8;           // rad/s, the config's reference
constexpr double kRate = 0.5;        // rad/s², its rate limit: r leaves y by kRate · Ts per cycle

LoopSettings settings() {
  LoopSettings s;
  s.period = 1ms;
  s.reference.steps = {{0.0, kR}};
  s.reference.rate_limit_per_s = kRate;
  s.valve_full_scale_units = 10.0;
  s.safe_spool_percent = kSafeSpool;
  s.encoder_timeout = 50ms;
  s.recovery_cycles = 20;
  s.diagnostic_hold = 200ms;
  return s;
}

Exp::Params step_params() {
  Exp::Params p;
  p.kind = Exp::Kind::Step;
  p.steady_window_s = 1.0;
  p.steady_band = 0.005;
  p.settle_timeout_s = 20.0;
  p.lead_s = 1.0;
  p.duration_s = 8.0;
  p.max_excursion = 1.0;
  p.step_u = 1.0;
  return p;
}

struct Rig {
  Rig()
      : design(test::manipulator_design(control::ControllerKind::Astrom)),
        bus(can::FakeBus::Config{.rx_capacity = 512, .tx_capacity = 2048, .cycle_period = 1ms}),
        telemetry(1 << 16, 1 << 12),
        commands(16),
        loop(std::make_unique<ControlLoop>(settings(), design, bus, telemetry, tunings, &commands)),
        plant(control::PlantModel::zoh(design.model.rational(), design.model.dead_time_s, kTs)) {}

  void cycle(bool answer = true) {
    bus.clear_sent();
    {
      test::AllocationCounter count;  // only run_cycle() is counted, not the rig's plant and vectors
      loop->run_cycle(std::chrono::nanoseconds(k * 1'000'000), 0ns);
      allocations += count.allocations() + count.deallocations();
    }
    ++k;
    for (const auto& f : bus.sent()) {
      const can::ValveCommand v = can::decode_valve(f.frame, loop->settings().frames.valve);
      if (v.status == can::CodecStatus::Ok) spool = v.spool_percent;
    }
    plant.update(spool / 10.0);
    if (answer) {
      can_frame f{};
      ASSERT_EQ(can::encode_encoder(0, plant.output(), loop->settings().frames.encoder, f), can::CodecStatus::Ok);
      ASSERT_TRUE(bus.push_frame(f));
    }
    while (const CycleRecord* r = telemetry.cycles.front()) {
      records.push_back(*r);
      telemetry.cycles.pop();
    }
    while (const EventRecord* e = telemetry.events.front()) {
      events.push_back(*e);
      telemetry.events.pop();
    }
  }
  void command(OperatorCommand::Kind kind, const Exp::Params& p = step_params()) {
    OperatorCommand c;
    c.kind = kind;
    c.serial = ++serial;
    c.experiment = p;
    ASSERT_TRUE(commands.try_push(c));
    cycle();  // the loop takes it
  }
  std::vector<EventRecord> of(EventCode code) const {
    std::vector<EventRecord> v;
    for (const EventRecord& e : events)
      if (e.code == code) v.push_back(e);
    return v;
  }
  void settle(double seconds) {
    for (int i = 0; i < static_cast<int>(seconds / kTs); ++i) cycle();
  }

  control::Design design;
  can::FakeBus bus;
  Telemetry telemetry;
  ParamMailbox<TuningRequest> tunings;
  SpscQueue<OperatorCommand> commands;
  std::unique_ptr<ControlLoop> loop;
  control::PlantModel plant;
  std::int64_t k = 0;
  double spool = 0.0;
  std::uint64_t serial = 0;
  std::vector<CycleRecord> records;
  std::vector<EventRecord> events;
  std::size_t allocations = 0;  ///< in run_cycle(), since construction
};

TEST(ControlLoopIdentifyTest, StepRunsFromTheSteadyPointAndControlResumesBumplessly) {
  Rig rig;
  rig.settle(15.0);  // the Åström controller at r = 0.8
  rig.command(OperatorCommand::Kind::Identify);
  const std::size_t from = rig.records.size();
  for (int i = 0; i < 25000 && rig.loop->experiment().phase() != Exp::Phase::Finished; ++i) rig.cycle();
  ASSERT_EQ(rig.loop->experiment().outcome(), Exp::Outcome::Completed);
  const double K = rig.design.model.gain;
  // The operating point: y = K u in steady state.
  EXPECT_NEAR(rig.loop->experiment().y0(), kR, 0.005);
  EXPECT_NEAR(rig.loop->experiment().u0(), kR / K, 0.005 / K);
  // The record: 1 s of lead at u0, then 8 s of u0 + 1, each cycle flagged, none controlled.
  std::vector<CycleRecord> exp;
  for (std::size_t i = from; i < rig.records.size(); ++i)
    if (rig.records[i].flags & kCycleExperiment) exp.push_back(rig.records[i]);
  ASSERT_EQ(exp.size(), 9000u);
  for (std::size_t i = 0; i < exp.size(); ++i) {
    EXPECT_EQ(exp[i].flags & (kCycleControlled | kCycleSafe), 0u);
    EXPECT_NEAR(exp[i].u, rig.loop->experiment().u0() + (i < 1000 ? 0.0 : 1.0), 1e-12) << i;
    if (i > 0) {
      EXPECT_EQ(exp[i].cycle, exp[i - 1].cycle + 1);
    }
  }
  // After 8 s ≫ T + L the step response has reached y0 + K Δu (within e^{-(8 − L)/T} ≈ 2e-4).
  EXPECT_NEAR(exp.back().y, rig.loop->experiment().y0() + K * 1.0, 0.003);
  // Events: settling, lead, exciting, then ended (completed).
  const auto phases = rig.of(EventCode::ExperimentPhase);
  ASSERT_EQ(phases.size(), 3u);
  EXPECT_EQ(phases[0].a, static_cast<std::uint32_t>(Exp::Phase::Settling));
  EXPECT_EQ(phases[1].a, static_cast<std::uint32_t>(Exp::Phase::Lead));
  EXPECT_EQ(phases[2].a, static_cast<std::uint32_t>(Exp::Phase::Exciting));
  ASSERT_EQ(rig.of(EventCode::ExperimentEnded).size(), 1u);
  EXPECT_EQ(rig.of(EventCode::ExperimentEnded)[0].a, static_cast<std::uint32_t>(Exp::Outcome::Completed));
  // Bumpless: the cycle that ends it is controlled again, from r = y and u = the last u.
  const CycleRecord& back = rig.records.back();
  ASSERT_NE(back.flags & kCycleControlled, 0u);
  // The profile was held at y (the previous cycle's) and moves from there at the rate limit.
  EXPECT_NEAR(back.r, rig.records[rig.records.size() - 2].y, kRate * kTs + 1e-12);
  EXPECT_NEAR(back.u, exp.back().u, 0.05);
  rig.settle(20.0);
  EXPECT_NEAR(rig.plant.output(), kR, 0.01);  // back at the config's reference
}

TEST(ControlLoopIdentifyTest, OperatorAbortGivesOneSafeCycleThenTheController) {
  Rig rig;
  rig.settle(15.0);
  rig.command(OperatorCommand::Kind::Identify);
  while (rig.loop->experiment().phase() != Exp::Phase::Exciting) rig.cycle();
  rig.settle(1.0);
  rig.command(OperatorCommand::Kind::Abort);
  const std::size_t from = rig.records.size() - 1;  // command() ran the cycle that took it
  rig.settle(0.1);
  EXPECT_EQ(rig.loop->experiment().outcome(), Exp::Outcome::Operator);
  ASSERT_GE(rig.records.size(), from + 3);
  EXPECT_NE(rig.records[from].flags & kCycleSafe, 0u);
  EXPECT_NEAR(rig.records[from].spool_percent, kSafeSpool, 1e-12);
  EXPECT_NE(rig.records[from + 1].flags & kCycleControlled, 0u);
  EXPECT_NEAR(rig.records[from + 1].r, rig.records[from].y, kRate * kTs + 1e-12);
  EXPECT_EQ(rig.of(EventCode::ExperimentEnded).size(), 1u);
  // Abort with nothing running is refused.
  rig.command(OperatorCommand::Kind::Abort);
  const auto refused = rig.of(EventCode::CommandRefused);
  ASSERT_EQ(refused.size(), 1u);
  EXPECT_EQ(refused[0].a, static_cast<std::uint32_t>(OperatorCommand::Kind::Abort) |
                              static_cast<std::uint32_t>(CommandRefusal::NoExperiment) << 8);
}

TEST(ControlLoopIdentifyTest, ExcursionGuardEndsItWithTheSafeCommand) {
  Rig rig;
  rig.settle(15.0);
  Exp::Params p = step_params();
  p.max_excursion = 0.1;  // K Δu = 0.31 would exceed it
  rig.command(OperatorCommand::Kind::Identify, p);
  for (int i = 0; i < 20000 && rig.loop->experiment().running(); ++i) rig.cycle();
  EXPECT_EQ(rig.loop->experiment().outcome(), Exp::Outcome::Excursion);
  const double y0 = rig.loop->experiment().y0();
  std::size_t safe_at = 0;
  for (std::size_t i = 0; i < rig.records.size(); ++i) {
    const CycleRecord& r = rig.records[i];
    if (r.flags & kCycleExperiment) {
      EXPECT_LE(std::abs(r.y - y0), 0.1) << "the guard lets no driven cycle beyond";
    }
    if ((r.flags & kCycleSafe) && r.cycle > 1000) safe_at = i;
  }
  ASSERT_GT(safe_at, 0u);
  EXPECT_GT(std::abs(rig.records[safe_at].y - y0), 0.1);
  rig.settle(0.01);
  EXPECT_NE(rig.records.back().flags & kCycleControlled, 0u);
}

TEST(ControlLoopIdentifyTest, EncoderLossEndsItAndTheSafeStateTakesOver) {
  Rig rig;
  rig.settle(15.0);
  rig.command(OperatorCommand::Kind::Identify);
  while (rig.loop->experiment().phase() != Exp::Phase::Exciting) rig.cycle();
  for (int i = 0; i < 100; ++i) rig.cycle(false);  // 100 ms of silence: stale
  EXPECT_EQ(rig.loop->experiment().outcome(), Exp::Outcome::Fault);
  EXPECT_TRUE(rig.loop->in_safe_state());
  rig.settle(0.1);  // recovery after 20 fresh frames: the controller, not the experiment
  EXPECT_FALSE(rig.loop->in_safe_state());
  EXPECT_NE(rig.records.back().flags & kCycleControlled, 0u);
  EXPECT_EQ(rig.records.back().flags & kCycleExperiment, 0u);
}

TEST(ControlLoopIdentifyTest, DisableEndsItAndIdentifyIsRefusedWhileNotControlling) {
  Rig rig;
  rig.settle(15.0);
  rig.command(OperatorCommand::Kind::Identify);
  rig.settle(0.5);
  rig.command(OperatorCommand::Kind::Disable);
  EXPECT_EQ(rig.loop->experiment().outcome(), Exp::Outcome::Disabled);
  rig.command(OperatorCommand::Kind::Identify);
  const auto refused = rig.of(EventCode::CommandRefused);
  ASSERT_EQ(refused.size(), 1u);
  EXPECT_EQ(refused[0].a >> 8, static_cast<std::uint32_t>(CommandRefusal::NotControlling));
}

// A disable while the experiment drives the valve: the safe command in that very cycle, the
// experiment ended as Disabled, and the controller on hold (not the experiment) after an enable.
TEST(ControlLoopIdentifyTest, DisableWhileExcitingGivesTheSafeCommandAtOnce) {
  Rig rig;
  rig.settle(15.0);
  rig.command(OperatorCommand::Kind::Identify);
  while (rig.loop->experiment().phase() != Exp::Phase::Exciting) rig.cycle();
  rig.settle(0.5);
  const std::size_t from = rig.records.size();
  rig.command(OperatorCommand::Kind::Disable);
  EXPECT_EQ(rig.loop->experiment().outcome(), Exp::Outcome::Disabled);
  ASSERT_GT(rig.records.size(), from);
  const CycleRecord& r = rig.records[from];
  EXPECT_NE(r.flags & kCycleDisabled, 0u);
  EXPECT_EQ(r.flags & kCycleExperiment, 0u);
  EXPECT_NEAR(r.spool_percent, kSafeSpool, 1e-12);
  rig.command(OperatorCommand::Kind::Enable);
  rig.settle(0.01);
  EXPECT_NE(rig.records.back().flags & kCycleControlled, 0u);
  EXPECT_EQ(rig.records.back().flags & kCycleExperiment, 0u);
}

TEST(ControlLoopIdentifyTest, SecondIdentifyAndBadParametersAreRefused) {
  Rig rig;
  rig.settle(15.0);
  Exp::Params bad = step_params();
  bad.step_u = 0.0;
  OperatorCommand c;
  c.kind = OperatorCommand::Kind::Identify;
  c.experiment = bad;
  EXPECT_EQ(check_command(c, rig.loop->settings().reference), CommandRefusal::BadExperiment);
  rig.command(OperatorCommand::Kind::Identify, bad);
  rig.command(OperatorCommand::Kind::Identify);
  rig.command(OperatorCommand::Kind::Identify);
  const auto refused = rig.of(EventCode::CommandRefused);
  ASSERT_EQ(refused.size(), 2u);
  EXPECT_EQ(refused[0].a >> 8, static_cast<std::uint32_t>(CommandRefusal::BadExperiment));
  EXPECT_EQ(refused[1].a >> 8, static_cast<std::uint32_t>(CommandRefusal::ExperimentRunning));
  EXPECT_TRUE(rig.loop->experiment().running());
}

TEST(ControlLoopIdentifyTest, AStepBeyondTheControllersLimitsIsRefusedBeforeAnythingMoves) {
  Rig rig;
  rig.settle(15.0);
  Exp::Params p = step_params();
  p.step_u = 8.0;  // u0 2.58 + 8 > u_max 10
  rig.command(OperatorCommand::Kind::Identify, p);
  for (int i = 0; i < 5000 && rig.loop->experiment().running(); ++i) rig.cycle();
  EXPECT_EQ(rig.loop->experiment().outcome(), Exp::Outcome::OutOfLimits);
  for (const CycleRecord& r : rig.records) {
    if (r.cycle > 100) {
      EXPECT_EQ(r.flags & (kCycleExperiment | kCycleSafe), 0u) << "cycle " << r.cycle;
    }
  }
}

TEST(ControlLoopIdentifyTest, ARelayExperimentAllocatesNothing) {
  Rig rig;
  rig.settle(15.0);
  Exp::Params p = step_params();
  p.kind = Exp::Kind::Relay;
  p.d_high = 1.0;
  p.d_low = 0.6;
  p.hysteresis = 0.01;
  p.duration_s = 15.0;
  const std::size_t before = rig.allocations;
  rig.command(OperatorCommand::Kind::Identify, p);
  for (int i = 0; i < 20000 && rig.loop->experiment().running(); ++i) rig.cycle();
  EXPECT_EQ(rig.loop->experiment().outcome(), Exp::Outcome::Completed);
  EXPECT_GE(rig.loop->experiment().switches(), 6u);
  EXPECT_EQ(rig.allocations - before, 0u);
}

}  // namespace
}  // namespace pdr::runtime
