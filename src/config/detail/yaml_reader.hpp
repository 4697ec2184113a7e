#pragma once
/// @file
/// The typed, range-checked YAML reading every pdr config file shares (scenarios, pdrd, pdr-plant):
/// Range, Field (a node with its dotted key path), Loader (reads that throw ConfigError naming the
/// key, the value, the allowed range and file:line or the `--set` responsible) and `--set` overrides.
/// Private to src/config: the only code that includes yaml-cpp. Non-RT.

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <initializer_list>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "common/format.hpp"
#include "config/config_error.hpp"

namespace pdr::config::detail {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

/// The project's one number format (common/format.hpp).
inline std::string fmt(double v) { return format_number(v); }

inline std::string join(const std::vector<std::string>& items, std::string_view sep) {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) out += (i ? std::string(sep) : std::string()) + items[i];
  return out;
}

inline std::string child_path(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}

inline std::vector<std::string> split_path(std::string_view key) {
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
inline std::size_t common_prefix(const std::vector<std::string>& a, const std::vector<std::string>& b) {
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

inline Range greater(double lo, std::string unit = "s") { return Range{lo, kInf, true, false, std::move(unit)}; }
inline Range at_least(double lo, std::string unit = "s") { return Range{lo, kInf, false, false, std::move(unit)}; }
inline Range any(std::string unit = "") { return Range{-kInf, kInf, false, false, std::move(unit)}; }

// A YAML node together with its dotted key path.
struct Field {
  YAML::Node node;
  std::string path;
};

// Typed, range-checked reads of Fields; every failure becomes a ConfigError naming key, value,
// allowed range and origin (file:line or the --set responsible).
class Loader {
 public:
  /// `time_base`: the keys that set the time base other ranges derive from (the sample rate, the
  /// duration): a value from the file judged against a time base a --set changed names that --set.
  Loader(std::string source, std::vector<Override> overrides, std::vector<std::string> time_base = {})
      : source_(std::move(source)), overrides_(std::move(overrides)), time_base_(std::move(time_base)) {}

  const std::string& source() const { return source_; }

  /// Where the value at `path` came from: the override that set it (or its parent), else file:line.
  std::string where(const std::string& path, const YAML::Node& node) const {
    const std::vector<std::string> p = split_path(path);
    for (auto it = overrides_.rbegin(); it != overrides_.rend(); ++it)
      if (common_prefix(it->path, p) == it->path.size()) return "--set " + it->text;
    const YAML::Mark m = node.IsDefined() ? node.Mark() : YAML::Mark::null_mark();
    if (!m.is_null()) {
      // A map from the file that an override changed inside (2a + b = 1 broken by --set q.b=...), or
      // a value whose range a sibling override moved (max = 100 is below --set min=1e308).
      std::string after;
      for (const Override& o : overrides_) {
        const std::size_t shared = common_prefix(o.path, p);
        const bool inside = o.path.size() > p.size() && shared == p.size();
        const bool sibling = o.path.size() == p.size() && !p.empty() && shared == p.size() - 1;
        const std::string key = o.text.substr(0, o.text.find('='));
        const bool time_base = std::find(time_base_.begin(), time_base_.end(), key) != time_base_.end();
        if (inside || sibling || time_base) after += ", after --set " + o.text;
      }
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

  /// Where a result of the whole document came from (a design depends on the model, the sample rate
  /// and the controller section together): where(path, node), then every --set it does not name.
  std::string where_all(const std::string& path, const YAML::Node& node) const {
    std::string w = where(path, node);
    for (const Override& o : overrides_)
      if (w.find("--set " + o.text) == std::string::npos) w += ", after --set " + o.text;
    return w;
  }

  /// A node's value for a message: a scalar as written, a collection in flow style on one line, cut
  /// after 60 characters. (ConfigError escapes control bytes and invalid UTF-8 in what is left.)
  static std::string text_of(const YAML::Node& node) {
    if (!node.IsDefined()) return "";
    if (node.IsNull()) return "null";
    std::string s;
    flow_text(node, s, 60);
    if (s.size() > 60) s = s.substr(0, 57) + "...";
    return s;
  }
  /// Appends `node` in flow style until `out` exceeds `budget` characters. Each level adds a character
  /// before it descends, so the work is bounded by the budget, however deep the nesting and even for
  /// an alias inside its own anchor (`&a [*a]`, a node that contains itself). yaml-cpp's emitter would
  /// emit a block-style node (as parsed) over several lines.
  static void flow_text(const YAML::Node& node, std::string& out, std::size_t budget) {
    if (out.size() > budget) return;
    if (node.IsScalar()) {
      out.append(node.Scalar(), 0, budget + 1 - out.size());
    } else if (node.IsSequence()) {
      out += '[';
      for (std::size_t i = 0; i < node.size() && out.size() <= budget; ++i) {
        if (i) out += ", ";
        flow_text(node[i], out, budget);
      }
      out += ']';
    } else if (node.IsMap()) {
      out += '{';
      bool first = true;
      for (auto it = node.begin(); it != node.end() && out.size() <= budget; ++it) {
        if (!first) out += ", ";
        first = false;
        flow_text(it->first, out, budget);
        out += ": ";
        flow_text(it->second, out, budget);
      }
      out += '}';
    } else {
      out += "null";
    }
  }

  /// Refuses a node whose YAML tag pdr does not read as `expected`: tags change what a value is
  /// (`!!str 1000` is text, `!!binary` base64 data, `!foo` an application type), so a tagged value
  /// is never read as an untagged one. Untagged nodes ("?" plain, "!" quoted) pass, and the
  /// standard tags of `expected` ("str", "int", "float", "bool", "map", "seq").
  void check_tag(const Field& f, std::initializer_list<std::string_view> expected, const std::string& allowed) const {
    const std::string& tag = f.node.Tag();
    if (tag.empty() || tag == "?" || tag == "!") return;
    constexpr std::string_view kStd = "tag:yaml.org,2002:";
    if (tag.rfind(kStd, 0) == 0)
      for (std::string_view e : expected)
        if (std::string_view(tag).substr(kStd.size()) == e) return;
    fail(f, "the tag " + (tag.rfind(kStd, 0) == 0 ? "!!" + tag.substr(kStd.size()) : tag) + " is not read here",
         allowed + " (untagged)");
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
    check_tag(f, {"map"}, "a map with keys " + join(allowed, ", "));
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
    // Not a map (a scalar where a section belongs): no key there. yaml-cpp's operator[] throws on a
    // scalar, which escaped the loaders as a YAML::Exception (found by fuzz_daemon_config); the
    // caller's expect_map() or require() then says what was wrong, as a ConfigError.
    if (!n.IsMap()) return std::nullopt;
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
    if (n.Tag() != "?" && n.Tag() != "tag:yaml.org,2002:float" && n.Tag() != "tag:yaml.org,2002:int")
      return std::nullopt;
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
  /// The number at `key`, or `fallback` (the struct's default) when the key is absent. A default is
  /// held to the same range as a written value: a range that another key moved (the sample rate, a
  /// window, the sync period) can exclude it, and then the key is named with "(default)" and where
  /// its map is. Non-finite fallbacks are sentinels ("none") and are not checked.
  double number_or(const Field& map, const std::string& key, const Range& range, double fallback) const {
    const auto c = child(map, key);
    if (c) return number(*c, range);
    if (std::isfinite(fallback) && !range.contains(fallback))
      throw ConfigError(where(map.path, map.node), child_path(map.path, key), fmt(fallback) + " (default)",
                        "the default is out of range here; set it", range.text());
    return fallback;
  }

  std::uint64_t unsigned_integer(const Field& f) const {
    const std::string allowed = "an integer in [0, 18446744073709551615]";
    if (!f.node.IsScalar() || f.node.Tag() == "!") fail(f, "expected an integer", allowed);
    check_tag(f, {"int"}, allowed);
    const std::string& s = f.node.Scalar();
    std::uint64_t v = 0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || ptr != s.data() + s.size() || s.empty()) fail(f, "expected an integer", allowed);
    return v;
  }

  std::string string(const Field& f, const std::string& allowed) const {
    if (!f.node.IsScalar()) fail(f, "expected a string", allowed);
    check_tag(f, {"str"}, allowed);
    // A NUL would cut the text wherever it meets C (an address, an interface name, a log line).
    if (f.node.Scalar().find('\0') != std::string::npos) fail(f, "contains a NUL byte", allowed);
    return f.node.Scalar();
  }

  std::vector<double> numbers(const Field& f, const std::string& allowed) const {
    if (!f.node.IsSequence()) fail(f, "expected a list of numbers", allowed);
    check_tag(f, {"seq"}, allowed);
    std::vector<double> out;
    for (std::size_t i = 0; i < f.node.size(); ++i) {
      const Field e{f.node[i], f.path + "." + std::to_string(i)};
      out.push_back(number(e, any()));
    }
    return out;
  }

  std::vector<Field> sequence(const Field& f, const std::string& allowed) const {
    if (!f.node.IsSequence()) fail(f, "expected a list", allowed);
    check_tag(f, {"seq"}, allowed);
    std::vector<Field> out;
    for (std::size_t i = 0; i < f.node.size(); ++i) out.push_back(Field{f.node[i], f.path + "." + std::to_string(i)});
    return out;
  }

 private:
  std::string source_;
  std::vector<Override> overrides_;
  std::vector<std::string> time_base_;
};


/// Largest config file read: pdr's configs are hand-written text of a few KiB; the bound keeps
/// parsing (~0.2 s per MiB) and its memory small whatever file is named.
inline constexpr std::size_t kMaxConfigBytes = 1 << 20;
/// Largest `--set key=value` text.
inline constexpr std::size_t kMaxOverrideBytes = 1 << 16;

/// Parses "key.path=value". @throws ConfigError for a malformed override.
Override parse_override(const std::string& text);
/// Applies one override to the YAML tree. @throws ConfigError for a path that cannot be set.
void apply_override(YAML::Node& root, const Override& o);

/// A parsed document with its overrides applied, and the Loader that reports against it.
struct Document {
  YAML::Node root;
  Loader loader;
};
/// Parses YAML text and applies the overrides. @throws ConfigError for a syntax error or a bad override.
Document parse_document(const std::string& yaml_text, const std::string& source_name,
                        const std::vector<std::string>& overrides, const std::vector<std::string>& time_base = {});
/// Reads a whole file. @throws ConfigError naming `what` when it cannot be opened.
std::string read_file(const std::string& path, const std::string& what);

}  // namespace pdr::config::detail
