// pdrd.yaml's canopen section (config/detail/canopen_section.hpp) and what it changes in the rest of
// the config: defaults, the derived speed scale and valve status frame, and an error for each way
// the section can be wrong, naming key, value, allowed range and line.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "config/daemon_config.hpp"

namespace pdr::config {
namespace {

const std::string kBase = R"(loop: {rate_hz: 500}
bus: {transport: socketcan, interface: vcan0}
model: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}
reference: {value: 0.8}
controller: {kind: proposed, lambda: 0.5, tau_s: 3.5136, output_limits: [-10, 10]}
)";

const std::string kCanopen = kBase + "canopen:\n  nodes: {encoder: {node_id: 0x10}, valve: {node_id: 0x20}}\n";

ConfigError error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    (void)parse_daemon_config(text, "t.yaml", overrides);
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "no ConfigError";
  return ConfigError("", "", "", "", "");
}

TEST(CanopenSectionTest, WithoutTheSectionPdrdStaysInRawMode) {
  const DaemonConfig c = parse_daemon_config(kBase, "t.yaml");
  EXPECT_FALSE(c.canopen.enabled);
  EXPECT_FALSE(c.loop.frames.valve_status.has_value());
  const DaemonConfig off = parse_daemon_config(kBase + "canopen: {enabled: false, nodes: {}}\n", "t.yaml");
  EXPECT_FALSE(off.canopen.enabled);
}

TEST(CanopenSectionTest, DefaultsAreThePredefinedConnectionSetAndCiA301Practice) {
  const DaemonConfig c = parse_daemon_config(kCanopen, "t.yaml");
  ASSERT_TRUE(c.canopen.enabled);
  EXPECT_EQ(c.canopen.node, 1);
  EXPECT_EQ(c.canopen.heartbeat_producer.count(), 50);
  EXPECT_EQ(c.canopen.encoder.profile, canopen::DeviceProfile::Cia406);
  EXPECT_EQ(c.canopen.valve.profile, canopen::DeviceProfile::Cia408);
  EXPECT_EQ(c.canopen.valve.rpdo_transmission, 255);
  EXPECT_EQ(c.canopen.valve.safe_state, canopen::ValveSafeState::Disabled);
  ASSERT_TRUE(c.loop.frames.valve_status.has_value()) << "a CiA 408 valve reports its status word";
  EXPECT_EQ(c.loop.frames.valve_status->spool.id, 0x1A0U);
}

TEST(CanopenSectionTest, TheEncoderSpeedUnitAndResolutionGiveTheVelocityScale) {
  const DaemonConfig per_s = parse_daemon_config(
      kBase + "canopen:\n  nodes: {encoder: {resolution: 4096, speed: steps_per_s}, valve: {}}\n", "t.yaml");
  EXPECT_DOUBLE_EQ(per_s.loop.frames.encoder.velocity.scale, 2 * std::numbers::pi / 4096);
  const DaemonConfig per_ms = parse_daemon_config(
      kBase + "frames: {encoder: {velocity: {length_bytes: 2, min: -20, max: 20}}}\n"
              "canopen:\n  nodes: {encoder: {resolution: 65536, speed: steps_per_ms}, valve: {}}\n",
      "t.yaml");
  EXPECT_DOUBLE_EQ(per_ms.loop.frames.encoder.velocity.scale, 2 * std::numbers::pi * 1000 / 65536);
  {
    const ConfigError e = error_of(kBase + "canopen:\n  nodes: {encoder: {speed: steps_per_s}, valve: {}}\n");
    EXPECT_EQ(e.key(), "canopen.nodes.encoder.resolution") << e.what();
  }
  {
    const ConfigError e = error_of(kBase + "frames: {encoder: {velocity: {scale: 1e-4}}}\n"
                                           "canopen:\n  nodes: {encoder: {resolution: 4096, speed: steps_per_s}, valve: {}}\n");
    EXPECT_EQ(e.key(), "frames.encoder.velocity.scale") << e.what();
    EXPECT_NE(std::string(e.what()).find("set twice"), std::string::npos) << e.what();
  }
}

TEST(CanopenSectionTest, SpeedPositionDifferentiatesAPositionOnlyFrame) {
  const DaemonConfig c = parse_daemon_config(
      kBase + "safety: {encoder_timeout_ms: 40}\n"
              "canopen:\n  nodes: {encoder: {resolution: 65536, total_range: 0x10000000, speed: position,\n"
              "                    speed_filter_ms: 8, max_speed_rad_s: 30}, valve: {}}\n",
      "t.yaml");
  EXPECT_FALSE(c.loop.frames.encoder.velocity_in_frame);
  EXPECT_EQ(c.loop.frames.encoder.dlc, 4);
  ASSERT_TRUE(c.loop.speed_from_position.has_value());
  const control::SpeedFromPosition::Params& p = *c.loop.speed_from_position;
  EXPECT_EQ(p.resolution, 65536u);
  EXPECT_EQ(p.range_counts, 0x10000000u);
  EXPECT_DOUBLE_EQ(p.filter_time_constant_s, 0.008);
  EXPECT_DOUBLE_EQ(p.max_speed_rad_s, 30.0);
  EXPECT_EQ(p.max_gap_samples, 19u);  // 40 ms at 500 Hz is 20 periods: a gap of 20 is a staleness
  EXPECT_EQ(p.field_bits, 32u);
  EXPECT_DOUBLE_EQ(p.ts_s, 2e-3);
  EXPECT_EQ(c.canopen.encoder.total_range, 0x10000000u);
  // What --check and the start's log say of it: the lag against the model's dead time.
  const auto note = speed_source_note(c);
  ASSERT_TRUE(note.has_value());
  EXPECT_FALSE(note->warning) << note->text;
  EXPECT_NE(note->text.find("lag 8.04"), std::string::npos) << note->text;  // T_f + Ts²/(12 T_f) = 8.042 ms
  EXPECT_NE(note->text.find("dead_time_s 834.2 ms"), std::string::npos) << note->text;
  const DaemonConfig slow = parse_daemon_config(
      kBase + "canopen:\n  nodes: {encoder: {resolution: 65536, total_range: 0x10000000, speed: position,\n"
              "                    speed_filter_ms: 100}, valve: {}}\n",
      "t.yaml");
  EXPECT_TRUE(speed_source_note(slow)->warning) << "100 ms of lag is 12 % of L = 834 ms";
  EXPECT_FALSE(speed_source_note(parse_daemon_config(kCanopen, "t.yaml")).has_value());
  // Without it the frame carries a velocity and y is that.
  const DaemonConfig v = parse_daemon_config(
      kBase + "canopen:\n  nodes: {encoder: {resolution: 4096, speed: steps_per_s}, valve: {}}\n", "t.yaml");
  EXPECT_TRUE(v.loop.frames.encoder.velocity_in_frame);
  EXPECT_FALSE(v.loop.speed_from_position.has_value());
}

TEST(CanopenSectionTest, SpeedPositionErrorsNameTheKey) {
  struct Case {
    std::string yaml, key, in_what;
  };
  const std::string enc = "canopen:\n  nodes: {valve: {}, encoder: {resolution: 4096, ";
  const std::vector<Case> cases = {
      {enc + "speed: position, speed_filter_ms: 8}}\n", "canopen.nodes.encoder.total_range", "0x6002"},
      {enc + "speed: position, total_range: 16777216}}\n", "canopen.nodes.encoder.speed_filter_ms", "dead_time_s"},
      {enc + "speed: position, total_range: 1, speed_filter_ms: 8}}\n", "canopen.nodes.encoder.total_range", "2"},
      {enc + "speed: steps_per_s, speed_filter_ms: 8}}\n", "canopen.nodes.encoder.speed_filter_ms", "speed: position"},
      {enc + "speed: steps_per_s, max_speed_rad_s: 8}}\n", "canopen.nodes.encoder.max_speed_rad_s", "speed: position"},
      {enc + "speed: velocity}}\n", "canopen.nodes.encoder.speed", "position"},
      {enc + "check_total_range: false}}\n", "canopen.nodes.encoder.check_total_range", "total_range"},
      // A single-turn encoder at 100 rad/s over the 25 samples of the 50 ms timeout: 3260 counts, more
      // than half a turn: a wrap would be ambiguous.
      {enc + "speed: position, total_range: 4096, speed_filter_ms: 8}}\n", "canopen.nodes.encoder",
       "wrap would be ambiguous"},
      {enc + "speed: position, total_range: 4096, speed_filter_ms: 8, max_speed_rad_s: 200}}\n",
       "canopen.nodes.encoder.max_speed_rad_s", "wrap would be ambiguous"},
      {"frames: {encoder: {velocity: {min: -5, max: 5}}}\n" + enc +
           "speed: position, total_range: 16777216, speed_filter_ms: 8}}\n",
       "frames.encoder.velocity", "no velocity"},
      {"frames: {encoder: {position: {length_bytes: 2}}}\n" + enc +
           "speed: position, total_range: 16777216, speed_filter_ms: 8, max_speed_rad_s: 10}}\n",
       "canopen.nodes.encoder.total_range", "65536"},
  };
  for (const Case& c : cases) {
    const ConfigError e = error_of(kBase + c.yaml);
    EXPECT_EQ(e.key(), c.key) << c.yaml << e.what();
    EXPECT_NE(std::string(e.what()).find(c.in_what), std::string::npos) << c.yaml << e.what();
  }
}

TEST(CanopenSectionTest, ErrorsNameTheKeyTheValueAndWhatIsAllowed) {
  struct Case {
    std::string yaml, key, in_allowed_or_problem;
  };
  const std::vector<Case> cases = {
      {"canopen:\n  nodes: {encoder: {node_id: 0}, valve: {}}\n", "canopen.nodes.encoder.node_id", "1"},
      {"canopen:\n  nodes: {encoder: {node_id: 0x20}, valve: {}}\n", "canopen.nodes.encoder.node_id", "distinct"},
      {"canopen:\n  nodes: {encoder: {node_id: 0x21}, valve: {node_id: 0x21}}\n", "canopen.nodes.valve.node_id", "distinct"},
      {"canopen:\n  node_id: 0x10\n  nodes: {encoder: {}, valve: {}}\n", "canopen.node_id", "other than 16"},
      {"canopen:\n  nodes: {encoder: {profile: cia408}, valve: {}}\n", "canopen.nodes.encoder.profile", "cia406 or raw"},
      {"canopen:\n  nodes: {encoder: {heartbeat_producer_ms: 200}, valve: {}}\n",
       "canopen.nodes.encoder.heartbeat_consumer_ms", "> heartbeat_producer_ms = 200"},
      {"canopen:\n  nodes: {encoder: {heartbeat_consumer_ms: 40}, valve: {}}\n",
       "canopen.nodes.encoder.heartbeat_consumer_ms", "> heartbeat_producer_ms = 50"},
      {"canopen:\n  nodes: {encoder: {heartbeat_consumer_ms: 1}, valve: {}}\n",
       "canopen.nodes.encoder.heartbeat_consumer_ms", "4"},  // two periods at 500 Hz
      {"canopen:\n  nodes: {encoder: {}, valve: {rpdo_transmission: 252}}\n", "canopen.nodes.valve.rpdo_transmission",
       "255"},
      {"canopen:\n  heartbeat_producer_ms: 200\n  nodes: {encoder: {}, valve: {}}\n",
       "canopen.nodes.valve.master_heartbeat_timeout_ms", "> canopen.heartbeat_producer_ms = 200"},
      {"canopen:\n  nodes: {encoder: {}, valve: {safe_state: off}}\n", "canopen.nodes.valve.safe_state", "hold"},
      {"canopen:\n  nodes: {encoder: {}, valve: {fault_reset: sometimes}}\n", "canopen.nodes.valve.fault_reset", "manual"},
      {"canopen:\n  nodes: {encoder: {}, valve: {fault_reset_delay_ms: 500}}\n",
       "canopen.nodes.valve.fault_reset_delay_ms", "fault_reset: auto"},
      {"canopen:\n  nodes: {encoder: {}, valve: {fault_reset: auto, fault_reset_max: 0}}\n",
       "canopen.nodes.valve.fault_reset_max", "1"},
      {"canopen:\n  nodes: {encoder: {sdo: [{index: 0x6000, sub_index: 0, value: 70000, size: 2}]}, valve: {}}\n",
       "canopen.nodes.encoder.sdo.0.value", "65535"},
      {"canopen:\n  nodes: {encoder: {sdo: [{index: 0x6000, sub_index: 0, value: 1, size: 3}]}, valve: {}}\n",
       "canopen.nodes.encoder.sdo.0.size", "1, 2 or 4"},
      {"canopen:\n  nodes: {encoder: {sdo: [{index: 0x6000, value: 1, size: 2}]}, valve: {}}\n",
       "canopen.nodes.encoder.sdo.0.sub_index", "0..255"},
      {"canopen:\n  nodes: {encoder: {nodeid: 3}, valve: {}}\n", "canopen.nodes.encoder.nodeid", "node_id"},
      {"canopen:\n  nodes: {encoder: {}, valve: {}, plc: {}}\n", "canopen.nodes.plc", "encoder"},
      {"valve: {control_word_enable: 0x7}\ncanopen:\n  nodes: {encoder: {}, valve: {}}\n", "valve.control_word_enable",
       "safe_state"},
      {"frames: {valve_status: {id: 0x1A0}}\n", "frames.valve_status", "canopen"},
      {"frames: {encoder: {id: 0x590}}\ncanopen:\n  nodes: {encoder: {}, valve: {}}\n", "frames.encoder.id",
       "SDO reply of node 16"},
      {"frames: {encoder: {velocity: {byte_order: big}}}\ncanopen:\n  nodes: {encoder: {}, valve: {}}\n",
       "canopen.nodes.encoder", "big-endian"},
  };
  for (const Case& c : cases) {
    const ConfigError e = error_of(kBase + c.yaml);
    EXPECT_EQ(e.key(), c.key) << c.yaml << e.what();
    EXPECT_NE(std::string(e.what()).find(c.in_allowed_or_problem), std::string::npos) << c.yaml << e.what();
    EXPECT_NE(e.where().find("t.yaml:"), std::string::npos) << c.yaml << e.what();
  }
}

TEST(CanopenSectionTest, TheAutomaticValveFaultResetReachesTheLoop) {
  const DaemonConfig c = parse_daemon_config(
      kBase + "canopen:\n  nodes: {encoder: {}, valve: {fault_reset: auto, fault_reset_delay_ms: 2500, fault_reset_max: 5}}\n",
      "t.yaml");
  ASSERT_TRUE(c.loop.canopen.has_value());
  EXPECT_TRUE(c.loop.canopen->auto_fault_reset);
  EXPECT_EQ(c.loop.canopen->fault_reset_delay, std::chrono::milliseconds(2500));
  EXPECT_EQ(c.loop.canopen->fault_reset_max, 5);
  EXPECT_FALSE(parse_daemon_config(kCanopen, "t.yaml").loop.canopen->auto_fault_reset) << "manual by default";
}

TEST(CanopenSectionTest, ExtraWritesAreReadWithTheirSizeAndVerifyFlag) {
  const DaemonConfig c = parse_daemon_config(
      kBase + "canopen:\n  nodes:\n    encoder: {sdo: [{index: 0x6000, sub_index: 0, value: 0x4, size: 2, verify: true},"
              " {index: 0x1010, sub_index: 1, value: 0x65766173, size: 4}]}\n    valve: {}\n",
      "t.yaml");
  ASSERT_EQ(c.canopen.encoder.sdo.size(), 2U);
  EXPECT_EQ(c.canopen.encoder.sdo[0].at, (canopen::ObjectAddress{0x6000, 0}));
  EXPECT_TRUE(c.canopen.encoder.sdo[0].verify);
  EXPECT_EQ(c.canopen.encoder.sdo[1].value, 0x65766173U);  // "save" into 0x1010:01
  EXPECT_FALSE(c.canopen.encoder.sdo[1].verify);
}

}  // namespace
}  // namespace pdr::config

namespace pdr::config {
namespace {

// 500 Hz: SYNC (55 bits worst case), encoder (135), valve command (95) and status (95) every cycle;
// the heartbeats of pdrd and both nodes (65 bits) every 50 ms.
TEST(CanopenSectionTest, ThePeriodicFramesAreTheCycleFramesAndTheHeartbeats) {
  const DaemonConfig raw = parse_daemon_config(kBase, "t.yaml");
  EXPECT_EQ(periodic_frames(raw).size(), 3U);
  const DaemonConfig c = parse_daemon_config(kCanopen, "t.yaml");
  const auto frames = periodic_frames(c);
  ASSERT_EQ(frames.size(), 7U);
  double bits = 0;
  for (const auto& f : frames) bits += f.bits_per_s();
  EXPECT_DOUBLE_EQ(bits, 500.0 * (55 + 135 + 95 + 95) + 3 * 20.0 * 65);
  EXPECT_EQ(frames[4].name, "heartbeat of pdrd (node 1)");
  const can::BusLoad load = bus_load(parse_daemon_config(kCanopen, "t.yaml", {"bus.bitrate_bps=250000"}));
  EXPECT_EQ(load.level, can::BusLoad::Level::Warning) << load.text();  // 77.6 %
}

}  // namespace
}  // namespace pdr::config
