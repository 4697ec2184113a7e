// The supervisor's identification duty end to end, in process: `identify` through
// Supervisor::handle, the experiment run by a real ControlLoop on the manipulator's model (the
// paper's example (c), K 0.3103, T 0.8681, L 0.8342, at 250 Hz over a FakeBus, with noise on the
// encoder's speed), the record collected and fitted by the Identifier, the λ proposed, the files
// written — and pdr-identify's reading of that CSV giving the same model. Expectations: the model
// the plant was built from, within issue 12's accuracy bounds for 1 % noise.
#include "app/identifier.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "can/encoder_codec.hpp"
#include "can/valve_codec.hpp"
#include "control/plant_model.hpp"
#include "offline_sim/identify.hpp"
#include "app/supervisor_rig.hpp"
#include "support/temp_dir.hpp"

namespace pdr::app {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
constexpr double kK = 0.3103, kT = 0.8681, kL = 0.8342;
constexpr double kTs = 1.0 / 250.0;

std::string yaml(const std::string& dir) {
  return test::daemon_yaml("astrom", "auto", 250, "{value: 0.8, rate_limit_per_s: 0.5}") +
         "identification: {record_dir: " + dir + "}\n";
}

/// The axis: the RT loop and the supervisor on the manipulator's FOPDT; the encoder's speed with
/// white noise of rms `noise` (a deterministic generator: the same run every time).
struct Axis {
  Axis(const std::string& dir, double noise_rms)
      : rig(test::SupervisorRig::FromYaml{}, yaml(dir)),
        plant(control::PlantModel::zoh(rig.config.controller.model.rational(), rig.config.controller.model.dead_time_s, kTs)),
        noise(noise_rms) {}

  double gauss() {  // Box–Muller on a 64-bit LCG
    const auto uni = [this] {
      state = state * 6364136223846793005ULL + 1442695040888963407ULL;
      return (static_cast<double>(state >> 11) + 0.5) / 9007199254740992.0;
    };
    const double a = uni(), b = uni();
    return std::sqrt(-2.0 * std::log(a)) * std::cos(2.0 * M_PI * b);
  }
  void cycle() {
    rig.bus.clear_sent();
    rig.loop.run_cycle(std::chrono::nanoseconds(k * rig.config.loop.period.count()), 0ns);
    ++k;
    for (const auto& f : rig.bus.sent()) {
      const can::ValveCommand v = can::decode_valve(f.frame, rig.config.loop.frames.valve);
      if (v.status == can::CodecStatus::Ok) spool = v.spool_percent;
    }
    plant.update(spool / 10.0);
    can_frame f{};
    EXPECT_EQ(can::encode_encoder(0, plant.output() + noise * gauss(), rig.config.loop.frames.encoder, f),
              can::CodecStatus::Ok);
    EXPECT_TRUE(rig.bus.push_frame(f));
    if (k % 5 == 0) rig.supervisor->pass(Supervisor::Clock::now(), nullptr);
  }
  json request(const json& msg) {
    ControlRequest r;
    r.cmd = msg["cmd"].get<std::string>();
    r.msg = msg;
    return rig.supervisor->handle(r);
  }
  /// Cycles until the identification is done or failed (or `max_s` of loop time).
  /// The fit runs on the Identifier's worker in wall time: while it fits, the loop goes on (a
  /// cycle, then 1 ms of wall time), for at most 120 s of wall time (a sanitizer build is slow).
  Identifier::State run_until_finished(double max_s) {
    const auto wall_limit = std::chrono::steady_clock::now() + 120s;
    for (int i = 0; i < static_cast<int>(max_s / kTs) || fitting(); ++i) {
      cycle();
      const auto st = rig.supervisor->identifier().state();
      if (st == Identifier::State::Done || st == Identifier::State::Failed) return st;
      if (st == Identifier::State::Fitting) {
        rig.supervisor->pass(Supervisor::Clock::now(), nullptr);
        std::this_thread::sleep_for(1ms);
      }
      if (std::chrono::steady_clock::now() > wall_limit) break;
    }
    return rig.supervisor->identifier().state();
  }
  bool fitting() const { return rig.supervisor->identifier().state() == Identifier::State::Fitting; }

  test::SupervisorRig rig;
  control::PlantModel plant;
  double noise;
  std::uint64_t state = 0x9E3779B97F4A7C15ULL;
  std::int64_t k = 0;
  double spool = 0.0;
};

/// A POSIX shell's words of `command`: blanks separate words, single quotes quote, a backslash
/// outside them makes the next character literal (pdrd writes a quote as '\\'').
std::vector<std::string> shell_words(const std::string& command) {
  std::vector<std::string> words;
  std::string w;
  bool in_word = false, quoted = false, escaped = false;
  for (char c : command) {
    if (escaped) {
      w += c;
      escaped = false;
    } else if (quoted) {
      if (c == '\'') quoted = false;
      else w += c;
    } else if (c == '\'') {
      quoted = in_word = true;
    } else if (c == '\\') {
      escaped = in_word = true;
    } else if (c == ' ') {
      if (in_word) words.push_back(w);
      w.clear();
      in_word = false;
    } else {
      w += c;
      in_word = true;
    }
  }
  if (in_word) words.push_back(w);
  return words;
}

/// What pdr-identify does with the command the `identification` reply printed.
analysis::Identification run_offline_command(const std::string& command, const std::string& csv) {
  const std::vector<std::string> words = shell_words(command);
  EXPECT_GE(words.size(), 2u);
  EXPECT_EQ(words.at(0), "pdr-identify");
  EXPECT_EQ(words.at(1), csv);
  const sim::IdentifyCommand c = sim::parse_identify_command({words.begin() + 1, words.end()});
  return sim::identify(sim::read_record(c.record_path, c.columns), c.options);
}

TEST(IdentifierTest, StepThroughPdrdGivesTheModelWithinTheBoundsAndTheSameAsPdrIdentify) {
  test::TempDir dir("identifier_step");
  Axis axis(dir.path().string(), 0.01 * kK * 1.0);  // noise rms 1 % of the step response K Δu
  for (int i = 0; i < static_cast<int>(15.0 / kTs); ++i) axis.cycle();
  const json q = axis.request({{"cmd", "identify"}, {"kind", "step"}, {"step_u", 1.0}, {"max_excursion", 0.6},
                               {"duration_s", 15.0}, {"lead_s", 3.0}, {"steady_band", 0.04}});
  ASSERT_TRUE(q.contains("serial")) << q.dump();
  // Before the loop took it: queued, not the block's idle.
  EXPECT_EQ(axis.request({{"cmd", "status"}})["identification"]["phase"], "queued");
  ASSERT_EQ(axis.run_until_finished(60.0), Identifier::State::Done) << axis.rig.supervisor->identifier().reason();
  ASSERT_NE(axis.rig.supervisor->identifier().result(), nullptr);
  const analysis::ModelFit& f = axis.rig.supervisor->identifier().result()->fit;
  std::printf("step through pdrd: K %+.3f %%, T %+.3f %%, L %+.2f ms (σ K %.3f %%, T %.3f %%, L %.2f ms), NRMSE %.2f %%\n",
              100 * (f.gain.value / kK - 1), 100 * (f.time_constant.value / kT - 1), 1e3 * (f.dead_time.value - kL),
              100 * f.gain.sigma / kK, 100 * f.time_constant.sigma / kT, 1e3 * f.dead_time.sigma, f.nrmse_percent);
  // Issue 12's bounds at 1 % noise: K and T within 2 %, L within 1 % or one sample.
  EXPECT_NEAR(f.gain.value, kK, 0.02 * kK);
  EXPECT_NEAR(f.time_constant.value, kT, 0.02 * kT);
  EXPECT_NEAR(f.dead_time.value, kL, std::max(0.01 * kL, kTs));
  EXPECT_GT(f.gain.sigma, 0.0);
  EXPECT_GT(f.nrmse_percent, 90.0);
  const json res = axis.request({{"cmd", "identification"}});
  EXPECT_EQ(res["state"], "done");
  // The warm-up: warmup_s (10 s by default) of the loop's cycles before the experiment, although it
  // began a steady window after the request (the ring ran from the start, and has wrapped).
  EXPECT_NEAR(res["fit"]["warmup_s"].get<double>(), 10.0, 1.5 * kTs) << res["fit"].dump();
  EXPECT_NE(res["offline_command"].get<std::string>().find("--warmup "), std::string::npos);
  EXPECT_TRUE(res["lambda"]["found"].get<bool>()) << res["lambda"].dump();
  EXPECT_NE(res["yaml"].get<std::string>().find("time_constant_s"), std::string::npos);
  // The files, and pdr-identify on the CSV: the same model to the last bit.
  ASSERT_TRUE(res.contains("record_path")) << res.dump();
  ASSERT_TRUE(std::filesystem::exists(res["model_path"].get<std::string>()));
  const std::string csv = res["record_path"].get<std::string>();
  const analysis::Identification offline = run_offline_command(res["offline_command"].get<std::string>(), csv);
  EXPECT_EQ(offline.fit.gain.value, f.gain.value);
  EXPECT_EQ(offline.fit.time_constant.value, f.time_constant.value);
  EXPECT_EQ(offline.fit.dead_time.value, f.dead_time.value);
  EXPECT_EQ(offline.fit.dead_time.sigma, f.dead_time.sigma);
  // Control resumed at the config's reference.
  for (int i = 0; i < static_cast<int>(15.0 / kTs); ++i) axis.cycle();
  EXPECT_NEAR(axis.plant.output(), 0.8, 0.02);
}

TEST(IdentifierTest, RelayThroughPdrdGivesTAndLWithinTwoPercent) {
  test::TempDir dir("identifier_relay");
  Axis axis(dir.path().string(), 0.01 * kK * 1.0);
  for (int i = 0; i < static_cast<int>(15.0 / kTs); ++i) axis.cycle();
  const json q = axis.request({{"cmd", "identify"}, {"kind", "relay"}, {"d_high", 1.0}, {"d_low", 0.6},
                               {"hysteresis", 0.012}, {"max_excursion", 0.6}, {"duration_s", 30.0},
                               {"lead_s", 2.0}, {"steady_band", 0.04}});
  ASSERT_TRUE(q.contains("serial")) << q.dump();
  ASSERT_EQ(axis.run_until_finished(80.0), Identifier::State::Done) << axis.rig.supervisor->identifier().reason();
  const analysis::Identification* found = axis.rig.supervisor->identifier().result();
  ASSERT_NE(found, nullptr);
  const analysis::Identification& id = *found;
  ASSERT_TRUE(id.relay.has_value());
  EXPECT_EQ(id.relay->status, analysis::RelayStatus::Ok);
  std::printf("relay through pdrd: %d cycles of %.3f s; relations T %+.3f %%, L %+.3f %%; fit K %+.3f %%, T %+.3f %%, L %+.3f %%\n",
              id.relay->cycles, id.relay->period_s, 100 * (id.relay->time_constant_s / kT - 1),
              100 * (id.relay->dead_time_s / kL - 1), 100 * (id.fit.gain.value / kK - 1),
              100 * (id.fit.time_constant.value / kT - 1), 100 * (id.fit.dead_time.value / kL - 1));
  EXPECT_NEAR(id.fit.time_constant.value, kT, 0.02 * kT);
  EXPECT_NEAR(id.fit.dead_time.value, kL, 0.02 * kL);
  EXPECT_NEAR(id.fit.gain.value, kK, 0.02 * kK);
  // The offline command carries the relay's settings: the same fit from the CSV.
  const json res = axis.request({{"cmd", "identification"}});
  EXPECT_NE(res["offline_command"].get<std::string>().find("--relay "), std::string::npos);
  const analysis::Identification offline =
      run_offline_command(res["offline_command"].get<std::string>(), res["record_path"].get<std::string>());
  EXPECT_EQ(offline.fit.gain.value, id.fit.gain.value);
  EXPECT_EQ(offline.fit.time_constant.value, id.fit.time_constant.value);
  EXPECT_EQ(offline.fit.dead_time.value, id.fit.dead_time.value);
  const json st = axis.request({{"cmd", "status"}});
  EXPECT_EQ(st["identification"]["state"], "done");
  EXPECT_EQ(st["identification"]["progress"], 1.0);
}

TEST(IdentifierTest, TheOfflineCommandCarriesPdrdsOverridesAndTheRunningTuning) {
  Identifier::Params p;
  p.ts_s = kTs;
  p.config_path = "/etc/pdr/axis 1.yaml";
  p.config_overrides = {"model={kind: fopdt, gain: 0.3, time_constant_s: 0.9, dead_time_s: 0.8}", "loop.rate_hz=250",
                        "control.socket=/run/pdr/axis's.sock"};
  Identifier id(p);
  const auto parsed = [&] {
    const std::vector<std::string> words = shell_words(id.offline_command("/var/lib/pdr/r.csv"));
    return sim::parse_identify_command({words.begin() + 1, words.end()});
  };
  sim::IdentifyCommand c = parsed();
  EXPECT_EQ(c.record_path, "/var/lib/pdr/r.csv");
  EXPECT_EQ(c.tune, p.config_path);
  EXPECT_EQ(c.tune_overrides, p.config_overrides) << id.offline_command("r.csv");
  EXPECT_FALSE(c.tuning.has_value());
  // The shipped config (tau_s: auto, with a retuner section) takes pdrd's overrides.
  EXPECT_NO_THROW(config::load_daemon_config(PDR_SOURCE_DIR "/config/pdrd.yaml", c.tune_overrides));
  // A retune since the start: λ was proposed for the τ, σ and Q the loop runs with, which the
  // command gives apart from the config (whose tau_s may be auto).
  id.retuned({.compensation = true, .tau_s = 3.1, .sigma_s = 1.95, .q_a = 0.2, .q_b = 0.6});
  c = parsed();
  EXPECT_EQ(c.tune_overrides, p.config_overrides);
  ASSERT_TRUE(c.tuning.has_value()) << id.offline_command("r.csv");
  EXPECT_EQ(*c.tuning, (std::array<double, 4>{3.1, 1.95, 0.2, 0.6}));
  // With the compensation off nothing changes.
  id.retuned({.compensation = false, .tau_s = 2.0, .sigma_s = 0.0, .q_a = 0.25, .q_b = 0.5});
  EXPECT_EQ(*parsed().tuning, (std::array<double, 4>{3.1, 1.95, 0.2, 0.6}));
}

TEST(IdentifierTest, RequestsAreCheckedAndNamed) {
  test::TempDir dir("identifier_refusals");
  Axis axis(dir.path().string(), 0.0);
  for (int i = 0; i < 250; ++i) axis.cycle();
  const auto refusal = [&](json msg, const std::string& code, const std::string& word) {
    msg["cmd"] = "identify";
    const json r = axis.request(msg);
    ASSERT_EQ(r.value("ok", true), false) << r.dump();
    EXPECT_EQ(r["error"]["code"], code) << r.dump();
    EXPECT_NE(r["error"]["message"].get<std::string>().find(word), std::string::npos) << r.dump();
  };
  refusal({{"kind", "ramp"}}, "bad_argument", "step or relay");
  refusal({{"kind", "step"}, {"step_u", 1.0}}, "bad_argument", "max_excursion");
  refusal({{"kind", "step"}, {"max_excursion", 0.5}}, "bad_argument", "step_u");
  refusal({{"kind", "step"}, {"step_u", 1.0}, {"max_excursion", 0.5}, {"d_high", 1.0}}, "bad_argument", "d_high");
  refusal({{"kind", "step"}, {"step_u", "big"}, {"max_excursion", 0.5}}, "bad_argument", "step_u");
  refusal({{"kind", "relay"}, {"d_high", 1.0}, {"d_low", 0.5}, {"hysteresis", 0.01}, {"max_excursion", 0.5},
           {"model", "ipdt"}},
          "bad_argument", "FOPDT");
  refusal({{"kind", "step"}, {"step_u", 1.0}, {"max_excursion", 0.5}, {"duration_s", 1000.0}}, "bad_argument",
          "max_record_s");
  refusal({{"kind", "step"}, {"step_u", 0.0}, {"max_excursion", 0.5}}, "bad_argument", "step_u");
  // One at a time; abort ends it, and the identification says why.
  const json ok = axis.request({{"cmd", "identify"}, {"kind", "step"}, {"step_u", 1.0}, {"max_excursion", 0.5}});
  ASSERT_TRUE(ok.contains("serial")) << ok.dump();
  refusal({{"kind", "step"}, {"step_u", 1.0}, {"max_excursion", 0.5}}, "experiment_running", "abort");
  for (int i = 0; i < 50; ++i) axis.cycle();
  EXPECT_EQ(axis.rig.supervisor->identifier().state(), Identifier::State::Running);
  axis.request({{"cmd", "abort"}});
  for (int i = 0; i < 50; ++i) axis.cycle();
  EXPECT_EQ(axis.rig.supervisor->identifier().state(), Identifier::State::Failed);
  EXPECT_NE(axis.rig.supervisor->identifier().reason().find("operator"), std::string::npos);
  // After a failure a new one may start; the loop refuses it while the axis is disabled, and the
  // identification says so (not "queued" for ever).
  axis.request({{"cmd", "disable"}});
  for (int i = 0; i < 5; ++i) axis.cycle();
  const json again = axis.request({{"cmd", "identify"}, {"kind", "step"}, {"step_u", 1.0}, {"max_excursion", 0.5}});
  ASSERT_TRUE(again.contains("serial")) << again.dump();
  for (int i = 0; i < 10; ++i) axis.cycle();
  EXPECT_EQ(axis.rig.supervisor->identifier().state(), Identifier::State::Failed);
  EXPECT_NE(axis.rig.supervisor->identifier().reason().find("refused"), std::string::npos)
      << axis.rig.supervisor->identifier().reason();
  refusal({{"kind", "step"}, {"step_u", 1.0}, {"max_excursion", 0.5}, {"steady_window_s", 0.01}}, "bad_argument",
          "loop periods");
}

// The events the full ring dropped: the snapshots alone carry the experiment to its end.
TEST(IdentifierTest, SnapshotsAloneCarryItWhenEventsAreLost) {
  Identifier::Params p;
  p.ts_s = kTs;
  Identifier id(p);
  Identifier::Request r;
  r.experiment.step_u = 1.0;
  r.experiment.lead_s = 1.0;
  r.experiment.duration_s = 2.0;
  r.serial = 7;
  ASSERT_FALSE(id.check(r).has_value());
  id.begin(r);
  runtime::LoopSnapshot s;
  s.t_s = 1.0;
  s.cycle = 250;
  s.experiment.serial = 7;
  s.experiment.phase = static_cast<std::uint8_t>(control::IdentificationExperiment::Phase::Lead);
  id.on_snapshot(s);
  EXPECT_EQ(id.state(), Identifier::State::Running);
  s.experiment.phase = static_cast<std::uint8_t>(control::IdentificationExperiment::Phase::Finished);
  s.experiment.outcome = static_cast<std::uint8_t>(control::IdentificationExperiment::Outcome::Excursion);
  id.on_snapshot(s);
  EXPECT_EQ(id.state(), Identifier::State::Failed);
  EXPECT_NE(id.reason().find("excursion"), std::string::npos) << id.reason();
  // A command that never shows up in a snapshot: given up after its longest run and the slack.
  r.serial = 8;
  id.begin(r);
  runtime::LoopSnapshot other;
  other.t_s = 100.0;
  id.on_snapshot(other);
  EXPECT_EQ(id.state(), Identifier::State::Queued);
  other.t_s = 100.0 + r.experiment.settle_timeout_s + 1.0 + 2.0 + Identifier::kSlack_s + 0.1;
  id.on_snapshot(other);
  EXPECT_EQ(id.state(), Identifier::State::Failed);
  EXPECT_NE(id.reason().find("lost"), std::string::npos) << id.reason();
}

}  // namespace
}  // namespace pdr::app
