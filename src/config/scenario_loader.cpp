#include "config/scenario_loader.hpp"

#include "config/detail/sections.hpp"
#include "config/detail/yaml_reader.hpp"

namespace pdr::config {

using namespace detail;

namespace {

constexpr double kMaxSamples = 1e9;  // duration_s * sample_rate_hz

const std::vector<std::string> kTopKeys = {"description", "sample_rate_hz", "duration_s", "plant", "model",
                                           "reference", "disturbance", "controller", "metrics"};

MetricsWindow parse_metrics(const Loader& ld, const std::optional<Field>& f, double duration_s) {
  MetricsWindow w = MetricsWindow::defaults_for(duration_s);
  if (!f) return w;
  ld.expect_map(*f, {"from_s", "to_s", "steady_from_s"});
  w.from_s = ld.number_or(*f, "from_s", Range{0.0, duration_s, false, true, "s"}, w.from_s);
  w.to_s = ld.number_or(*f, "to_s", Range{w.from_s, duration_s, true, false, "s, after from_s"}, w.to_s);
  w.steady_from_s = ld.number_or(*f, "steady_from_s", Range{0.0, duration_s, false, true, "s"}, w.steady_from_s);
  return w;
}

Scenario build(const YAML::Node& root_node, const Loader& ld) {
  const Field root{root_node, ""};
  if (!root.node.IsMap())
    throw ConfigError(ld.source(), "(top level)", Loader::text_of(root.node), "expected a map of scenario keys",
                      join(kTopKeys, ", "));
  ld.expect_map(root, kTopKeys);
  Scenario sc;
  if (auto d = Loader::child(root, "description")) sc.description = ld.string(*d, "text");
  // Below 1 Hz no hydraulic loop is sampled; up to 1 MHz is simulated (Ts >= 1 us, the shortest
  // time constant a key accepts). Ranges derived from Ts (beta > Ts/2, tau_s >= Ts, Nyquist) stay
  // meaningful in between.
  sc.sample_rate_hz = ld.number_or(root, "sample_rate_hz", Range{1.0, 1e6, false, false, "Hz"}, sc.sample_rate_hz);
  const double ts = sc.ts_s();
  const Field duration = ld.require(root, "duration_s", "> 0 (s)");
  sc.duration_s = ld.number(duration, greater(0.0));
  if (sc.duration_s * sc.sample_rate_hz > kMaxSamples || sc.duration_s * sc.sample_rate_hz < 1.0)
    ld.fail(duration, "duration_s * sample_rate_hz = " + fmt(sc.duration_s * sc.sample_rate_hz) + " samples",
            "1 to 1e9 samples");

  sc.plant = parse_model(ld, ld.require(root, "plant", "{kind: fopdt|ipdt|tf, ...}"), ts);
  if (auto m = Loader::child(root, "model")) {
    sc.model_is_plant = false;
    sc.controller.model = parse_model(ld, *m, ts);
  } else {
    sc.controller.model = sc.plant;
  }
  const ReferenceSpec ref = parse_reference(ld, ld.require(root, "reference", "{value, at_s} or {steps: [...]}"),
                                            sc.duration_s, "s, within the simulation");
  sc.reference = ref.steps;
  sc.reference_rate_limit_per_s = ref.rate_limit_per_s;
  sc.reference_accel_limit_per_s2 = ref.accel_limit_per_s2;
  if (auto d = Loader::child(root, "disturbance")) sc.disturbance = parse_disturbance(ld, *d, ts, sc.duration_s);
  else sc.disturbance.ts_s = ts;
  const control::ModelSpec model = sc.controller.model;
  const Field ctl = ld.require(root, "controller", "a map with at least lambda and tau_s");
  sc.controller = parse_controller(ld, ctl, ts, model, sc.model_is_plant ? "plant" : "model", sc.retuner);
  sc.design_origin = ld.where_all(ctl.path, ctl.node);
  sc.metrics = parse_metrics(ld, Loader::child(root, "metrics"), sc.duration_s);
  return sc;
}

std::string stem_of(const std::string& path) {
  std::string name = path.substr(path.find_last_of('/') == std::string::npos ? 0 : path.find_last_of('/') + 1);
  const std::size_t dot = name.rfind('.');
  return dot == std::string::npos || dot == 0 ? name : name.substr(0, dot);
}

}  // namespace

Scenario parse_scenario(const std::string& yaml_text, const std::string& source_name,
                        const std::vector<std::string>& overrides) {
  const Document doc = parse_document(yaml_text, source_name, overrides, {"sample_rate_hz", "duration_s"});
  Scenario sc = build(doc.root, doc.loader);
  sc.path = source_name;
  sc.name = stem_of(source_name);
  sc.overrides = overrides;
  return sc;
}

Scenario load_scenario(const std::string& path, const std::vector<std::string>& overrides) {
  return parse_scenario(read_file(path, "scenario file"), path, overrides);
}

}  // namespace pdr::config
