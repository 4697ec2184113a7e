#include "config/scenario_loader.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <string_view>
#include <utility>

#include "control/discretize.hpp"
#include "control/plant_model.hpp"

namespace pdr::config {

ConfigError::ConfigError(std::string where, std::string key, std::string value, std::string problem,
                         std::string allowed)
    : std::runtime_error(where + ": " + key + (value.empty() ? std::string() : " = " + value) + ": " + problem +
                         (allowed.empty() ? std::string() : "; allowed: " + allowed)),
      where_(std::move(where)),
      key_(std::move(key)),
      value_(std::move(value)),
      allowed_(std::move(allowed)) {}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kMaxSamples = 1e9;        // duration_s * sample_rate_hz
constexpr double kMaxHistorySamples = 1e7; // e history (max_tau_s / Ts): 80 MB

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string join(const std::vector<std::string>& items, std::string_view sep) {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) out += (i ? std::string(sep) : std::string()) + items[i];
  return out;
}

std::string child_path(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}

std::vector<std::string> split_path(std::string_view key) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t dot = key.find('.', start);
    parts.emplace_back(key.substr(start, dot == std::string_view::npos ? std::string_view::npos : dot - start));
    if (dot == std::string_view::npos) break;
    start = dot + 1;
  }
  return parts;
}

// Number of leading path components a and b share.
std::size_t common_prefix(const std::vector<std::string>& a, const std::vector<std::string>& b) {
  std::size_t n = 0;
  while (n < a.size() && n < b.size() && a[n] == b[n]) ++n;
  return n;
}

struct Override {
  std::string text;                 // "key.path=value" as given
  std::vector<std::string> path;    // key.path split at dots
};

/// A closed or open interval for numeric keys, with the text the error message shows.
struct Range {
  double lo = -kInf, hi = kInf;
  bool lo_open = false, hi_open = false;
  std::string unit;

  bool contains(double v) const {
    if (!std::isfinite(v)) return false;
    if (lo_open ? !(v > lo) : !(v >= lo)) return false;
    if (hi_open ? !(v < hi) : !(v <= hi)) return false;
    return true;
  }
  std::string text() const {
    std::string s;
    if (lo == -kInf && hi == kInf) s = "any finite number";
    else if (hi == kInf) s = std::string(lo_open ? "> " : ">= ") + fmt(lo);
    else if (lo == -kInf) s = std::string(hi_open ? "< " : "<= ") + fmt(hi);
    else s = std::string(lo_open ? "(" : "[") + fmt(lo) + ", " + fmt(hi) + (hi_open ? ")" : "]");
    return unit.empty() ? s : s + " (" + unit + ")";
  }
};

Range greater(double lo, std::string unit = "s") { return Range{lo, kInf, true, false, std::move(unit)}; }
Range at_least(double lo, std::string unit = "s") { return Range{lo, kInf, false, false, std::move(unit)}; }
Range any(std::string unit = "") { return Range{-kInf, kInf, false, false, std::move(unit)}; }

// A YAML node together with its dotted key path.
struct Field {
  YAML::Node node;
  std::string path;
};

// Typed, range-checked reads of Fields; every failure becomes a ConfigError naming key, value,
// allowed range and origin (file:line or the --set responsible).
class Loader {
 public:
  Loader(std::string source, std::vector<Override> overrides)
      : source_(std::move(source)), overrides_(std::move(overrides)) {}

  const std::string& source() const { return source_; }

  /// Where the value at `path` came from: the override that set it (or its parent), else file:line.
  std::string where(const std::string& path, const YAML::Node& node) const {
    const std::vector<std::string> p = split_path(path);
    for (auto it = overrides_.rbegin(); it != overrides_.rend(); ++it)
      if (common_prefix(it->path, p) == it->path.size()) return "--set " + it->text;
    const YAML::Mark m = node.IsDefined() ? node.Mark() : YAML::Mark::null_mark();
    if (!m.is_null()) {
      // A map from the file that an override changed inside (2a + b = 1 broken by --set q.b=...).
      std::string after;
      for (const Override& o : overrides_)
        if (o.path.size() > p.size() && common_prefix(o.path, p) == p.size()) after += ", after --set " + o.text;
      return source_ + ":" + std::to_string(m.line + 1) + after;
    }
    // A node that an override created (a map made for `--set model.gain=...`): name that override.
    const Override* best = nullptr;
    std::size_t best_n = 0;
    for (const Override& o : overrides_) {
      const std::size_t n = common_prefix(o.path, p);
      if (n > 0 && n >= best_n) {
        best = &o;
        best_n = n;
      }
    }
    if (best) return "--set " + best->text;
    return source_;
  }

  static std::string text_of(const YAML::Node& node) {
    if (!node.IsDefined()) return "";
    if (node.IsNull()) return "null";
    if (node.IsScalar()) return node.Scalar();
    YAML::Emitter out;
    out << YAML::Flow << node;
    std::string s = out.c_str();
    if (s.size() > 60) s = s.substr(0, 57) + "...";
    return s;
  }

  [[noreturn]] void fail(const Field& f, const std::string& problem, const std::string& allowed) const {
    throw ConfigError(where(f.path, f.node), f.path, text_of(f.node), problem, allowed);
  }
  [[noreturn]] void fail_missing(const Field& parent, const std::string& key, const std::string& allowed) const {
    throw ConfigError(where(child_path(parent.path, key), parent.node), child_path(parent.path, key), "",
                      "missing", allowed);
  }

  /// Checks that f is a map whose keys are all in `allowed`.
  void expect_map(const Field& f, const std::vector<std::string>& allowed) const {
    if (!f.node.IsMap()) fail(f, "expected a map", "a map with keys " + join(allowed, ", "));
    std::vector<std::string> seen;
    for (auto it = f.node.begin(); it != f.node.end(); ++it) {
      const std::string key = it->first.IsScalar() ? it->first.Scalar() : text_of(it->first);
      if (std::find(allowed.begin(), allowed.end(), key) == allowed.end())
        throw ConfigError(where(child_path(f.path, key), it->first), child_path(f.path, key), text_of(it->second),
                          "unknown key", "keys " + join(allowed, ", "));
      // yaml-cpp keeps both entries of a repeated key and reads one: that must not pass silently.
      if (std::find(seen.begin(), seen.end(), key) != seen.end())
        throw ConfigError(where(child_path(f.path, key), it->first), child_path(f.path, key), text_of(it->second),
                          "duplicate key", "each key once");
      seen.push_back(key);
    }
  }

  static std::optional<Field> child(const Field& map, const std::string& key) {
    const YAML::Node& n = map.node;  // const: reading must not create keys
    YAML::Node c = n[key];
    if (!c.IsDefined()) return std::nullopt;
    return Field{c, child_path(map.path, key)};
  }
  Field require(const Field& map, const std::string& key, const std::string& allowed) const {
    auto c = child(map, key);
    if (!c) fail_missing(map, key, allowed);
    return *c;
  }

  /// A plain (unquoted) scalar parsed as a double.
  std::optional<double> parse_double(const YAML::Node& n) const {
    if (!n.IsScalar() || n.Tag() == "!") return std::nullopt;
    std::string_view s = n.Scalar();
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || ptr != s.data() + s.size() || s.empty()) return std::nullopt;
    return v;
  }

  double number(const Field& f, const Range& range) const {
    const auto v = parse_double(f.node);
    if (!v) fail(f, "expected a number", range.text());
    if (!range.contains(*v)) fail(f, "out of range", range.text());
    return *v;
  }
  double number(const Field& map, const std::string& key, const Range& range) const {
    return number(require(map, key, range.text()), range);
  }
  double number_or(const Field& map, const std::string& key, const Range& range, double fallback) const {
    const auto c = child(map, key);
    return c ? number(*c, range) : fallback;
  }

  std::uint64_t unsigned_integer(const Field& f) const {
    const std::string allowed = "an integer in [0, 18446744073709551615]";
    if (!f.node.IsScalar() || f.node.Tag() == "!") fail(f, "expected an integer", allowed);
    const std::string& s = f.node.Scalar();
    std::uint64_t v = 0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || ptr != s.data() + s.size() || s.empty()) fail(f, "expected an integer", allowed);
    return v;
  }

  std::string string(const Field& f, const std::string& allowed) const {
    if (!f.node.IsScalar()) fail(f, "expected a string", allowed);
    return f.node.Scalar();
  }

  std::vector<double> numbers(const Field& f, const std::string& allowed) const {
    if (!f.node.IsSequence()) fail(f, "expected a list of numbers", allowed);
    std::vector<double> out;
    for (std::size_t i = 0; i < f.node.size(); ++i) {
      const Field e{f.node[i], f.path + "." + std::to_string(i)};
      out.push_back(number(e, any()));
    }
    return out;
  }

  std::vector<Field> sequence(const Field& f, const std::string& allowed) const {
    if (!f.node.IsSequence()) fail(f, "expected a list", allowed);
    std::vector<Field> out;
    for (std::size_t i = 0; i < f.node.size(); ++i) out.push_back(Field{f.node[i], f.path + "." + std::to_string(i)});
    return out;
  }

 private:
  std::string source_;
  std::vector<Override> overrides_;
};

// ---------------------------------------------------------------------------------------------
// --set key.path=value

Override parse_override(const std::string& text) {
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos)
    throw ConfigError("--set " + text, text, "", "expected key.path=value", "e.g. --set controller.lambda=0.6");
  Override o{text, split_path(std::string_view(text).substr(0, eq))};
  for (const std::string& part : o.path)
    if (part.empty())
      throw ConfigError("--set " + text, text.substr(0, eq), "", "empty component in the key path",
                        "dot-separated keys, e.g. controller.q.a");
  return o;
}

void apply_override(YAML::Node& root, const Override& o) {
  const std::string key = o.text.substr(0, o.text.find('='));
  const std::string value_text = o.text.substr(o.text.find('=') + 1);
  const std::string where = "--set " + o.text;
  YAML::Node value;
  try {
    value = YAML::Load(value_text);
  } catch (const YAML::Exception& ex) {
    throw ConfigError(where, key, value_text, "not a YAML value (" + ex.msg + ")",
                      "a YAML scalar or flow node, e.g. 0.5, [-5, 5], {a: 0.25, b: 0.5}");
  }
  if (!root.IsMap()) root = YAML::Node(YAML::NodeType::Map);
  YAML::Node cur = root;
  std::string walked;
  for (std::size_t i = 0; i < o.path.size(); ++i) {
    const std::string& part = o.path[i];
    const bool last = i + 1 == o.path.size();
    walked = child_path(walked, part);
    if (cur.IsSequence()) {
      std::size_t index = 0;
      const auto [ptr, ec] = std::from_chars(part.data(), part.data() + part.size(), index);
      if (ec != std::errc() || ptr != part.data() + part.size() || index >= cur.size())
        throw ConfigError(where, walked, part, "not an index of this list",
                          "0.." + std::to_string(cur.size() == 0 ? 0 : cur.size() - 1));
      if (last) {
        cur[index] = value;
      } else {
        YAML::Node next = cur[index];
        cur.reset(next);
      }
    } else if (cur.IsMap()) {
      if (last) {
        cur[part] = value;
      } else {
        const YAML::Node& view = cur;
        if (!view[part].IsDefined() || view[part].IsNull()) cur[part] = YAML::Node(YAML::NodeType::Map);
        YAML::Node next = cur[part];
        cur.reset(next);
      }
    } else {
      throw ConfigError(where, walked.substr(0, walked.rfind('.') == std::string::npos ? 0 : walked.rfind('.')),
                        Loader::text_of(cur), "is a value, so '" + part + "' cannot be set inside it",
                        "a key path through maps and list indices");
    }
  }
}

// ---------------------------------------------------------------------------------------------
// The schema

const std::vector<std::string> kTopKeys = {"description", "sample_rate_hz", "duration_s", "plant", "model",
                                           "reference", "disturbance", "controller", "metrics"};

control::ModelSpec parse_model(const Loader& ld, const Field& f, double ts_s) {
  const std::string kinds = "fopdt, ipdt, tf";
  if (!f.node.IsMap()) ld.fail(f, "expected a map", "{kind: fopdt|ipdt|tf, ...}");
  const Field kind_f = ld.require(f, "kind", kinds);
  const std::string kind = ld.string(kind_f, kinds);
  control::ModelSpec m;
  const Range dead_time = at_least(0.0);
  if (kind == "fopdt" || kind == "ipdt") {
    ld.expect_map(f, {"kind", "gain", "time_constant_s", "dead_time_s"});
    m.kind = kind == "fopdt" ? control::ModelSpec::Kind::Fopdt : control::ModelSpec::Kind::Ipdt;
    const Field gain = ld.require(f, "gain", "a finite non-zero number");
    m.gain = ld.number(gain, any());
    if (m.gain == 0.0) ld.fail(gain, "out of range", "a finite non-zero number");
    m.time_constant_s = ld.number(f, "time_constant_s", greater(0.0));
    m.dead_time_s = ld.number(f, "dead_time_s", dead_time);
  } else if (kind == "tf") {
    ld.expect_map(f, {"kind", "num", "den", "dead_time_s"});
    m.kind = control::ModelSpec::Kind::Tf;
    const std::string poly = "a list of numbers, descending powers of s, leading coefficient non-zero";
    const Field num = ld.require(f, "num", poly);
    const Field den = ld.require(f, "den", poly);
    m.num = ld.numbers(num, poly);
    m.den = ld.numbers(den, poly);
    if (m.num.empty() || (m.num.size() > 1 && m.num.front() == 0.0) ||
        std::all_of(m.num.begin(), m.num.end(), [](double v) { return v == 0.0; }))
      ld.fail(num, "invalid numerator", poly + ", not all zero");
    if (m.den.empty() || m.den.front() == 0.0) ld.fail(den, "invalid denominator", poly);
    if (m.den.size() > static_cast<std::size_t>(control::kMaxOrder) + 1)
      ld.fail(den, "order " + std::to_string(m.den.size() - 1) + " is too high",
              "order <= " + std::to_string(control::kMaxOrder));
    if (m.num.size() >= m.den.size())
      ld.fail(num, "G(s) must be strictly proper", "deg num < deg den = " + std::to_string(m.den.size() - 1));
    m.dead_time_s = ld.number(f, "dead_time_s", dead_time);
  } else {
    ld.fail(kind_f, "unknown model kind", kinds);
  }
  // The same check the simulator's ZOH discretization makes, reported against this key.
  try {
    (void)control::PlantModel::zoh(m.rational(), m.dead_time_s, ts_s);
  } catch (const std::invalid_argument& ex) {
    ld.fail(f, std::string("not a valid model: ") + ex.what(), "a stable-or-integrating strictly proper G(s)");
  }
  return m;
}

std::vector<ReferenceStep> parse_reference(const Loader& ld, const Field& f, double duration_s) {
  ld.expect_map(f, {"value", "at_s", "steps"});
  const Range at = Range{0.0, duration_s, false, true, "s, within the simulation"};
  std::vector<ReferenceStep> out;
  if (auto steps = Loader::child(f, "steps")) {
    if (Loader::child(f, "value") || Loader::child(f, "at_s"))
      ld.fail(f, "give either value/at_s or steps, not both", "{value, at_s} or {steps: [{at_s, value}, ...]}");
    const auto items = ld.sequence(*steps, "a non-empty list of {at_s, value}");
    if (items.empty()) ld.fail(*steps, "empty list", "a non-empty list of {at_s, value}");
    for (const Field& item : items) {
      ld.expect_map(item, {"at_s", "value"});
      ReferenceStep s{ld.number(item, "at_s", at), ld.number(item, "value", any())};
      if (!out.empty() && !(s.at_s > out.back().at_s))
        ld.fail(*Loader::child(item, "at_s"), "not after the previous step's " + fmt(out.back().at_s) + " s",
                "strictly increasing at_s");
      out.push_back(s);
    }
  } else {
    out.push_back(ReferenceStep{ld.number_or(f, "at_s", at, 0.0), ld.number(f, "value", any())});
  }
  return out;
}

plant::Disturbance::Params parse_disturbance(const Loader& ld, const Field& f, double ts_s, double duration_s) {
  plant::Disturbance::Params d;
  d.ts_s = ts_s;
  if (f.node.IsNull()) return d;
  ld.expect_map(f, {"harmonics", "steps", "noise"});
  const double nyquist = 0.5 / ts_s;
  if (auto h = Loader::child(f, "harmonics")) {
    for (const Field& item : ld.sequence(*h, "a list of {amplitude, frequency_hz, phase_rad, from_s, to_s}")) {
      ld.expect_map(item, {"amplitude", "frequency_hz", "phase_rad", "from_s", "to_s"});
      plant::Disturbance::Harmonic x;
      x.amplitude = ld.number(item, "amplitude", Range{0.0, kInf, false, false, "plant-input units; phase_rad: 3.14159 flips the sign"});
      x.frequency_hz = ld.number(item, "frequency_hz", Range{0.0, nyquist, true, true, "Hz, below Nyquist"});
      x.phase_rad = ld.number_or(item, "phase_rad", any("rad"), 0.0);
      x.from_s = ld.number_or(item, "from_s", Range{0.0, duration_s, false, false, "s, start of the active window"}, 0.0);
      x.to_s = ld.number_or(item, "to_s", Range{x.from_s, kInf, true, false, "s, after from_s"}, kInf);
      d.harmonics.push_back(x);
    }
  }
  if (auto s = Loader::child(f, "steps")) {
    for (const Field& item : ld.sequence(*s, "a list of {at_s, value}")) {
      ld.expect_map(item, {"at_s", "value"});
      plant::Disturbance::Step x;
      x.at_s = ld.number(item, "at_s", Range{0.0, duration_s, false, false, "s, within the simulation"});
      x.value = ld.number(item, "value", any("plant-input units"));
      d.steps.push_back(x);
    }
  }
  if (auto n = Loader::child(f, "noise")) {
    ld.expect_map(*n, {"rms", "bandwidth_hz", "seed"});
    d.noise.rms = ld.number(*n, "rms", at_least(0.0, "plant-input units"));
    d.noise.bandwidth_hz = ld.number(*n, "bandwidth_hz", Range{0.0, nyquist, true, false, "Hz, up to Nyquist"});
    if (auto seed = Loader::child(*n, "seed")) d.noise.seed = ld.unsigned_integer(*seed);
  }
  return d;
}

RetunerSettings parse_retuner(const Loader& ld, const Field& f, double ts_s) {
  ld.expect_map(f, {"decimation", "window_s", "min_window_s", "segment_s", "update_period_s", "settle_s", "fade_s",
                    "min_frequency_hz", "max_frequency_hz", "line_threshold", "min_confidence", "residual_target",
                    "confirmations"});
  RetunerSettings r;
  r.enabled = true;
  if (auto d = Loader::child(f, "decimation")) {
    const std::uint64_t v = ld.unsigned_integer(*d);
    if (v < 1 || v > 100000) ld.fail(*d, "out of range", "an integer from 1 to 100000");
    r.decimation = static_cast<int>(v);
  }
  r.segment_s = ld.number_or(f, "segment_s", greater(0.0, "s"), r.segment_s);
  r.min_window_s = ld.number_or(f, "min_window_s", at_least(r.segment_s, "s, >= segment_s"), r.min_window_s);
  r.window_s = ld.number_or(f, "window_s", at_least(r.min_window_s, "s, >= min_window_s"), r.window_s);
  r.update_period_s = ld.number_or(f, "update_period_s", at_least(ts_s, "s"), r.update_period_s);
  r.settle_s = ld.number_or(f, "settle_s", at_least(0.0, "s"), r.settle_s);
  r.fade_s = ld.number_or(f, "fade_s", at_least(ts_s, "s"), r.fade_s);
  r.min_frequency_hz = ld.number_or(f, "min_frequency_hz", greater(0.0, "Hz"), r.min_frequency_hz);
  r.max_frequency_hz = ld.number_or(f, "max_frequency_hz", greater(r.min_frequency_hz, "Hz, > min_frequency_hz"), 0.0);
  r.line_threshold = ld.number_or(f, "line_threshold", greater(1.0, "x the local noise floor"), r.line_threshold);
  r.min_confidence = ld.number_or(f, "min_confidence", Range{0.0, 1.0, true, false, ""}, r.min_confidence);
  r.residual_target = ld.number_or(f, "residual_target", Range{0.0, 1.0, true, false, ""}, r.residual_target);
  if (auto c = Loader::child(f, "confirmations")) {
    const std::uint64_t v = ld.unsigned_integer(*c);
    if (v < 1 || v > 100) ld.fail(*c, "out of range", "an integer from 1 to 100");
    r.confirmations = static_cast<int>(v);
  }
  return r;
}

control::Design parse_controller(const Loader& ld, const Field& f, double ts_s, const control::ModelSpec& model,
                                 RetunerSettings& retuner) {
  ld.expect_map(f, {"kind", "lambda", "beta", "phi", "tau_s", "q", "lowpass_time_constant_s", "output_limits",
                    "rate_limit_per_s", "derivative_filter_s", "max_tau_s", "pi", "retuner"});
  control::Design d;
  d.ts_s = ts_s;
  d.model = model;
  const std::string kinds = "pi, smith, astrom, proposed, proposed-lag";
  if (auto k = Loader::child(f, "kind")) {
    const auto kind = control::parse_controller_kind(ld.string(*k, kinds));
    if (!kind) ld.fail(*k, "unknown controller kind", kinds);
    d.kind = *kind;
  }
  d.lambda_s = ld.number(f, "lambda", greater(0.0, "s, C = Pm^-1/(lambda s), eq. 9"));
  d.beta_s = ld.number_or(f, "beta", greater(0.5 * ts_s, "s, > Ts/2, eq. 14"), 1.0);
  d.phi_s = ld.number_or(f, "phi", at_least(0.0, "s, eq. 16"), 0.5);

  const Range tau_range = at_least(ts_s, "s, >= Ts; eq. 26: k/f0 - L");
  const Field tau = ld.require(f, "tau_s", tau_range.text());
  const bool automatic = tau.node.IsScalar() && tau.node.Scalar() == "auto";
  if (automatic) {
    d.tau_s = std::numeric_limits<double>::quiet_NaN();  // found online (issue 3)
    retuner.enabled = true;
  } else {
    d.tau_s = ld.number(tau, tau_range);
  }
  if (auto rt = Loader::child(f, "retuner")) {
    if (!automatic) ld.fail(*rt, "retuner settings need tau_s: auto", "omit retuner, or set tau_s: auto");
    retuner = parse_retuner(ld, *rt, ts_s);
  }

  if (auto q = Loader::child(f, "q")) {
    ld.expect_map(*q, {"a", "b", "sigma_s"});
    d.q_a = ld.number_or(*q, "a", greater(0.0, "eq. 29, 2a + b = 1"), 0.25);
    d.q_b = ld.number_or(*q, "b", Range{0.0, 1.0, false, true, "eq. 29, 2a + b = 1"}, 0.5);
    if (std::abs(2.0 * d.q_a + d.q_b - 1.0) > 1e-9)
      ld.fail(*q, "2a + b = " + fmt(2.0 * d.q_a + d.q_b) + ", must be 1 (eq. 31)",
              "a and b with 2a + b = 1, e.g. {a: 0.25, b: 0.5}");
    if (auto sigma = Loader::child(*q, "sigma_s")) {
      if (automatic) ld.fail(*sigma, "sigma_s is found online with tau_s: auto", "omit sigma_s");
      const double want = 0.5 * (model.dead_time_s + d.tau_s);
      d.sigma_s = ld.number(*sigma, greater(0.0));
      if (std::abs(2.0 * d.sigma_s - (model.dead_time_s + d.tau_s)) > ts_s + 1e-12)
        ld.fail(*sigma, "must equal (L + tau_s)/2 = " + fmt(want) + " s (eq. 32), within Ts/2",
                "[" + fmt(want - 0.5 * ts_s) + ", " + fmt(want + 0.5 * ts_s) + "] s, or omit it");
    }
  }
  d.lowpass_time_constant_s = ld.number_or(f, "lowpass_time_constant_s", at_least(0.0, "s, 0 = no F_LP"), 0.2);
  if (auto lim = Loader::child(f, "output_limits")) {
    const std::string allowed = "[lo, hi] with finite lo < hi";
    const auto v = ld.numbers(*lim, allowed);
    if (v.size() != 2 || !(v[0] < v[1])) ld.fail(*lim, "invalid limits", allowed);
    d.limits.u_min = v[0];
    d.limits.u_max = v[1];
  }
  if (auto r = Loader::child(f, "rate_limit_per_s")) d.limits.rate_max_per_s = ld.number(*r, greater(0.0, "units/s"));
  if (auto g = Loader::child(f, "derivative_filter_s")) d.derivative_filter_s = ld.number(*g, greater(0.0));

  const double history_max_s = kMaxHistorySamples * ts_s;
  if (auto mt = Loader::child(f, "max_tau_s")) {
    d.max_tau_s = ld.number(*mt, Range{automatic ? ts_s : d.tau_s, history_max_s, false, false,
                                       "s, >= tau_s, <= 1e7 samples"});
  } else if (d.max_tau_or_default() > history_max_s) {
    ld.fail(tau, "needs an e history of " + fmt(d.max_tau_or_default()) + " s, more than 1e7 samples",
            "tau_s <= " + fmt(0.5 * history_max_s - model.dead_time_s) + " s");
  }
  if (auto pi = Loader::child(f, "pi")) {
    ld.expect_map(*pi, {"kp", "ti_s", "td_s", "tau_c_s"});
    d.pi.kp = ld.number_or(*pi, "kp", greater(0.0, ""), d.pi.kp);
    d.pi.ti_s = ld.number_or(*pi, "ti_s", greater(0.0), d.pi.ti_s);
    d.pi.td_s = ld.number_or(*pi, "td_s", at_least(0.0), d.pi.td_s);
    d.pi.tau_c_s = ld.number_or(*pi, "tau_c_s", greater(0.0), d.pi.tau_c_s);
  }
  return d;
}

MetricsWindow parse_metrics(const Loader& ld, const std::optional<Field>& f, double duration_s) {
  MetricsWindow w{0.0, duration_s, 0.5 * duration_s};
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
  sc.sample_rate_hz = ld.number_or(root, "sample_rate_hz", Range{0.0, 1e6, true, false, "Hz"}, 1000.0);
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
  sc.reference = parse_reference(ld, ld.require(root, "reference", "{value, at_s} or {steps: [...]}"), sc.duration_s);
  if (auto d = Loader::child(root, "disturbance")) sc.disturbance = parse_disturbance(ld, *d, ts, sc.duration_s);
  else sc.disturbance.ts_s = ts;
  const control::ModelSpec model = sc.controller.model;
  sc.controller = parse_controller(ld, ld.require(root, "controller", "a map with at least lambda and tau_s"), ts, model, sc.retuner);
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
  std::vector<Override> parsed;
  for (const std::string& o : overrides) parsed.push_back(parse_override(o));
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& ex) {
    const std::string where =
        ex.mark.is_null() ? source_name : source_name + ":" + std::to_string(ex.mark.line + 1);
    throw ConfigError(where, "(yaml)", "", "syntax error: " + ex.msg, "YAML 1.2");
  }
  for (const Override& o : parsed) apply_override(root, o);
  const Loader ld(source_name, parsed);
  Scenario sc = build(root, ld);
  sc.path = source_name;
  sc.name = stem_of(source_name);
  sc.overrides = overrides;
  return sc;
}

Scenario load_scenario(const std::string& path, const std::vector<std::string>& overrides) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path, "(file)", "", "cannot open the scenario file", "a readable YAML file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_scenario(text.str(), path, overrides);
}

}  // namespace pdr::config
