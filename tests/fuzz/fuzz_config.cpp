// libFuzzer harness: pdr's YAML loaders on any text — the daemon's config (PDR_FUZZ_LOADER 0),
// pdr-plant's (1), and pdr-sim's scenarios (2). A loader returns a validated config or throws
// ConfigError naming what was wrong; anything else escaping it (a YAML::Exception, a
// std::out_of_range, a crash, a hang) is a finding. The shipped configs are the seed corpus.
#include <cstddef>
#include <cstdint>
#include <string>

#include "config/config_error.hpp"
#include "config/daemon_config.hpp"
#include "config/plant_config.hpp"
#include "config/scenario_loader.hpp"

#ifndef PDR_FUZZ_LOADER
#error "PDR_FUZZ_LOADER: 0 daemon, 1 plant, 2 scenario"
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
#if PDR_FUZZ_LOADER == 0
    (void)pdr::config::parse_daemon_config(text, "fuzz.yaml");
#elif PDR_FUZZ_LOADER == 1
    (void)pdr::config::parse_plant_config(text, "fuzz.yaml");
#else
    (void)pdr::config::parse_scenario(text, "fuzz.yaml");
#endif
  } catch (const pdr::config::ConfigError&) {
  }
  return 0;
}
