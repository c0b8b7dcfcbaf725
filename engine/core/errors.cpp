#include "engine/core/errors.hpp"

namespace regocal {

ConfigError::ConfigError(std::string field, const std::string& message)
    : std::runtime_error(field.empty() ? message : "field '" + field + "': " + message),
      field_(std::move(field)) {}

}  // namespace regocal
