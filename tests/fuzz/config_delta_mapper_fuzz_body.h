#pragma once

// One fuzz iteration over the mapping-pipeline option reader (daemon/config), shared by the
// libFuzzer target (tests/fuzz/config_delta_mapper_fuzz.cpp) and the deterministic replay
// (tests/fuzz_replay). Text that yaml-cpp cannot parse is a rejection; any parsed document is
// either refused with a message (never an exception) or gives options that print as YAML which
// reads back to the same options. Aborts (DELTAMAP_CHECK) on any broken invariant.

#include <yaml-cpp/yaml.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "core/common/check.h"
#include "daemon/config/delta_mapper_config.h"

namespace deltamap::daemon {

inline void fuzzDeltaMapperOptions(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  YAML::Node node;
  try {
    node = YAML::Load(text);
  } catch (const YAML::Exception&) {
    return;  // malformed YAML: the daemon reports yaml-cpp's message
  }
  core::DeltaMapperOptions options;
  const core::Status status = readDeltaMapperOptions(node, "fuzz", &options);
  if (!status.isOk()) {
    DELTAMAP_CHECK(status.message().rfind("fuzz", 0) == 0);
    return;
  }
  DELTAMAP_CHECK(options.validate().isOk());
  const std::string printed = printDeltaMapperOptions(options);
  core::DeltaMapperOptions again;
  DELTAMAP_CHECK(readDeltaMapperOptions(YAML::Load(printed), "fuzz", &again).isOk());
  DELTAMAP_CHECK(printDeltaMapperOptions(again) == printed);
}

}  // namespace deltamap::daemon
