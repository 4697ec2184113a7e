#include "config/config_error.hpp"

#include <utility>

namespace pdr::config {

ConfigError::ConfigError(std::string where, std::string key, std::string value, std::string problem,
                         std::string allowed)
    : std::runtime_error(where + ": " + key + (value.empty() ? std::string() : " = " + value) + ": " + problem +
                         (allowed.empty() ? std::string() : "; allowed: " + allowed)),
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
