#include "daemon/exchange/exchange_config.h"

#include <vector>

namespace deltamap::daemon {

core::Status readMapExchangeOptions(const YAML::Node& node, const std::string& source,
                                    MapExchangeOptions* options) {
  std::vector<std::string> errors;
  OptionReader reader(node, "exchange", &errors);
  visitMapExchangeOptions(reader, options);
  reader.finish();
  if (auto s = errorsToStatus(source, errors); !s.isOk()) return s;
  if (auto s = options->validate(); !s.isOk()) {
    return core::invalidArgument(source + ": " + s.message());
  }
  return core::Status::ok();
}

std::string printMapExchangeOptions(const MapExchangeOptions& options) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  OptionPrinter printer(&out);
  MapExchangeOptions copy = options;
  visitMapExchangeOptions(printer, &copy);
  out << YAML::EndMap;
  return out.c_str();
}

}  // namespace deltamap::daemon
