#pragma once
/// @file
/// ConfigError: what every config loader of pdr throws (scenarios, pdrd, pdr-plant). Non-RT.

#include <stdexcept>
#include <string>

namespace pdr::config {

/// A configuration error: what(), plus its parts for tests and tools. what() is one printable line
/// whatever the input held (control bytes and invalid UTF-8 escaped as \n, \xNN; long parts cut).
class ConfigError : public std::runtime_error {
 public:
  /// @param where  "file:line" or "--set key=value"
  /// @param key    key path, e.g. "controller.lambda"
  /// @param value  the offending value as written ("" when missing)
  /// @param problem what is wrong
  /// @param allowed the allowed range or values
  ConfigError(std::string where, std::string key, std::string value, std::string problem, std::string allowed);

  /// "file:line", "--set key=value", or "file:line, after --set key=value".
  const std::string& where() const noexcept { return where_; }
  /// Dotted key path ("controller.q.a", list items by index: "disturbance.harmonics.0.amplitude").
  const std::string& key() const noexcept { return key_; }
  /// The offending value as written ("" when the key is missing).
  const std::string& value() const noexcept { return value_; }
  /// The allowed range or values.
  const std::string& allowed() const noexcept { return allowed_; }

 private:
  std::string where_, key_, value_, allowed_;
};

/// The ConfigError for a design refused as a whole (by the Controller, or by the retuner's analysis)
/// although each key passed its own range, e.g. "not internally stable" for a phi too large for beta.
/// @param origin where the design came from: the controller section's file:line and every --set
///               applied (Scenario::design_origin, DaemonConfig::design_origin)
/// @param key    "controller" or "controller.retuner"
/// @param kind   the controller kind ("proposed")
/// @param reason the refusal (std::invalid_argument::what())
ConfigError design_refused(const std::string& origin, const std::string& key, const std::string& kind,
                           const std::string& reason);

}  // namespace pdr::config
