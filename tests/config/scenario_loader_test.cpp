// load_scenario(): a valid file maps onto control::Design; every bad input names key, value,
// allowed range and file:line (or the --set that caused it).
#include "config/scenario_loader.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "control/controller.hpp"
#include "control/reference_schedule.hpp"

namespace {

using pdr::config::ConfigError;
using pdr::config::parse_scenario;
using pdr::config::Scenario;
using pdr::control::ControllerKind;

// Line numbers below refer to this text (line 1 is "sample_rate_hz").
const std::string kValid =
    "sample_rate_hz: 1000\n"                                                               // 1
    "duration_s: 120\n"                                                                    // 2
    "plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}\n"   // 3
    "reference: {value: 0.8, at_s: 0}\n"                                                   // 4
    "disturbance:\n"                                                                       // 5
    "  harmonics: [{amplitude: 0.5, frequency_hz: 0.23, phase_rad: 0}]\n"                  // 6
    "  steps: [{at_s: 5, value: 0.1}]\n"                                                   // 7
    "  noise: {rms: 0.1, bandwidth_hz: 0.3, seed: 1}\n"                                    // 8
    "controller:\n"                                                                        // 9
    "  kind: proposed\n"                                                                   // 10
    "  lambda: 0.5\n"                                                                      // 11
    "  beta: 1.0\n"                                                                        // 12
    "  phi: 0.5\n"                                                                         // 13
    "  tau_s: 3.5136\n"                                                                    // 14
    "  q: {a: 0.25, b: 0.5}\n"                                                             // 15
    "  lowpass_time_constant_s: 0.2\n"                                                     // 16
    "  output_limits: [-10, 10]\n"                                                         // 17
    "metrics: {from_s: 0, to_s: 25, steady_from_s: 60}\n";                                 // 18

// Replaces the first occurrence of `from` in `s`.
std::string subst(std::string s, const std::string& from, const std::string& to) {
  const std::size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

// kValid with the first `from` replaced.
std::string with(const std::string& from, const std::string& to) { return subst(kValid, from, to); }

// The ConfigError that parsing `text` throws (fails the test if none).
ConfigError error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    (void)parse_scenario(text, "test.yaml", overrides);
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "no ConfigError for:\n" << text;
  return ConfigError("", "", "", "", "");
}

void expect_mentions(const ConfigError& e, const std::vector<std::string>& parts) {
  const std::string what = e.what();
  for (const std::string& p : parts) EXPECT_NE(what.find(p), std::string::npos) << "'" << p << "' not in: " << what;
}

TEST(ScenarioLoaderTest, LoadsValidScenarioToExpectedDesign) {
  const Scenario sc = parse_scenario(kValid, "dir/c_test.yaml");
  EXPECT_EQ(sc.name, "c_test");
  EXPECT_DOUBLE_EQ(sc.sample_rate_hz, 1000.0);
  EXPECT_DOUBLE_EQ(sc.ts_s(), 1e-3);
  EXPECT_EQ(sc.samples(), 120000u);
  EXPECT_EQ(sc.plant.kind, pdr::control::ModelSpec::Kind::Fopdt);
  EXPECT_DOUBLE_EQ(sc.plant.gain, 0.3103);
  EXPECT_DOUBLE_EQ(sc.plant.time_constant_s, 0.8681);
  EXPECT_DOUBLE_EQ(sc.plant.dead_time_s, 0.8342);
  EXPECT_TRUE(sc.model_is_plant);

  const pdr::control::Design& d = sc.controller;
  EXPECT_EQ(d.kind, ControllerKind::Proposed);
  EXPECT_DOUBLE_EQ(d.ts_s, 1e-3);
  EXPECT_DOUBLE_EQ(d.model.gain, 0.3103);
  EXPECT_DOUBLE_EQ(d.model.dead_time_s, 0.8342);
  EXPECT_DOUBLE_EQ(d.lambda_s, 0.5);
  EXPECT_DOUBLE_EQ(d.beta_s, 1.0);
  EXPECT_DOUBLE_EQ(d.phi_s, 0.5);
  EXPECT_DOUBLE_EQ(d.tau_s, 3.5136);
  EXPECT_TRUE(std::isnan(d.sigma_s));  // default: (L + τ)/2, eq. (32)
  EXPECT_NEAR(d.sigma_or_default(), 2.1739, 1e-12);
  EXPECT_DOUBLE_EQ(d.q_a, 0.25);
  EXPECT_DOUBLE_EQ(d.q_b, 0.5);
  EXPECT_DOUBLE_EQ(d.lowpass_time_constant_s, 0.2);
  EXPECT_DOUBLE_EQ(d.limits.u_min, -10.0);
  EXPECT_DOUBLE_EQ(d.limits.u_max, 10.0);
  EXPECT_TRUE(std::isinf(d.limits.rate_max_per_s));
  EXPECT_TRUE(std::isnan(d.pi.kp));

  ASSERT_EQ(sc.reference.size(), 1u);
  EXPECT_DOUBLE_EQ(sc.reference[0].value, 0.8);
  ASSERT_EQ(sc.disturbance.harmonics.size(), 1u);
  EXPECT_DOUBLE_EQ(sc.disturbance.harmonics[0].amplitude, 0.5);
  EXPECT_DOUBLE_EQ(sc.disturbance.harmonics[0].frequency_hz, 0.23);
  ASSERT_EQ(sc.disturbance.steps.size(), 1u);
  EXPECT_DOUBLE_EQ(sc.disturbance.steps[0].at_s, 5.0);
  EXPECT_DOUBLE_EQ(sc.disturbance.noise.rms, 0.1);
  EXPECT_DOUBLE_EQ(sc.disturbance.noise.bandwidth_hz, 0.3);
  EXPECT_EQ(sc.disturbance.noise.seed, 1u);
  EXPECT_DOUBLE_EQ(sc.disturbance.ts_s, 1e-3);
  EXPECT_DOUBLE_EQ(sc.metrics.to_s, 25.0);
  EXPECT_DOUBLE_EQ(sc.metrics.steady_from_s, 60.0);

  // The design is one the Controller accepts.
  EXPECT_NO_THROW(pdr::control::Controller{d});
}

TEST(ScenarioLoaderTest, ModelKeyReplacesThePlantAsControllerModel) {
  const Scenario sc = parse_scenario(
      with("reference:", "model: {kind: fopdt, gain: 0.3, time_constant_s: 0.9, dead_time_s: 0.8}\nreference:"), "t.yaml");
  EXPECT_FALSE(sc.model_is_plant);
  EXPECT_DOUBLE_EQ(sc.plant.gain, 0.3103);
  EXPECT_DOUBLE_EQ(sc.controller.model.gain, 0.3);
  EXPECT_DOUBLE_EQ(sc.controller.model.dead_time_s, 0.8);
}

TEST(ScenarioLoaderTest, OptionalKeysTakeDocumentedDefaults) {
  const std::string minimal =
      "duration_s: 10\n"
      "plant: {kind: ipdt, gain: 1, time_constant_s: 1, dead_time_s: 8}\n"
      "reference: {value: 1}\n"
      "controller: {lambda: 0.5, tau_s: 1}\n";
  const Scenario sc = parse_scenario(minimal, "m.yaml");
  EXPECT_DOUBLE_EQ(sc.sample_rate_hz, 1000.0);
  EXPECT_EQ(sc.controller.kind, ControllerKind::Proposed);
  EXPECT_DOUBLE_EQ(sc.controller.beta_s, 1.0);
  EXPECT_DOUBLE_EQ(sc.controller.phi_s, 0.5);
  EXPECT_DOUBLE_EQ(sc.controller.lowpass_time_constant_s, 0.2);
  EXPECT_NEAR(sc.controller.sigma_or_default(), 4.5, 1e-12);
  EXPECT_TRUE(sc.disturbance.harmonics.empty());
  EXPECT_DOUBLE_EQ(sc.disturbance.noise.rms, 0.0);
  EXPECT_DOUBLE_EQ(sc.metrics.from_s, 0.0);
  EXPECT_DOUBLE_EQ(sc.metrics.to_s, 10.0);
  EXPECT_DOUBLE_EQ(sc.metrics.steady_from_s, 5.0);
  EXPECT_TRUE(std::isinf(sc.controller.limits.u_max));
}

TEST(ScenarioLoaderTest, ParsesTfPlantAndReferenceSteps) {
  const Scenario sc = parse_scenario(
      subst(with("plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}",
                 "plant: {kind: tf, num: [3.648], den: [0.5, 10, 0], dead_time_s: 0.5}"),
            "reference: {value: 0.8, at_s: 0}", "reference: {steps: [{at_s: 0, value: 1}, {at_s: 50, value: 2}]}"),
      "b.yaml");
  EXPECT_EQ(sc.plant.kind, pdr::control::ModelSpec::Kind::Tf);
  EXPECT_EQ(sc.plant.den, (pdr::control::Polynomial{0.5, 10.0, 0.0}));
  ASSERT_EQ(sc.reference.size(), 2u);
  const pdr::control::ReferenceSchedule r({sc.reference, sc.ts_s()});
  EXPECT_DOUBLE_EQ(r.value_at(49.999), 1.0);
  EXPECT_DOUBLE_EQ(r.value_at(50.0), 2.0);
}

TEST(ScenarioLoaderTest, RejectsNegativeLambdaNamingKeyValueRangeAndLine) {
  const ConfigError e = error_of(with("lambda: 0.5", "lambda: -0.5"));
  EXPECT_EQ(e.key(), "controller.lambda");
  EXPECT_EQ(e.value(), "-0.5");
  EXPECT_EQ(e.where(), "test.yaml:11");
  expect_mentions(e, {"test.yaml:11", "controller.lambda", "-0.5", "[1e-06, 100000]"});
}

TEST(ScenarioLoaderTest, RejectsUnknownKey) {
  const ConfigError e = error_of(with("  beta: 1.0", "  betta: 1.0"));
  EXPECT_EQ(e.key(), "controller.betta");
  EXPECT_EQ(e.where(), "test.yaml:12");
  expect_mentions(e, {"unknown key", "betta", "beta", "test.yaml:12"});
  const ConfigError dup = error_of(with("  phi: 0.5\n", "  phi: 0.5\n  phi: 0.7\n"));
  EXPECT_EQ(dup.key(), "controller.phi");
  EXPECT_EQ(dup.where(), "test.yaml:14");
  expect_mentions(dup, {"duplicate key"});
  const ConfigError top = error_of("durations_s: 3\n" + kValid);
  EXPECT_EQ(top.key(), "durations_s");
  EXPECT_EQ(top.where(), "test.yaml:1");
}

TEST(ScenarioLoaderTest, RejectsWrongType) {
  const ConfigError e = error_of(with("tau_s: 3.5136", "tau_s: fast"));
  EXPECT_EQ(e.key(), "controller.tau_s");
  EXPECT_EQ(e.value(), "fast");
  EXPECT_EQ(e.where(), "test.yaml:14");
  expect_mentions(e, {"expected a number"});
  const ConfigError list = error_of(with("output_limits: [-10, 10]", "output_limits: 10"));
  EXPECT_EQ(list.key(), "controller.output_limits");
  EXPECT_EQ(list.where(), "test.yaml:17");
  const ConfigError quoted = error_of(with("lambda: 0.5", "lambda: \"0.5\""));
  EXPECT_EQ(quoted.key(), "controller.lambda");
  const ConfigError map = error_of(with("controller:\n", "controller: 3\nx:\n"));
  EXPECT_EQ(map.key(), "x");  // unknown keys are reported before types
}

TEST(ScenarioLoaderTest, RejectsMissingPlant) {
  std::string text = kValid;
  text.erase(text.find("plant:"), text.find("reference:") - text.find("plant:"));
  const ConfigError e = error_of(text);
  EXPECT_EQ(e.key(), "plant");
  expect_mentions(e, {"missing", "fopdt"});
  const ConfigError gain = error_of(with("gain: 0.3103, ", ""));
  EXPECT_EQ(gain.key(), "plant.gain");
  EXPECT_EQ(gain.where(), "test.yaml:3");
}

TEST(ScenarioLoaderTest, TauAutoEnablesTheRetunerWithItsSettings) {
  const Scenario sc = parse_scenario(with("tau_s: 3.5136", "tau_s: auto"), "test.yaml",
                                     {"controller.retuner={window_s: 80, decimation: 50, confirmations: 3}"});
  EXPECT_TRUE(std::isnan(sc.controller.tau_s));
  EXPECT_TRUE(pdr::analysis::runs_retuner(sc.controller));
  EXPECT_DOUBLE_EQ(sc.retuner.window_s, 80.0);
  EXPECT_EQ(sc.retuner.decimation, 50);
  EXPECT_EQ(sc.retuner.confirmations, 3);
  EXPECT_DOUBLE_EQ(sc.retuner.min_window_s, 25.0);  // default kept
}

TEST(ScenarioLoaderTest, RejectsRetunerSettingsThatCannotWork) {
  const std::string automatic = with("tau_s: 3.5136", "tau_s: auto");
  // Retuner settings without tau_s: auto.
  EXPECT_EQ(error_of(kValid, {"controller.retuner={window_s: 80}"}).key(), "controller.retuner");
  // A window shorter than the first analysis.
  const ConfigError w = error_of(automatic, {"controller.retuner={window_s: 10}"});
  EXPECT_EQ(w.key(), "controller.retuner.window_s");
  EXPECT_EQ(w.value(), "10");
  // Unknown keys, out-of-range integers.
  EXPECT_EQ(error_of(automatic, {"controller.retuner={windw_s: 80}"}).key(), "controller.retuner.windw_s");
  EXPECT_EQ(error_of(automatic, {"controller.retuner={confirmations: 0}"}).key(), "controller.retuner.confirmations");
  // σ is found online too.
  EXPECT_EQ(error_of(with("q: {a: 0.25, b: 0.5}", "q: {a: 0.25, b: 0.5, sigma_s: 2}"), {"controller.tau_s=auto"}).key(),
            "controller.q.sigma_s");
}

TEST(ScenarioLoaderTest, RejectsOutOfRangeValuesWithoutClamping) {
  EXPECT_EQ(error_of(with("b: 0.5", "b: 0.6")).key(), "controller.q");  // 2a + b != 1
  EXPECT_EQ(error_of(with("q: {a: 0.25, b: 0.5}", "q: {a: 0.25, b: 0.5, sigma_s: 3}")).key(), "controller.q.sigma_s");
  EXPECT_EQ(error_of(with("frequency_hz: 0.23", "frequency_hz: 600")).key(), "disturbance.harmonics.0.frequency_hz");
  EXPECT_EQ(error_of(with("amplitude: 0.5", "amplitude: -0.5")).key(), "disturbance.harmonics.0.amplitude");
  EXPECT_EQ(error_of(with("seed: 1", "seed: -1")).key(), "disturbance.noise.seed");
  EXPECT_EQ(error_of(with("rms: 0.1", "rms: -0.1")).key(), "disturbance.noise.rms");
  EXPECT_EQ(error_of(with("[-10, 10]", "[10, -10]")).key(), "controller.output_limits");
  EXPECT_EQ(error_of(with("to_s: 25", "to_s: 200")).key(), "metrics.to_s");
  EXPECT_EQ(error_of(with("kind: proposed", "kind: pid")).key(), "controller.kind");
  EXPECT_EQ(error_of(with("kind: fopdt", "kind: sopdt")).key(), "plant.kind");
  EXPECT_EQ(error_of(with("time_constant_s: 0.8681", "time_constant_s: 0")).key(), "plant.time_constant_s");
  EXPECT_EQ(error_of(with("beta: 1.0", "beta: 0.0001")).key(), "controller.beta");
  const ConfigError tf = error_of(with("kind: fopdt, gain: 0.3103, time_constant_s: 0.8681",
                                       "kind: tf, num: [1, 1], den: [1, 1]"));
  EXPECT_EQ(tf.key(), "plant.num");
  expect_mentions(tf, {"strictly proper"});
  // A dead time of more samples than an int holds is a bad value at its key, not a crash (UBSan
  // found the conversion overflow in the plant model; the loader's range now stops it first, and
  // discretize_zoh's own refusal is tested in tests/control).
  const ConfigError long_delay = error_of(with("dead_time_s: 0.8342", "dead_time_s: 1e19"));
  EXPECT_EQ(long_delay.key(), "plant.dead_time_s");
  expect_mentions(long_delay, {"out of range", "2^20 samples"});
}

TEST(ScenarioLoaderTest, SetOverridesApplyBeforeValidation) {
  const Scenario sc = parse_scenario(kValid, "t.yaml",
                                     {"controller.lambda=0.7", "controller.output_limits=[-5, 5]",
                                      "disturbance.harmonics.0.amplitude=0.3", "controller.kind=astrom",
                                      "model.kind=ipdt", "model.gain=1", "model.time_constant_s=1",
                                      "model.dead_time_s=8"});
  EXPECT_DOUBLE_EQ(sc.controller.lambda_s, 0.7);
  EXPECT_DOUBLE_EQ(sc.controller.limits.u_min, -5.0);
  EXPECT_DOUBLE_EQ(sc.disturbance.harmonics[0].amplitude, 0.3);
  EXPECT_EQ(sc.controller.kind, ControllerKind::Astrom);
  EXPECT_FALSE(sc.model_is_plant);
  EXPECT_EQ(sc.controller.model.kind, pdr::control::ModelSpec::Kind::Ipdt);
  EXPECT_EQ(sc.overrides.size(), 8u);
}

TEST(ScenarioLoaderTest, RejectsBadSetNamingTheSet) {
  const ConfigError range = error_of(kValid, {"controller.lambda=-1"});
  EXPECT_EQ(range.where(), "--set controller.lambda=-1");
  EXPECT_EQ(range.key(), "controller.lambda");
  expect_mentions(range, {"--set controller.lambda=-1", "-1", "[1e-06, 100000]"});

  const ConfigError unknown = error_of(kValid, {"controller.lamda=1"});
  EXPECT_EQ(unknown.where(), "--set controller.lamda=1");
  expect_mentions(unknown, {"unknown key"});

  EXPECT_EQ(error_of(kValid, {"controller.lambda"}).where(), "--set controller.lambda");
  EXPECT_EQ(error_of(kValid, {"controller..lambda=1"}).where(), "--set controller..lambda=1");
  EXPECT_EQ(error_of(kValid, {"controller.lambda=[1,"}).where(), "--set controller.lambda=[1,");
  EXPECT_EQ(error_of(kValid, {"disturbance.harmonics.3.amplitude=1"}).where(),
            "--set disturbance.harmonics.3.amplitude=1");
  EXPECT_EQ(error_of(kValid, {"duration_s.x=1"}).where(), "--set duration_s.x=1");
  // A file map broken by an override inside it names both.
  const ConfigError inside = error_of(kValid, {"controller.q.b=0.6"});
  EXPECT_EQ(inside.key(), "controller.q");
  EXPECT_EQ(inside.where(), "test.yaml:15, after --set controller.q.b=0.6");
  // A map an override creates is reported against that override.
  const ConfigError partial = error_of(kValid, {"model.gain=0.3"});
  EXPECT_EQ(partial.key(), "model.kind");
  EXPECT_EQ(partial.where(), "--set model.gain=0.3");
}

// sample_rate_hz = 1e-308 passed (0, 1e6] and the error named whatever key Ts moved first.
TEST(ScenarioLoaderTest, SampleRateBelowOneHertzIsRefusedAtTheRate) {
  const ConfigError e = error_of(kValid, {"sample_rate_hz=1e-308"});
  EXPECT_EQ(e.key(), "sample_rate_hz") << e.what();
  EXPECT_EQ(e.allowed(), "[1, 1e+06] (Hz)") << e.what();
}

// These passed the loader and failed deep in the design ("IntegralFilter: k_i must be finite",
// "count_rhp_zeros: inconclusive count 0.5", "PlantModel: dead time split d, theta out of range",
// "LinearFilter: coefficients must be finite"), naming no key.
TEST(ScenarioLoaderTest, ModelValuesOutsidePhysicalRangesAreRefusedAtTheirKey) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"plant.gain=1e-308", "[1e-09, 1e+09]"},           {"plant.gain=-1e308", "[1e-09, 1e+09]"},
      {"plant.time_constant_s=1e-308", "[1e-06, 100000]"}, {"plant.time_constant_s=1e308", "[1e-06, 100000]"},
      {"plant.dead_time_s=1e-308", "0, or [1e-06, 1048.58]"}, {"plant.dead_time_s=2147483647", "0, or [1e-06, 1048.58]"}};
  for (const auto& [set, allowed] : cases) {
    const ConfigError e = error_of(kValid, {set});
    EXPECT_EQ(e.key(), set.substr(0, set.find('='))) << e.what();
    EXPECT_NE(e.allowed().find(allowed), std::string::npos) << e.what();
  }
  EXPECT_EQ(parse_scenario(kValid, "test.yaml", {"plant.dead_time_s=0"}).plant.dead_time_s, 0.0);
  const std::string tf = with("plant: {kind: fopdt, gain: 0.3103, time_constant_s: 0.8681, dead_time_s: 0.8342}",
                              "plant: {kind: tf, num: [3.648], den: [0.5, 10, 0], dead_time_s: 0.5}");
  EXPECT_NO_THROW((void)parse_scenario(tf, "test.yaml"));
  EXPECT_EQ(error_of(tf, {"plant.den.1=1e-308"}).key(), "plant.den.1");
  EXPECT_EQ(error_of(tf, {"plant.num.0=1e13"}).key(), "plant.num.0");
  const ConfigError pole = error_of(tf, {"plant.den.0=1e-9"});  // a pole at -1e10 rad/s
  EXPECT_EQ(pole.key(), "plant.den") << pole.what();
  expect_mentions(pole, {"a pole at s = -1e+10", "time constant 1/|s| = 1e-10 s"});
  // Near the origin is not at it: den [0.5, 10, 1e-12] is a lag of 1e13 s (counted as an integrator,
  // its pi loop's polynomial vanished at s = 0 to rounding: "count_rhp_zeros: f(0) = 0").
  EXPECT_EQ(error_of(tf, {"plant.den.2=1e-12"}).key(), "plant.den");
  EXPECT_EQ(error_of(tf, {"plant.den.1=1e-6"}).key(), "plant.den");  // a 5e5 s lag
  // An unstable pole at +1e6 rad/s: e^{1e6 Ts} overflows in the ZOH ("PlantModel: coefficients must
  // be finite" from the simulation, naming no key).
  const ConfigError zoh = error_of(tf, {"plant.den.0=-1e-5"});
  EXPECT_EQ(zoh.key(), "plant") << zoh.what();
  expect_mentions(zoh, {"zero-order-hold discretization at Ts = 0.001 s overflows"});
}

// reference.value = 1e308 loaded; the run's u, e and ISE were inf. Signals are bounded like gains.
TEST(ScenarioLoaderTest, SignalsBeyondAUnitErrorAreRefused) {
  for (const char* set : {"reference.value=1e308", "disturbance.harmonics.0.amplitude=1e308",
                          "disturbance.steps.0.value=-1e308", "disturbance.noise.rms=1e308"}) {
    const ConfigError e = error_of(kValid, {set});
    EXPECT_EQ(e.key(), std::string(set).substr(0, std::string(set).find('='))) << e.what();
    EXPECT_NE(e.allowed().find("1e+09"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW((void)parse_scenario(kValid, "t.yaml", {"reference.value=-1e9"}));
}

// These passed the loader and then failed in the retuner (pdrd --check did not build it; pdrd refused
// to start, pdr-sim refused the run): "FFT length must be >= 2" for segment_s = 1e-308, an FFT length
// that overflowed to 0 (or "FFTW could not allocate 2.7e11 points") for window_s = 1e308, "analysis:
// need ... max_frequency_hz <= 0.45 rate (11.25 Hz)" for 100 Hz.
TEST(ScenarioLoaderTest, RetunerValuesOutsideWhatTheAnalysisCanDoAreRefusedAtTheirKey) {
  const std::string automatic = with("tau_s: 3.5136", "tau_s: auto");
  for (const char* set : {"controller.retuner.window_s=1e308", "controller.retuner.segment_s=1e-308",
                          "controller.retuner.segment_s=1e308", "controller.retuner.min_window_s=1e308",
                          "controller.retuner.max_frequency_hz=100", "controller.retuner.min_frequency_hz=1e308",
                          "controller.retuner.fade_s=1e308", "controller.retuner.update_period_s=1e308",
                          "controller.retuner.settle_s=1e308"}) {
    const ConfigError e = error_of(automatic, {set});
    EXPECT_NE(std::string(e.what()).find(std::string(set).substr(0, std::string(set).find('='))), std::string::npos)
        << e.what();
  }
  // The retuner's tau range [Ts, max_tau_s] was empty ("analysis: need 0 < tau_min_s < tau_max_s").
  EXPECT_EQ(error_of(automatic, {"controller.max_tau_s=0.001"}).key(), "controller.max_tau_s");
  // Against a default: segment_s = 100 s is longer than the default min_window_s = 25 s.
  const ConfigError seg = error_of(automatic, {"controller.retuner.segment_s=100"});
  EXPECT_EQ(seg.key(), "controller.retuner.segment_s") << seg.what();
  EXPECT_NE(std::string(seg.what()).find("min_window_s = 25 s (default)"), std::string::npos) << seg.what();
  const ConfigError f = error_of(automatic, {"controller.retuner.max_frequency_hz=100"});
  EXPECT_NE(f.allowed().find("0.45 x the analysis rate; the analysis runs at 25 Hz"), std::string::npos) << f.what();
  // With decimation 1 the analysis runs at 1 kHz: 100 Hz is within it, and 2^20 samples are 1048.58 s.
  EXPECT_NO_THROW((void)parse_scenario(automatic, "t.yaml", {"controller.retuner={decimation: 1, max_frequency_hz: 100}"}));
  EXPECT_NE(error_of(automatic, {"controller.retuner={decimation: 1, window_s: 2000}"}).allowed().find("1048.58"),
            std::string::npos);
}

// These passed the loader and then failed in the design routines, naming no key: lambda = 1e-308
// "LinearFilter: coefficients must be finite", beta = 1e308 and phi = 1e308 "count_rhp_zeros: no
// convergence", T_F = 1e-308 "LinearFilter: ...". max_tau_s = 1e4 s passed "<= 1e7 samples" and then
// DelayLine refused the e history it needs (9e7 samples, 690 MiB): the bound is now that history's.
TEST(ScenarioLoaderTest, ControllerValuesOutsidePhysicalRangesAreRefusedAtTheirKey) {
  for (const char* set : {"controller.lambda=1e-308", "controller.beta=1e308", "controller.phi=1e-308",
                          "controller.phi=1e308", "controller.lowpass_time_constant_s=1e-308",
                          "controller.derivative_filter_s=1e308", "controller.rate_limit_per_s=1e308",
                          "controller.output_limits=[-1e308, 1e308]", "controller.pi.kp=1e308",
                          "controller.pi.td_s=1e-308", "controller.max_tau_s=10000", "controller.tau_s=1e308"}) {
    const ConfigError e = error_of(kValid, {set});
    const std::string key = std::string(set).substr(0, std::string(set).find('='));
    EXPECT_EQ(e.key(), key) << e.what();
  }
  EXPECT_EQ(parse_scenario(kValid, "test.yaml", {"controller.phi=0"}).controller.phi_s, 0.0);
  // kp = 1e5 on example (c) (60000 x SIMC's 1.68): "count_rhp_zeros: inconclusive" for pi.
  const ConfigError kp = error_of(kValid, {"controller.pi.kp=1e5"});
  EXPECT_EQ(kp.key(), "controller.pi.kp") << kp.what();
  expect_mentions(kp, {"at most 1000 x the SIMC gain 1.6"});
  EXPECT_EQ(parse_scenario(kValid, "test.yaml", {"controller.lowpass_time_constant_s=0"}).controller.lowpass_time_constant_s, 0.0);
  const ConfigError history = error_of(kValid, {"controller.max_tau_s=10000"});
  expect_mentions(history, {"2^24 samples (128 MiB)", "L = plant.dead_time_s = 0.8342 s"});
  // The default max_tau_s = 2 (L + tau_s) follows the dead time: the message names it.
  const ConfigError from_l = error_of(kValid, {"plant.dead_time_s=1000"});
  EXPECT_EQ(from_l.key(), "controller.tau_s") << from_l.what();
  expect_mentions(from_l, {"L = plant.dead_time_s = 1000 s", "max_tau_s <= 975.215 s"});
  // proposed-lag reads e at tau - T_F: refused by the loader for the configured kind.
  const ConfigError lag = error_of(kValid, {"controller.kind=proposed-lag", "controller.lowpass_time_constant_s=5"});
  EXPECT_EQ(lag.key(), "controller.tau_s") << lag.what();
}

// A range derived from a sibling key names the --set that moved it: the message was about the key
// whose value came from the file only ("metrics.to_s = 25: out of range; allowed: (1e+308, 120]").
TEST(ScenarioLoaderTest, ARangeMovedByASiblingOverrideNamesThatOverride) {
  const ConfigError e = error_of(kValid, {"metrics.from_s=100"});
  EXPECT_EQ(e.key(), "metrics.to_s") << e.what();
  EXPECT_EQ(e.where(), "test.yaml:18, after --set metrics.from_s=100") << e.what();
  // The time base: metrics.to_s = 25 is out of a 10 s run, which --set duration_s made (the message
  // named only metrics.to_s and the file's line).
  EXPECT_EQ(error_of(kValid, {"duration_s=10"}).where(), "test.yaml:18, after --set duration_s=10");
  // Not a sibling: the value does not depend on it.
  EXPECT_EQ(error_of(kValid, {"controller.lambda=0.6", "metrics.from_s=100"}).where(),
            "test.yaml:18, after --set metrics.from_s=100");
}

TEST(ScenarioLoaderTest, RejectsSyntaxErrorsAndMissingFiles) {
  const ConfigError syntax = error_of("duration_s: [1, 2\nplant: 3\n");
  EXPECT_EQ(syntax.key(), "(yaml)");
  EXPECT_NE(syntax.where().find("test.yaml:"), std::string::npos);
  EXPECT_THROW((void)pdr::config::load_scenario("/nonexistent/x.yaml"), ConfigError);
}

// Bad-config mutations found these: a NUL byte cut pdrd's message at the value (printf %s), a block
// map's value and a multi-line scalar broke it over lines, a megabyte scalar was printed whole.
TEST(ScenarioLoaderTest, MessagesAreOnePrintableLineWhateverTheFileHolds) {
  auto one_line = [](const ConfigError& e) {
    const std::string w = e.what();
    for (char c : w) EXPECT_TRUE(static_cast<unsigned char>(c) >= 0x20 && c != 0x7F) << w;
    EXPECT_LT(w.size(), 3000u);
  };
  const ConfigError nul = error_of(with("lambda: 0.5", std::string("lambda: 10\x00" "00", 13)));
  one_line(nul);
  expect_mentions(nul, {"controller.lambda = 10\\x00", "expected a number; allowed: [1e-06"});
  const ConfigError block = error_of(kValid + "extra:\n  a: 1\n  b: [2, 3]\n");
  one_line(block);
  expect_mentions(block, {"extra = {a: 1, b: [2, 3]}: unknown key"});
  const ConfigError lines = error_of(with("kind: proposed", "kind: \"pro\\nposed\\t\\r\""));
  one_line(lines);
  expect_mentions(lines, {"pro\\nposed\\t\\r"});
  const ConfigError bytes = error_of(with("kind: proposed", "kind: \"pr\xff\xfeo\xc3\xa9\""));
  one_line(bytes);
  expect_mentions(bytes, {"pr\\xFF\\xFEo\xc3\xa9"});  // é is UTF-8 and stays
  const ConfigError huge = error_of(with("kind: proposed", "kind: " + std::string(500000, 'x')));
  one_line(huge);
  expect_mentions(huge, {"controller.kind = xxxx", "...: unknown controller kind"});
}

// `!!str 1000` is text and `!foo` an application type: read as untagged values, they passed.
TEST(ScenarioLoaderTest, RejectsTaggedValuesItCannotRead) {
  for (const char* tagged : {"lambda: !!str 0.5", "lambda: !foo 0.5", "lambda: !!binary aGVsbG8="}) {
    const ConfigError e = error_of(with("lambda: 0.5", tagged));
    EXPECT_EQ(e.key(), "controller.lambda") << e.what();
  }
  EXPECT_EQ(error_of(with("kind: proposed", "kind: !!binary cHJvcG9zZWQ=")).key(), "controller.kind");
  EXPECT_EQ(error_of(with("q: {a: 0.25, b: 0.5}", "q: !foo {a: 0.25, b: 0.5}")).key(), "controller.q");
  EXPECT_EQ(error_of(with("output_limits: [-10, 10]", "output_limits: !!set [-10, 10]")).key(),
            "controller.output_limits");
  // The standard tags of the type read: !!float, !!int, !!str, !!map, !!seq.
  const Scenario sc = parse_scenario(
      subst(subst(with("lambda: 0.5", "lambda: !!float 0.5"), "kind: proposed", "kind: !!str proposed"),
            "output_limits: [-10, 10]", "output_limits: !!seq [-10, 10]"),
      "test.yaml");
  EXPECT_EQ(sc.controller.lambda_s, 0.5);
}

TEST(ScenarioLoaderTest, RejectsAFileLargerThanAMebibyteAndDeepNesting) {
  const ConfigError big = error_of(kValid + "# " + std::string(1 << 20, 'x') + "\n");
  EXPECT_EQ(big.key(), "(file)") << big.what();
  EXPECT_NE(std::string(big.what()).find("larger than 1048576 bytes"), std::string::npos) << big.what();
  try {
    (void)pdr::config::load_scenario("/dev/zero");  // was read until memory ran out
    ADD_FAILURE() << "no ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.where(), "/dev/zero") << e.what();
  }
  EXPECT_NE(std::string(error_of(kValid, {"description=" + std::string(100000, 'x')}).what()).find("longer than 65536"),
            std::string::npos);
  // yaml-cpp refuses deep nesting with "bad file": the message says what it is.
  const ConfigError deep = error_of(kValid + "extra: " + std::string(10000, '[') + std::string(10000, ']') + "\n");
  EXPECT_EQ(deep.key(), "(yaml)") << deep.what();
  expect_mentions(deep, {"test.yaml:19", "nested deeper than"});
}

TEST(ScenarioLoaderTest, LoadsEveryShippedScenario) {
  const std::filesystem::path dir = std::filesystem::path(PDR_SOURCE_DIR) / "config" / "scenarios";
  std::size_t count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".yaml") continue;
    SCOPED_TRACE(entry.path().string());
    const Scenario sc = pdr::config::load_scenario(entry.path().string());
    EXPECT_NO_THROW(pdr::control::Controller{sc.controller});
    ++count;
  }
  EXPECT_GE(count, 7u);
}

TEST(ScenarioLoaderTest, NumericalExampleMatchesThePaper) {
  const Scenario sc =
      pdr::config::load_scenario((std::filesystem::path(PDR_SOURCE_DIR) / "config/scenarios/a_numerical.yaml").string());
  EXPECT_EQ(sc.plant.kind, pdr::control::ModelSpec::Kind::Ipdt);
  EXPECT_DOUBLE_EQ(sc.plant.dead_time_s, 8.0);
  EXPECT_DOUBLE_EQ(sc.controller.tau_s, 1.0);
  EXPECT_NEAR(sc.controller.sigma_or_default(), 4.5, 1e-12);
  ASSERT_EQ(sc.disturbance.harmonics.size(), 4u);
  // Every line is a harmonic of T0 = 3 s and L + τ = 9 s is a whole number of their periods.
  for (const auto& h : sc.disturbance.harmonics) {
    const double periods = h.frequency_hz * (sc.controller.model.dead_time_s + sc.controller.tau_s);
    EXPECT_NEAR(periods, std::round(periods), 1e-9) << h.frequency_hz;
  }
}

}  // namespace
