#include "mutator.hpp"

#include <algorithm>
#include <random>
#include <string_view>

namespace pdr::test {

namespace {

using Rng = std::mt19937_64;

std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> lines;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t nl = text.find('\n', start);
    if (nl == std::string::npos) {
      if (start < text.size()) lines.push_back(text.substr(start));
      break;
    }
    lines.push_back(text.substr(start, nl - start));
    start = nl + 1;
  }
  return lines;
}

std::string join_lines(const std::vector<std::string>& lines) {
  std::string out;
  for (const std::string& l : lines) out += l + "\n";
  return out;
}

std::size_t pick(Rng& rng, std::size_t n) { return n == 0 ? 0 : std::uniform_int_distribution<std::size_t>(0, n - 1)(rng); }

template <class T>
const T& pick_of(Rng& rng, const std::vector<T>& v) {
  return v[pick(rng, v.size())];
}

bool is_content(const std::string& line) {
  const std::size_t first = line.find_first_not_of(' ');
  return first != std::string::npos && line[first] != '#';
}

// Lines with content (not blank, not comments).
std::vector<std::size_t> content_lines(const std::vector<std::string>& lines) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < lines.size(); ++i)
    if (is_content(lines[i])) out.push_back(i);
  return out;
}

// Spans [begin, end) of the scalar values on a line: what follows "key: " up to a comma, a closing
// bracket or a comment, and list items.
std::vector<std::pair<std::size_t, std::size_t>> value_spans(const std::string& line) {
  std::vector<std::pair<std::size_t, std::size_t>> spans;
  // Outside quotes and before a comment only.
  std::vector<bool> quoted(line.size(), false);
  std::size_t end = line.size();
  char quote = 0;
  for (std::size_t i = 0; i < line.size(); ++i) {
    if (quote) {
      quoted[i] = true;
      if (line[i] == quote) quote = 0;
    } else if (line[i] == '"' || line[i] == '\'') {
      quote = line[i];
    } else if (line[i] == '#' && (i == 0 || line[i - 1] == ' ')) {
      end = i;
      break;
    }
  }
  for (std::size_t i = 0; i + 1 < end; ++i) {
    if (quoted[i]) continue;
    const bool after_colon = line[i] == ':' && line[i + 1] == ' ';
    const bool after_open = (line[i] == '[' || line[i] == ',') && i + 1 < line.size();
    if (!after_colon && !after_open) continue;
    std::size_t b = i + 1;
    while (b < end && line[b] == ' ') ++b;
    if (b >= end || line[b] == '{' || line[b] == '[') continue;
    std::size_t e = b;
    if (line[b] == '"') {
      e = line.find('"', b + 1);
      e = e == std::string::npos ? end : e + 1;
    } else {
      while (e < end && line[e] != ',' && line[e] != '}' && line[e] != ']') ++e;
    }
    while (e > b && line[e - 1] == ' ') --e;
    if (e > b) spans.emplace_back(b, e);
  }
  return spans;
}

const std::vector<std::string> kNumbers = {
    "0", "-0", "1", "-1", "0.5", "1e-308", "-1e-308", "4.9406564584124654e-324", "1e308", "-1e308", "1e400", "-1e400",
    "1.7976931348623157e308", "inf", "-inf", "nan", ".inf", "-.inf", ".nan", ".NaN", "2147483647", "-2147483648",
    "4294967296", "9223372036854775807", "-9223372036854775808", "18446744073709551615", "18446744073709551616",
    "9007199254740993", "0x7FFFFFFF", "0xFFFFFFFFFFFFFFFF", "0x10000000000000000", "0x", "0x-1", "1e-7", "1e-5",
    "1e-3", "1e3", "1e5", "1e7", "1e9", "1e12", "123456789012345678901234567890", "0.000000000000000000001", "+5",
    "1_000", "0o17", "0b101", "1,5", "5.", ".5", "-.5", "1e", "e5", "--1", "1..2", "0.0.0"};

const std::vector<std::string> kOtherValues = {
    "",        "~",         "null",      "true",       "false",     "yes",           "\"\"",         "''",
    "abc",     "\"1.5\"",   "'auto'",    "auto",       "[]",        "{}",            "[1, 2]",       "{a: 1}",
    "[[1]]",   "{kind: tf}", "!!str 1",  "!!binary aGVsbG8=", "!foo 1", "!!int 1.5", "!!float abc", "!!map {}",
    "!!seq []", "!<tag:yaml.org,2002:str> 1", "*undefined", "&a 1", "|\n  block", ">\n  folded", "\"\\u0000\"",
    "\"\\x00\"", "\"a\\nb\"", "\"\\uD800\"", "fopdt", "ipdt", "tf", "pi", "smith", "astrom", "proposed",
    "proposed-lag", "socketcan", "udp", "sync", "realtime", "little", "big", "\"127.0.0.1:0\"", "\"1.2.3.4:99999\"",
    "\"::1:20000\"", "\"256.0.0.1\"", "can0/x", "\"a b\""};

std::string deep_flow(char open, std::size_t n) {
  const char close = open == '[' ? ']' : '}';
  std::string s;
  if (open == '{') {
    for (std::size_t i = 0; i < n; ++i) s += "{a: ";
    s += "1";
    for (std::size_t i = 0; i < n; ++i) s += close;
  } else {
    s.assign(n, open);
    s.append(n, close);
  }
  return s;
}

std::string billion_laughs() {
  std::string s = "&l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]";
  std::string out = "[" + s;
  for (int i = 1; i <= 9; ++i) {
    out += ", &l" + std::to_string(i) + " [";
    for (int j = 0; j < 10; ++j) out += (j ? ", *l" : "*l") + std::to_string(i - 1);
    out += "]";
  }
  return out + "]";
}

// One mutation of `lines` (and maybe `overrides`); returns its description.
std::string mutate_once(Rng& rng, std::vector<std::string>& lines, std::vector<std::string>& overrides) {
  const std::vector<std::size_t> content = content_lines(lines);
  if (content.empty() || lines.empty()) {
    lines.push_back("a: 1");
    return "append a line to an empty text";
  }
  const std::size_t li = pick_of(rng, content);
  std::string& line = lines[li];
  const std::string where = " on line " + std::to_string(li + 1);
  const auto spans = value_spans(line);
  const std::size_t indent = line.find_first_not_of(' ');
  // Weights: numbers and types most often (they reach the ranges and the design), the structural and
  // byte-level oddities (mostly syntax errors) less often each.
  static const int kWeights[24] = {4, 4, 4, 3, 3, 2, 2, 1, 1, 1, 1, 2, 1, 2, 1, 1, 1, 1, 1, 1, 1, 2, 1, 1};
  int total = 0;
  for (int w : kWeights) total += w;
  int r = static_cast<int>(pick(rng, static_cast<std::size_t>(total)));
  int which = 0;
  while (r >= kWeights[which]) r -= kWeights[which++];
  switch (which) {
    case 0:
    case 1:
    case 2: {  // a number changed
      if (spans.empty()) break;
      const auto [b, e] = pick_of(rng, spans);
      const std::string v = pick_of(rng, kNumbers);
      line.replace(b, e - b, v);
      return "value -> " + v + where;
    }
    case 3:
    case 4: {  // a value's type changed
      if (spans.empty()) break;
      const auto [b, e] = pick_of(rng, spans);
      const std::string v = pick_of(rng, kOtherValues);
      line.replace(b, e - b, v);
      return "value -> '" + v + "'" + where;
    }
    case 5: {  // a key deleted (its line, or its whole block)
      std::size_t end = li + 1;
      if (pick(rng, 2) == 0)
        while (end < lines.size() && (!is_content(lines[end]) || lines[end].find_first_not_of(' ') > indent)) ++end;
      lines.erase(lines.begin() + static_cast<long>(li), lines.begin() + static_cast<long>(end));
      return "delete lines " + std::to_string(li + 1) + "-" + std::to_string(end);
    }
    case 6: {  // a line duplicated: a duplicate key (or list item)
      lines.insert(lines.begin() + static_cast<long>(li), line);
      return "duplicate line " + std::to_string(li + 1);
    }
    case 7: {  // a line moved elsewhere
      const std::string moved = line;
      lines.erase(lines.begin() + static_cast<long>(li));
      const std::size_t to = pick(rng, lines.size() + 1);
      lines.insert(lines.begin() + static_cast<long>(to), moved);
      return "move line " + std::to_string(li + 1) + " to " + std::to_string(to + 1);
    }
    case 8: {  // a line cut at a random byte
      const std::size_t at = pick(rng, line.size() + 1);
      line.resize(at);
      return "cut line " + std::to_string(li + 1) + " at byte " + std::to_string(at);
    }
    case 9: {  // the text cut at a random byte (after the other mutations are joined: marked here)
      const std::size_t keep = pick(rng, lines.size()) + 1;
      lines.resize(keep);
      lines.back().resize(pick(rng, lines.back().size() + 1));
      return "truncate the text in line " + std::to_string(keep);
    }
    case 10: {  // indentation broken
      const std::size_t k = pick(rng, 4);
      if (k == 0) line.insert(0, std::string(1 + pick(rng, 3), ' '));
      else if (k == 1 && indent != std::string::npos && indent > 0) line.erase(0, 1 + pick(rng, indent));
      else if (k == 2) line.insert(0, "\t");
      else line = std::string(pick(rng, 8), ' ') + line.substr(indent == std::string::npos ? 0 : indent);
      return "indentation" + where;
    }
    case 11: {  // anchors and aliases
      const std::size_t k = pick(rng, 6);
      const std::string key = std::string(indent == std::string::npos ? 0 : indent, ' ');
      if (k == 0 && !spans.empty()) {  // an anchor here, an alias at another value
        const auto [b, e] = spans.front();
        line.insert(b, "&anc ");
        std::string& other = lines[pick_of(rng, content)];
        const auto os = value_spans(other);
        if (!os.empty()) other.replace(os.front().first, os.front().second - os.front().first, "*anc");
        return "anchor and alias" + where;
      }
      if (k == 1 && !spans.empty()) {
        line.replace(spans.front().first, spans.front().second - spans.front().first, "*nowhere");
        return "undefined alias" + where;
      }
      if (k == 2 && !spans.empty()) {
        line.replace(spans.front().first, spans.front().second - spans.front().first, "&self [*self, *self]");
        return "self-referencing alias" + where;
      }
      if (k == 3) {
        lines.insert(lines.begin() + static_cast<long>(li), key + "laughs: " + billion_laughs());
        return "billion laughs before line " + std::to_string(li + 1);
      }
      if (k == 4 && !spans.empty()) {
        line.replace(spans.front().first, spans.front().second - spans.front().first, billion_laughs());
        return "billion laughs as a value" + where;
      }
      lines.insert(lines.begin(), "base: &base {kind: fopdt, lambda: 0.5, rate_hz: 500}");
      return "an anchored map at the top";
    }
    case 12: {  // merge keys
      const std::string key = std::string(indent == std::string::npos ? 0 : indent, ' ');
      const std::size_t k = pick(rng, 3);
      if (k == 0) lines.insert(lines.begin() + static_cast<long>(li), key + "<<: {lambda: 0.7, gain: 2}");
      else if (k == 1) lines.insert(lines.begin() + static_cast<long>(li), key + "<<: *nowhere");
      else {
        lines.insert(lines.begin(), "defaults: &defaults {rate_hz: 500, lambda: 0.6}");
        lines.insert(lines.begin() + static_cast<long>(li) + 1, key + "<<: *defaults");
      }
      return "merge key before line " + std::to_string(li + 1);
    }
    case 13: {  // tags
      if (spans.empty()) break;
      static const std::vector<std::string> tags = {"!!str ", "!!binary ", "!!int ", "!!float ", "!!bool ", "!!map ",
                                                    "!!seq ", "!foo ", "! ", "!<tag:yaml.org,2002:str> ", "!!null ",
                                                    "!!timestamp "};
      const std::string t = pick_of(rng, tags);
      line.insert(pick_of(rng, spans).first, t);
      return "tag " + t + where;
    }
    case 14: {  // flow vs block: a flow collection broken or a block map made flow
      const std::size_t brace = line.find_first_of("{[");
      if (brace != std::string::npos && pick(rng, 2) == 0) {
        const std::size_t close = line.find_last_of("}]");
        if (close != std::string::npos) line.erase(close, 1);
        else line.insert(brace, "[");
        return "unbalanced flow collection" + where;
      }
      const std::size_t colon = line.find(':');
      if (colon != std::string::npos) line.insert(colon + 1, " {");
      return "open a flow map" + where;
    }
    case 15: {  // nesting 10,000 levels deep
      const std::string key = std::string(indent == std::string::npos ? 0 : indent, ' ');
      const std::size_t k = pick(rng, 4);
      std::string deep;
      if (k == 0) deep = deep_flow('[', 10000);
      else if (k == 1) deep = deep_flow('{', 10000);
      else if (k == 2) {
        for (int i = 0; i < 10000; ++i) deep += "- ";
        deep += "1";
        lines.insert(lines.begin() + static_cast<long>(li), key + "deep:");
        lines.insert(lines.begin() + static_cast<long>(li) + 1, key + "  " + deep);
        return "block sequence 10000 deep before line " + std::to_string(li + 1);
      } else {
        std::vector<std::string> block;
        for (int i = 0; i < 300; ++i) block.push_back(std::string(static_cast<std::size_t>(i), ' ') + "k" + std::to_string(i) + ":");
        lines.insert(lines.begin() + static_cast<long>(li), block.begin(), block.end());
        return "block map 300 deep before line " + std::to_string(li + 1);
      }
      if (!spans.empty()) line.replace(spans.front().first, spans.front().second - spans.front().first, deep);
      else lines.insert(lines.begin() + static_cast<long>(li), key + "deep: " + deep);
      return "flow nesting 10000 deep" + where;
    }
    case 16: {  // long scalars and keys
      const std::size_t n = std::size_t{1} << (10 + pick(rng, 8));  // 1 KiB .. 128 KiB
      const std::string big(n, static_cast<char>('a' + pick(rng, 26)));
      if (!spans.empty() && pick(rng, 2) == 0) {
        line.replace(spans.front().first, spans.front().second - spans.front().first, big);
        return "a value of " + std::to_string(n) + " bytes" + where;
      }
      lines.insert(lines.begin() + static_cast<long>(li), std::string(indent == std::string::npos ? 0 : indent, ' ') + big + ": 1");
      return "a key of " + std::to_string(n) + " bytes before line " + std::to_string(li + 1);
    }
    case 17:
    case 18: {  // NUL, invalid UTF-8, control bytes, BOM
      static const std::vector<std::string> bytes = {
          std::string(1, '\0'), "\xff", "\xfe\xff", "\xc0\xaf", "\xed\xa0\x80", "\xf4\x90\x80\x80", "\xe2\x82",
          "\x80", "\xef\xbb\xbf", "\x01", "\x1b[31m", "\x7f", "\r", "\x0c", "\x0b", "\t", "\xc3\xa9", "\xe2\x80\xa8"};
      const std::string b = pick_of(rng, bytes);
      const std::size_t at = pick(rng, line.size() + 1);
      line.insert(at, b);
      std::string shown;
      for (unsigned char c : b) shown += "\\x" + std::string(1, "0123456789ABCDEF"[c >> 4]) + "0123456789ABCDEF"[c & 15];
      return "bytes " + shown + " at byte " + std::to_string(at) + where;
    }
    case 19: {  // line ends and document markers, directives
      static const std::vector<std::string> inserts = {"---", "...", "--- !!map", "%YAML 1.1", "%YAML 2.0", "%TAG ! tag:x,2000:",
                                                      "--- |", "? complex key", ": value", "- item", "#"};
      const std::size_t k = pick(rng, 3);
      if (k == 0) {
        for (std::string& l : lines) l += "\r";
        return "CRLF line ends";
      }
      const std::string ins = pick_of(rng, inserts);
      lines.insert(lines.begin() + static_cast<long>(k == 1 ? 0 : li), ins);
      return "insert '" + ins + "' at line " + std::to_string((k == 1 ? 0 : li) + 1);
    }
    case 20: {  // a key renamed (a typo, a case change, an empty or odd key)
      const std::size_t colon = line.find(':');
      if (colon == std::string::npos || indent == std::string::npos || colon <= indent) break;
      static const std::vector<std::string> keys = {"", "\"\"", "~", "1", "[a]", "{b: 1}", "Kind", "kind ", "ki nd", "<<", "?"};
      const std::size_t k = pick(rng, 2);
      if (k == 0) line.replace(indent, colon - indent, pick_of(rng, keys));
      else line.insert(indent + pick(rng, colon - indent + 1), "x");
      return "key renamed" + where;
    }
    case 21:
    case 22: {  // a --set override with an odd path or value
      static const std::vector<std::string> paths = {
          "controller", "controller.lambda", "controller.q.a.b", "controller..lambda", ".x", "x.", "", "a.b.c.d.e.f",
          "disturbance.harmonics.99.amplitude", "disturbance.harmonics.-1.amplitude", "disturbance.harmonics.x",
          "plant.num.0", "model.den.18446744073709551616", "loop.rate_hz", "sample_rate_hz", "bus.udp.local",
          "frames.valve.spool.scale", "realtime.cpus.0", "controller.retuner.window_s", "description"};
      const std::string p = pick_of(rng, paths);
      const std::string v = pick(rng, 2) == 0 ? pick_of(rng, kNumbers) : pick_of(rng, kOtherValues);
      const std::size_t k = pick(rng, 6);
      overrides.push_back(k == 0 ? p : k == 1 ? p + "=" + deep_flow('[', 5000) : p + "=" + v);
      return "--set " + overrides.back().substr(0, 60);
    }
    default: {  // a whole block replaced by a scalar or a scalar by a block
      if (pick(rng, 2) == 0 && !spans.empty()) {
        line.replace(spans.front().first, spans.front().second - spans.front().first, "");
        lines.insert(lines.begin() + static_cast<long>(li) + 1,
                     std::string((indent == std::string::npos ? 0 : indent) + 2, ' ') + "inner: 1");
        return "scalar made a map" + where;
      }
      const std::size_t colon = line.find(':');
      if (colon == std::string::npos) break;
      line = line.substr(0, colon + 1) + " 7";
      return "value made a scalar 7" + where;
    }
  }
  // The chosen mutation did not apply to this line: delete it instead.
  lines.erase(lines.begin() + static_cast<long>(li));
  return "delete line " + std::to_string(li + 1);
}

}  // namespace

Mutant mutate(const std::string& text, std::uint64_t seed, std::uint64_t index) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(index), static_cast<std::uint32_t>(index >> 32)};
  Rng rng(seq);
  Mutant m;
  std::vector<std::string> lines = split_lines(text);
  const std::size_t n = 1 + pick(rng, 3);
  for (std::size_t i = 0; i < n; ++i) {
    if (i) m.description += "; ";
    m.description += mutate_once(rng, lines, m.overrides);
  }
  m.text = join_lines(lines);
  // Now and then the whole text is cut at a random byte (a file written half).
  if (pick(rng, 10) == 0) {
    const std::size_t at = pick(rng, m.text.size() + 1);
    m.text.resize(at);
    m.description += "; truncate the text at byte " + std::to_string(at);
  }
  return m;
}

}  // namespace pdr::test
