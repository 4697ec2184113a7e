// pdrd's CANopen master (ControlLoop + CanopenMaster) against pdr-plant's CANopen slaves
// (PlantEmulator with canopen.enabled), in one process over two FakeBuses wired to each other,
// plant time locked to pdrd's SYNC: cold boot to control and to the reference, a valve power
// cycle mid-run (safe, booted again, control resumed), and pdrd falling silent (the valve's own
// fault reaction through its consumer of pdrd's heartbeat).
#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>

#include "app/canopen_master.hpp"
#include "app/supervisor_rig.hpp"
#include "can/fake_bus.hpp"
#include "config/daemon_config.hpp"
#include "config/plant_config.hpp"
#include "plant_emulator/plant_emulator.hpp"
#include "runtime/control_loop.hpp"

namespace pdr::app {
namespace {

using namespace std::chrono_literals;

const std::string kPlant = R"(sample_rate_hz: 1000
timing: sync
sync_period_us: 1000
plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}
valve: {full_scale_units: 10, fail_safe_percent: 0}
encoder: {counts_per_rev: 4096}
bus: {transport: udp, udp: {local: "127.0.0.1:1", peer: "127.0.0.1:2"}}
canopen: {encoder: {node_id: 0x10, speed: steps_per_s}, valve: {node_id: 0x20, fault_reaction: hold}}
)";

constexpr const char* kSpeedObject = "{resolution: 4096, speed: steps_per_s}";

struct Cell {
  /// `encoder`: pdrd's canopen.nodes.encoder.
  explicit Cell(const std::string& encoder = kSpeedObject)
      : pdrd(config::parse_daemon_config(
            test::daemon_yaml("astrom", "auto", 1000, "{value: 0.8, rate_limit_per_s: 0.5}") +
                "canopen:\n  nodes: {encoder: " + encoder + ", valve: {}}\n",
            "pdrd.yaml")),
        plant_cfg(config::parse_plant_config(kPlant, "plant.yaml")),
        loop_bus(can::FakeBus::Config{.rx_capacity = 1024, .tx_capacity = 1024, .cycle_period = 1ms}),
        plant_bus(can::FakeBus::Config{.rx_capacity = 1024, .tx_capacity = 1024, .cycle_period = 1ms}),
        telemetry(1 << 16, 1 << 12),
        loop(pdrd.loop, pdrd.controller, loop_bus, telemetry, tunings, &commands, &queues),
        master(pdrd, CanopenMaster::Io{tx, rx, commands}),
        plant(plant_cfg, plant_bus) {
    spdlog::set_level(spdlog::level::off);
  }

  /// One ms: pdrd's cycle (unless silent), its frames to the plant, the plant's poll (it advances on
  /// SYNC), its frames back; the master every 2 ms.
  void cycle(bool pdrd_runs = true) {
    loop_bus.clear_sent();
    if (pdrd_runs) loop.run_cycle(std::chrono::nanoseconds(k * 1'000'000), 0ns);
    for (const auto& s : loop_bus.sent()) ASSERT_TRUE(plant_bus.push_frame(s.frame));
    (void)plant.poll();
    if (!pdrd_runs) plant.advance();  // no SYNC: plant time runs on (as in its realtime timing)
    // What the plant sent since the last cycle (a power cycle's boot-up between cycles included).
    for (const auto& s : plant_bus.sent()) ASSERT_TRUE(loop_bus.push_frame(s.frame));
    plant_bus.clear_sent();
    while (const runtime::EventRecord* e = telemetry.events.front()) {
      if (e->code == runtime::EventCode::CanopenReady) ++ready_events;
      telemetry.events.pop();
    }
    while (const runtime::CycleRecord* r = telemetry.cycles.front()) {
      controlled = (r->flags & runtime::kCycleControlled) != 0;
      if (controlled && first_controlled < 0) first_controlled = k;
      telemetry.cycles.pop();
    }
    while (const runtime::LoopSnapshot* sn = telemetry.snapshots.front()) {  // as the supervisor does
      master.on_snapshot(*sn, std::chrono::milliseconds(k));
      telemetry.snapshots.pop();
    }
    if (k % 2 == 0) master.service(std::chrono::milliseconds(k));
    ++k;
  }
  void run(int ms, bool pdrd_runs = true) {
    for (int i = 0; i < ms; ++i) cycle(pdrd_runs);
  }

  config::DaemonConfig pdrd;
  config::PlantConfig plant_cfg;
  can::FakeBus loop_bus, plant_bus;
  runtime::Telemetry telemetry;
  runtime::ParamMailbox<runtime::TuningRequest> tunings;
  runtime::SpscQueue<runtime::OperatorCommand> commands{64};
  runtime::SpscQueue<can_frame> tx{1024};
  runtime::SpscQueue<runtime::ServiceFrame> rx{1024};
  runtime::CanopenQueues queues{tx, rx};
  runtime::ControlLoop loop;
  CanopenMaster master;
  plant_emulator::PlantEmulator plant;
  std::int64_t k = 0, first_controlled = -1;
  int ready_events = 0;
  bool controlled = false;
};

TEST(CanopenEmulatorTest, ColdBootRemapsTheEmulatorsDefaultsAndTheAxisReachesTheReference) {
  Cell c;
  c.run(15000);
  ASSERT_GE(c.first_controlled, 0) << c.master.status_json(15000ms).dump();
  std::printf("cold boot to control against pdr-plant's slaves: %lld ms\n", static_cast<long long>(c.first_controlled));
  EXPECT_LT(c.first_controlled, 2000);
  EXPECT_TRUE(c.controlled);
  EXPECT_NEAR(c.plant.y_rad_s(), 0.8, 0.02) << "after 15 s";
  // The emulator's objects as pdrd's boot left them (its defaults were position-only TPDO1, RPDO1
  // with the control word only, device mode 0).
  const auto& enc = c.plant.canopen_encoder().slave();
  EXPECT_EQ(enc.get(0x1A00, 0), 2U);
  EXPECT_EQ(enc.get(0x1A00, 2), 0x60300120U);
  const auto& valve = c.plant.canopen_valve().slave();
  EXPECT_EQ(valve.get(0x1600, 2), 0x63000110U);
  EXPECT_EQ(valve.get(0x6042, 0), 1U);
  EXPECT_EQ(c.plant.canopen_valve().status_nibble(), 0xF);
  EXPECT_EQ(enc.counters().sdo_aborts_sent + valve.counters().sdo_aborts_sent, 0U);
  EXPECT_EQ(valve.counters().rpdos_short + valve.counters().rpdos_long, 0U) << "pdrd's RPDO has the mapped length";
}

// An encoder configured without its speed object: pdrd maps the emulator's TPDO1 to 0x6004 alone,
// checks its total measuring range, and controls on the differentiated position.
TEST(CanopenEmulatorTest, WithSpeedPositionTheAxisIsControlledOnTheDifferentiatedPosition) {
  Cell c("{resolution: 4096, total_range: 16777216, speed: position, speed_filter_ms: 10}");
  c.run(15000);
  ASSERT_GE(c.first_controlled, 0) << c.master.status_json(15000ms).dump();
  EXPECT_TRUE(c.controlled);
  EXPECT_NEAR(c.plant.y_rad_s(), 0.8, 0.02) << "after 15 s";
  const auto& enc = c.plant.canopen_encoder().slave();
  EXPECT_EQ(enc.get(0x1A00, 0), 1U);
  EXPECT_EQ(enc.get(0x1A00, 1), 0x60040020U);
  EXPECT_EQ(enc.counters().sdo_aborts_sent, 0U);
  EXPECT_EQ(c.loop.stats().encoder_rejected, 0U);
  // A wrong total range: the boot stops at 0x6002 and the valve never leaves its safe state.
  Cell wrong("{resolution: 4096, total_range: 4096, speed: position, speed_filter_ms: 10, max_speed_rad_s: 20}");
  wrong.run(3000);
  EXPECT_LT(wrong.first_controlled, 0);
  EXPECT_NE(wrong.master.status_json(3000ms).dump().find("total measuring range"), std::string::npos)
      << wrong.master.status_json(3000ms).dump();
}

// The emulated CiA 406 encoder's position counts 0..0x6002-1 and wraps there, in both directions.
TEST(CanopenEmulatorTest, TheEmulatedEncodersPositionWrapsAtItsTotalMeasuringRange) {
  plant_emulator::EncoderNode node(0x10, 4096, plant_emulator::EncoderNode::SpeedUnit::StepsPerS);
  const std::uint32_t range = node.slave().get(0x6002, 0);
  EXPECT_EQ(range, 4096U * 4096U);
  node.update(std::int64_t{range} + 5, 0.0);
  EXPECT_EQ(node.slave().get(0x6004, 0), 5U);
  node.update(-5, 0.0);
  EXPECT_EQ(node.slave().get(0x6004, 0), range - 5);
  node.update(3 * std::int64_t{range} + 17, 0.0);
  EXPECT_EQ(node.slave().get(0x6004, 0), 17U);
}

TEST(CanopenEmulatorTest, AValvePowerCycleIsSafeAtOnceRebootedAndControlResumes) {
  Cell c;
  c.run(8000);
  ASSERT_TRUE(c.controlled);
  c.plant.power_cycle(/*valve=*/true);
  c.run(3);
  EXPECT_TRUE(c.loop.in_safe_state());
  EXPECT_TRUE(c.loop.faults().is_raised(runtime::Fault::NodeReset));
  c.run(7000);
  EXPECT_EQ(c.master.boots(runtime::CanopenNode::Valve), 2U);
  EXPECT_TRUE(c.controlled);
  EXPECT_FALSE(c.loop.faults().is_raised(runtime::Fault::NodeReset));
  EXPECT_NEAR(c.plant.y_rad_s(), 0.8, 0.03);
}

TEST(CanopenEmulatorTest, WhenPdrdFallsSilentTheValveTakesItsFaultReactionWithinItsConsumerTime) {
  Cell c;
  c.run(8000);
  ASSERT_TRUE(c.controlled);
  ASSERT_GT(std::abs(c.plant.last_sample().spool_percent), 0.5) << "the valve is moving the axis";
  int reacted_after = -1;
  for (int i = 0; i < 400; ++i) {
    c.cycle(/*pdrd_runs=*/false);
    if (c.plant.canopen_valve().status_nibble() == 0x3) {
      reacted_after = i + 1;
      break;
    }
  }
  ASSERT_GT(reacted_after, 0);
  // pdrd's last heartbeat came at most 50 ms before it fell silent; 150 ms consumer time.
  EXPECT_LE(reacted_after, 151);
  EXPECT_GE(reacted_after, 100);
  c.run(2, false);
  EXPECT_EQ(c.plant.last_sample().spool_percent, 0.0) << "FAULT_HOLD: the hold set-point (0)";
  EXPECT_EQ(c.plant.canopen_valve().slave().master_losses(), 1U);
}

}  // namespace
}  // namespace pdr::app
