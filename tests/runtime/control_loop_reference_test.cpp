// ControlLoop's reference path (step 4 of the cycle): the sources of r* (the config's schedule, the
// cell PLC's set-point PDO, the operator's set-reference), the ReferenceProfile between r* and r, the
// bumpless holds at the measured y, SetpointStale / SetpointRejected, the PLC's enable bit and the
// operator's commands. Every expectation is derived here from the settings — a ramp of rate R at
// period h moves R·h per cycle, an acceleration limit A reaches R after R/A s, a frame that went on
// the bus at t_a goes stale at t_a + timeout — not read back from the implementation.
// The encoder is not a plant here: it reports a fixed y that the test sets, so that r can be
// compared with numbers, and "r = y" can be told from "r = the last r".
#include "runtime/control_loop.hpp"

#include <gtest/gtest.h>
#include <linux/can/error.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "can/encoder_codec.hpp"
#include "can/fake_bus.hpp"
#include "can/setpoint_codec.hpp"
#include "can/valve_codec.hpp"
#include "support/alloc_counter.hpp"
#include "support/manipulator.hpp"

namespace pdr::runtime {
namespace {

using namespace std::chrono_literals;
using Kind = OperatorCommand::Kind;

constexpr std::int64_t kPeriodNs = 1'000'000;
constexpr double kH = 1e-3;           // s, the period
constexpr double kSafeSpool = 6.25;   // % = 1024 counts of 100/16384 %: exact in the valve frame
constexpr std::uint32_t kSetpointId = 0x211;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// recovery_cycles 3 and the encoder frame on the bus before every cycle: cycles 0 and 1 wait for
// the encoder (safe), cycle 2 is the first that controls.
constexpr int kRecovery = 3;
constexpr std::int64_t kFirstControlled = kRecovery - 1;

LoopSettings base_settings() {
  LoopSettings s;
  s.period = 1ms;
  s.reference.steps = {{0.0, 0.8}};
  s.valve_full_scale_units = 10.0;
  s.safe_spool_percent = kSafeSpool;
  s.control_word_enable = 0x000F;
  s.control_word_safe = 0x0000;
  s.encoder_timeout = 50ms;
  s.recovery_cycles = kRecovery;
  s.diagnostic_hold = 200ms;
  return s;
}

can::SetpointLayout plc_layout(bool with_command) {
  can::SetpointLayout sp;  // id 0x211, int32 LE at byte 0, 1e-4 per count, [-100, 100]
  if (with_command) {
    sp.has_command = true;
    sp.command.byte_offset = 4;
    sp.command.length_bytes = 1;
    sp.enable_bit = 2;
    sp.dlc = 5;
  }
  return sp;
}

// Source can: r* in [-2, 2], rate limit 1 /s (1e-3 per cycle), timeout 50 ms, hold.
LoopSettings can_settings(bool with_command = false) {
  LoopSettings s = base_settings();
  s.reference.source = ReferenceSource::Can;
  s.reference.steps = {{0.0, 0.0}};
  s.reference.rate_limit_per_s = 1.0;
  s.reference.min = -2.0;
  s.reference.max = 2.0;
  s.reference.timeout = 50ms;
  s.reference.on_timeout = StaleAction::Hold;
  s.frames.setpoint = plc_layout(with_command);
  return s;
}

LoopSettings socket_settings() {
  LoopSettings s = base_settings();
  s.reference.source = ReferenceSource::Socket;
  s.reference.steps = {{0.0, 0.0}};
  s.reference.rate_limit_per_s = 1.0;
  s.reference.min = -1.0;
  s.reference.max = 1.0;
  return s;
}

bool same_frame(const can_frame& a, const can_frame& b) {
  return a.can_id == b.can_id && a.len == b.len && std::memcmp(a.data, b.data, a.len) == 0;
}

// The loop on a FakeBus with an encoder that reports `y` (its frame goes on the bus before each
// cycle, answering the previous SYNC) and an operator command queue.
struct Rig {
  explicit Rig(const LoopSettings& s)
      : design(test::manipulator_design(control::ControllerKind::Astrom)),
        bus(can::FakeBus::Config{.rx_capacity = 512, .tx_capacity = 64, .cycle_period = 1ms}),
        telemetry(1 << 12, 1 << 12),
        commands(64),
        loop(std::make_unique<ControlLoop>(s, design, bus, telemetry, tunings, &commands)) {
    EXPECT_EQ(can::encode_valve(kSafeSpool, s.control_word_safe, s.frames.valve, safe_frame), can::CodecStatus::Ok);
  }

  void push_encoder(double v) {
    can_frame f{};
    ASSERT_EQ(can::encode_encoder(0, v, loop->settings().frames.encoder, f), can::CodecStatus::Ok);
    ASSERT_TRUE(bus.push_frame(f));
  }
  static can_frame plc_frame(double value, bool enable, const can::SetpointLayout& layout) {
    can_frame f{};
    EXPECT_EQ(can::encode_setpoint(value, enable, layout, f), can::CodecStatus::Ok);
    return f;
  }
  void push_setpoint(double value, bool enable = true) {
    ASSERT_TRUE(bus.push_frame(plc_frame(value, enable, *loop->settings().frames.setpoint)));
  }
  void command(Kind kind, std::uint64_t serial, double value = 0.0) {
    ASSERT_TRUE(commands.try_push(OperatorCommand{kind, value, serial}));
  }

  // Cycle k at t = k ms; returns its record, keeps its events and the valve frame it sent.
  CycleRecord cycle() {
    if (encoder) push_encoder(y);
    bus.clear_sent();
    loop->run_cycle(std::chrono::nanoseconds(k * kPeriodNs), 0ns);
    ++k;
    return collect();
  }
  CycleRecord collect() {
    valve_frames = 0;
    for (const auto& f : bus.sent()) {
      if ((f.frame.can_id & CAN_SFF_MASK) == loop->settings().frames.valve.spool.id) {
        valve = f.frame;
        ++valve_frames;
      }
    }
    CycleRecord rec{};
    int n = 0;
    while (const CycleRecord* r = telemetry.cycles.front()) {
      rec = *r;
      ++n;
      telemetry.cycles.pop();
    }
    EXPECT_EQ(n, 1) << "one record per cycle";
    while (const EventRecord* e = telemetry.events.front()) {
      events.push_back(*e);
      telemetry.events.pop();
    }
    return rec;
  }
  bool valve_is_safe() const { return valve_frames == 1 && same_frame(valve, safe_frame); }
  can::ValveCommand valve_command() const { return can::decode_valve(valve, loop->settings().frames.valve); }

  std::vector<EventRecord> take_events(EventCode code) {
    std::vector<EventRecord> out, rest;
    for (const EventRecord& e : events) (e.code == code ? out : rest).push_back(e);
    events.swap(rest);
    return out;
  }
  bool raised(Fault f) const { return loop->faults().is_raised(f); }

  control::Design design;
  can::FakeBus bus;
  Telemetry telemetry;
  ParamMailbox<TuningRequest> tunings;
  SpscQueue<OperatorCommand> commands;
  std::unique_ptr<ControlLoop> loop;
  can_frame safe_frame{};
  can_frame valve{};
  int valve_frames = 0;
  std::int64_t k = 0;  // the next cycle
  double y = 0.0;
  bool encoder = true;
  std::vector<EventRecord> events;
};

// ---- source config ------------------------------------------------------------------------------

TEST(ControlLoopReferenceTest, WithoutLimitsRIsTheConfigSchedule) {
  LoopSettings s = base_settings();
  // Steps at 0, 50 ms, 100 ms: samples 0, 50, 100 (t/h, a step on a sample instant lands on it).
  s.reference.steps = {{0.0, 0.2}, {0.05, 0.8}, {0.1, -0.3}};
  Rig rig(s);
  for (int i = 0; i < 200; ++i) {
    const std::int64_t k = rig.k;
    const CycleRecord rec = rig.cycle();
    if (k < kFirstControlled) {
      EXPECT_TRUE(rec.flags & kCycleSafe) << k;
      EXPECT_EQ(rec.r, rec.y) << "waiting for the encoder: r held at y, cycle " << k;
      continue;
    }
    ASSERT_TRUE(rec.flags & kCycleControlled) << k;
    const double expected = k < 50 ? 0.2 : k < 100 ? 0.8 : -0.3;
    EXPECT_EQ(rec.r, expected) << "cycle " << k;
  }
}

TEST(ControlLoopReferenceTest, RateLimitRampsByRateTimesPeriodAndLandsOnTheStepAtThePredictedCycle) {
  LoopSettings s = base_settings();
  constexpr double kRate = 2.0;  // /s: 0.002 per cycle
  s.reference.steps = {{0.0, 0.0}, {0.1, 0.8}, {0.7, 0.3}};
  s.reference.rate_limit_per_s = kRate;
  Rig rig(s);
  // Up: from 0 at cycle 99 to 0.8, 0.002 per cycle: r(100 + j) = 0.002 (j + 1), 0.8 at j = 399.
  // Down: from 0.8 at cycle 699 to 0.3: r(700 + j) = 0.8 - 0.002 (j + 1), 0.3 at j = 249.
  constexpr std::int64_t kUpLands = 100 + 399, kDownLands = 700 + 249;
  double prev = 0.0;
  for (int i = 0; i < 1100; ++i) {
    const std::int64_t k = rig.k;
    const CycleRecord rec = rig.cycle();
    if (k < kFirstControlled) continue;
    ASSERT_TRUE(rec.flags & kCycleControlled) << k;
    const double step = kRate * kH;
    double expected = 0.0;
    if (k < 100) expected = 0.0;
    else if (k < kUpLands) expected = step * static_cast<double>(k - 100 + 1);
    else if (k < 700) expected = 0.8;
    else if (k < kDownLands) expected = 0.8 - step * static_cast<double>(k - 700 + 1);
    else expected = 0.3;
    ASSERT_NEAR(rec.r, expected, 1e-9) << "cycle " << k;
    if (k > kFirstControlled) {
      EXPECT_LE(std::abs(rec.r - prev), step + 1e-9) << "cycle " << k;
    }
    // Never beyond the target, in either direction.
    EXPECT_LE(rec.r, 0.8) << k;
    if (k >= 700) {
      EXPECT_GE(rec.r, 0.3) << k;
    }
    if (k == kUpLands - 1) {
      EXPECT_LT(rec.r, 0.8 - step / 2) << "not there one cycle early";
    }
    if (k == kDownLands - 1) {
      EXPECT_GT(rec.r, 0.3 + step / 2) << "not there one cycle early";
    }
    prev = rec.r;
  }
}

TEST(ControlLoopReferenceTest, AccelerationLimitReachesTheRateAfterRateOverAccelSeconds) {
  LoopSettings s = base_settings();
  constexpr double kRate = 1.0, kAccel = 10.0;  // R/A = 0.1 s = 100 cycles; A h = 0.01 /s per cycle
  s.reference.steps = {{0.0, 0.0}, {0.1, 1.0}};
  s.reference.rate_limit_per_s = kRate;
  s.reference.accel_limit_per_s2 = kAccel;
  Rig rig(s);
  for (int i = 0; i < 100; ++i) rig.cycle();  // r* = 0 = y: r stays 0
  double prev_r = 0.0, prev_v = 0.0;
  std::int64_t landed = -1;
  for (int j = 1; j <= 1300; ++j) {  // j: samples since the step (cycle 99 + j)
    const CycleRecord rec = rig.cycle();
    const double v = (rec.r - prev_r) / kH;
    if (j <= 100) {
      // Speed rises by A h per sample: v_j = j A h, R at j = R / (A h) = 100, i.e. after R/A s.
      ASSERT_NEAR(v, j * kAccel * kH, 1e-9) << "sample " << j;
    }
    EXPECT_LE(v, kRate + 1e-9) << "sample " << j;
    EXPECT_GE(v, -1e-9) << "a ramp up never goes back, sample " << j;
    EXPECT_LE(std::abs(v - prev_v), kAccel * kH + 1e-9) << "sample " << j;
    EXPECT_LE(rec.r, 1.0) << "no overshoot, sample " << j;
    if (landed < 0 && rec.r == 1.0) landed = j;
    prev_r = rec.r;
    prev_v = v;
  }
  // The continuous time-optimal trapezoid takes V/R + R/A = 1.1 s = 1100 samples; the sampled one
  // lands within two samples of it (it applies each speed for a whole sample).
  ASSERT_GT(landed, 0);
  EXPECT_NEAR(static_cast<double>(landed), 1100.0, 2.0);
}

TEST(ControlLoopReferenceTest, ControlStartsAndResumesFromTheMeasuredSpeed) {
  LoopSettings s = base_settings();
  constexpr double kRate = 2.0;
  s.reference.steps = {{0.0, 0.8}};
  s.reference.rate_limit_per_s = kRate;
  Rig rig(s);
  rig.y = 0.3;  // the axis moves already when pdrd starts
  for (std::int64_t k = 0; k < kFirstControlled; ++k) {
    const CycleRecord rec = rig.cycle();
    EXPECT_TRUE(rec.flags & kCycleSafe);
    EXPECT_NEAR(rec.r, 0.3, 1e-9) << "held at y while waiting for the encoder";
  }
  // The first controlling cycle starts the ramp from y0, not from 0 and not at the target: one ramp
  // sample above y0.
  CycleRecord rec = rig.cycle();
  ASSERT_TRUE(rec.flags & kCycleControlled);
  EXPECT_NEAR(rec.r, 0.3 + kRate * kH, 1e-9);
  EXPECT_NEAR(rec.r - rec.y, kRate * kH, 1e-9) << "r - y is one ramp sample, no step";
  for (int j = 1; j < 250; ++j) {
    rec = rig.cycle();
    ASSERT_NEAR(rec.r, 0.3 + kRate * kH * (j + 1), 1e-9) << j;
  }
  EXPECT_NEAR(rec.r, 0.8, 1e-9);  // (0.8 - 0.3) / 0.002 = 250 samples
  for (int j = 0; j < 50; ++j) rec = rig.cycle();
  EXPECT_EQ(rec.r, 0.8);

  // The encoder falls silent: EncoderStale, safe. It comes back reporting 0.5: during recovery r is
  // held at the new y, and the ramp to 0.8 restarts from 0.5, not from the 0.8 it had reached.
  rig.encoder = false;
  for (int j = 0; j < 60; ++j) rec = rig.cycle();
  ASSERT_TRUE(rig.raised(Fault::EncoderStale));
  EXPECT_TRUE(rec.flags & kCycleSafe);
  EXPECT_TRUE(rig.valve_is_safe());
  rig.encoder = true;
  rig.y = 0.5;
  int safe_cycles = 0;
  for (;;) {
    rec = rig.cycle();
    if (!(rec.flags & kCycleSafe)) break;
    ++safe_cycles;
    EXPECT_NEAR(rec.r, 0.5, 1e-9) << "held at the measured y";
    ASSERT_LT(safe_cycles, 10);
  }
  EXPECT_EQ(safe_cycles, kRecovery - 1) << "the 3rd fresh frame ends the safe state";
  EXPECT_NEAR(rec.r, 0.5 + kRate * kH, 1e-9) << "bumpless resume from y";
}

// ---- source can ---------------------------------------------------------------------------------

TEST(ControlLoopReferenceTest, PlcSetpointIsFollowedRejectedByReasonAndGoesStaleOnSilence) {
  Rig rig(can_settings());
  rig.y = 0.1;
  const LoopStats& st = rig.loop->stats();
  // A: no set-point frame yet: r* holds the measured speed, and the PLC cannot be "silent" yet
  // (100 ms of it, twice the timeout).
  for (int i = 0; i < 100; ++i) {
    const std::int64_t k = rig.k;
    const CycleRecord rec = rig.cycle();
    if (k >= kFirstControlled) {
      ASSERT_TRUE(rec.flags & kCycleControlled) << k;
      EXPECT_EQ(rec.r, rec.y) << k;
    }
  }
  EXPECT_FALSE(rig.raised(Fault::SetpointStale));
  EXPECT_EQ(st.setpoint_stale_events, 0u);

  // B: the PLC sends 0.5 every cycle from cycle 100: r ramps from y = 0.1 at 1e-3 per cycle,
  // r(100 + j) = 0.1 + 0.001 (j + 1), 0.5 at j = 399.
  for (int j = 0; j < 450; ++j) {
    rig.push_setpoint(0.5);
    const CycleRecord rec = rig.cycle();
    const double expected = j < 399 ? 0.1 + 1e-3 * (j + 1) : 0.5;
    ASSERT_NEAR(rec.r, expected, 1e-9) << j;
    ASSERT_LE(rec.r, 0.5) << j;
  }
  EXPECT_EQ(st.setpoint_frames, 450u);
  EXPECT_EQ(st.setpoint_rejected, 0u);
  const std::int64_t last_valid_read = rig.k - 1;  // 549: that frame went on the bus after cycle 548

  // C: two bad frames in cycle 550: 3.0 is inside the codec's ±100 but outside reference [-2, 2];
  // the other's DLC 2 does not cover the int32.
  ASSERT_TRUE(rig.bus.push_frame(Rig::plc_frame(3.0, true, *rig.loop->settings().frames.setpoint)));
  can_frame short_frame = Rig::plc_frame(0.5, true, *rig.loop->settings().frames.setpoint);
  short_frame.len = 2;
  ASSERT_TRUE(rig.bus.push_frame(short_frame));
  CycleRecord rec = rig.cycle();
  EXPECT_EQ(rec.r, 0.5) << "r* unchanged by rejected frames";
  EXPECT_EQ(st.setpoint_rejected, 2u);
  EXPECT_EQ(st.setpoint_rejected_by_status[static_cast<std::size_t>(can::CodecStatus::OutOfRange)], 1u);
  EXPECT_EQ(st.setpoint_rejected_by_status[static_cast<std::size_t>(can::CodecStatus::DlcTooShort)], 1u);
  EXPECT_EQ(st.setpoint_frames, 450u);
  EXPECT_TRUE(rig.raised(Fault::SetpointRejected));
  EXPECT_TRUE(rec.faults & fault_bit(Fault::SetpointRejected));
  const auto rejected = rig.take_events(EventCode::SetpointRejected);
  ASSERT_EQ(rejected.size(), 2u);
  EXPECT_EQ(rejected[0].a, static_cast<std::uint32_t>(can::CodecStatus::OutOfRange));
  EXPECT_EQ(rejected[1].a, static_cast<std::uint32_t>(can::CodecStatus::DlcTooShort));
  EXPECT_EQ(rejected[0].b, kSetpointId);
  EXPECT_EQ(rig.loop->stats().encoder_rejected, 0u) << "counted as set-point frames, not the encoder's";

  // D: silence. The last valid frame went on the bus at t_a = 548 ms; the loop must act within the
  // timeout of it, so SetpointStale latches in the cycle at t_a + 50 ms = cycle 598 (the rejected
  // frames of cycle 550 do not count as fresh), not earlier.
  const std::int64_t arrival_ns = (last_valid_read - 1) * kPeriodNs;
  const std::int64_t stale_cycle = (arrival_ns + 50'000'000) / kPeriodNs;
  ASSERT_EQ(stale_cycle, 598);
  while (rig.k < stale_cycle) {
    rec = rig.cycle();
    ASSERT_FALSE(rig.raised(Fault::SetpointStale)) << "cycle " << rig.k - 1;
  }
  rec = rig.cycle();
  EXPECT_TRUE(rig.raised(Fault::SetpointStale)) << "cycle " << stale_cycle;
  EXPECT_TRUE(rec.faults & fault_bit(Fault::SetpointStale));
  EXPECT_EQ(st.setpoint_stale_events, 1u);
  EXPECT_TRUE(rec.flags & kCycleControlled) << "a diagnostic for the valve: control goes on";
  std::size_t stale_raised = 0;
  for (const EventRecord& e : rig.take_events(EventCode::FaultRaised))
    if (e.a == static_cast<std::uint32_t>(Fault::SetpointStale)) {
      ++stale_raised;
      EXPECT_EQ(e.cycle, static_cast<std::uint64_t>(stale_cycle));
    }
  EXPECT_EQ(stale_raised, 1u);
  // Hold: r keeps the last r*.
  while (rig.k < 700) {
    rec = rig.cycle();
    ASSERT_EQ(rec.r, 0.5) << rig.k - 1;
  }

  // E: frames while latched are counted as ignored and do not move r*.
  for (int j = 0; j < 10; ++j) {
    rig.push_setpoint(-1.0);
    rec = rig.cycle();
    ASSERT_EQ(rec.r, 0.5);
  }
  EXPECT_EQ(st.setpoint_ignored, 10u);
  EXPECT_EQ(st.setpoint_frames, 460u);

  // F: reset-faults while the PLC is silent (90 ms since its last frame): SetpointStale stays.
  while (rig.k < 800) rec = rig.cycle();
  rig.take_events(EventCode::CommandApplied);
  rig.command(Kind::ResetFaults, 5);
  rec = rig.cycle();
  EXPECT_TRUE(rig.raised(Fault::SetpointStale));
  auto applied = rig.take_events(EventCode::CommandApplied);
  ASSERT_EQ(applied.size(), 1u);
  EXPECT_EQ(applied[0].a, static_cast<std::uint32_t>(Kind::ResetFaults));
  EXPECT_EQ(applied[0].b, 5u);
  EXPECT_EQ(static_cast<std::uint32_t>(applied[0].x) & fault_bit(Fault::SetpointStale), 0u);
  EXPECT_EQ(rec.r, 0.5);

  // G: the PLC is back (-1.0): two fresh frames, still ignored; then reset-faults clears the fault
  // and the frame of that cycle is followed: r ramps down from 0.5 at 1e-3 per cycle, -1.0 at j = 1499.
  for (int j = 0; j < 2; ++j) {
    rig.push_setpoint(-1.0);
    rec = rig.cycle();
    EXPECT_EQ(rec.r, 0.5);
  }
  EXPECT_EQ(st.setpoint_ignored, 12u);
  rig.take_events(EventCode::FaultCleared);
  rig.command(Kind::ResetFaults, 6);
  for (int j = 0; j < 1600; ++j) {
    rig.push_setpoint(-1.0);
    rec = rig.cycle();
    if (j == 0) {
      EXPECT_FALSE(rig.raised(Fault::SetpointStale));
      applied = rig.take_events(EventCode::CommandApplied);
      ASSERT_EQ(applied.size(), 1u);
      EXPECT_EQ(applied[0].b, 6u);
      EXPECT_NE(static_cast<std::uint32_t>(applied[0].x) & fault_bit(Fault::SetpointStale), 0u);
      std::size_t cleared = 0;
      for (const EventRecord& e : rig.take_events(EventCode::FaultCleared))
        cleared += e.a == static_cast<std::uint32_t>(Fault::SetpointStale);
      EXPECT_EQ(cleared, 1u);
    }
    const double expected = j < 1499 ? 0.5 - 1e-3 * (j + 1) : -1.0;
    ASSERT_NEAR(rec.r, expected, 1e-9) << j;
    ASSERT_GE(rec.r, -1.0) << j;
  }
  EXPECT_EQ(st.setpoint_ignored, 12u);
  EXPECT_EQ(st.setpoint_stale_events, 1u);
  EXPECT_FALSE(rig.raised(Fault::SetpointStale));
}

TEST(ControlLoopReferenceTest, PlcSilenceWithRampGoesToTheTimeoutValueAtTheRateLimit) {
  LoopSettings s = can_settings();
  s.reference.timeout = 30ms;
  s.reference.on_timeout = StaleAction::Ramp;
  s.reference.timeout_value = -0.5;
  Rig rig(s);
  for (int i = 0; i < 10; ++i) rig.cycle();
  CycleRecord rec{};
  for (int j = 0; j < 500; ++j) {  // cycles 10..509: 0.4 reached at cycle 10 + 399
    rig.push_setpoint(0.4);
    rec = rig.cycle();
  }
  ASSERT_EQ(rec.r, 0.4);
  // The last frame went on the bus after cycle 508: stale at 508 ms + 30 ms, cycle 538.
  const std::int64_t stale_cycle = 508 + 30;
  while (rig.k < stale_cycle) {
    rec = rig.cycle();
    ASSERT_FALSE(rig.raised(Fault::SetpointStale)) << rig.k - 1;
    ASSERT_EQ(rec.r, 0.4);
  }
  // From the stale cycle on, r ramps at 1e-3 per cycle to -0.5: r(538 + j) = 0.4 - 0.001 (j + 1),
  // -0.5 at j = 899. Frames during the latch (cycles 600..609, 0.9) are ignored.
  for (int j = 0; j < 1000; ++j) {
    if (rig.k >= 600 && rig.k < 610) rig.push_setpoint(0.9);
    rec = rig.cycle();
    if (j == 0) {
      EXPECT_TRUE(rig.raised(Fault::SetpointStale));
    }
    const double expected = j < 899 ? 0.4 - 1e-3 * (j + 1) : -0.5;
    ASSERT_NEAR(rec.r, expected, 1e-9) << j;
    ASSERT_GE(rec.r, -0.5) << j;
  }
  EXPECT_EQ(rig.loop->stats().setpoint_ignored, 10u);
  EXPECT_EQ(rig.loop->stats().setpoint_stale_events, 1u);
}

TEST(ControlLoopReferenceTest, PlcEnableBitClearGivesTheSafeFrameAndSetResumesFromY) {
  Rig rig(can_settings(/*with_command=*/true));
  rig.y = 0.2;
  const LoopStats& st = rig.loop->stats();
  // With a command word the axis waits for the PLC's enable: disabled until its first frame.
  CycleRecord rec{};
  for (int i = 0; i < 10; ++i) {
    rec = rig.cycle();
    EXPECT_TRUE(rec.flags & kCycleDisabled) << i;
    EXPECT_TRUE(rig.valve_is_safe()) << i;
  }
  EXPECT_EQ(st.disabled_cycles, 10u - kFirstControlled);
  // Enabled with r* = 0.5 from cycle 10: the ramp starts from y.
  for (int j = 0; j < 100; ++j) {
    rig.push_setpoint(0.5, true);
    rec = rig.cycle();
    ASSERT_TRUE(rec.flags & kCycleControlled) << j;
    ASSERT_FALSE(rec.flags & kCycleDisabled) << j;
    ASSERT_NEAR(rec.r, 0.2 + 1e-3 * (j + 1), 1e-9) << j;
    const can::ValveCommand v = rig.valve_command();
    ASSERT_EQ(v.status, can::CodecStatus::Ok);
    ASSERT_EQ(v.control_word, 0x000F);
  }
  ASSERT_NEAR(rec.r, 0.3, 1e-9);
  // The PLC clears the enable bit (cycle 110): the safe frame goes out in that very cycle.
  const std::uint64_t disabled_before = st.disabled_cycles, safe_before = st.safe_cycles;
  for (int j = 0; j < 10; ++j) {
    if (j == 5) rig.y = 0.35;  // the axis drifts while disabled
    rig.push_setpoint(0.5, false);
    rec = rig.cycle();
    EXPECT_TRUE(rig.loop->disabled()) << j;
    EXPECT_TRUE(rec.flags & kCycleDisabled) << j;
    EXPECT_FALSE(rec.flags & kCycleControlled) << j;
    EXPECT_FALSE(rec.flags & kCycleSafe) << "disabled is not a fault, cycle " << j;
    ASSERT_TRUE(rig.valve_is_safe()) << j;
    const can::ValveCommand v = rig.valve_command();
    EXPECT_EQ(v.spool_percent, kSafeSpool);
    EXPECT_EQ(v.control_word, 0x0000);
    EXPECT_NEAR(rec.u, kSafeSpool / 100.0 * 10.0, 1e-12);
    EXPECT_NEAR(rec.r, rig.y, 1e-9) << "r held at the measured y, cycle " << j;
  }
  EXPECT_EQ(st.disabled_cycles - disabled_before, 10u);
  EXPECT_EQ(st.safe_cycles, safe_before) << "disabled cycles are not counted as safe-state cycles";
  // Enabled again: control resumes from y = 0.35 (not from the 0.3 reached before).
  rig.push_setpoint(0.5, true);
  rec = rig.cycle();
  EXPECT_TRUE(rec.flags & kCycleControlled);
  EXPECT_FALSE(rec.flags & kCycleDisabled);
  EXPECT_NEAR(rec.r, 0.35 + 1e-3, 1e-9);
  EXPECT_EQ(rig.valve_command().control_word, 0x000F);

  // The PLC falls silent: SetpointStale. Its frames are now ignored, but a clear enable bit is
  // obeyed at once; a set one waits, as the values do, for a reset-faults with fresh frames.
  for (int j = 0; j < 60; ++j) rec = rig.cycle();
  ASSERT_TRUE(rig.raised(Fault::SetpointStale));
  ASSERT_TRUE(rec.flags & kCycleControlled);
  rig.push_setpoint(0.5, false);
  rec = rig.cycle();
  EXPECT_TRUE(rec.flags & kCycleDisabled);
  EXPECT_TRUE(rig.valve_is_safe());
  EXPECT_EQ(st.setpoint_ignored, 1u);
  for (int j = 0; j < 3; ++j) {
    rig.push_setpoint(0.5, true);
    rec = rig.cycle();
    EXPECT_TRUE(rec.flags & kCycleDisabled) << "latched: the enable waits for reset-faults, cycle " << j;
    EXPECT_TRUE(rig.valve_is_safe()) << j;
  }
  EXPECT_EQ(st.setpoint_ignored, 4u);
  rig.command(Kind::ResetFaults, 9);
  rig.push_setpoint(0.5, true);
  rec = rig.cycle();
  EXPECT_FALSE(rig.raised(Fault::SetpointStale));
  EXPECT_TRUE(rec.flags & kCycleControlled);
  EXPECT_NEAR(rec.r, 0.35 + 1e-3, 1e-9) << "resumes from y again";
}

// ---- operator commands --------------------------------------------------------------------------

TEST(ControlLoopReferenceTest, SetReferenceIsAppliedForSourceSocketAndRefusedOutOfRange) {
  Rig rig(socket_settings());
  rig.y = 0.25;
  CycleRecord rec{};
  for (int i = 0; i < 10; ++i) rec = rig.cycle();
  EXPECT_EQ(rec.r, rec.y) << "before any set-reference r* holds y";
  rig.events.clear();
  rig.command(Kind::SetReference, 11, 0.6);
  rec = rig.cycle();  // cycle 10
  EXPECT_NEAR(rec.r, 0.25 + 1e-3, 1e-9);
  rig.command(Kind::SetReference, 12, 1.5);
  rig.command(Kind::SetReference, 13, kNaN);
  rig.command(Kind::SetReference, 14, -kInf);
  rig.command(Kind::SetReference, 15, -1.0);  // the bound itself is in range
  rig.command(Kind::SetReference, 16, 0.6);
  rec = rig.cycle();  // cycle 11: r* = 0.6 again after -1.0
  EXPECT_NEAR(rec.r, 0.25 + 2e-3, 1e-9);
  const auto applied = rig.take_events(EventCode::CommandApplied);
  const auto refused = rig.take_events(EventCode::CommandRefused);
  ASSERT_EQ(applied.size(), 3u);
  EXPECT_EQ(applied[0].a, static_cast<std::uint32_t>(Kind::SetReference));
  EXPECT_EQ(applied[0].b, 11u);
  EXPECT_EQ(applied[0].x, 0.6);
  EXPECT_EQ(applied[0].cycle, 10u);
  EXPECT_EQ(applied[1].b, 15u);
  EXPECT_EQ(applied[1].x, -1.0);
  EXPECT_EQ(applied[2].b, 16u);
  ASSERT_EQ(refused.size(), 3u);
  const std::uint32_t out_of_range =
      static_cast<std::uint32_t>(Kind::SetReference) | static_cast<std::uint32_t>(CommandRefusal::OutOfRange) << 8;
  for (const EventRecord& e : refused) EXPECT_EQ(e.a, out_of_range) << e.b;
  EXPECT_EQ(refused[0].b, 12u);
  EXPECT_EQ(refused[0].x, 1.5);
  EXPECT_EQ(refused[1].b, 13u);
  EXPECT_TRUE(std::isnan(refused[1].x));
  EXPECT_EQ(refused[2].b, 14u);
  EXPECT_EQ(refused[2].x, -kInf);
  EXPECT_EQ(rig.loop->stats().commands_applied, 3u);
  EXPECT_EQ(rig.loop->stats().commands_refused, 3u);
  // r reaches 0.6 at 1e-3 per cycle: (0.6 - 0.25) / 0.001 = 350 samples from cycle 10, at cycle 359.
  while (rig.k < 360) rec = rig.cycle();
  EXPECT_NEAR(rec.r, 0.6, 1e-9);
  rec = rig.cycle();
  EXPECT_EQ(rec.r, 0.6);
}

TEST(ControlLoopReferenceTest, SetReferenceIsRefusedWithWrongSourceForSourcesConfigAndCan) {
  for (const ReferenceSource source : {ReferenceSource::Config, ReferenceSource::Can}) {
    LoopSettings s = source == ReferenceSource::Can ? can_settings() : base_settings();
    Rig rig(s);
    for (int i = 0; i < 10; ++i) rig.cycle();
    const double r_before = rig.cycle().r;
    rig.command(Kind::SetReference, 1, 0.5);
    rig.command(Kind::SetReference, 2, kNaN);  // the source is checked first
    const CycleRecord rec = rig.cycle();
    EXPECT_EQ(rec.r, r_before) << to_string(source);
    const auto refused = rig.take_events(EventCode::CommandRefused);
    ASSERT_EQ(refused.size(), 2u) << to_string(source);
    const std::uint32_t wrong_source =
        static_cast<std::uint32_t>(Kind::SetReference) | static_cast<std::uint32_t>(CommandRefusal::WrongSource) << 8;
    EXPECT_EQ(refused[0].a, wrong_source);
    EXPECT_EQ(refused[0].b, 1u);
    EXPECT_EQ(refused[0].x, 0.5);
    EXPECT_EQ(refused[1].a, wrong_source);
    EXPECT_EQ(refused[1].b, 2u);
    EXPECT_TRUE(rig.take_events(EventCode::CommandApplied).empty());
    EXPECT_EQ(rig.loop->stats().commands_refused, 2u);
    EXPECT_EQ(rig.loop->stats().commands_applied, 0u);
  }
}

TEST(ControlLoopReferenceTest, DisableGivesTheSafeCommandAndEnableResumesFromY) {
  Rig rig(socket_settings());
  rig.y = 0.25;
  for (int i = 0; i < 10; ++i) rig.cycle();
  rig.command(Kind::SetReference, 11, 0.6);
  CycleRecord rec{};
  while (rig.k < 400) rec = rig.cycle();
  ASSERT_EQ(rec.r, 0.6);
  const LoopStats& st = rig.loop->stats();
  const std::uint64_t safe_before = st.safe_cycles;
  rig.events.clear();
  rig.command(Kind::Disable, 20);
  for (int j = 0; j < 50; ++j) {  // cycles 400..449
    if (j == 20) rig.y = 0.1;
    rec = rig.cycle();
    ASSERT_TRUE(rig.valve_is_safe()) << j;
    EXPECT_TRUE(rec.flags & kCycleDisabled) << j;
    EXPECT_FALSE(rec.flags & kCycleControlled) << j;
    EXPECT_NEAR(rec.r, rig.y, 1e-9) << j;
  }
  EXPECT_EQ(st.disabled_cycles, 50u);
  EXPECT_EQ(st.safe_cycles, safe_before);
  EXPECT_TRUE(rig.loop->disabled());
  rig.command(Kind::Enable, 21);
  rec = rig.cycle();
  EXPECT_TRUE(rec.flags & kCycleControlled);
  EXPECT_EQ(rig.valve_command().control_word, 0x000F);
  EXPECT_NEAR(rec.r, 0.1 + 1e-3, 1e-9) << "from y = 0.1 towards r* = 0.6, not from the 0.6 before";
  EXPECT_EQ(st.disabled_cycles, 50u);
  rig.command(Kind::ResetFaults, 22);
  rig.cycle();
  const auto applied = rig.take_events(EventCode::CommandApplied);
  ASSERT_EQ(applied.size(), 3u);
  EXPECT_EQ(applied[0].a, static_cast<std::uint32_t>(Kind::Disable));
  EXPECT_EQ(applied[0].b, 20u);
  EXPECT_EQ(applied[0].cycle, 400u);
  EXPECT_EQ(applied[1].a, static_cast<std::uint32_t>(Kind::Enable));
  EXPECT_EQ(applied[1].b, 21u);
  EXPECT_EQ(applied[1].cycle, 450u);
  EXPECT_EQ(applied[2].a, static_cast<std::uint32_t>(Kind::ResetFaults));
  EXPECT_EQ(applied[2].b, 22u);
  EXPECT_EQ(applied[2].x, 0.0) << "nothing to clear";
  EXPECT_EQ(st.commands_applied, 4u);
}

TEST(ControlLoopReferenceTest, StartEnabledFalseStartsDisabledUntilEnable) {
  LoopSettings s = base_settings();
  s.reference.rate_limit_per_s = 2.0;
  s.start_enabled = false;
  Rig rig(s);
  rig.y = 0.2;
  CycleRecord rec{};
  for (int i = 0; i < 50; ++i) {
    rec = rig.cycle();
    EXPECT_TRUE(rec.flags & kCycleDisabled) << i;
    EXPECT_FALSE(rec.flags & kCycleControlled) << i;
    EXPECT_TRUE(rig.valve_is_safe()) << i;
  }
  const LoopStats& st = rig.loop->stats();
  EXPECT_EQ(st.safe_cycles, static_cast<std::uint64_t>(kFirstControlled)) << "waiting for the encoder";
  EXPECT_EQ(st.disabled_cycles, 50u - kFirstControlled);
  rig.command(Kind::Enable, 1);
  rec = rig.cycle();
  EXPECT_TRUE(rec.flags & kCycleControlled);
  EXPECT_NEAR(rec.r, 0.2 + 2.0 * kH, 1e-9);
}

TEST(ControlLoopReferenceTest, CommandsBeyondThePerCycleBudgetWaitForTheNextCycles) {
  Rig rig(socket_settings());
  for (int i = 0; i < 10; ++i) rig.cycle();
  rig.events.clear();
  constexpr int kCommands = 2 * ControlLoop::kCommandsPerCycle + 4;
  for (int i = 0; i < kCommands; ++i)
    rig.command(i % 2 == 0 ? Kind::Disable : Kind::Enable, 100 + static_cast<std::uint64_t>(i));
  const std::uint64_t first = static_cast<std::uint64_t>(rig.k);
  for (int c = 0; c < 4; ++c) rig.cycle();
  const auto applied = rig.take_events(EventCode::CommandApplied);
  ASSERT_EQ(applied.size(), static_cast<std::size_t>(kCommands));
  for (int i = 0; i < kCommands; ++i) {
    EXPECT_EQ(applied[i].b, 100u + static_cast<std::uint32_t>(i)) << "in order";
    EXPECT_EQ(applied[i].cycle, first + static_cast<std::uint64_t>(i / ControlLoop::kCommandsPerCycle)) << i;
  }
  EXPECT_EQ(rig.commands.front(), nullptr);
  EXPECT_FALSE(rig.loop->disabled()) << "the last command was an enable";
}

// ---- no allocation ------------------------------------------------------------------------------

TEST(ControlLoopReferenceTest, CyclesDoNotAllocateOnTheReferenceAndCommandPaths) {
  std::size_t allocations = 0;
  auto counted_cycle = [&allocations](Rig& rig) {
    if (rig.encoder) rig.push_encoder(rig.y);
    rig.bus.clear_sent();
    {
      test::AllocationCounter count;
      rig.loop->run_cycle(std::chrono::nanoseconds(rig.k * kPeriodNs), 0ns);
      allocations += count.allocations() + count.deallocations();
    }
    ++rig.k;
    while (rig.telemetry.cycles.front()) rig.telemetry.cycles.pop();
    while (rig.telemetry.events.front()) rig.telemetry.events.pop();
  };
  {
    // Source can with an enable bit: valid frames, rejected frames, the enable bit cleared and set,
    // silence (stale, hold), frames ignored while latched, reset-faults early and late, commands.
    LoopSettings s = can_settings(true);
    Rig rig(s);
    const can::SetpointLayout& sp = *rig.loop->settings().frames.setpoint;
    can_frame out_of_range = Rig::plc_frame(3.0, true, sp), short_frame = Rig::plc_frame(0.5, true, sp);
    short_frame.len = 2;
    for (int i = 0; i < 1200; ++i) {
      const bool silent = i >= 600 && i < 700;
      if (!silent) rig.push_setpoint(0.3 + 1e-4 * (i % 50), !(i >= 300 && i < 320));
      if (i % 97 == 0) {
        ASSERT_TRUE(rig.bus.push_frame(out_of_range));
      }
      if (i % 101 == 0) {
        ASSERT_TRUE(rig.bus.push_frame(short_frame));
      }
      if (i == 680 || i == 750) rig.command(Kind::ResetFaults, static_cast<std::uint64_t>(i));
      if (i == 800) rig.command(Kind::SetReference, 1, 0.5);  // refused: WrongSource
      if (i == 900) rig.command(Kind::Disable, 2);
      if (i == 950) rig.command(Kind::Enable, 3);
      rig.y = 0.2 + 1e-4 * (i % 30);
      counted_cycle(rig);
    }
    const LoopStats& st = rig.loop->stats();
    EXPECT_EQ(st.setpoint_stale_events, 1u);
    EXPECT_GT(st.setpoint_ignored, 0u);
    EXPECT_GT(st.setpoint_rejected, 0u);
    EXPECT_GT(st.disabled_cycles, 0u);
    EXPECT_FALSE(rig.raised(Fault::SetpointStale)) << "cleared by the reset-faults at 750";
    EXPECT_EQ(st.commands_refused, 1u);
    EXPECT_EQ(st.commands_applied, 4u);
  }
  {
    // Source socket: set-reference applied and refused, encoder silence (safe) and recovery.
    Rig rig(socket_settings());
    for (int i = 0; i < 600; ++i) {
      if (i % 50 == 10) rig.command(Kind::SetReference, static_cast<std::uint64_t>(i), 0.01 * (i % 7));
      if (i % 50 == 20) rig.command(Kind::SetReference, static_cast<std::uint64_t>(i), kNaN);
      if (i == 100) {
        for (int c = 0; c < 12; ++c) rig.command(Kind::Enable, 1000 + static_cast<std::uint64_t>(c));
      }
      rig.encoder = !(i >= 300 && i < 400);
      counted_cycle(rig);
    }
    EXPECT_EQ(rig.loop->stats().stale_events, 1u);
    EXPECT_EQ(rig.loop->stats().recoveries, 1u);
    EXPECT_GT(rig.loop->stats().commands_refused, 0u);
  }
  EXPECT_EQ(allocations, 0u);
}

// ---- settings the loop refuses --------------------------------------------------------------------

void expect_refused(const LoopSettings& s, const std::string& needle) {
  can::FakeBus bus;
  Telemetry t(8, 8);
  ParamMailbox<TuningRequest> mb;
  const control::Design design = test::manipulator_design(control::ControllerKind::Astrom);
  try {
    ControlLoop loop(s, design, bus, t, mb);
    ADD_FAILURE() << "accepted; expected a refusal containing \"" << needle << "\"";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

void expect_accepted(const LoopSettings& s, const char* what) {
  can::FakeBus bus;
  Telemetry t(8, 8);
  ParamMailbox<TuningRequest> mb;
  const control::Design design = test::manipulator_design(control::ControllerKind::Astrom);
  try {
    ControlLoop loop(s, design, bus, t, mb);
  } catch (const std::exception& e) {
    ADD_FAILURE() << what << ": refused: " << e.what();
  }
}

TEST(ControlLoopReferenceTest, RefusesReferenceSettingsItCannotHonour) {
  {
    LoopSettings s = can_settings();
    s.frames.setpoint.reset();
    expect_refused(s, "needs frames.setpoint");
  }
  {
    LoopSettings s = base_settings();
    s.frames.setpoint = plc_layout(false);
    expect_refused(s, "frames.setpoint is given but reference source is config");
    s.reference.source = ReferenceSource::Socket;
    s.reference.steps = {{0.0, 0.0}};
    expect_refused(s, "reference source is socket");
  }
  {
    LoopSettings s = can_settings();
    s.reference.timeout = 1999us;
    expect_refused(s, "set-point timeout shorter than two periods");
    s.reference.timeout = 2ms;
    expect_accepted(s, "a timeout of two periods");
  }
  {
    LoopSettings s = base_settings();
    s.reference.min = -1.0;
    s.reference.max = 1.0;
    s.reference.steps = {{0.0, 0.5}, {1.0, 1.5}};
    expect_refused(s, "reference step value 1.5 outside [-1, 1]");
    s.reference.steps = {{0.0, -1.0}, {1.0, 1.0}};
    expect_accepted(s, "steps on the bounds");
  }
  {
    LoopSettings s = base_settings();
    s.reference.min = 1.0;
    s.reference.max = -1.0;
    expect_refused(s, "reference range [1, -1]");
  }
  {
    LoopSettings s = can_settings();
    s.reference.on_timeout = StaleAction::Ramp;
    s.reference.timeout_value = 3.0;
    expect_refused(s, "timeout_value 3 outside [-2, 2]");
  }
  {
    // Sources can and socket have no schedule: a range without 0 (the unused default step) is theirs
    // to choose.
    LoopSettings s = can_settings();
    s.reference.min = 0.5;
    s.reference.max = 1.5;
    expect_accepted(s, "source can with r* in [0.5, 1.5]");
    LoopSettings t = socket_settings();
    t.reference.min = -3.0;
    t.reference.max = -1.0;
    expect_accepted(t, "source socket with r* in [-3, -1]");
  }
}

}  // namespace
}  // namespace pdr::runtime
