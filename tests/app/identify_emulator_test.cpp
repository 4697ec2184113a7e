// Issue 12's accuracy table, on the emulator: pdrd's RT loop and supervisor (a real ControlLoop,
// the Identifier, `identify` through Supervisor::handle) against pdr-plant's PlantEmulator (the
// hydraulic axis integrated at 1 kHz, the valve taking pdrd's RPDO, the encoder answering its SYNC
// with the speed rounded to the frame's 1e-4 rad/s), wired in one process over two FakeBuses, plant
// time locked to pdrd's SYNC. The emulator's encoder adds white noise of rms 1 % or 5 % of the
// step response (a new seed per run). The truth: the emulator's model — the manipulator's FOPDT
// K 0.3103, T 0.8681, L 0.8342, and example (a)'s IPDT 1/s e^{-8s} — and the CAN path's own delay
// in L, which here is none: pdrd sends u(k), then the SYNC of cycle k; the plant follows u(k) for
// one period and answers; pdrd reads that in cycle k + 1 — y(k + 1) answers u(k), the model's own
// convention (checked first, without noise: L_eff = L). Bounds (issue
// 12): 1 % noise, K and T within 2 %, L within 1 % of L or one sample; 5 % noise, 5 % and 2 %;
// the relay at 1 %, T and L within 2 %; the IPDT within the same bounds. The spread over the seeds
// is printed.
#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "app/identifier.hpp"
#include "app/supervisor_rig.hpp"
#include "can/fake_bus.hpp"
#include "config/plant_config.hpp"
#include "plant_emulator/plant_emulator.hpp"

namespace pdr::app {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;

/// A plant and the experiment run on it.
struct Axis {
  const char* name;
  const char* model;  ///< the plant's and the first controller's model (YAML flow map)
  double k, t, l;     ///< the truth (t = 0: IPDT)
  int rate_hz;        ///< pdrd's loop
  double response;    ///< the step (bump) response the noise is a fraction of
};
constexpr Axis kManipulator{"manipulator", "{kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}",
                            0.3103, 0.8681, 0.8342, 250, 0.3103 * 1.0};
// The bump of 0.1 for one L raises y by K 0.1 L = 0.8.
constexpr Axis kExampleA{"(a) 1/s e^{-8s}", "{kind: ipdt, gain: 1, time_constant_s: 1, dead_time_s: 8}", 1.0, 0.0, 8.0,
                         20, 0.8};

std::string daemon_yaml(const Axis& a) {
  return "loop: {rate_hz: " + std::to_string(a.rate_hz) +
         "}\n"
         "realtime: {enabled: false}\n"
         "bus: {transport: udp, udp: {local: \"127.0.0.1:1\", peer: \"127.0.0.1:2\"}}\n"
         "model: " + std::string(a.model) +
         "\n"
         "reference: {value: 0.8, rate_limit_per_s: 0.5}\n"
         "controller: {kind: astrom, lambda: " + (a.t > 0.0 ? "0.5" : "8") +
         ", tau_s: 3.5, output_limits: [-10, 10]}\n"
         "telemetry: {cycle_ring: 16384, event_ring: 1024}\n"
         "control: {enabled: false}\n"
         "safety: {encoder_timeout_ms: " + std::to_string(3000 / a.rate_hz) + "}\n";  // three periods
}

std::string plant_yaml(const Axis& a, double noise_rms, std::uint64_t seed) {
  return "sample_rate_hz: 1000\ntiming: sync\nsync_period_us: " + std::to_string(1000000 / a.rate_hz) +
         "\nplant: " + a.model +
         "\nvalve: {full_scale_units: 10, fail_safe_percent: 0}\n"
         "encoder: {counts_per_rev: 1048576, noise_rms_rad_s: " + std::to_string(noise_rms) +
         ", noise_seed: " + std::to_string(seed) +
         "}\n"
         "bus: {transport: udp, udp: {local: \"127.0.0.1:3\", peer: \"127.0.0.1:4\"}}\n";
}

/// pdrd and pdr-plant in one process.
struct Bench {
  Bench(const Axis& a, double noise_rms, std::uint64_t seed)
      : ts(1.0 / a.rate_hz),
        rig(test::SupervisorRig::FromYaml{}, daemon_yaml(a)),
        plant_cfg(config::parse_plant_config(plant_yaml(a, noise_rms, seed), "plant.yaml")),
        plant_bus(can::FakeBus::Config{.rx_capacity = 256, .tx_capacity = 256, .cycle_period = rig.config.loop.period}),
        plant(plant_cfg, plant_bus) {
    spdlog::set_level(spdlog::level::off);
  }
  /// One period: pdrd's cycle, its frames to the plant (which advances on the SYNC and answers),
  /// the answer back for pdrd's next cycle; the supervisor every 20 ms of loop time.
  void cycle() {
    rig.bus.clear_sent();
    rig.loop.run_cycle(std::chrono::nanoseconds(k * rig.config.loop.period.count()), 0ns);
    ++k;
    for (const auto& s : rig.bus.sent()) ASSERT_TRUE(plant_bus.push_frame(s.frame));
    (void)plant.poll();
    for (const auto& s : plant_bus.sent()) ASSERT_TRUE(rig.bus.push_frame(s.frame));
    plant_bus.clear_sent();
    if (k % std::max<std::int64_t>(1, std::llround(0.02 / ts)) == 0) rig.supervisor->pass(Supervisor::Clock::now(), nullptr);
  }
  void run(double s) {
    for (int i = 0; i < static_cast<int>(s / ts); ++i) cycle();
  }
  /// `identify` with these arguments, then cycles until it is done or failed (the fit runs on the
  /// Identifier's worker in wall time: meanwhile a cycle per ms, for at most 120 s of wall time).
  const analysis::Identification* identify(json msg, double max_s) {
    msg["cmd"] = "identify";
    ControlRequest r;
    r.cmd = "identify";
    r.msg = msg;
    const json q = rig.supervisor->handle(r);
    EXPECT_TRUE(q.contains("serial")) << q.dump();
    const Identifier& id = rig.supervisor->identifier();
    const auto wall_limit = std::chrono::steady_clock::now() + 120s;
    for (int i = 0; i < static_cast<int>(max_s / ts) || id.state() == Identifier::State::Fitting; ++i) {
      cycle();
      if (id.state() == Identifier::State::Done || id.state() == Identifier::State::Failed) break;
      if (id.state() == Identifier::State::Fitting) {
        rig.supervisor->pass(Supervisor::Clock::now(), nullptr);
        std::this_thread::sleep_for(1ms);
      }
      if (std::chrono::steady_clock::now() > wall_limit) break;
    }
    EXPECT_EQ(id.state(), Identifier::State::Done) << id.reason();
    return id.result();
  }

  double ts;
  test::SupervisorRig rig;
  config::PlantConfig plant_cfg;
  can::FakeBus plant_bus;
  plant_emulator::PlantEmulator plant;
  std::int64_t k = 0;
};

json step_experiment(const Axis& a, double noise_rms) {
  // The steady band: the noise's extremes over the window (about ±4.5σ) and a little settling.
  const double band = std::max(0.02, 6.0 * noise_rms);
  if (a.t > 0.0)
    return {{"kind", "step"}, {"step_u", 1.0}, {"max_excursion", 0.6}, {"duration_s", 15.0}, {"lead_s", 3.0},
            {"steady_band", band}, {"steady_window_s", 3.0}, {"settle_timeout_s", 60.0}};
  // The bump: one L of 0.1, 20 s still before it (u_b is seen only there), 24 s at rest after.
  return {{"kind", "step"},         {"step_u", 0.1},  {"pulse_s", 8.0},         {"max_excursion", 1.5},
          {"duration_s", 32.0},     {"lead_s", 20.0}, {"steady_band", band},    {"steady_window_s", 10.0},
          {"settle_timeout_s", 120.0}, {"model", "ipdt"}};
}

struct Errors {
  std::vector<double> k, t, l;  // relative (K, T) and absolute (L − L_eff, s)
  void print(const char* what, int seeds) const {
    const auto stats = [](const std::vector<double>& v) {
      double m = 0.0, sd = 0.0, worst = 0.0;
      for (double x : v) m += x / static_cast<double>(v.size());
      for (double x : v) {
        sd += (x - m) * (x - m) / static_cast<double>(std::max<std::size_t>(1, v.size() - 1));
        worst = std::max(worst, std::abs(x));
      }
      return std::array<double, 3>{m, std::sqrt(sd), worst};
    };
    const auto sk = stats(k), sl = stats(l);
    std::printf("%s, %d seeds: K %+.3f %% ± %.3f %% (worst %.3f %%)", what, seeds, 100 * sk[0], 100 * sk[1], 100 * sk[2]);
    if (!t.empty()) {
      const auto st = stats(t);
      std::printf(", T %+.3f %% ± %.3f %% (worst %.3f %%)", 100 * st[0], 100 * st[1], 100 * st[2]);
    }
    std::printf(", L − L_eff %+.2f ms ± %.2f ms (worst %.2f ms)\n", 1e3 * sl[0], 1e3 * sl[1], 1e3 * sl[2]);
  }
};

/// The path's delay, measured without noise: L_eff − L, which must be none.
void path_adds_no_delay(const Axis& a) {
  Bench b(a, 0.0, 1);
  b.run(a.t > 0.0 ? 15.0 : 60.0);
  const analysis::Identification* id = b.identify(step_experiment(a, 0.0), 200.0);
  ASSERT_NE(id, nullptr);
  const double delay = id->fit.dead_time.value - a.l;
  std::printf("%s without noise: K %+.4f %%, L − L_plant = %.3f ms (Ts %.1f ms)\n", a.name, 100 * (id->fit.gain.value / a.k - 1),
              1e3 * delay, 1e3 * b.ts);
  EXPECT_NEAR(delay, 0.0, 0.05 * b.ts) << id->report();
  // K to the valve's resolution: the record holds u as computed, the valve gets it in counts of
  // 100/16384 % of its stroke (10 units): Δu is known to one count.
  const double count = 10.0 * (100.0 / 16384.0) / 100.0;
  const double du = step_experiment(a, 0.0)["step_u"].get<double>();
  EXPECT_NEAR(id->fit.gain.value, a.k, count / du * a.k) << id->report();
  if (a.t > 0.0) {
    EXPECT_NEAR(id->fit.time_constant.value, a.t, 1e-3 * a.t) << id->report();
  }
}

void step_over_seeds(const Axis& a, double noise, double kt_bound, double l_bound, int seeds) {
  Errors e;
  for (int seed = 1; seed <= seeds; ++seed) {
    const double rms = noise * a.response;
    Bench b(a, rms, static_cast<std::uint64_t>(seed));
    b.run(a.t > 0.0 ? 15.0 : 60.0);
    const analysis::Identification* id = b.identify(step_experiment(a, rms), 200.0);
    ASSERT_NE(id, nullptr) << a.name << " seed " << seed;
    const analysis::ModelFit& f = id->fit;
    const double l_eff = a.l;
    e.k.push_back(f.gain.value / a.k - 1);
    if (a.t > 0.0) e.t.push_back(f.time_constant.value / a.t - 1);
    e.l.push_back(f.dead_time.value - l_eff);
    EXPECT_LE(std::abs(e.k.back()), kt_bound) << a.name << " seed " << seed << "\n" << id->report();
    if (a.t > 0.0) {
      EXPECT_LE(std::abs(e.t.back()), kt_bound) << a.name << " seed " << seed << "\n" << id->report();
    }
    EXPECT_LE(std::abs(e.l.back()), std::max(l_bound * a.l, b.ts)) << a.name << " seed " << seed << "\n" << id->report();
    EXPECT_TRUE(f.lines.empty()) << "white noise has no lines\n" << id->report();
  }
  const std::string what = std::string(a.name) + (a.t > 0.0 ? " step" : " bump") + " on the emulator, " +
                           std::to_string(static_cast<int>(std::lround(100 * noise))) + " % noise";
  e.print(what.c_str(), seeds);
}

TEST(IdentifyEmulatorTest, TheCanPathAddsNoDelayToTheModelsConvention) {
  path_adds_no_delay(kManipulator);
  path_adds_no_delay(kExampleA);
}

TEST(IdentifyEmulatorTest, StepOfTheManipulatorWithinTheIssuesBoundsOverSeeds) {
  step_over_seeds(kManipulator, 0.01, 0.02, 0.01, 20);
  step_over_seeds(kManipulator, 0.05, 0.05, 0.02, 20);
}

TEST(IdentifyEmulatorTest, BumpOfExampleAAsIpdtWithinTheSameBoundsOverSeeds) {
  step_over_seeds(kExampleA, 0.01, 0.02, 0.01, 20);
  step_over_seeds(kExampleA, 0.05, 0.05, 0.02, 20);
}

TEST(IdentifyEmulatorTest, RelayOfTheManipulatorGivesTAndLWithinTwoPercentOverSeeds) {
  Errors e;
  constexpr int kSeeds = 20;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const double rms = 0.01 * kManipulator.k * 1.0;  // 1 % of K d_high
    Bench b(kManipulator, rms, static_cast<std::uint64_t>(seed));
    b.run(15.0);
    const analysis::Identification* id =
        b.identify({{"kind", "relay"}, {"d_high", 1.0}, {"d_low", 0.6}, {"hysteresis", 3.0 * rms}, {"max_excursion", 0.6},
                    {"duration_s", 30.0}, {"lead_s", 2.0}, {"steady_band", 0.04}, {"steady_window_s", 3.0}},
                   80.0);
    ASSERT_NE(id, nullptr) << "seed " << seed;
    ASSERT_TRUE(id->relay.has_value());
    const double l_eff = kManipulator.l;
    e.k.push_back(id->fit.gain.value / kManipulator.k - 1);
    e.t.push_back(id->fit.time_constant.value / kManipulator.t - 1);
    e.l.push_back(id->fit.dead_time.value - l_eff);
    EXPECT_LE(std::abs(e.t.back()), 0.02) << "seed " << seed << "\n" << id->report();
    EXPECT_LE(std::abs(e.l.back()), 0.02 * kManipulator.l) << "seed " << seed << "\n" << id->report();
    EXPECT_LE(std::abs(e.k.back()), 0.02) << "seed " << seed << "\n" << id->report();
    EXPECT_FALSE(id->relay_disagrees) << id->report();
  }
  e.print("manipulator relay on the emulator, 1 % noise", kSeeds);
}

}  // namespace
}  // namespace pdr::app
