#include "daemon/config/hal_config.h"

namespace deltamap::daemon {

core::Status readHalConfig(const YAML::Node& node, const std::string& source,
                           hal::HalConfig* config) {
  std::vector<std::string> errors;
  OptionReader r(node, "hal", &errors);
  visitHalConfig(r, config, &errors);
  r.finish();
  if (auto s = errorsToStatus(source, errors); !s.isOk()) return s;
  if (auto s = config->validate(); !s.isOk()) {
    return core::invalidArgument(source + ": hal: " + s.message());
  }
  return core::Status::ok();
}

}  // namespace deltamap::daemon
