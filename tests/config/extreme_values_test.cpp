// Extreme values for every numeric key of the shipped configs (daemon, plant, scenarios): each of
// ±0, the smallest denormal, ±1e-308, ±DBL_MAX, ±1e308, ±inf, nan and the integer limits, applied as a
// `--set key=value` override through the in-process loader, then what the program builds from the
// config (config_cases.hpp: pdrd --check's control loop, Controller and retuner; pdr-plant's
// emulator; pdr-sim's controllers, retuner, plant and certificate for every kind). Every case must
// end in success or in a one-line refusal that names the key, within a CPU-time budget: the cases
// run in child processes under ITIMER_PROF (support/bounded_cases.hpp), so a design routine that
// spins on a value (phi = 1e308 did) is killed and reported as that case's failure.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <map>
#include <set>
#include <tuple>
#include <string>
#include <vector>

#include "config_cases.hpp"
#include "support/bounded_cases.hpp"

namespace pdr::test {
namespace {

// Each value as written after `--set key=`: ±0, the smallest denormal, ±1e-308, ±1e308, DBL_MAX, ±inf
// and nan (as from_chars and as YAML write them), the int32 and int64 limits, UINT64_MAX, 2^53 + 1.
const std::vector<std::string> kValues = {
    "0", "-0", "4.9406564584124654e-324", "1e-308", "-1e-308", "1e308", "-1e308", "1.7976931348623157e308",
    "inf", "-inf", ".inf", "nan", "-2147483648", "2147483647", "-9223372036854775808", "9223372036854775807",
    "18446744073709551615", "9007199254740993", "0xFFFFFFFFFFFFFFFF"};

// Numeric keys of the schema that no shipped file sets, tried on the files named.
const std::map<std::string, std::vector<std::string>> kExtraKeys = {
    {"config/pdrd.yaml",
     {"controller.tau_s", "controller.max_tau_s", "controller.derivative_filter_s", "controller.pi.kp",
      "controller.pi.ti_s", "controller.pi.td_s", "controller.pi.tau_c_s", "controller.retuner.decimation",
      "controller.retuner.min_window_s", "controller.retuner.segment_s", "controller.retuner.update_period_s",
      "controller.retuner.settle_s", "controller.retuner.fade_s", "controller.retuner.min_frequency_hz",
      "controller.retuner.max_frequency_hz", "controller.retuner.line_threshold",
      "controller.retuner.min_confidence", "controller.retuner.residual_target",
      "controller.retuner.confirmations", "realtime.prefault_stack_kib", "telemetry.cycle_ring",
      "telemetry.event_ring", "bus.sndbuf_bytes", "bus.rcvbuf_bytes", "reference.at_s", "frames.sync.dlc",
      "frames.encoder.velocity.offset", "frames.valve.spool.offset"}},
    {"config/examples/pdrd_udp.yaml",
     {"controller.max_tau_s", "controller.q.sigma_s", "controller.q.a", "controller.q.b", "controller.beta",
      "controller.phi", "bus.rcvbuf_bytes", "controller.rate_limit_per_s"}},
    {"config/plant/manipulator.yaml",
     {"disturbance.harmonics.0.from_s", "disturbance.harmonics.0.to_s", "disturbance.steps.0.at_s",
      "disturbance.speed_proportional.reference_speed_rad_s", "bus.sndbuf_bytes", "bus.rcvbuf_bytes",
      "frames.encoder.velocity.scale", "frames.valve.spool.scale"}},
    {"config/scenarios/c_manipulator.yaml",
     {"controller.max_tau_s", "controller.q.sigma_s", "controller.derivative_filter_s", "controller.pi.kp",
      "controller.pi.ti_s", "controller.pi.td_s", "controller.pi.tau_c_s", "controller.rate_limit_per_s",
      "disturbance.harmonics.0.from_s", "disturbance.harmonics.0.to_s", "disturbance.steps.0.at_s",
      "disturbance.steps.0.value", "model.gain", "model.time_constant_s", "model.dead_time_s"}},
    {"config/scenarios/c_auto.yaml",
     {"controller.max_tau_s", "controller.retuner.decimation", "controller.retuner.min_window_s",
      "controller.retuner.segment_s", "controller.retuner.update_period_s", "controller.retuner.settle_s",
      "controller.retuner.fade_s", "controller.retuner.min_frequency_hz", "controller.retuner.max_frequency_hz",
      "controller.retuner.line_threshold", "controller.retuner.min_confidence",
      "controller.retuner.residual_target", "controller.retuner.confirmations"}},
};

struct Case {
  const ShippedConfig* file;
  std::string key;
  std::string value;
};

// Every (file, key, value), each key once per kind of config and way of tuning (a fixed tau_s or
// auto: the same key is read against a different design), the extra keys on the files named.
std::vector<Case> cases(const std::vector<ShippedConfig>& files, const std::vector<std::string>& values) {
  std::vector<Case> out;
  std::set<std::tuple<ConfigKind, bool, std::string>> seen;
  for (const ShippedConfig& f : files) {
    std::vector<std::string> keys = numeric_keys(f.text);
    if (kExtraKeys.count(f.path) > 0) keys.insert(keys.end(), kExtraKeys.at(f.path).begin(), kExtraKeys.at(f.path).end());
    const bool automatic = f.text.find("tau_s: auto") != std::string::npos;
    for (const std::string& k : keys) {
      if (!seen.insert({f.kind, automatic, k}).second) continue;
      for (const std::string& v : values) out.push_back({&f, k, v});
    }
  }
  return out;
}

// "" when the case ends well, else what went wrong.
std::string run_case(const Case& c) {
  const std::string set = c.key + "=" + c.value;
  const std::string what = c.file->path + " --set " + set + ": ";
  Outcome o;
  try {
    o = load_and_build(c.file->kind, c.file->text, c.file->path, {set});
  } catch (const std::exception& e) {
    return what + "unexpected exception: " + e.what();
  }
  if (!o.failure.empty()) return what + o.failure;
  if (o.accepted) return "";
  if (o.message.find('\n') != std::string::npos) return what + "the message is not one line: " + o.message;
  // The refusal must point at this key (a message that merely contains it would not do: where
  // lists every --set applied to a design). It names the key itself or the map it is in
  // ("controller.q" for a broken 2a + b = 1); or it is a design refused as a whole, which names its
  // section ("controller", "controller.retuner"); or its where names this --set as the source of
  // the value or as what moved the range (a sibling's bound, a map the --set created); or its
  // problem names this key (a constraint across keys: "outside ..., frames.valve.spool.min = ...").
  const bool its_key = o.key == c.key || c.key.rfind(o.key + ".", 0) == 0;
  const bool design = o.key == "controller" || o.key == "controller.retuner";
  const bool set_named = o.where.find("--set " + c.key + "=") != std::string::npos;
  const bool problem_names = o.message.size() > o.where.size() && o.message.find(c.key, o.where.size()) != std::string::npos;
  if (!(its_key || design || set_named || problem_names))
    return what + "the refusal names " + o.key + " at " + o.where + ", not " + c.key + ": " + o.message;
  return "";
}

#ifndef PDR_DECADE_SCAN
TEST(ExtremeValuesTest, EveryNumericKeyEndsInSuccessOrARefusalNamingItWithinACpuBudget) {
  const std::vector<ShippedConfig> files = shipped_configs();
  ASSERT_GE(files.size(), 18u);
  const std::vector<Case> all = cases(files, kValues);
  std::map<ConfigKind, std::size_t> per_kind;
  std::set<std::pair<ConfigKind, std::string>> keys;
  for (const Case& c : all) {
    ++per_kind[c.file->kind];
    keys.insert({c.file->kind, c.key});
  }
  // A budget far above what any case needs (< 0.2 s in Release, a few times that under ASan), and far
  // below "forever": phi = 1e308 swept a grid to 1e60 rad/s. PDR_EXTREME_CPU_S and
  // PDR_EXTREME_MEMORY_MIB change the budget and the address space a case may map beyond its start.
  const double budget_s = std::getenv("PDR_EXTREME_CPU_S") ? std::atof(std::getenv("PDR_EXTREME_CPU_S")) : 20.0;
  const std::size_t memory = (std::getenv("PDR_EXTREME_MEMORY_MIB") ? std::strtoull(std::getenv("PDR_EXTREME_MEMORY_MIB"), nullptr, 10) : 4096)
                             << 20;
  const BoundedRun run = run_bounded(
      all.size(), [&](std::size_t i) { return run_case(all[i]); }, budget_s, memory,
      [&](std::size_t i) { return all[i].file->path + " --set " + all[i].key + "=" + all[i].value; });
  std::printf("[extreme values] %zu cases (%zu keys; daemon %zu, plant %zu, scenario %zu cases), %zu children, "
              "CPU %.1f s, slowest case %.3f s (%s --set %s=%s)\n",
              run.cases, keys.size(), per_kind[ConfigKind::Daemon], per_kind[ConfigKind::Plant],
              per_kind[ConfigKind::Scenario], run.children, run.cpu_s, run.max_case_cpu_s,
              all[run.max_case].file->path.c_str(), all[run.max_case].key.c_str(), all[run.max_case].value.c_str());
  EXPECT_EQ(run.cases, all.size());
  for (const std::string& f : run.failures) ADD_FAILURE() << f;
}

#else
// In-range values the ranges let through: decades from 1e-12 to 1e12 of either sign (the range bounds
// 1e-9, 1e-6, 1e6, 1e9, 1e12 among them). A minute or two of CPU: its own executable
// (config_decade_scan_test, this file built with PDR_DECADE_SCAN), label soak, run by the Release
// stage of tools/test.sh.
std::vector<std::string> decades() {
  std::vector<std::string> v;
  for (int k = -12; k <= 12; ++k) {
    v.push_back("1e" + std::to_string(k));
    v.push_back("-1e" + std::to_string(k));
  }
  return v;
}

TEST(ExtremeValuesTest, DecadeScanOfEveryNumericKey) {
  const std::vector<ShippedConfig> files = shipped_configs();
  const std::vector<Case> all = cases(files, decades());
  const BoundedRun run = run_bounded(
      all.size(), [&](std::size_t i) { return run_case(all[i]); }, 60.0, std::size_t{4} << 30,
      [&](std::size_t i) { return all[i].file->path + " --set " + all[i].key + "=" + all[i].value; });
  std::printf("[decade scan] %zu cases, CPU %.1f s, slowest case %.3f s (%s --set %s=%s)\n", run.cases, run.cpu_s,
              run.max_case_cpu_s, all[run.max_case].file->path.c_str(), all[run.max_case].key.c_str(),
              all[run.max_case].value.c_str());
  for (const std::string& f : run.failures) ADD_FAILURE() << f;
}
#endif

}  // namespace
}  // namespace pdr::test
