#pragma once

// One fuzz iteration over the simulator's warehouse layout parser (simulator/world/layout.h),
// shared by the libFuzzer target (tests/fuzz/world_layout_fuzz.cpp) and the deterministic
// replay (tests/fuzz_replay). Text that yaml-cpp cannot parse is a rejection; any parsed
// document (the layout mapping itself, or under a `layout:` key) is refused with a message
// (never an exception) or gives a layout that validates and expands to its slots.
// Aborts (DELTAMAP_CHECK) on any broken invariant.

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "core/common/check.h"
#include "simulator/world/layout.h"

namespace deltamap::sim {

inline void fuzzLayout(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception&) {
    return;  // malformed YAML: loadLayoutFile reports yaml-cpp's message
  }
  const YAML::Node node = root.IsMap() && root["layout"] ? root["layout"] : root;
  const core::Result<Layout> layout = parseLayout(node, "fuzz");
  if (!layout) {
    DELTAMAP_CHECK(!layout.status().message().empty());
    return;
  }
  DELTAMAP_CHECK(layout->validate().isOk());
  const std::vector<SlotSpec> slots = layout->expandSlots();
  DELTAMAP_CHECK(slots.size() >= layout->extra_slots.size());
  for (const SlotSpec& s : slots) {
    DELTAMAP_CHECK(std::isfinite(s.area.x_m) && std::isfinite(s.area.y_m));
    DELTAMAP_CHECK(s.area.w_m > 0.0 && s.area.h_m > 0.0);
  }
}

}  // namespace deltamap::sim
