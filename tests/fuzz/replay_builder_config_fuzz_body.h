#pragma once

// One fuzz iteration over the map builder's option reader (tools/deltamap_replay, a
// "map_builder:" section), shared by the libFuzzer target
// (tests/fuzz/replay_builder_config_fuzz.cpp) and the deterministic replay (tests/fuzz_replay).
// Text that yaml-cpp cannot parse is a rejection; any parsed document is either refused with a
// message (never an exception) or gives options that validate and print as YAML which reads
// back to the same options. Aborts (DELTAMAP_CHECK) on any broken invariant.

#include <yaml-cpp/yaml.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "core/common/check.h"
#include "tools/deltamap_replay/map_builder_config.h"

namespace deltamap::tools {

inline void fuzzBuilderOptions(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  YAML::Node node;
  try {
    node = YAML::Load(text);
  } catch (const YAML::Exception&) {
    return;  // malformed YAML: the tool reports yaml-cpp's message
  }
  core::PoseGraphMapBuilderOptions options;
  core::Status status;
  try {
    status =
        readPoseGraphMapBuilderOptions(node.IsMap() ? node["map_builder"] : node, "fuzz", &options);
  } catch (const YAML::Exception&) {
    DELTAMAP_CHECK(false);  // the reader must turn every YAML problem into a Status
  }
  if (!status.isOk()) {
    DELTAMAP_CHECK(status.message().rfind("fuzz", 0) == 0);
    return;
  }
  DELTAMAP_CHECK(options.validate().isOk());
  const std::string printed = printPoseGraphMapBuilderOptions(options);
  core::PoseGraphMapBuilderOptions again;
  DELTAMAP_CHECK(
      readPoseGraphMapBuilderOptions(YAML::Load(printed)["map_builder"], "fuzz", &again).isOk());
  DELTAMAP_CHECK(printPoseGraphMapBuilderOptions(again) == printed);
}

}  // namespace deltamap::tools
