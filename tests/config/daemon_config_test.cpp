// pdrd.yaml: the shipped configs load to what they say; errors name key, value, allowed range and line;
// restart_required() tells reloadable tuning from keys that need a restart.
#include "config/daemon_config.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include <cmath>
#include <string>

namespace pdr::config {
namespace {

const std::string kSource = PDR_SOURCE_DIR;

const std::string kMinimal = R"(loop: {rate_hz: 500}
bus: {transport: socketcan, interface: vcan0}
model: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}
reference: {value: 0.8}
controller:
  kind: proposed
  lambda: 0.5
  tau_s: 3.5136
  output_limits: [-10, 10]
)";

ConfigError error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    (void)parse_daemon_config(text, "t.yaml", overrides);
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "no ConfigError";
  return ConfigError("", "", "", "", "");
}

TEST(DaemonConfigTest, TheShippedConfigLoadsWithTheDefaultFrameLayout) {
  const DaemonConfig c = load_daemon_config(kSource + "/config/pdrd.yaml");
  EXPECT_EQ(c.rate_hz, 1000.0);
  EXPECT_EQ(c.loop.period, std::chrono::milliseconds(1));
  EXPECT_EQ(c.controller.ts_s, 1e-3);
  EXPECT_EQ(c.bus.transport, can::Transport::SocketCan);
  EXPECT_EQ(c.bus.socketcan.interface, "can0");
  EXPECT_EQ(c.loop.frames.sync.id, 0x080u);
  EXPECT_EQ(c.loop.frames.encoder.velocity.id, 0x190u);
  EXPECT_EQ(c.loop.frames.encoder.velocity.scale, 1e-4);
  EXPECT_EQ(c.loop.frames.valve.spool.id, 0x220u);
  EXPECT_EQ(c.loop.frames.valve.spool.scale, 100.0 / 16384.0);
  EXPECT_TRUE(std::isnan(c.controller.tau_s)) << "tau_s: auto";
  EXPECT_TRUE(pdr::analysis::runs_retuner(c.controller));
  EXPECT_EQ(c.retuner.window_s, 120.0);
  EXPECT_EQ(c.loop.encoder_timeout, std::chrono::milliseconds(50));
  EXPECT_TRUE(c.realtime.require_realtime);
  EXPECT_EQ(c.realtime.priority, 80);
  EXPECT_FALSE(c.tuning().compensation) << "off until the retuner engages";
  for (const char* f : {"/config/examples/pdrd_udp.yaml", "/config/examples/pdrd_vcan.yaml"}) {
    const DaemonConfig e = load_daemon_config(kSource + f);
    EXPECT_TRUE(e.tuning().compensation) << f;
    EXPECT_NEAR(e.tuning().sigma_s, 0.5 * (0.8342 + 3.5136), 1e-12) << f << ": eq. (32)";
  }
}

TEST(DaemonConfigTest, RateSetsTheControllerSampleTime) {
  const DaemonConfig c = parse_daemon_config(kMinimal, "t.yaml");
  EXPECT_EQ(c.loop.period, std::chrono::microseconds(2000));
  EXPECT_EQ(c.controller.ts_s, 2e-3);
  EXPECT_FALSE(pdr::analysis::runs_retuner(c.controller));
}

// The identification section: its defaults, and each key's refusal naming it.
TEST(DaemonConfigTest, IdentificationSectionDefaultsAndRefusals) {
  const DaemonConfig d = parse_daemon_config(kMinimal, "t.yaml");
  EXPECT_EQ(d.identification.record_dir, "");
  EXPECT_EQ(d.identification.lambda_margin, 1.5);
  EXPECT_EQ(d.identification.max_record_s, 600.0);
  EXPECT_EQ(d.identification.warmup_s, 10.0);
  const DaemonConfig c = parse_daemon_config(
      kMinimal + "identification: {record_dir: /var/lib/pdr, lambda_margin: 2, max_record_s: 120, warmup_s: 0}\n",
      "t.yaml");
  EXPECT_EQ(c.identification.warmup_s, 0.0);
  EXPECT_EQ(c.identification.record_dir, "/var/lib/pdr");
  EXPECT_EQ(c.identification.lambda_margin, 2.0);
  EXPECT_EQ(c.identification.max_record_s, 120.0);
  EXPECT_EQ(error_of(kMinimal + "identification: {record_dir: records}\n").key(), "identification.record_dir");
  EXPECT_EQ(error_of(kMinimal + "identification: {lambda_margin: 0.9}\n").key(), "identification.lambda_margin");
  EXPECT_EQ(error_of(kMinimal + "identification: {max_record_s: 0}\n").key(), "identification.max_record_s");
  EXPECT_EQ(error_of(kMinimal + "identification: {record: /x}\n").key(), "identification.record");
  EXPECT_EQ(error_of(kMinimal + "identification: {warmup_s: -1}\n").key(), "identification.warmup_s");
  EXPECT_EQ(error_of(kMinimal + "identification: {warmup_s: 601}\n").key(), "identification.warmup_s");
}

TEST(DaemonConfigTest, ErrorsNameKeyValueAllowedRangeAndLine) {
  {
    const ConfigError e = error_of(kMinimal, {"safety.encoder_timeout_ms=0.5"});
    EXPECT_EQ(e.key(), "safety.encoder_timeout_ms");
    EXPECT_EQ(e.value(), "0.5");
    EXPECT_NE(e.allowed().find(">= two periods"), std::string::npos) << e.what();
  }
  {
    std::string t = kMinimal;
    t.replace(t.find("interface: vcan0"), 16, "interface: a/b");
    const ConfigError e = error_of(t);
    EXPECT_EQ(e.key(), "bus.interface");
    EXPECT_EQ(e.where(), "t.yaml:2");
  }
  {
    const ConfigError e = error_of(kMinimal + "valve: {full_scale_units: 5}\n");
    EXPECT_EQ(e.key(), "controller.output_limits");
    EXPECT_EQ(e.where(), "t.yaml:9");
    EXPECT_NE(e.allowed().find("±5"), std::string::npos) << e.what();
  }
  {
    const ConfigError e = error_of(kMinimal + "frames: {encoder: {id: 0x800}}\n");
    EXPECT_EQ(e.key(), "frames.encoder.id");
    EXPECT_EQ(e.value(), "0x800");
    EXPECT_NE(e.allowed().find("2047"), std::string::npos) << e.what();
  }
  {
    const ConfigError e = error_of(kMinimal + "realtime: {priority: 120}\n");
    EXPECT_EQ(e.key(), "realtime.priority");
  }
  {
    const ConfigError e = error_of(kMinimal + "realtime: {cpus: [4096]}\n");
    EXPECT_EQ(e.key(), "realtime.cpus.0");
  }
  {
    const ConfigError e = error_of(kMinimal + "safty: {}\n");
    EXPECT_EQ(e.key(), "safty");
    EXPECT_NE(std::string(e.what()).find("unknown key"), std::string::npos);
  }
  {
    const ConfigError e = error_of(kMinimal, {"loop.rate_hz=3000"});
    EXPECT_EQ(e.key(), "loop.rate_hz");
    EXPECT_NE(std::string(e.what()).find("whole number of nanoseconds"), std::string::npos) << e.what();
  }
  {
    const ConfigError e = error_of(kMinimal, {"bus.transport=udp"});
    EXPECT_EQ(e.key(), "bus.interface");
  }
  {
    const ConfigError e = error_of(kMinimal + "frames: {valve: {id: 0x190}}\n");
    EXPECT_EQ(e.key(), "frames");
    EXPECT_NE(std::string(e.what()).find("distinct ids"), std::string::npos) << e.what();
  }
}

// A default is held to the range a written value would be: a range another key moved can exclude
// it, and then the key is named as a default, with the --set that moved it.
TEST(DaemonConfigTest, DefaultsOutOfTheirRangeAreRefusedNamingTheKeyAsADefault) {
  {  // 50 ms is less than two periods at 20 Hz
    const ConfigError e = error_of(kMinimal, {"loop.rate_hz=20"});
    EXPECT_EQ(e.key(), "safety.encoder_timeout_ms") << e.what();
    EXPECT_EQ(e.value(), "50 (default)") << e.what();
    EXPECT_NE(std::string(e.what()).find("--set loop.rate_hz=20"), std::string::npos) << e.what();
  }
  {  // at 1 kHz / 100000 the analysis runs at 0.01 Hz: the default 20 s Welch segment has no 16 samples
    const ConfigError e = error_of(kMinimal, {"controller.tau_s=auto", "controller.retuner={decimation: 100000}"});
    EXPECT_EQ(e.key(), "controller.retuner.segment_s") << e.what();
    EXPECT_EQ(e.value(), "20 (default)") << e.what();
  }
  {  // the default update period of 5 s is longer than a 2 s window
    const ConfigError e =
        error_of(kMinimal, {"controller.tau_s=auto", "controller.retuner={window_s: 2, min_window_s: 1, segment_s: 1}"});
    EXPECT_EQ(e.key(), "controller.retuner.update_period_s") << e.what();
  }
  {  // segment_s given, min_window_s default: the default is marked as one
    const ConfigError e = error_of(kMinimal, {"controller.tau_s=auto", "controller.retuner={segment_s: 30}"});
    EXPECT_EQ(e.key(), "controller.retuner.segment_s") << e.what();
    EXPECT_NE(std::string(e.what()).find("segment_s = 30 s is longer than min_window_s = 25 s (default)"), std::string::npos)
        << e.what();
  }
  {  // pdrd runs for months, not forever: a reference step is at most kMaxRunS after the start
    const ConfigError e = error_of(kMinimal, {"reference={value: 1, at_s: 1e308}"});
    EXPECT_EQ(e.key(), "reference.at_s") << e.what();
    EXPECT_NE(std::string(e.what()).find("after the loop starts"), std::string::npos) << e.what();
  }
}

TEST(DaemonConfigTest, EveryCommandTheLoopCanSendMustBeEncodable) {
  {
    const ConfigError e = error_of(kMinimal + "valve: {safe_percent: 60}\nframes: {valve: {spool: {min: -50, max: 50}}}\n");
    EXPECT_EQ(e.key(), "valve.safe_percent");
  }
  {
    const ConfigError e = error_of(kMinimal + "valve: {control_word_enable: 0x100}\n"
                                              "frames: {valve: {dlc: 3, control_word: {length_bytes: 1}, spool: {byte_offset: 1}}}\n");
    EXPECT_EQ(e.key(), "valve.control_word_enable");
  }
  // A spool range that no longer covers the limits is blamed on the spool, not on
  // control_word_enable (which the error named), and the message says the range.
  {
    const ConfigError e = error_of(kMinimal, {"frames.valve.spool.min=0"});
    EXPECT_EQ(e.key(), "frames.valve.spool") << e.what();
    EXPECT_EQ(e.where(), "--set frames.valve.spool.min=0") << e.what();
    const ConfigError safe = error_of(kMinimal, {"frames.valve.spool.min=1e-308"});
    EXPECT_EQ(safe.key(), "frames.valve.spool") << safe.what();  // kMinimal has no valve.safe_percent
    EXPECT_NE(std::string(safe.what()).find("frames.valve.spool.min = 1e-308"), std::string::npos) << safe.what();
  }
  // u = ±full scale is ±100 % even where 100 u / full scale rounds above 100.
  const DaemonConfig c = parse_daemon_config(kMinimal, "t.yaml", {"valve.full_scale_units=5.27", "controller.output_limits=[-5.27, 5.27]"});
  EXPECT_EQ(runtime::spool_of(5.27, 5.27), 100.0);
  EXPECT_EQ(runtime::spool_of(-5.27, 5.27), -100.0);
  EXPECT_EQ(c.loop.valve_full_scale_units, 5.27);
}

TEST(DaemonConfigTest, RawFieldsTakeTheRangeOfTheirWidth) {
  // A 1-byte control word and a 2-byte position are valid layouts; their range is the field's.
  const DaemonConfig c = parse_daemon_config(
      kMinimal + "frames:\n  valve: {dlc: 3, control_word: {length_bytes: 1}, spool: {byte_offset: 1}}\n"
                 "  encoder: {dlc: 6, position: {length_bytes: 2}, velocity: {byte_offset: 2}}\n",
      "t.yaml");
  EXPECT_EQ(c.loop.frames.valve.control_word.max, 255.0);
  EXPECT_EQ(c.loop.frames.encoder.position.min, -32768.0);
  EXPECT_EQ(c.loop.frames.encoder.position.max, 32767.0);
}

TEST(DaemonConfigTest, OnlyTheFixedTuningReloadsWithoutARestart) {
  const DaemonConfig a = parse_daemon_config(kMinimal, "t.yaml");
  EXPECT_TRUE(restart_required(a, parse_daemon_config(kMinimal, "t.yaml", {"controller.tau_s=7.8614"})).empty());
  EXPECT_TRUE(restart_required(a, parse_daemon_config(kMinimal, "t.yaml", {"controller.q={a: 0.3, b: 0.4}"})).empty());
  const auto model = restart_required(a, parse_daemon_config(kMinimal, "t.yaml", {"model.gain=0.4"}));
  ASSERT_EQ(model.size(), 1u);
  EXPECT_EQ(model[0], "model");
  const auto lambda = restart_required(a, parse_daemon_config(kMinimal, "t.yaml", {"controller.lambda=0.6"}));
  ASSERT_EQ(lambda.size(), 1u);
  EXPECT_EQ(lambda[0], "controller.lambda");
  const auto added = restart_required(a, parse_daemon_config(kMinimal + "safety: {recovery_cycles: 5}\n", "t.yaml"));
  ASSERT_EQ(added.size(), 1u);
  EXPECT_EQ(added[0], "safety");
  // auto <-> fixed is a restart: the retuner thread's life changes with it.
  EXPECT_FALSE(restart_required(a, parse_daemon_config(kMinimal, "t.yaml", {"controller.tau_s=auto"})).empty());
}

// loop.rate_hz = 1e-308 passed its range (0, 20000]: the period was infinite (llround(inf) undefined)
// and the error named controller.beta ("allowed: > 5e+307").
TEST(DaemonConfigTest, RateBelowOneHertzIsRefusedAtTheRate) {
  for (const char* v : {"1e-308", "4.9406564584124654e-324", "0.5"}) {
    const ConfigError e = error_of(kMinimal, {std::string("loop.rate_hz=") + v});
    EXPECT_EQ(e.key(), "loop.rate_hz") << e.what();
    EXPECT_EQ(e.allowed(), "[1, 20000] (Hz)") << e.what();
  }
  // 1 Hz is a rate (with an encoder timeout of two periods at least: the default 50 ms is refused).
  EXPECT_EQ(parse_daemon_config(kMinimal, "t.yaml", {"loop.rate_hz=1", "safety.encoder_timeout_ms=2000"}).loop.period,
            std::chrono::seconds(1));
  // A range derived from the rate names the --set that changed it (50 ms is less than a 100 ms period).
  const ConfigError timeout = error_of(kMinimal + "safety: {encoder_timeout_ms: 50}\n", {"loop.rate_hz=10"});
  EXPECT_EQ(timeout.key(), "safety.encoder_timeout_ms") << timeout.what();
  EXPECT_EQ(timeout.where(), "t.yaml:10, after --set loop.rate_hz=10") << timeout.what();
}

// spool.scale = 1e308 loaded: every command encoded to 0 counts. A 2^24-record cycle ring (1.5 GiB,
// locked in memory at start) passed --check, which did not allocate it.
TEST(DaemonConfigTest, FrameResolutionValveScaleAndRingsAreBounded) {
  const ConfigError coarse = error_of(kMinimal, {"frames.valve.spool.scale=1e308"});
  EXPECT_EQ(coarse.key(), "frames.valve.spool.scale") << coarse.what();
  EXPECT_NE(std::string(coarse.what()).find("into 2e-306 counts"), std::string::npos) << coarse.what();
  EXPECT_EQ(error_of(kMinimal, {"frames.encoder.velocity.scale=10"}).key(), "frames.encoder.velocity.scale");
  EXPECT_EQ(error_of(kMinimal, {"telemetry.cycle_ring=16777216"}).key(), "telemetry.cycle_ring");
  EXPECT_EQ(error_of(kMinimal, {"valve.full_scale_units=1e308"}).key(), "valve.full_scale_units");
  EXPECT_NO_THROW((void)parse_daemon_config(kMinimal, "t.yaml", {"telemetry.cycle_ring=1048576"}));
}

// A NUL cut what C saw (the interface can0\0x was can0, the address 127.0.0.1\0junk 127.0.0.1); control
// bytes and non-ASCII are no interface name a user typed.
TEST(DaemonConfigTest, RejectsInterfaceNamesAndAddressesWithUnusualBytes) {
  for (const std::string& name : {std::string("\"can0\\0x\""), std::string("\"can\\x01\""), std::string("\"can\xff\xfe" "0\""),
                                  std::string("\"a:b\"")}) {
    std::string t = kMinimal;
    t.replace(t.find("interface: vcan0"), 16, "interface: " + name);
    const ConfigError e = error_of(t);
    EXPECT_EQ(e.key(), "bus.interface") << name << ": " << e.what();
  }
  const ConfigError udp = error_of(kMinimal, {"bus={transport: udp, udp: {local: \"127.0.0.1\\0junk:20000\"}}"});
  EXPECT_EQ(udp.key(), "bus.udp.local") << udp.what();
  EXPECT_NE(std::string(udp.what()).find("NUL"), std::string::npos) << udp.what();
}

// The reference section with its sources (config, can, socket) and the PLC's set-point PDO.
std::string with_reference(const std::string& reference, const std::string& extra = "") {
  std::string t = kMinimal;
  const std::string old = "reference: {value: 0.8}\n";
  t.replace(t.find(old), old.size(), reference + "\n");
  return t + extra;
}
const std::string kSetpointFrame = "frames:\n  setpoint: {id: 0x211}\n";

// The key is the error's and the message names it.
void expect_key(const ConfigError& e, const std::string& key) {
  EXPECT_EQ(e.key(), key) << e.what();
  EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
}

TEST(DaemonConfigTest, ReferenceFromThePlcParsesIntoTheLoopSettings) {
  // Its range without 0: the unused schedule of source can ({0, 0}) must not be held to it.
  const std::string text = with_reference(
      "reference: {source: can, rate_limit_per_s: 2, accel_limit_per_s2: 10, min: 0.5, max: 5, timeout_ms: 100,\n"
      "            on_timeout: ramp, timeout_value: 1}",
      "frames:\n"
      "  setpoint:\n"
      "    id: 0x212\n"
      "    dlc: 7\n"
      "    value: {scale: 1.0e-3, min: -50, max: 50}\n"
      "    command: {byte_offset: 4, length_bytes: 2, enable_bit: 3}\n");
  const DaemonConfig c = parse_daemon_config(text, "t.yaml");
  const runtime::ReferenceSettings& r = c.loop.reference;
  EXPECT_EQ(r.source, runtime::ReferenceSource::Can);
  EXPECT_EQ(r.rate_limit_per_s, 2.0);
  EXPECT_EQ(r.accel_limit_per_s2, 10.0);
  EXPECT_EQ(r.min, 0.5);
  EXPECT_EQ(r.max, 5.0);
  EXPECT_EQ(r.timeout, std::chrono::milliseconds(100));
  EXPECT_EQ(r.on_timeout, runtime::StaleAction::Ramp);
  EXPECT_EQ(r.timeout_value, 1.0);
  ASSERT_TRUE(c.loop.frames.setpoint.has_value());
  const can::SetpointLayout& sp = *c.loop.frames.setpoint;
  EXPECT_EQ(sp.value.id, 0x212u);
  EXPECT_FALSE(sp.value.extended);
  EXPECT_EQ(sp.value.byte_offset, 0u);
  EXPECT_EQ(sp.value.length_bytes, 4u);
  EXPECT_EQ(sp.value.scale, 1e-3);
  EXPECT_EQ(sp.value.min, -50.0);
  EXPECT_EQ(sp.value.max, 50.0);
  EXPECT_TRUE(sp.has_command);
  EXPECT_EQ(sp.command.id, 0x212u) << "one message: the command word shares the value's id";
  EXPECT_EQ(sp.command.byte_offset, 4u);
  EXPECT_EQ(sp.command.length_bytes, 2u);
  EXPECT_EQ(sp.command.max, 65535.0);
  EXPECT_EQ(sp.enable_bit, 3u);
  EXPECT_EQ(sp.dlc, 7u);
  EXPECT_NO_THROW(check_daemon_setup(c)) << "pdrd --check builds the loop from it";

  // Defaults: dlc covers the signals (4 bytes without a command word), hold, 200 ms, no acceleration
  // limit; the rate limit has none (r* from the PLC or the socket needs one).
  const DaemonConfig d = parse_daemon_config(with_reference("reference: {source: can, rate_limit_per_s: 1}", kSetpointFrame), "t.yaml");
  EXPECT_EQ(d.loop.reference.source, runtime::ReferenceSource::Can);
  EXPECT_EQ(d.loop.reference.on_timeout, runtime::StaleAction::Hold);
  EXPECT_EQ(d.loop.reference.timeout, std::chrono::milliseconds(200));
  EXPECT_EQ(d.loop.reference.rate_limit_per_s, 1.0);
  EXPECT_TRUE(std::isinf(d.loop.reference.accel_limit_per_s2));
  ASSERT_TRUE(d.loop.frames.setpoint.has_value());
  EXPECT_FALSE(d.loop.frames.setpoint->has_command);
  EXPECT_EQ(d.loop.frames.setpoint->dlc, 4u);
  EXPECT_NO_THROW(check_daemon_setup(d));

  // Source socket, with a range of its own; source config keeps its steps and their limits.
  const DaemonConfig s = parse_daemon_config(with_reference("reference: {source: socket, rate_limit_per_s: 1, min: -3, max: -1}"), "t.yaml");
  EXPECT_EQ(s.loop.reference.source, runtime::ReferenceSource::Socket);
  EXPECT_EQ(s.loop.reference.min, -3.0);
  EXPECT_EQ(s.loop.reference.max, -1.0);
  EXPECT_FALSE(s.loop.frames.setpoint.has_value());
  EXPECT_NO_THROW(check_daemon_setup(s));
  const DaemonConfig k = parse_daemon_config(
      with_reference("reference: {steps: [{at_s: 0, value: 0.2}, {at_s: 5, value: 0.8}], rate_limit_per_s: 0.5}"),
      "t.yaml");
  EXPECT_EQ(k.loop.reference.source, runtime::ReferenceSource::Config);
  ASSERT_EQ(k.loop.reference.steps.size(), 2u);
  EXPECT_EQ(k.loop.reference.steps[1].at_s, 5.0);
  EXPECT_EQ(k.loop.reference.steps[1].value, 0.8);
  EXPECT_EQ(k.loop.reference.rate_limit_per_s, 0.5);
}

TEST(DaemonConfigTest, ReferenceSourceMisuseNamesTheKey) {
  // A value with source can: r* is the PLC's.
  expect_key(error_of(with_reference("reference: {source: can, rate_limit_per_s: 1, value: 0.8}", kSetpointFrame)), "reference.value");
  expect_key(error_of(with_reference("reference: {source: socket, rate_limit_per_s: 1, steps: [{at_s: 0, value: 1}]}")), "reference.steps");
  // The PLC's timeout with source config.
  expect_key(error_of(with_reference("reference: {value: 0.8, timeout_ms: 100}")), "reference.timeout_ms");
  expect_key(error_of(with_reference("reference: {source: socket, rate_limit_per_s: 1, on_timeout: hold}")), "reference.on_timeout");
  // on_timeout is hold or ramp.
  {
    const ConfigError e = error_of(with_reference("reference: {source: can, rate_limit_per_s: 1, on_timeout: stop}", kSetpointFrame));
    expect_key(e, "reference.on_timeout");
    EXPECT_EQ(e.value(), "stop");
    EXPECT_NE(e.allowed().find("hold"), std::string::npos) << e.what();
    EXPECT_NE(e.allowed().find("ramp"), std::string::npos) << e.what();
  }
  // timeout_value only with ramp.
  expect_key(error_of(with_reference("reference: {source: can, rate_limit_per_s: 1, timeout_value: 0.1}", kSetpointFrame)),
             "reference.timeout_value");
  // Source can without the PLC's PDO: the source is blamed, the allowed text names frames.setpoint.
  {
    const ConfigError e = error_of(with_reference("reference: {source: can, rate_limit_per_s: 1}"));
    expect_key(e, "reference.source");
    EXPECT_NE(e.allowed().find("frames.setpoint"), std::string::npos) << e.what();
  }
  // A set-point PDO with source config (or socket): nobody would read it.
  expect_key(error_of(with_reference("reference: {value: 0.8}", kSetpointFrame)), "frames.setpoint");
  expect_key(error_of(with_reference("reference: {source: socket, rate_limit_per_s: 1}", kSetpointFrame)), "frames.setpoint");
  // The command word is 1 or 2 bytes.
  {
    const ConfigError e = error_of(with_reference(
        "reference: {source: can, rate_limit_per_s: 1}", "frames:\n  setpoint: {id: 0x211, command: {byte_offset: 4, length_bytes: 3}}\n"));
    expect_key(e, "frames.setpoint.command.length_bytes");
    EXPECT_EQ(e.value(), "3");
  }
  // The enable bit lies inside the command word.
  expect_key(error_of(with_reference("reference: {source: can, rate_limit_per_s: 1}",
                                     "frames:\n  setpoint: {id: 0x211, command: {length_bytes: 1, enable_bit: 8}}\n")),
             "frames.setpoint.command.enable_bit");
  // The PLC program fixes the id: no default.
  expect_key(error_of(with_reference("reference: {source: can, rate_limit_per_s: 1}", "frames:\n  setpoint: {dlc: 4}\n")),
             "frames.setpoint.id");
  // Limits are > 0.
  for (const char* v : {"-1", "0"}) {
    const ConfigError e = error_of(with_reference(std::string("reference: {value: 0.8, rate_limit_per_s: ") + v + "}"));
    expect_key(e, "reference.rate_limit_per_s");
    EXPECT_EQ(e.value(), v);
  }
  expect_key(error_of(with_reference("reference: {value: 0.8, accel_limit_per_s2: -5}")), "reference.accel_limit_per_s2");
  // r* from the PLC or the socket needs a rate limit (r must not jump with it); from the config not.
  using Case = std::pair<std::string, std::string>;
  for (const auto& [ref, frames] : {Case{"reference: {source: socket}", ""},
                                    Case{"reference: {source: can, accel_limit_per_s2: 1}", kSetpointFrame}}) {
    const ConfigError e = error_of(with_reference(ref, frames));
    expect_key(e, "reference.rate_limit_per_s");
    EXPECT_NE(std::string(e.what()).find("missing"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("must not jump"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW((void)parse_daemon_config(with_reference("reference: {value: 0.8}"), "t.yaml"));
  // Unknown source; min > max; a step outside [min, max]; a timeout shorter than two periods (2 ms at 500 Hz).
  expect_key(error_of(with_reference("reference: {source: plc}")), "reference.source");
  expect_key(error_of(with_reference("reference: {value: 0.8, min: 1, max: -1}")), "reference.max");
  expect_key(error_of(with_reference("reference: {value: 0.8, min: -0.5, max: 0.5}")), "reference.value");
  expect_key(error_of(with_reference("reference: {steps: [{at_s: 0, value: 0.2}, {at_s: 1, value: 0.9}], max: 0.5}")),
             "reference.steps.1.value");
  {
    const ConfigError e = error_of(with_reference("reference: {source: can, rate_limit_per_s: 1, timeout_ms: 3}", kSetpointFrame));
    expect_key(e, "reference.timeout_ms");
    EXPECT_NE(e.allowed().find("two periods"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW((void)parse_daemon_config(with_reference("reference: {source: can, rate_limit_per_s: 1, timeout_ms: 4}", kSetpointFrame), "t.yaml"));
  // timeout_value within [min, max].
  expect_key(error_of(with_reference("reference: {source: can, rate_limit_per_s: 1, min: -1, max: 1, on_timeout: ramp, timeout_value: 2}",
                                     kSetpointFrame)),
             "reference.timeout_value");
}

// pdrd --check builds what a start builds: the retuner was not built by --check, so a config whose
// analysis the retuner refuses passed the check and then failed the start (exit 78). A refusal of the
// design as a whole is a ConfigError naming the section, where it came from and every --set applied.
TEST(DaemonConfigTest, CheckDaemonSetupBuildsTheLoopAndTheRetunerAndNamesTheOverrides) {
  const DaemonConfig ok = load_daemon_config(kSource + "/config/pdrd.yaml");
  EXPECT_NO_THROW(check_daemon_setup(ok));
  // Where the controller section is, found in the file (not counted here): a block mapping, whose
  // position is that of its first key, the line after "controller:".
  int controller_line = 0;
  {
    std::ifstream in(kSource + "/config/pdrd.yaml");
    std::string l;
    for (int n = 1; std::getline(in, l); ++n)
      if (l.rfind("controller:", 0) == 0) controller_line = n;
  }
  ASSERT_GT(controller_line, 0);
  const std::string section = kSource + "/config/pdrd.yaml:" + std::to_string(controller_line + 1);
  EXPECT_EQ(ok.design_origin, section);

  DaemonConfig bad_retuner = load_daemon_config(kSource + "/config/pdrd.yaml", {"model.gain=0.4"});
  bad_retuner.retuner.estimator.segment_s = 1e-9;  // past the loader: the retuner's own check is defence in depth
  try {
    check_daemon_setup(bad_retuner);
    ADD_FAILURE() << "no ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "controller.retuner") << e.what();
    EXPECT_EQ(e.where(), section + ", after --set model.gain=0.4") << e.what();
    EXPECT_NE(std::string(e.what()).find("retuner refused: "), std::string::npos) << e.what();
  }

  const DaemonConfig smith = parse_daemon_config(kMinimal, "t.yaml", {"controller.kind=smith", "model.kind=ipdt"});
  try {
    check_daemon_setup(smith);
    ADD_FAILURE() << "no ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "controller") << e.what();
    EXPECT_EQ(e.value(), "smith") << e.what();
    EXPECT_EQ(e.where(), "t.yaml:6, after --set controller.kind=smith, after --set model.kind=ipdt") << e.what();
    EXPECT_NE(std::string(e.what()).find("design refused: not internally stable"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pdr::config
