#pragma once

// One fuzz iteration over deltamapd's configuration reader (daemon/config/daemon_config.h:
// YAML → DaemonConfig, every section), shared by the libFuzzer target
// (tests/fuzz/app_config_fuzz.cpp) and the deterministic replay (tests/fuzz_replay). Text that
// yaml-cpp cannot parse is a rejection; a parsed document is either refused with a one-line
// message naming the source (never an exception) or gives a valid configuration whose printed
// YAML reads back and prints to the same text. Aborts (DELTAMAP_CHECK) on a broken invariant.

#include <yaml-cpp/yaml.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "core/common/check.h"
#include "daemon/config/daemon_config.h"

namespace deltamap::daemon {

inline void fuzzDaemonConfig(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  YAML::Node node;
  try {
    node = YAML::Load(text);
  } catch (const YAML::Exception&) {
    return;
  }
  DaemonConfig config;
  const core::Status status = readDaemonConfig(node, "fuzz", "", &config);
  if (!status.isOk()) {
    DELTAMAP_CHECK(status.message().rfind("fuzz", 0) == 0);
    DELTAMAP_CHECK(status.message().find('\n') == std::string::npos);
    return;
  }
  DELTAMAP_CHECK(config.validate().isOk());
  const std::string printed = printDaemonConfig(config);
  DaemonConfig again;
  DELTAMAP_CHECK(readDaemonConfig(YAML::Load(printed), "fuzz", "", &again).isOk());
  DELTAMAP_CHECK(printDaemonConfig(again) == printed);
}

}  // namespace deltamap::daemon
