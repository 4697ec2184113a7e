#pragma once
/// @file
/// Test support: a shipped scenario of config/scenarios/ by name, with --set style overrides.

#include <filesystem>
#include <string>
#include <vector>

#include "config/scenario_loader.hpp"

namespace pdr::test {

/// config/scenarios/<name>.yaml loaded with `overrides` (PDR_SOURCE_DIR is the source tree).
inline pdr::config::Scenario scenario(const std::string& name, const std::vector<std::string>& overrides = {}) {
  return pdr::config::load_scenario(
      (std::filesystem::path(PDR_SOURCE_DIR) / "config" / "scenarios" / (name + ".yaml")).string(), overrides);
}

}  // namespace pdr::test
