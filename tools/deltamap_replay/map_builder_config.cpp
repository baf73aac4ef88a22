#include "tools/deltamap_replay/map_builder_config.h"

#include <vector>

namespace deltamap::tools {

core::Status readPoseGraphMapBuilderOptions(const YAML::Node& node, const std::string& source,
                                            core::PoseGraphMapBuilderOptions* options) {
  std::vector<std::string> errors;
  daemon::OptionReader reader(node, "map_builder", &errors);
  visitPoseGraphMapBuilderOptions(reader, options);
  reader.finish();
  if (!errors.empty()) return daemon::errorsToStatus(source, errors);
  if (core::Status s = options->validate(); !s) {
    return core::invalidArgument(source + ": " + s.message());
  }
  return core::Status::ok();
}

std::string printPoseGraphMapBuilderOptions(const core::PoseGraphMapBuilderOptions& options) {
  core::PoseGraphMapBuilderOptions copy = options;
  YAML::Emitter out;
  out << YAML::BeginMap << YAML::Key << "map_builder" << YAML::Value << YAML::BeginMap;
  daemon::OptionPrinter printer(&out);
  visitPoseGraphMapBuilderOptions(printer, &copy);
  out << YAML::EndMap << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace deltamap::tools
