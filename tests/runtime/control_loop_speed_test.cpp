// ControlLoop with an encoder that sends its position only (a CiA 406 TPDO of 0x6004): y is the
// position differentiated. Checked against a twin SpeedFromPosition fed the same positions (the
// wiring: the cycle's last position, once per cycle), against the FOPDT's physics (the step is
// tracked), and against the allocation counter; the first position, a glitch and a silence are
// handled as the header of control_loop.hpp says.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <numbers>

#include "can/encoder_codec.hpp"
#include "can/fake_bus.hpp"
#include "can/valve_codec.hpp"
#include "control/plant_model.hpp"
#include "control/speed_from_position.hpp"
#include "runtime/control_loop.hpp"
#include "support/alloc_counter.hpp"
#include "support/manipulator.hpp"

namespace pdr::runtime {
namespace {

using namespace std::chrono_literals;
constexpr double kTs = 1e-3;
constexpr std::uint32_t kResolution = 1u << 16;  // counts per turn

control::SpeedFromPosition::Params speed_params() {
  return {.resolution = kResolution, .range_counts = std::uint64_t{1} << 32, .filter_time_constant_s = 0.02,
          .max_speed_rad_s = 20.0, .max_gap_samples = 50, .ts_s = kTs};
}

LoopSettings settings() {
  LoopSettings s;
  s.period = 1ms;
  s.reference.steps = {{0.0, 0.8}};
  s.encoder_timeout = 50ms;
  s.recovery_cycles = 20;
  s.diagnostic_hold = 200ms;
  s.frames.encoder.velocity_in_frame = false;
  s.frames.encoder.dlc = 4;
  s.speed_from_position = speed_params();
  return s;
}

// The loop, its bus and an emulated plant whose shaft angle is the sum of its speed; each SYNC is
// answered with the position of the new angle, rounded to counts and wrapped to the int32 field.
struct Rig {
  explicit Rig(LoopSettings s = settings())
      : design(test::manipulator_design(control::ControllerKind::Proposed)),
        bus(can::FakeBus::Config{.rx_capacity = 512, .tx_capacity = 2048, .cycle_period = 1ms}),
        telemetry(1 << 16, 1 << 12),
        loop(std::make_unique<ControlLoop>(s, design, bus, telemetry, tunings)),
        plant(control::PlantModel::zoh(design.model.rational(), design.model.dead_time_s, kTs)) {}

  /// An overrun: the loop misses `n` grid points while the plant runs on.
  void skip(int n) {
    for (int i = 0; i < n; ++i) {
      plant.update(spool / 10.0);
      angle += plant.output() * kTs;
    }
    k += n;
  }
  void cycle(bool answer = true) {
    bus.clear_sent();
    {
      test::AllocationCounter count;
      loop->run_cycle(std::chrono::nanoseconds(k * 1'000'000), 0ns);
      allocations += count.allocations() + count.deallocations();
    }
    ++k;
    for (const auto& f : bus.sent()) {
      const can::ValveCommand v = can::decode_valve(f.frame, loop->settings().frames.valve);
      if (v.status == can::CodecStatus::Ok) spool = v.spool_percent;
    }
    plant.update(spool / 10.0);
    angle += plant.output() * kTs;
    if (answer) push_position(counts());
    while (telemetry.cycles.front()) telemetry.cycles.pop();
  }
  std::int64_t counts() const {
    const auto c = static_cast<std::int64_t>(std::llround(angle * kResolution / (2.0 * std::numbers::pi)));
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(c));  // the int32 field's wrap
  }
  void push_position(std::int64_t c) {
    can_frame f{};
    ASSERT_EQ(can::encode_encoder(c, 0.0, loop->settings().frames.encoder, f), can::CodecStatus::Ok);
    ASSERT_EQ(f.len, 4);
    ASSERT_TRUE(bus.push_frame(f));
  }

  control::Design design;
  can::FakeBus bus;
  Telemetry telemetry;
  ParamMailbox<TuningRequest> tunings;
  std::unique_ptr<ControlLoop> loop;
  control::PlantModel plant;
  std::int64_t k = 0;
  double spool = 0.0;
  double angle = 1e5;  // far from 0: the counter wraps (2^31 counts = 2^15 turns) only in a long run
  std::size_t allocations = 0;
};

TEST(ControlLoopSpeedTest, YIsThePositionDifferentiatedAndTheStepIsTracked) {
  Rig rig;
  control::SpeedFromPosition twin(speed_params());
  double y_twin = 0.0;
  double err_sum = 0.0;
  int err_n = 0;
  for (int i = 0; i < 20000; ++i) {
    const std::int64_t c = rig.counts();  // the position the loop reads in this cycle (0 in the first: none)
    rig.cycle();
    if (i > 0) {
      const auto r = twin.step(c, static_cast<std::uint64_t>(i));
      if (r.status == control::SpeedFromPosition::Status::Speed) y_twin = r.speed_rad_s;
    }
    ASSERT_EQ(rig.loop->measured(), y_twin) << "cycle " << i;
    if (i >= 15000) {
      err_sum += 0.8 - rig.plant.output();
      ++err_n;
    }
  }
  // The step to 0.8 rad/s is tracked (the controller's integral action) through the filter's lag.
  EXPECT_NEAR(err_sum / err_n, 0.0, 5e-3);
  EXPECT_EQ(rig.loop->stats().encoder_rejected, 0u);
  EXPECT_EQ(rig.allocations, 0u);
}

TEST(ControlLoopSpeedTest, TheWarmUpDelaysTheEncoderOnlineByTheFiltersTimeConstant) {
  Rig rig;
  const int recovery = rig.loop->settings().recovery_cycles;
  const int w = 20;  // T_f / Ts
  // Cycle 0 reads nothing; cycle 1 the first position, which starts the warm-up; cycle 1 + w the
  // first speed; recovery fresh speeds later the encoder is online.
  for (int i = 0; i < w + recovery; ++i) rig.cycle();
  EXPECT_EQ(rig.loop->stats().encoder_frames, static_cast<std::uint64_t>(w + recovery - 1));
  EXPECT_TRUE(rig.loop->in_safe_state());  // waiting for the encoder
  rig.cycle();
  EXPECT_FALSE(rig.loop->in_safe_state());
}

TEST(ControlLoopSpeedTest, AnOverrunsSkippedCyclesAreInTheInterval) {
  // The loop misses 5 grid points (an overrun): the SYNCs around it are 6 periods apart, and the
  // position difference over them is a speed over 6 periods, not 1 (which would read 4.8 rad/s).
  Rig rig;
  for (int i = 0; i < 8000; ++i) rig.cycle();
  ASSERT_NEAR(rig.plant.output(), 0.8, 0.01);
  rig.skip(5);
  double worst = 0.0;
  for (int i = 0; i < 50; ++i) {
    rig.cycle();
    worst = std::max(worst, std::abs(rig.loop->measured() - rig.plant.output()));
  }
  EXPECT_LT(worst, 0.02);
  EXPECT_EQ(rig.loop->stats().encoder_rejected, 0u);
}

TEST(ControlLoopSpeedTest, AGlitchedPositionIsRejectedTwiceAndControlGoesOn) {
  Rig rig;
  for (int i = 0; i < 3000; ++i) rig.cycle();
  const std::uint64_t safe_before = rig.loop->stats().safe_cycles;
  // One frame 10^6 counts off (96 turns in a millisecond): refused, and the good one after it too.
  rig.bus.clear_sent();
  rig.push_position(rig.counts() + 1'000'000);
  rig.cycle(false);
  rig.cycle();
  rig.cycle();
  for (int i = 0; i < 100; ++i) rig.cycle();
  const LoopStats& s = rig.loop->stats();
  EXPECT_EQ(s.encoder_rejected, 2u);
  EXPECT_EQ(s.rejected_by_status[static_cast<std::size_t>(can::CodecStatus::OutOfRange)], 2u);
  std::size_t implausible = 0;
  while (const EventRecord* e = rig.telemetry.events.front()) {
    if (e->code == EventCode::SpeedImplausible) {
      ++implausible;
      EXPECT_GT(std::abs(e->x), 20.0);  // the refused speed, beyond max_speed_rad_s
    }
    rig.telemetry.events.pop();
  }
  EXPECT_EQ(implausible, 2u);
  EXPECT_EQ(s.safe_cycles, safe_before);  // two cycles without a fresh speed are not a staleness
  EXPECT_NEAR(rig.loop->measured(), rig.plant.output(), 0.05);
  EXPECT_EQ(rig.allocations, 0u);
}

TEST(ControlLoopSpeedTest, AfterASilenceTheDifferenceStartsAgainWithoutASpike) {
  Rig rig;
  for (int i = 0; i < 5000; ++i) rig.cycle();
  // 200 ms without frames: stale (safe), and the shaft turned meanwhile. The first position after
  // the gap is a new start: no speed averaged over the silence.
  for (int i = 0; i < 200; ++i) rig.cycle(false);
  EXPECT_EQ(rig.loop->stats().stale_events, 1u);
  double max_dev = 0.0;
  for (int i = 0; i < 3000; ++i) {
    rig.cycle();
    if (rig.loop->stats().recoveries == 1) max_dev = std::max(max_dev, std::abs(rig.loop->measured() - rig.plant.output()));
  }
  EXPECT_EQ(rig.loop->stats().recoveries, 1u);
  EXPECT_LT(max_dev, 0.05);
  EXPECT_EQ(rig.allocations, 0u);
}

TEST(ControlLoopSpeedTest, RefusesASpeedTwiceOrNone) {
  can::FakeBus bus;
  Telemetry t(8, 8);
  ParamMailbox<TuningRequest> mb;
  const auto design = test::manipulator_design(control::ControllerKind::Astrom);
  const auto refused = [&](const LoopSettings& s, const char* what) {
    try {
      ControlLoop loop(s, design, bus, t, mb);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  LoopSettings s = settings();
  s.frames.encoder.velocity_in_frame = true;
  s.frames.encoder.dlc = 8;
  refused(s, "one speed only");
  s = settings();
  s.speed_from_position.reset();
  refused(s, "needs speed from position");
  s = settings();
  s.speed_from_position->ts_s = 2e-3;
  refused(s, "differs from the loop period");
  s = settings();
  s.speed_from_position->resolution = 0;
  refused(s, "resolution");
}

}  // namespace
}  // namespace pdr::runtime
