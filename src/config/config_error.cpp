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

}  // namespace pdr::config
