#include "config_cases.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "can/fake_bus.hpp"
#include "config/config_error.hpp"
#include "config/daemon_config.hpp"
#include "config/plant_config.hpp"
#include "config/scenario_loader.hpp"
#include "control/design.hpp"
#include "offline_sim/simulation.hpp"
#include "plant_emulator/plant_emulator.hpp"

namespace pdr::test {

const char* to_string(ConfigKind kind) {
  switch (kind) {
    case ConfigKind::Daemon: return "daemon";
    case ConfigKind::Plant: return "plant";
    case ConfigKind::Scenario: return "scenario";
  }
  return "?";
}

std::vector<ShippedConfig> shipped_configs() {
  namespace fs = std::filesystem;
  const fs::path root(PDR_SOURCE_DIR);
  std::vector<ShippedConfig> out;
  auto add = [&](const fs::path& p, ConfigKind kind) {
    std::ifstream in(p);
    std::ostringstream text;
    text << in.rdbuf();
    if (!in || text.str().empty()) throw std::runtime_error("cannot read the shipped config " + p.string());
    out.push_back({fs::relative(p, root).string(), kind, text.str()});
  };
  add(root / "config" / "pdrd.yaml", ConfigKind::Daemon);
  for (const auto& [dir, kind] : {std::pair{"examples", ConfigKind::Daemon}, std::pair{"plant", ConfigKind::Plant},
                                  std::pair{"scenarios", ConfigKind::Scenario}}) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(root / "config" / dir))
      if (e.path().extension() == ".yaml") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const fs::path& p : files) add(p, kind);
  }
  return out;
}

namespace {

bool reads_as_number(const YAML::Node& n) {
  if (!n.IsScalar() || n.Tag() == "!") return false;
  std::string_view s = n.Scalar();
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    std::uint64_t v = 0;
    const auto [p, ec] = std::from_chars(s.data() + 2, s.data() + s.size(), v, 16);
    return ec == std::errc() && p == s.data() + s.size();
  }
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  double v = 0.0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return !s.empty() && ec == std::errc() && p == s.data() + s.size();
}

void walk(const YAML::Node& n, const std::string& path, std::vector<std::string>& out) {
  if (n.IsMap()) {
    for (auto it = n.begin(); it != n.end(); ++it)
      walk(it->second, path.empty() ? it->first.Scalar() : path + "." + it->first.Scalar(), out);
  } else if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i) walk(n[i], path + "." + std::to_string(i), out);
  } else if (reads_as_number(n)) {
    out.push_back(path);
  }
}

}  // namespace

std::vector<std::string> numeric_keys(const std::string& yaml_text) {
  std::vector<std::string> out;
  walk(YAML::Load(yaml_text), "", out);
  return out;
}

bool numerical_failure(const std::string& reason) {
  // SIMC's refusals are decisions about the model (no delay to tune for, an unstable pole).
  if (reason.rfind("SIMC:", 0) == 0) return false;
  // The voices of the numerical routines under the design, failing on numbers a key's range should
  // have kept from them.
  static const char* const kMarkers[] = {
      "count_rhp_zeros", "inconclusive", "overflow", "not finite", "must be finite", "DelayLine", "FFT", "improper",
      "split_integrator", "IntegralFilter", "LinearFilter", "PlantModel", "discretize", "realize", "Welch", "decimat",
      "Eigen", "bad_alloc", "coefficient"};
  return std::any_of(std::begin(kMarkers), std::end(kMarkers),
                     [&](const char* m) { return reason.find(m) != std::string::npos; });
}

bool internal_refusal(const std::string& reason) {
  // The consistency checks of the blocks and the analysis below the config: a refusal that reaches
  // the user with them is a range the loader is missing.
  static const char* const kMarkers[] = {"analysis: ", "retuner: need", "retuner: ", "Q: ", "must be > 0",
                                         "must be >= 0", "must be >= one sample", "exceeds max_tau_s",
                                         "exceeds the buffer", "beta must be", "lambda must be"};
  return numerical_failure(reason) || std::any_of(std::begin(kMarkers), std::end(kMarkers), [&](const char* m) {
           return reason.find(m) != std::string::npos;
         });
}

Outcome load_and_build(ConfigKind kind, const std::string& text, const std::string& source,
                       const std::vector<std::string>& overrides) {
  Outcome o;
  try {
    switch (kind) {
      case ConfigKind::Daemon: {
        const config::DaemonConfig cfg = config::parse_daemon_config(text, source, overrides);
        config::check_daemon_setup(cfg);
        break;
      }
      case ConfigKind::Plant: {
        const config::PlantConfig pc = config::parse_plant_config(text, source, overrides);
        can::FakeBus bus;
        try {
          const plant_emulator::PlantEmulator emu(pc, bus);
        } catch (const std::invalid_argument& e) {
          o.failure = std::string("PlantEmulator refused a validated config: ") + e.what();
          return o;
        }
        break;
      }
      case ConfigKind::Scenario: {
        const config::Scenario sc = config::parse_scenario(text, source, overrides);
        sim::RunOptions opt;
        opt.setup_only = true;
        for (control::ControllerKind k : control::kAllControllerKinds) {
          // The certificate of the configured kind, as a plain run computes it; the others' designs
          // (pdr-sim --controller all) without theirs, which are the same sweep of a built design.
          opt.certificate = k == sc.controller.kind;
          const sim::RunResult r = sim::simulate(sc, k, opt);
          if (!r.refused) continue;
          // Another kind's refusal is a row of pdr-sim --controller all's table: a decision, or a
          // consistency check of its own, but never a numerical failure.
          if (numerical_failure(r.refusal)) {
            o.failure = "controller " + r.controller + " refused with a numerical failure: " + r.refusal;
            return o;
          }
          if (k == sc.controller.kind)
            throw config::design_refused(sc.design_origin, r.refused_key, r.controller, r.refusal);
        }
        break;
      }
    }
  } catch (const config::ConfigError& e) {
    o.message = e.what();
    o.key = e.key();
    o.where = e.where();
    // A design refusal carries the routine's reason after "design refused: ".
    const std::string m = e.what();
    if (const std::size_t at = m.find("refused: "); at != std::string::npos && internal_refusal(m.substr(at)))
      o.failure = "the design was refused by a check below the config (a range is missing): " + m;
    return o;
  }
  o.accepted = true;
  return o;
}

}  // namespace pdr::test
