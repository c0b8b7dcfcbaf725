#pragma once
// Internal to db/: the forward migrations. Migration i (0-based) takes user_version i to i + 1.
// Never edit a released migration; append a new one instead, so every existing file upgrades.
#include <string>
#include <vector>

namespace regocal::detail {

const std::vector<std::string>& schema_migrations();

}  // namespace regocal::detail
