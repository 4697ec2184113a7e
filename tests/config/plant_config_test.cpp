// load_plant_config(): the shipped configs load to the expected values; every bad input names key,
// value, allowed range and file:line (or the --set that caused it); unknown keys are rejected.
#include "config/plant_config.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

namespace pdr::config {
namespace {

std::string shipped(const std::string& name) {
  return (std::filesystem::path(PDR_SOURCE_DIR) / "config" / "plant" / name).string();
}

// Line numbers below refer to this text.
const std::string kValid =
    "description: test\n"                                                                  // 1
    "sample_rate_hz: 1000\n"                                                               // 2
    "timing: realtime\n"                                                                   // 3
    "sync_period_us: 1000\n"                                                               // 4
    "duration_s: 0\n"                                                                      // 5
    "plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}\n"   // 6
    "valve:\n"                                                                             // 7
    "  full_scale_units: 10\n"                                                             // 8
    "  saturation_percent: 100\n"                                                          // 9
    "  fail_safe_percent: 0\n"                                                             // 10
    "  command_timeout_ms: 100\n"                                                          // 11
    "  enable_mask: 0x0001\n"                                                              // 12
    "disturbance:\n"                                                                       // 13
    "  harmonics: [{amplitude: 0.5, frequency_hz: 0.23, phase_rad: 0}]\n"                  // 14
    "  noise: {rms: 0.1, bandwidth_hz: 0.3, seed: 1}\n"                                    // 15
    "  speed_proportional: {reference_speed_rad_s: 0.8}\n"                                 // 16
    "encoder:\n"                                                                           // 17
    "  counts_per_rev: 1048576\n"                                                          // 18
    "  velocity_quantum_rad_s: 0\n"                                                        // 19
    "bus: {transport: socketcan, interface: vcan0}\n";                                     // 20

std::string with(const std::string& from, const std::string& to) {
  std::string s = kValid;
  const std::size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

ConfigError error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    (void)parse_plant_config(text, "plant.yaml", overrides);
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "no ConfigError for:\n" << text;
  return ConfigError("", "", "", "", "");
}

// The error names the key, the value, the allowed range and where.
void expect_error(const ConfigError& e, const std::string& key, const std::string& value, const std::string& allowed,
                  const std::string& where) {
  EXPECT_EQ(e.key(), key) << e.what();
  EXPECT_EQ(e.value(), value) << e.what();
  EXPECT_NE(e.allowed().find(allowed), std::string::npos) << "'" << allowed << "' not in: " << e.what();
  EXPECT_EQ(e.where(), where) << e.what();
  const std::string what = e.what();
  for (const std::string& part : {key, where, allowed})
    EXPECT_NE(what.find(part), std::string::npos) << "'" << part << "' not in: " << what;
}

TEST(PlantConfigTest, LoadsTheShippedSocketCanConfig) {
  const PlantConfig pc = load_plant_config(shipped("manipulator.yaml"));
  EXPECT_DOUBLE_EQ(pc.sample_rate_hz, 1000.0);
  EXPECT_EQ(pc.timing, PlantTiming::Realtime);
  EXPECT_EQ(pc.sync_period_us, 1000);
  EXPECT_DOUBLE_EQ(pc.duration_s, 0.0);
  EXPECT_EQ(pc.plant.kind, control::ModelSpec::Kind::Fopdt);
  EXPECT_DOUBLE_EQ(pc.plant.gain, 0.3103);
  EXPECT_DOUBLE_EQ(pc.plant.time_constant_s, 0.8681);
  EXPECT_DOUBLE_EQ(pc.plant.dead_time_s, 0.8342);
  EXPECT_DOUBLE_EQ(pc.valve.full_scale_units, 10.0);
  EXPECT_DOUBLE_EQ(pc.valve.command_timeout_ms, 100.0);
  EXPECT_EQ(pc.valve.enable_mask, 0x0001);
  ASSERT_EQ(pc.disturbance.harmonics.size(), 3u);
  EXPECT_DOUBLE_EQ(pc.disturbance.harmonics[0].amplitude, 0.5);
  EXPECT_DOUBLE_EQ(pc.disturbance.harmonics[0].frequency_hz, 0.23);
  EXPECT_DOUBLE_EQ(pc.disturbance.harmonics[1].amplitude, 0.25);
  EXPECT_DOUBLE_EQ(pc.disturbance.harmonics[1].frequency_hz, 0.46);
  EXPECT_DOUBLE_EQ(pc.disturbance.harmonics[1].phase_rad, 0.5);
  EXPECT_DOUBLE_EQ(pc.disturbance.harmonics[2].amplitude, 0.15);
  EXPECT_DOUBLE_EQ(pc.disturbance.harmonics[2].frequency_hz, 0.69);
  EXPECT_DOUBLE_EQ(pc.disturbance.harmonics[2].phase_rad, 1.2);
  EXPECT_DOUBLE_EQ(pc.disturbance.noise.rms, 0.1);
  EXPECT_DOUBLE_EQ(pc.disturbance.noise.bandwidth_hz, 0.3);
  EXPECT_EQ(pc.disturbance.noise.seed, 1u);
  EXPECT_DOUBLE_EQ(pc.disturbance.ts_s, 1e-3);
  EXPECT_FALSE(pc.speed_proportional.enabled);
  EXPECT_EQ(pc.encoder.counts_per_rev, 1048576u);
  EXPECT_EQ(pc.bus.transport, can::Transport::SocketCan);
  EXPECT_EQ(pc.bus.socketcan.interface, "vcan0");
  EXPECT_EQ(pc.frames.sync.id, 0x080u);
  EXPECT_EQ(pc.frames.encoder.velocity.id, 0x190u);
  EXPECT_EQ(pc.frames.valve.spool.id, 0x220u);
}

TEST(PlantConfigTest, LoadsTheShippedUdpConfigWithTheSamePlant) {
  const PlantConfig can_pc = load_plant_config(shipped("manipulator.yaml"));
  const PlantConfig pc = load_plant_config(shipped("manipulator_udp.yaml"));
  EXPECT_EQ(pc.bus.transport, can::Transport::Udp);
  EXPECT_EQ(pc.bus.udp.local_address, "127.0.0.1");
  EXPECT_EQ(pc.bus.udp.local_port, 20001);
  EXPECT_EQ(pc.bus.udp.peer_address, "127.0.0.1");
  EXPECT_EQ(pc.bus.udp.peer_port, 20000);
  EXPECT_DOUBLE_EQ(pc.plant.gain, can_pc.plant.gain);
  EXPECT_DOUBLE_EQ(pc.plant.dead_time_s, can_pc.plant.dead_time_s);
  EXPECT_EQ(pc.disturbance.harmonics.size(), can_pc.disturbance.harmonics.size());
  EXPECT_DOUBLE_EQ(pc.disturbance.noise.rms, can_pc.disturbance.noise.rms);
}

TEST(PlantConfigTest, LoadsEveryKeyOfTheSchema) {
  const PlantConfig pc = parse_plant_config(kValid, "plant.yaml");
  EXPECT_EQ(pc.description, "test");
  EXPECT_TRUE(pc.speed_proportional.enabled);
  EXPECT_DOUBLE_EQ(pc.speed_proportional.reference_speed_rad_s, 0.8);
  const PlantConfig s = parse_plant_config(kValid, "plant.yaml",
                                           {"timing=sync", "sync_period_us=4000", "valve.enable_mask=0x8001",
                                            "frames.sync.id=0x81"});
  EXPECT_EQ(s.timing, PlantTiming::Sync);
  EXPECT_EQ(s.steps_per_sync(), 4);
  EXPECT_EQ(s.valve.enable_mask, 0x8001);
  EXPECT_EQ(s.frames.sync.id, 0x81u);
  EXPECT_EQ(s.overrides.size(), 4u);
}

TEST(PlantConfigTest, MinimalConfigGetsTheDocumentedDefaults) {
  const PlantConfig pc = parse_plant_config(
      "plant: {kind: fopdt, gain: 1, time_constant_s: 1, dead_time_s: 0.1}\n"
      "bus: {transport: udp, udp: {peer: \"127.0.0.1\"}}\n",
      "min.yaml");
  EXPECT_DOUBLE_EQ(pc.sample_rate_hz, 1000.0);
  EXPECT_EQ(pc.timing, PlantTiming::Realtime);
  EXPECT_DOUBLE_EQ(pc.valve.full_scale_units, 10.0);
  EXPECT_DOUBLE_EQ(pc.valve.saturation_percent, 100.0);
  EXPECT_DOUBLE_EQ(pc.valve.fail_safe_percent, 0.0);
  EXPECT_DOUBLE_EQ(pc.valve.command_timeout_ms, 100.0);
  EXPECT_EQ(pc.valve.enable_mask, 0x0001);
  EXPECT_TRUE(pc.disturbance.harmonics.empty());
  EXPECT_EQ(pc.encoder.counts_per_rev, 1048576u);
  EXPECT_EQ(pc.bus.udp.local_port, 20001);  // pdr-plant's defaults: listen on 20001, talk to 20000
  EXPECT_EQ(pc.bus.udp.peer_port, 20000);
}

// Without a valve section the default command timeout (100 ms) is still held to its range: at a
// 200 ms sync period it would fail safe between two SYNCs.
TEST(PlantConfigTest, DefaultCommandTimeoutShorterThanTheSyncPeriodIsRefused) {
  const std::string minimal =
      "plant: {kind: fopdt, gain: 1, time_constant_s: 1, dead_time_s: 0.1}\n"
      "bus: {transport: udp, udp: {peer: \"127.0.0.1\"}}\n";
  try {
    (void)parse_plant_config(minimal, "min.yaml", {"timing=sync", "sync_period_us=200000"});
    ADD_FAILURE() << "no ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "valve.command_timeout_ms") << e.what();
    EXPECT_EQ(e.value(), "100 (default)") << e.what();
    EXPECT_NE(std::string(e.what()).find("one sync period"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW((void)parse_plant_config(minimal, "min.yaml", {"timing=sync", "sync_period_us=50000"}));
}

TEST(PlantConfigTest, RejectsOutOfRangeValuesNamingKeyValueRangeAndLine) {
  expect_error(error_of(with("saturation_percent: 100", "saturation_percent: 120")), "valve.saturation_percent", "120",
               "(0, 100]", "plant.yaml:9");
  expect_error(error_of(with("fail_safe_percent: 0", "fail_safe_percent: -30"), {"valve.saturation_percent=20"}),
               "valve.fail_safe_percent", "-30", "[-20, 20]", "plant.yaml:10, after --set valve.saturation_percent=20");
  expect_error(error_of(with("command_timeout_ms: 100", "command_timeout_ms: 0.5")), "valve.command_timeout_ms", "0.5",
               "[1, 1e+07] (ms, >= one plant step)", "plant.yaml:11");
  expect_error(error_of(with("enable_mask: 0x0001", "enable_mask: 0x10000")), "valve.enable_mask", "0x10000",
               "[0, 65535]", "plant.yaml:12");
  expect_error(error_of(with("sample_rate_hz: 1000", "sample_rate_hz: 0")), "sample_rate_hz", "0", "[1, 100000]",
               "plant.yaml:2");
  // 1e-308 passed (0, 100000] and the error named valve.command_timeout_ms ("allowed: [inf, 1e+07]").
  expect_error(error_of(kValid, {"sample_rate_hz=1e-308"}), "sample_rate_hz", "1e-308", "[1, 100000]",
               "--set sample_rate_hz=1e-308");
  // A quantum of 1e-308 rad/s made y/quantum overflow: every encoder frame was dropped as unencodable.
  expect_error(error_of(kValid, {"encoder.velocity_quantum_rad_s=1e-308"}), "encoder.velocity_quantum_rad_s",
               "1e-308", "0, or [0.0001, 1e+09]", "--set encoder.velocity_quantum_rad_s=1e-308");
  expect_error(error_of(kValid, {"encoder.noise_rms_rad_s=-0.1"}), "encoder.noise_rms_rad_s", "-0.1", "[0, 1e+09]",
               "--set encoder.noise_rms_rad_s=-0.1");
  expect_error(error_of(kValid, {"disturbance.speed_proportional.reference_speed_rad_s=1e-308"}),
               "disturbance.speed_proportional.reference_speed_rad_s", "1e-308", "[1e-09, 1e+09]",
               "--set disturbance.speed_proportional.reference_speed_rad_s=1e-308");
  // Without a duration a window starting at 1e308 s overflowed the disturbance's sample index.
  expect_error(error_of(kValid, {"disturbance.harmonics.0.from_s=1e308"}), "disturbance.harmonics.0.from_s", "1e308",
               "[0, 1e+09]", "--set disturbance.harmonics.0.from_s=1e308");
  expect_error(error_of(with("duration_s: 0", "duration_s: -1")), "duration_s", "-1", "[0, 1e+09]", "plant.yaml:5");
  expect_error(error_of(with("counts_per_rev: 1048576", "counts_per_rev: 0")), "encoder.counts_per_rev", "0",
               "[1, 4294967296]", "plant.yaml:18");
  expect_error(error_of(with("reference_speed_rad_s: 0.8", "reference_speed_rad_s: 0")),
               "disturbance.speed_proportional.reference_speed_rad_s", "0", "[1e-09, 1e+09]", "plant.yaml:16");
  expect_error(error_of(with("timing: realtime", "timing: fast")), "timing", "fast", "realtime, sync", "plant.yaml:3");
}

TEST(PlantConfigTest, RejectsUnknownKeysEverywhere) {
  expect_error(error_of(with("duration_s: 0", "duration: 0")), "duration", "0", "keys description", "plant.yaml:5");
  expect_error(error_of(with("  full_scale_units: 10", "  full_scale: 10")), "valve.full_scale", "10",
               "full_scale_units", "plant.yaml:8");
  // speed_proportional is the only key the emulator adds to the shared disturbance section.
  expect_error(error_of(with("  noise:", "  noisy:")), "disturbance.noisy", "{rms: 0.1, bandwidth_hz: 0.3, seed: 1}",
               "speed_proportional", "plant.yaml:15");
  expect_error(error_of(with("{reference_speed_rad_s: 0.8}", "{reference_speed: 0.8}")),
               "disturbance.speed_proportional.reference_speed", "0.8", "reference_speed_rad_s", "plant.yaml:16");
  expect_error(error_of(with("velocity_quantum_rad_s: 0", "velocity_quantum: 0")), "encoder.velocity_quantum", "0",
               "counts_per_rev", "plant.yaml:19");
}

TEST(PlantConfigTest, SyncPeriodMustBeAWholeNumberOfPlantSteps) {
  expect_error(error_of(kValid, {"timing=sync", "sync_period_us=1500"}), "sync_period_us", "1500",
               "whole multiple of the plant step", "--set sync_period_us=1500");
  expect_error(error_of(with("sync_period_us: 1000", "sync_period_us: 2500"), {"timing=sync"}), "sync_period_us",
               "2500", "1000 us", "plant.yaml:4, after --set timing=sync");
  // In sync timing the timeout is at least one sync period.
  expect_error(error_of(kValid, {"timing=sync", "sync_period_us=10000", "valve.command_timeout_ms=5"}),
               "valve.command_timeout_ms", "5", "[10, 1e+07] (ms, >= one sync period)", "--set valve.command_timeout_ms=5");
  // Realtime timing does not use it: any whole microsecond count passes.
  EXPECT_NO_THROW((void)parse_plant_config(with("sync_period_us: 1000", "sync_period_us: 1500"), "plant.yaml"));
}

TEST(PlantConfigTest, RejectsMissingRequiredSections) {
  std::string no_bus = kValid.substr(0, kValid.find("bus:"));
  const ConfigError e = error_of(no_bus);
  EXPECT_EQ(e.key(), "bus");
  EXPECT_NE(std::string(e.what()).find("missing"), std::string::npos) << e.what();
  std::string no_plant = with("plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}\n", "");
  EXPECT_EQ(error_of(no_plant).key(), "plant");
}

TEST(PlantConfigTest, RejectsAPlantWhoseAngleCannotBeSimulated) {
  // Order 6 is the most a model may have; the encoder's G(s)/s would be order 7.
  const ConfigError e = error_of(with("plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}",
                                      "plant: {kind: tf, num: [1], den: [1, 6, 15, 20, 15, 6, 1], dead_time_s: 0.1}"));
  EXPECT_EQ(e.key(), "plant");
  EXPECT_EQ(e.where(), "plant.yaml:6");
  EXPECT_NE(e.allowed().find("order <= 5"), std::string::npos) << e.what();
}

TEST(PlantConfigTest, BusAndFrameErrorsComeFromTheSharedSections) {
  expect_error(error_of(with("{transport: socketcan, interface: vcan0}", "{transport: can, interface: vcan0}")),
               "bus.transport", "can", "socketcan, udp", "plant.yaml:20");
  const ConfigError e = error_of(kValid, {"frames.valve.id=0x80"});
  EXPECT_EQ(e.key(), "frames");
  EXPECT_NE(std::string(e.what()).find("distinct"), std::string::npos) << e.what();
}

TEST(PlantConfigTest, ReportsAnUnreadableFile) {
  try {
    (void)load_plant_config("/nonexistent/plant.yaml");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.where(), "/nonexistent/plant.yaml");
  }
}

}  // namespace
}  // namespace pdr::config
