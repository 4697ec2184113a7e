#pragma once
/// @file
/// Test support for the bad-config tests: the shipped config files, the numeric keys in them, and
/// one call that does what a program does with a config — load it with `--set` overrides through the
/// in-process loader, then build what `--check` (and a start) builds from it:
///   daemon:   parse_daemon_config() + check_daemon_setup() (control loop, Controller, telemetry
///             rings, retuner), as `pdrd --check`;
///   plant:    parse_plant_config() + a PlantEmulator on a FakeBus, as `pdr-plant --check`;
///   scenario: parse_scenario() + sim::simulate(setup_only) for every controller kind, as
///             `pdr-sim --check --controller all` (the certificate for the configured kind, as a
///             plain run); the configured kind's refusal is the scenario's refusal,
///             config::design_refused(), as pdr-sim prints it.

#include <optional>
#include <string>
#include <vector>

namespace pdr::test {

enum class ConfigKind { Daemon, Plant, Scenario };

/// "daemon", "plant", "scenario".
const char* to_string(ConfigKind kind);

/// One shipped file.
struct ShippedConfig {
  std::string path;  ///< relative to the source tree, e.g. "config/pdrd.yaml"
  ConfigKind kind;
  std::string text;  ///< its contents
};

/// config/pdrd.yaml, config/examples/*.yaml, config/plant/*.yaml, config/scenarios/*.yaml, sorted.
/// @throws std::runtime_error if one cannot be read or is empty.
std::vector<ShippedConfig> shipped_configs();

/// Dotted key paths of every scalar in the YAML text that reads as a number (decimal, or 0x hex),
/// list elements by index ("disturbance.harmonics.0.amplitude"), in document order.
std::vector<std::string> numeric_keys(const std::string& yaml_text);

/// What happened to one config.
struct Outcome {
  bool accepted = false;  ///< loaded and everything was built
  std::string message;    ///< the refusal as the program prints it (ConfigError::what()), when refused
  std::string key;        ///< the key the refusal names (ConfigError::key()), when refused
  std::string where;      ///< where it says the value came from (ConfigError::where()), when refused
  std::string failure;    ///< set when the outcome is not a clear refusal (a bug): what went wrong
};

/// Loads `text` as a `kind` config named `source` with `overrides` and builds what the program builds.
/// A ConfigError (from the loader or a design refusal) is a refusal. A refusal of the design whose
/// reason is a failure of a routine or a block's consistency check (an inconclusive count, an
/// overflow, a buffer too large, "analysis: need ...") rather than a decision about the design ("not
/// internally stable", too short a dead time) is a failure: a key's range should have refused it
/// first. Another kind than the configured one (pdr-sim --controller all) may be refused by its own
/// consistency checks — a row of the table — but not by a numerical failure. A PlantEmulator that
/// refuses a validated config is a failure. Other exceptions propagate.
Outcome load_and_build(ConfigKind kind, const std::string& text, const std::string& source,
                       const std::vector<std::string>& overrides);

/// True if a design refusal's reason is a numerical failure deep in a design routine.
bool numerical_failure(const std::string& reason);
/// True if it is that, or a consistency check of a block or of the analysis (which the config's
/// ranges should have made first, naming the key).
bool internal_refusal(const std::string& reason);

}  // namespace pdr::test
