#include "daemon/config/delta_mapper_config.h"

namespace deltamap::daemon {

core::Status readDeltaMapperOptions(const YAML::Node& node, const std::string& source,
                                    core::DeltaMapperOptions* options) {
  std::vector<std::string> errors;
  OptionReader reader(node, "", &errors);
  visitDeltaMapperOptions(reader, options);
  reader.finish();
  if (auto s = errorsToStatus(source, errors); !s.isOk()) return s;
  if (auto s = options->validate(); !s.isOk()) {
    return core::invalidArgument(source + ": " + s.message());
  }
  return core::Status::ok();
}

std::string printDeltaMapperOptions(const core::DeltaMapperOptions& options) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  OptionPrinter printer(&out);
  core::DeltaMapperOptions copy = options;
  visitDeltaMapperOptions(printer, &copy);
  out << YAML::EndMap;
  return out.c_str();
}

}  // namespace deltamap::daemon
