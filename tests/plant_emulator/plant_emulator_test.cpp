// PlantEmulator on a scripted FakeBus, against independent expectations: the analytic FOPDT step
// response and its integral, |G(jω)| of the FOPDT, the codecs' frame formats, exact step counts for
// the timeout and the sync lockstep.
#include "plant_emulator/plant_emulator.hpp"

#include <linux/can/error.h>

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstdint>
#include <numbers>
#include <string>
#include <vector>

#include "can/encoder_codec.hpp"
#include "can/fake_bus.hpp"
#include "can/sync_codec.hpp"
#include "can/valve_codec.hpp"
#include "config/plant_config.hpp"
#include "support/alloc_counter.hpp"

namespace pdr::plant_emulator {
namespace {

constexpr double kK = 0.3103;   // the paper's FOPDT, example (c)
constexpr double kT = 0.8681;
constexpr double kL = 0.8342;
constexpr double kTs = 1e-3;
constexpr double kScale = 1e-4;  // default encoder velocity scale, rad/s per count
constexpr double kPi = std::numbers::pi;

// The spool set-point as the valve frame carries it: ±16384 counts = ±100 %.
double spool_q(double percent) { return std::round(percent * 163.84) * (100.0 / 16384.0); }
// u of that set-point with full_scale_units 10.
double u_of(double percent) { return spool_q(percent) * 0.1; }

// A plant config through the real loader: the base below plus --set overrides.
config::PlantConfig make_config(const std::vector<std::string>& overrides = {}) {
  const std::string base =
      "sample_rate_hz: 1000\n"
      "timing: realtime\n"
      "plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}\n"
      "bus: {transport: socketcan, interface: vcan0}\n";
  return config::parse_plant_config(base, "test.yaml", overrides);
}

can::FakeBus make_bus() {
  return can::FakeBus(can::FakeBus::Config{.rx_capacity = 4096, .tx_capacity = 8192,
                                           .cycle_period = std::chrono::milliseconds(1)});
}

can_frame valve_frame(double spool_percent, std::uint16_t control_word = 0x0001) {
  can_frame f{};
  EXPECT_EQ(can::encode_valve(spool_percent, control_word, can::ValveLayout{}, f), can::CodecStatus::Ok);
  return f;
}

can_frame sync_frame() {
  can_frame f{};
  EXPECT_EQ(can::make_sync(can::SyncLayout{}, f), can::CodecStatus::Ok);
  return f;
}

// K u (1 - e^{-(t - L)/T}) for t > L, else 0: the FOPDT's response to a step of u at t = 0.
double step_response(double u, double t_s) {
  return t_s > kL ? kK * u * (1.0 - std::exp(-(t_s - kL) / kT)) : 0.0;
}
// Its integral: K u ((t - L) - T (1 - e^{-(t - L)/T})).
double step_angle(double u, double t_s) {
  return t_s > kL ? kK * u * ((t_s - kL) - kT * (1.0 - std::exp(-(t_s - kL) / kT))) : 0.0;
}

// Collects every sample.
struct Recorder final : SampleSink {
  std::vector<PlantSample> samples;
  void record(const PlantSample& s) noexcept override { samples.push_back(s); }
};

TEST(PlantEmulatorTest, StepResponseMatchesAnalyticFopdt) {
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config(), bus);
  const double u = 5.0;  // 50 % of full_scale_units 10
  const double counts_per_rad = 1048576.0 / (2.0 * kPi);
  double worst_true = 0.0, worst_reported = 0.0;
  for (int k = 0; k < 6000; ++k) {
    ASSERT_TRUE(bus.push_frame(valve_frame(50.0)));  // one command per tick, as pdrd sends them
    emu.step_tick();
    const PlantSample& s = emu.last_sample();
    const double t = k * kTs;
    ASSERT_DOUBLE_EQ(s.t_s, t);
    ASSERT_DOUBLE_EQ(s.u_applied, u);
    ASSERT_FALSE(s.fail_safe);
    const double expected = step_response(u, t);
    if (t <= kL) {
      ASSERT_EQ(s.y_true_rad_s, 0.0) << "before the dead time, k = " << k;
    }
    worst_true = std::max(worst_true, std::abs(s.y_true_rad_s - expected));
    worst_reported = std::max(worst_reported, std::abs(s.y_reported_rad_s - expected));
    // The encoder's angle is the exact integral of y, in counts (round to nearest).
    ASSERT_LE(std::abs(static_cast<double>(s.position_counts) - step_angle(u, t) * counts_per_rad), 0.5 + 1e-6)
        << "k = " << k;
  }
  EXPECT_LT(worst_true, 1e-9);                      // exact ZOH: rounding only
  EXPECT_LE(worst_reported, 0.5 * kScale + 1e-9);   // the frame's quantum
  EXPECT_GT(emu.y_rad_s(), 0.99 * kK * u * (1.0 - std::exp(-(6.0 - kL) / kT)));
}

TEST(PlantEmulatorTest, AnswersEachSyncWithOneEncoderFrameOfTheCurrentOutput) {
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config(), bus);
  const can::EncoderLayout layout{};
  int syncs = 0;
  for (int k = 0; k < 3000; ++k) {
    ASSERT_TRUE(bus.push_frame(valve_frame(-80.0)));
    const bool sync = k % 7 == 3;  // SYNCs on some ticks only: no tick answers without one
    if (sync) {
      ASSERT_TRUE(bus.push_frame(sync_frame()));
    }
    const std::size_t before = bus.sent().size();
    emu.step_tick();
    ASSERT_EQ(bus.sent().size() - before, sync ? 1u : 0u) << "k = " << k;
    if (!sync) continue;
    ++syncs;
    const can::EncoderReading r = can::decode_encoder(bus.sent().back().frame, layout);
    ASSERT_EQ(r.status, can::CodecStatus::Ok);
    // The reply of tick k carries y at t = k Ts (the state before this tick's step).
    const double y = step_response(u_of(-80.0), k * kTs);
    ASSERT_NEAR(r.velocity_rad_s, y, 0.5 * kScale + 1e-9) << "k = " << k;
    ASSERT_EQ(r.velocity_rad_s, emu.last_sample().y_reported_rad_s);
    ASSERT_EQ(r.position_counts, emu.last_sample().position_counts);
  }
  EXPECT_EQ(emu.counters().syncs_received, static_cast<std::uint64_t>(syncs));
  EXPECT_EQ(emu.counters().syncs_answered, static_cast<std::uint64_t>(syncs));
  EXPECT_LT(emu.last_sample().position_counts, 0);  // turning backwards
}

TEST(PlantEmulatorTest, VelocityQuantumRoundsTheReportedVelocity) {
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config({"encoder.velocity_quantum_rad_s=0.01"}), bus);
  for (int k = 0; k < 3000; ++k) {
    ASSERT_TRUE(bus.push_frame(valve_frame(30.0)));
    ASSERT_TRUE(bus.push_frame(sync_frame()));
    emu.step_tick();
    const can::EncoderReading r = can::decode_encoder(bus.sent().back().frame, can::EncoderLayout{});
    ASSERT_EQ(r.status, can::CodecStatus::Ok);
    const double y = emu.last_sample().y_true_rad_s;
    ASSERT_NEAR(r.velocity_rad_s, std::round(y / 0.01) * 0.01, 1e-9);
    ASSERT_LE(std::abs(r.velocity_rad_s - y), 0.005 + 1e-9);
  }
  bus.clear_sent();
}

TEST(PlantEmulatorTest, EncoderNoiseIsWhiteOfItsRmsSeededAndOnTheReportOnly) {
  // The reported speed − the true one: mean 0, rms as configured (within 3 % over 20000 draws, about
  // 6 standard errors of an rms), uncorrelated from step to step; the plant itself unchanged; the
  // same seed the same draws.
  const auto run = [](std::uint64_t seed, std::vector<double>& err, std::vector<double>& truth) {
    can::FakeBus bus = make_bus();
    PlantEmulator emu(make_config({"encoder.noise_rms_rad_s=0.01", "encoder.noise_seed=" + std::to_string(seed)}), bus);
    for (int k = 0; k < 20000; ++k) {
      ASSERT_TRUE(bus.push_frame(valve_frame(30.0)));
      ASSERT_TRUE(bus.push_frame(sync_frame()));
      emu.step_tick();
      const can::EncoderReading r = can::decode_encoder(bus.sent().back().frame, can::EncoderLayout{});
      ASSERT_EQ(r.status, can::CodecStatus::Ok);
      ASSERT_EQ(r.velocity_rad_s, emu.last_sample().y_reported_rad_s);
      err.push_back(r.velocity_rad_s - emu.last_sample().y_true_rad_s);
      truth.push_back(emu.last_sample().y_true_rad_s);
      bus.clear_sent();
    }
  };
  std::vector<double> e1, t1, e2, t2, e3, t3;
  run(7, e1, t1);
  run(7, e2, t2);
  run(8, e3, t3);
  EXPECT_EQ(e1, e2);
  EXPECT_NE(e1, e3);
  EXPECT_EQ(t1, t3) << "the noise is on the report, not in the plant";
  double mean = 0.0, var = 0.0, lag1 = 0.0;
  for (double x : e1) mean += x / static_cast<double>(e1.size());
  for (std::size_t k = 0; k < e1.size(); ++k) {
    var += (e1[k] - mean) * (e1[k] - mean) / static_cast<double>(e1.size());
    if (k > 0) lag1 += (e1[k] - mean) * (e1[k - 1] - mean) / static_cast<double>(e1.size());
  }
  EXPECT_NEAR(mean, 0.0, 4.0 * 0.01 / std::sqrt(20000.0));
  EXPECT_NEAR(std::sqrt(var), 0.01, 0.03 * 0.01);
  EXPECT_LT(std::abs(lag1 / var), 4.0 / std::sqrt(20000.0));
}

TEST(PlantEmulatorTest, PositionWrapsAsAnInt32) {
  // At 2^32 counts/rev the int32 field spans one revolution: a fast plant (gain 100, T = 10 ms, no
  // dead time) at 50 rad/s wraps it about eight times a second.
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config({"plant={kind: fopdt, gain: 100, time_constant_s: 0.01, dead_time_s: 0}",
                                 "encoder.counts_per_rev=4294967296"}),
                    bus);
  const double u = u_of(5.0), gain = 100.0, tc = 0.01;  // 5 % spool
  int wraps = 0;
  std::int64_t previous = 0;
  for (int k = 0; k < 1000; ++k) {
    ASSERT_TRUE(bus.push_frame(valve_frame(5.0)));
    ASSERT_TRUE(bus.push_frame(sync_frame()));
    emu.step_tick();
    const std::int64_t c = emu.last_sample().position_counts;
    ASSERT_GE(c, INT32_MIN);
    ASSERT_LE(c, INT32_MAX);
    const can::EncoderReading r = can::decode_encoder(bus.sent().back().frame, can::EncoderLayout{});
    ASSERT_EQ(r.status, can::CodecStatus::Ok);
    ASSERT_EQ(r.position_counts, c);
    // The analytic angle K u (t - T(1 - e^{-t/T})) in counts, kept modulo 2^32 as an int32 counter
    // would: the low 32 bits agree within one count (rounding).
    const double t = k * kTs;
    const double theta = gain * u * (t - tc * (1.0 - std::exp(-t / tc)));
    const auto counts = static_cast<std::int64_t>(std::round(theta * 4294967296.0 / (2.0 * kPi)));
    const auto low = static_cast<std::uint32_t>(static_cast<std::uint64_t>(counts));
    const auto diff = static_cast<std::int32_t>(static_cast<std::uint32_t>(static_cast<std::int32_t>(c)) - low);
    ASSERT_LE(std::abs(diff), 1) << "k = " << k;
    if (c < previous) ++wraps;
    previous = c;
  }
  EXPECT_GE(wraps, 7);
  EXPECT_EQ(emu.counters().encoder_range_faults, 0u);
}

TEST(PlantEmulatorTest, VelocityOutsideTheFrameRangeIsACountedFaultNotAClampedReply) {
  can::FakeBus bus = make_bus();
  // The frame carries at most 1 rad/s; the plant reaches K · 10 = 3.1 rad/s.
  PlantEmulator emu(make_config({"frames.encoder.velocity.max=1", "frames.encoder.velocity.min=-1"}), bus);
  std::uint64_t faults_expected = 0;
  for (int k = 0; k < 6000; ++k) {
    ASSERT_TRUE(bus.push_frame(valve_frame(100.0)));
    ASSERT_TRUE(bus.push_frame(sync_frame()));
    const std::size_t before = bus.sent().size();
    emu.step_tick();
    if (std::abs(emu.last_sample().y_reported_rad_s) > 1.0) {
      ++faults_expected;
      ASSERT_EQ(bus.sent().size(), before) << "no reply with a clamped value";
    } else {
      ASSERT_EQ(bus.sent().size(), before + 1);
    }
    if (bus.sent().size() > 4000) bus.clear_sent();
  }
  EXPECT_GT(faults_expected, 1000u);
  EXPECT_EQ(emu.counters().encoder_range_faults, faults_expected);
  EXPECT_NE(emu.summary().find("encoder range faults " + std::to_string(faults_expected)), std::string::npos);
  EXPECT_NE(emu.summary().find("NOT sent"), std::string::npos);
}

TEST(PlantEmulatorTest, CommandTimeoutFailsSafeAfterExactlyTheTimeoutAndRecovers) {
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config({"valve.command_timeout_ms=100", "valve.fail_safe_percent=-5"}), bus);
  ASSERT_EQ(emu.timeout_steps(), 100);
  // Before any command: fail-safe, not counted as an activation.
  emu.step_tick();
  EXPECT_EQ(emu.valve_state(), ValveState::NoCommand);
  EXPECT_TRUE(emu.last_sample().fail_safe);
  EXPECT_DOUBLE_EQ(emu.last_sample().spool_percent, -5.0);
  // Commands on steps 1..10; the last one is handled at step 10.
  for (int k = 1; k <= 10; ++k) {
    ASSERT_TRUE(bus.push_frame(valve_frame(40.0)));
    emu.step_tick();
    ASSERT_EQ(emu.valve_state(), ValveState::Following);
  }
  // Followed through step 10 + 99, fail-safe from step 10 + 100 = t 110 ms.
  for (int k = 11; k < 110; ++k) {
    emu.step_tick();
    ASSERT_DOUBLE_EQ(emu.last_sample().spool_percent, spool_q(40.0)) << "k = " << k;
    ASSERT_FALSE(emu.last_sample().fail_safe);
  }
  emu.step_tick();
  EXPECT_DOUBLE_EQ(emu.last_sample().t_s, 0.110);
  EXPECT_TRUE(emu.last_sample().fail_safe);
  EXPECT_DOUBLE_EQ(emu.last_sample().spool_percent, -5.0);
  EXPECT_DOUBLE_EQ(emu.last_sample().u_applied, -0.5);
  EXPECT_EQ(emu.valve_state(), ValveState::TimedOut);
  EXPECT_EQ(emu.counters().timeouts, 1u);
  EXPECT_EQ(emu.counters().fail_safe_activations, 1u);
  // Latched: stays fail-safe without commands.
  for (int k = 111; k < 200; ++k) {
    emu.step_tick();
    ASSERT_TRUE(emu.last_sample().fail_safe);
  }
  EXPECT_EQ(emu.counters().timeouts, 1u);
  // The next valid frame ends it, in the step that handles it.
  ASSERT_TRUE(bus.push_frame(valve_frame(-20.0)));
  emu.step_tick();
  EXPECT_FALSE(emu.last_sample().fail_safe);
  EXPECT_DOUBLE_EQ(emu.last_sample().spool_percent, spool_q(-20.0));
  EXPECT_EQ(emu.valve_state(), ValveState::Following);
  EXPECT_EQ(emu.counters().fail_safe_activations, 1u);
}

TEST(PlantEmulatorTest, ControlWordWithoutEnableBitsFailsSafe) {
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config({"valve.enable_mask=0x0003"}), bus);
  ASSERT_TRUE(bus.push_frame(valve_frame(60.0, 0x0003)));
  emu.step_tick();
  EXPECT_EQ(emu.valve_state(), ValveState::Following);
  ASSERT_TRUE(bus.push_frame(valve_frame(60.0, 0x0001)));  // one of the two bits missing
  emu.step_tick();
  EXPECT_EQ(emu.valve_state(), ValveState::Disabled);
  EXPECT_TRUE(emu.last_sample().fail_safe);
  EXPECT_DOUBLE_EQ(emu.last_sample().spool_percent, 0.0);
  EXPECT_EQ(emu.counters().fail_safe_activations, 1u);
  EXPECT_EQ(emu.counters().valve_applied, 2u);  // a valid frame that commands fail-safe
  ASSERT_TRUE(bus.push_frame(valve_frame(60.0, 0x0007)));  // extra bits do not matter
  emu.step_tick();
  EXPECT_EQ(emu.valve_state(), ValveState::Following);
  EXPECT_DOUBLE_EQ(emu.last_sample().spool_percent, spool_q(60.0));
}

TEST(PlantEmulatorTest, RejectsBadValveFramesAndKeepsThePreviousCommand) {
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config({"valve.command_timeout_ms=50"}), bus);
  ASSERT_TRUE(bus.push_frame(valve_frame(25.0)));
  emu.step_tick();  // step 0: command handled
  ASSERT_DOUBLE_EQ(emu.last_sample().spool_percent, 25.0);

  can_frame short_dlc = valve_frame(90.0);
  short_dlc.len = 3;  // the spool's second byte is missing
  can_frame out_of_range = valve_frame(0.0);
  out_of_range.data[2] = 0x01;  // raw spool 16385 = +100.006 %
  out_of_range.data[3] = 0x40;
  can_frame remote = valve_frame(90.0);
  remote.can_id |= CAN_RTR_FLAG;
  std::uint64_t bad = 0;
  for (int k = 1; k < 50; ++k) {  // bad frames every step do not refresh the timeout
    for (const can_frame& f : {short_dlc, out_of_range, remote}) {
      ASSERT_TRUE(bus.push_frame(f));
      ++bad;
    }
    emu.step_tick();
    ASSERT_DOUBLE_EQ(emu.last_sample().spool_percent, 25.0) << "k = " << k;
  }
  EXPECT_EQ(emu.counters().valve_rejected, bad);
  EXPECT_EQ(emu.counters().valve_applied, 1u);
  ASSERT_TRUE(bus.push_frame(short_dlc));
  emu.step_tick();  // step 50 = 0 + timeout: fail-safe
  EXPECT_TRUE(emu.last_sample().fail_safe);
  EXPECT_EQ(emu.counters().timeouts, 1u);
  EXPECT_NE(emu.summary().find("rejected " + std::to_string(bad + 1)), std::string::npos) << emu.summary();
}

TEST(PlantEmulatorTest, SpoolSaturatesAtTheConfiguredLimit) {
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config({"valve.saturation_percent=60"}), bus);
  for (int k = 0; k < 5; ++k) {
    ASSERT_TRUE(bus.push_frame(valve_frame(80.0)));
    emu.step_tick();
    EXPECT_DOUBLE_EQ(emu.last_sample().spool_percent, 60.0);
    EXPECT_DOUBLE_EQ(emu.last_sample().u_applied, 6.0);
  }
  ASSERT_TRUE(bus.push_frame(valve_frame(-100.0)));
  emu.step_tick();
  EXPECT_DOUBLE_EQ(emu.last_sample().spool_percent, -60.0);
  EXPECT_DOUBLE_EQ(emu.last_sample().u_applied, -6.0);
  ASSERT_TRUE(bus.push_frame(valve_frame(59.0)));  // inside the limit: not saturated
  emu.step_tick();
  EXPECT_DOUBLE_EQ(emu.last_sample().spool_percent, spool_q(59.0));
  EXPECT_EQ(emu.counters().saturated_steps, 6u);
  // The plant sees the saturated input: steady state K · 6.
  for (int k = 0; k < 12000; ++k) {
    ASSERT_TRUE(bus.push_frame(valve_frame(100.0)));
    emu.step_tick();
  }
  EXPECT_NEAR(emu.y_rad_s(), kK * 6.0, 1e-4);
}

TEST(PlantEmulatorTest, DisturbanceHarmonicsAppearWithTheFopdtGainAndPhase) {
  // No command: u = 0, so y = G(s) e^{-Ls} d. Lines at 0.23 and 0.46 Hz; 100 s hold 23 and 46 cycles.
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config({"disturbance={harmonics: [{amplitude: 0.5, frequency_hz: 0.23, phase_rad: 0},"
                                 " {amplitude: 0.25, frequency_hz: 0.46, phase_rad: 0.5}]}"}),
                    bus);
  const int settle = 30000, n = 100000;
  for (int k = 0; k < settle; ++k) emu.advance();
  struct Line {
    double f_hz, amplitude, phase_rad;
    std::complex<double> acc{0.0};
  };
  std::vector<Line> lines = {{0.23, 0.5, 0.0}, {0.46, 0.25, 0.5}, {0.37, 0.0, 0.0}, {0.69, 0.0, 0.0}};
  for (int i = 0; i < n; ++i) {
    const double t = (settle + i) * kTs;
    const double y = emu.y_rad_s();
    for (Line& l : lines) l.acc += y * std::polar(1.0, -2.0 * kPi * l.f_hz * t);
    emu.advance();
  }
  for (const Line& l : lines) {
    const std::complex<double> measured = l.acc * (2.0 / n);  // B e^{j(ψ - π/2)} for B sin(ωt + ψ)
    if (l.amplitude == 0.0) {
      EXPECT_LT(std::abs(measured), 1e-4) << "no line at " << l.f_hz << " Hz";
      continue;
    }
    const double w = 2.0 * kPi * l.f_hz;
    // FOPDT K e^{-jωL}/(jωT + 1); the ZOH staircase of the sampled d adds a delay of Ts/2.
    const std::complex<double> g = kK * std::polar(1.0, -w * (kL + 0.5 * kTs)) / std::complex<double>(1.0, w * kT);
    const std::complex<double> expected = l.amplitude * g * std::polar(1.0, l.phase_rad - 0.5 * kPi);
    EXPECT_NEAR(std::abs(measured) / std::abs(expected), 1.0, 1e-4) << l.f_hz << " Hz";
    EXPECT_NEAR(std::arg(measured / expected), 0.0, 1e-4) << l.f_hz << " Hz";
  }
}

TEST(PlantEmulatorTest, SpeedProportionalDisturbanceScalesWithSpeed) {
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config({"disturbance={harmonics: [{amplitude: 0.5, frequency_hz: 0.23}],"
                                 " speed_proportional: {reference_speed_rad_s: 0.8}}"}),
                    bus);
  const config::PlantConfig& pc = emu.settings();
  for (int k = 0; k < 8000; ++k) {
    ASSERT_TRUE(bus.push_frame(valve_frame(50.0)));
    emu.step_tick();
    const PlantSample& s = emu.last_sample();
    const double periodic = plant::Disturbance::periodic_reference(pc.disturbance, s.t_s);
    ASSERT_NEAR(s.d, periodic * std::abs(s.y_true_rad_s) / 0.8, 1e-9) << "k = " << k;
  }
  EXPECT_GT(emu.y_rad_s(), 1.0);  // the scaling was exercised above |y| = reference speed
}

TEST(PlantEmulatorTest, SyncTimingAdvancesExactlyOneSyncPeriodPerSync) {
  can::FakeBus bus = make_bus();
  Recorder rec;
  PlantEmulator emu(make_config({"timing=sync", "sync_period_us=5000"}), bus, &rec);
  // No SYNC, no plant time, however often the bus is polled or ticked.
  for (int i = 0; i < 100; ++i) EXPECT_EQ(emu.poll(), 0);
  for (int i = 0; i < 100; ++i) emu.step_tick();
  EXPECT_EQ(emu.counters().plant_steps, 0u);

  // A command, then SYNCs (several per poll too): the reply to SYNC j carries y(j · 5 ms).
  const int n_sync = 400;
  int pushed = 0;
  for (int poll = 0; pushed < n_sync; ++poll) {
    const int burst = 1 + poll % 3;
    for (int b = 0; b < burst && pushed < n_sync; ++b, ++pushed) {
      ASSERT_TRUE(bus.push_frame(valve_frame(50.0)));
      ASSERT_TRUE(bus.push_frame(sync_frame()));
    }
    (void)emu.poll();
  }
  EXPECT_EQ(emu.counters().syncs_answered, static_cast<std::uint64_t>(n_sync));
  EXPECT_EQ(emu.counters().plant_steps, static_cast<std::uint64_t>(5 * n_sync));
  EXPECT_DOUBLE_EQ(emu.t_s(), n_sync * 0.005);
  ASSERT_EQ(bus.sent().size(), static_cast<std::size_t>(n_sync));
  for (int j = 1; j <= n_sync; ++j) {
    const can::EncoderReading r = can::decode_encoder(bus.sent()[static_cast<std::size_t>(j - 1)].frame, {});
    ASSERT_EQ(r.status, can::CodecStatus::Ok);
    ASSERT_NEAR(r.velocity_rad_s, step_response(5.0, j * 0.005), 0.5 * kScale + 1e-9) << "SYNC " << j;
  }
  ASSERT_EQ(rec.samples.size(), static_cast<std::size_t>(5 * n_sync));
  for (std::size_t i = 0; i < rec.samples.size(); ++i) ASSERT_DOUBLE_EQ(rec.samples[i].t_s, static_cast<double>(i) * kTs);
}

TEST(PlantEmulatorTest, SyncTimingAppliesTheValveFramesReceivedBeforeEachSync) {
  can::FakeBus bus = make_bus();
  Recorder rec;
  PlantEmulator emu(make_config({"timing=sync", "sync_period_us=3000"}), bus, &rec);
  for (const can_frame& f : {valve_frame(50.0), sync_frame(), valve_frame(-50.0), valve_frame(-30.0), sync_frame(),
                             valve_frame(10.0)})
    ASSERT_TRUE(bus.push_frame(f));
  EXPECT_EQ(emu.poll(), 6);
  ASSERT_EQ(rec.samples.size(), 6u);
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(rec.samples[static_cast<std::size_t>(i)].spool_percent, 50.0);
  for (int i = 3; i < 6; ++i) EXPECT_DOUBLE_EQ(rec.samples[static_cast<std::size_t>(i)].spool_percent, spool_q(-30.0));
  // The last frame came after the second SYNC: it waits for the third.
  ASSERT_TRUE(bus.push_frame(sync_frame()));
  (void)emu.poll();
  EXPECT_DOUBLE_EQ(rec.samples.back().spool_percent, spool_q(10.0));
}

TEST(PlantEmulatorTest, SyncTimingTimeoutCountsPlantTime) {
  can::FakeBus bus = make_bus();
  Recorder rec;
  PlantEmulator emu(make_config({"timing=sync", "sync_period_us=10000", "valve.command_timeout_ms=30"}), bus, &rec);
  ASSERT_TRUE(bus.push_frame(valve_frame(50.0)));  // handled at step 0
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(bus.push_frame(sync_frame()));  // steps 10 i .. 10 i + 9
    (void)emu.poll();
  }
  ASSERT_EQ(rec.samples.size(), 40u);
  for (std::size_t k = 0; k < 30; ++k) ASSERT_FALSE(rec.samples[k].fail_safe) << "k = " << k;
  for (std::size_t k = 30; k < 40; ++k) ASSERT_TRUE(rec.samples[k].fail_safe) << "k = " << k;
  EXPECT_EQ(emu.counters().timeouts, 1u);
}

TEST(PlantEmulatorTest, RejectsSyncWithWrongDlcAndIgnoresOtherIds) {
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config(), bus);
  can_frame long_sync = sync_frame();
  long_sync.len = 1;
  can_frame other{};
  other.can_id = 0x123;
  ASSERT_TRUE(bus.push_frame(long_sync));
  ASSERT_TRUE(bus.push_frame(other));
  ASSERT_TRUE(bus.push_error_frame(CAN_ERR_CRTL));
  emu.step_tick();
  EXPECT_TRUE(bus.sent().empty());
  EXPECT_EQ(emu.counters().syncs_rejected, 1u);
  EXPECT_EQ(emu.counters().ignored_frames, 1u);
  EXPECT_EQ(emu.counters().rx_error_frames, 1u);
}

TEST(PlantEmulatorTest, CountsReplyTransmitFaults) {
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config(), bus);
  bus.fail_sends(can::TxStatus::QueueFull, 2);
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(bus.push_frame(sync_frame()));
    emu.step_tick();
  }
  EXPECT_EQ(emu.counters().tx_faults, 2u);
  EXPECT_EQ(emu.counters().syncs_answered, 1u);
}

TEST(PlantEmulatorTest, SameSeedGivesTheSameRun) {
  auto run = [](std::uint64_t seed) {
    can::FakeBus bus = make_bus();
    Recorder rec;
    PlantEmulator emu(make_config({"disturbance={noise: {rms: 0.1, bandwidth_hz: 0.3, seed: " + std::to_string(seed) +
                                   "}}"}),
                      bus, &rec);
    for (int k = 0; k < 3000; ++k) {
      (void)bus.push_frame(valve_frame(20.0));
      emu.step_tick();
    }
    std::vector<double> y;
    for (const PlantSample& s : rec.samples) y.push_back(s.y_true_rad_s);
    return y;
  };
  EXPECT_EQ(run(7), run(7));
  EXPECT_NE(run(7), run(8));
}

TEST(PlantEmulatorTest, RejectsAnInconsistentHandMadeConfig) {
  can::FakeBus bus = make_bus();
  config::PlantConfig pc = make_config();
  pc.valve.fail_safe_percent = 120.0;
  EXPECT_THROW({ PlantEmulator emu(pc, bus); }, std::invalid_argument);
  pc = make_config();
  pc.frames.valve.spool.id = pc.frames.sync.id;
  pc.frames.valve.control_word.id = pc.frames.sync.id;
  EXPECT_THROW({ PlantEmulator emu(pc, bus); }, std::invalid_argument);
  pc = make_config({"timing=sync"});
  pc.sync_period_us = 1500;
  EXPECT_THROW({ PlantEmulator emu(pc, bus); }, std::invalid_argument);
}

TEST(PlantEmulatorTest, StepDoesNotAllocate) {
  can::FakeBus bus = make_bus();
  PlantEmulator emu(make_config({"disturbance={harmonics: [{amplitude: 0.5, frequency_hz: 0.23}],"
                                 " noise: {rms: 0.1, bandwidth_hz: 0.3, seed: 1}}"}),
                    bus);
  const can_frame v = valve_frame(50.0), s = sync_frame();
  test::AllocationCounter guard;
  for (int k = 0; k < 2000; ++k) {
    (void)bus.push_frame(v);
    (void)bus.push_frame(s);
    emu.step_tick();
  }
  EXPECT_EQ(guard.allocations(), 0u);
  EXPECT_EQ(guard.deallocations(), 0u);
}

}  // namespace
}  // namespace pdr::plant_emulator
