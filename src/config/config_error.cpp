#include "config/config_error.hpp"

#include <cstdio>
#include <string_view>
#include <utility>

namespace pdr::config {

namespace {

// Length of the valid UTF-8 sequence at s[i], 0 if the bytes there are not one.
std::size_t utf8_length(std::string_view s, std::size_t i) {
  const auto b = static_cast<unsigned char>(s[i]);
  std::size_t n = 0;
  if (b >= 0xC2 && b <= 0xDF) n = 2;
  else if (b >= 0xE0 && b <= 0xEF) n = 3;
  else if (b >= 0xF0 && b <= 0xF4) n = 4;
  else return 0;
  if (i + n > s.size()) return 0;
  for (std::size_t k = 1; k < n; ++k)
    if ((static_cast<unsigned char>(s[i + k]) & 0xC0) != 0x80) return 0;
  const auto b1 = static_cast<unsigned char>(s[i + 1]);
  if ((b == 0xE0 && b1 < 0xA0) || (b == 0xED && b1 > 0x9F) || (b == 0xF0 && b1 < 0x90) || (b == 0xF4 && b1 > 0x8F))
    return 0;  // overlong, a surrogate, or beyond U+10FFFF
  return n;
}

// The text on one line and printable whatever a config file held: control bytes (NUL, line breaks)
// and bytes that are not UTF-8 become \n, \t, \xNN; at most `max_bytes` of the input are shown.
std::string printable(std::string_view s, std::size_t max_bytes) {
  std::string out;
  const bool cut = s.size() > max_bytes;
  if (cut) s = s.substr(0, max_bytes);
  for (std::size_t i = 0; i < s.size();) {
    const auto b = static_cast<unsigned char>(s[i]);
    if (b >= 0x20 && b < 0x7F) {
      out += s[i++];
    } else if (const std::size_t n = b >= 0x80 ? utf8_length(s, i) : 0; n > 0) {
      out.append(s.substr(i, n));
      i += n;
    } else {
      char esc[8];
      if (b == '\n') std::snprintf(esc, sizeof esc, "\\n");
      else if (b == '\t') std::snprintf(esc, sizeof esc, "\\t");
      else if (b == '\r') std::snprintf(esc, sizeof esc, "\\r");
      else std::snprintf(esc, sizeof esc, "\\x%02X", static_cast<unsigned>(b));
      out += esc;
      ++i;
    }
  }
  if (cut) out += "...";
  return out;
}

std::string message(const std::string& where, const std::string& key, const std::string& value,
                    const std::string& problem, const std::string& allowed) {
  // A value or a key from a mutated file can be a megabyte long; a --set text too.
  return printable(where, 400) + ": " + printable(key, 200) + (value.empty() ? std::string() : " = " + printable(value, 80)) +
         ": " + printable(problem, 2000) + (allowed.empty() ? std::string() : "; allowed: " + printable(allowed, 2000));
}

}  // namespace

ConfigError::ConfigError(std::string where, std::string key, std::string value, std::string problem,
                         std::string allowed)
    : std::runtime_error(message(where, key, value, problem, allowed)),
      where_(std::move(where)),
      key_(std::move(key)),
      value_(std::move(value)),
      allowed_(std::move(allowed)) {}

ConfigError design_refused(const std::string& origin, const std::string& key, const std::string& kind,
                           const std::string& reason) {
  const bool retuner = key == "controller.retuner";
  return ConfigError(origin, key, kind, (retuner ? "retuner refused: " : "design refused: ") + reason,
                     retuner ? "retuner settings the analysis accepts with this design and sample rate"
                             : "a design that passes the Controller's checks (internal stability of every loop, "
                               "buffer sizes)");
}

}  // namespace pdr::config
