#pragma once

// One fuzz iteration over the warehouse layout generator's parameters
// (simulator/world/layout_generator.h), shared by the libFuzzer target
// (tests/fuzz/world_generator_fuzz.cpp) and the deterministic replay (tests/fuzz_replay). The
// bytes become generator options, in and out of their bands; options that do not validate are
// refused with a message, any other seed gives a layout that passes every check
// (validateGeneratedLayout) or a clear error. Aborts (DELTAMAP_CHECK) on a broken invariant.

#include <cstddef>
#include <cstdint>

#include "core/common/check.h"
#include "simulator/world/layout_generator.h"

namespace deltamap::sim {

// Returns true when a layout was generated (and checked).
inline bool fuzzLayoutGenerator(const std::uint8_t* data, std::size_t size) {
  std::size_t at = 0;
  auto byte = [&]() -> int { return at < size ? data[at++] : 0; };
  LayoutGeneratorOptions o;
  o.seed = 0;
  for (int k = 0; k < 8; ++k) o.seed = (o.seed << 8) | static_cast<std::uint64_t>(byte());
  const int w = byte(), h = byte();
  o.width_m = w == 0 ? 0.0 : 14.0 + 0.3 * w;  // 14.3-90.5 m: some out of band
  o.height_m = h == 0 ? 0.0 : 12.0 + 0.3 * h;
  o.rack_depth_min = byte() % 4;  // 0 is out of band
  o.rack_depth_max = byte() % 5;
  o.gap_min_m = byte() / 600.0;
  o.gap_max_m = o.gap_min_m + byte() / 600.0;
  o.aisle_min_m = 2.3 + byte() / 50.0;
  o.aisle_max_m = o.aisle_min_m + byte() / 60.0;
  const int staging = byte();
  o.staging_fraction = staging == 255 ? -1.0 : staging / 350.0;
  const int pillars = byte();
  o.pillar_spacing_m = pillars < 30 ? -1.0 : pillars < 60 ? 0.0 : pillars / 8.0;
  o.partition_probability = byte() / 250.0;
  o.back_to_back_probability = byte() / 250.0;
  o.staging_block_probability = byte() / 250.0;
  o.fill_min = byte() / 255.0;
  o.fill_max = o.fill_min + byte() / 255.0;
  const bool valid_options = o.validate().isOk();
  const core::Result<Layout> layout = generateLayout(o);
  if (!valid_options) {
    DELTAMAP_CHECK(!layout.isOk());
  }
  if (!layout) {
    DELTAMAP_CHECK(!layout.status().message().empty());
    return false;
  }
  DELTAMAP_CHECK(layout->generated && layout->has_forklift_dock);
  DELTAMAP_CHECK(layout->validate().isOk());
  DELTAMAP_CHECK(validateGeneratedLayout(*layout).isOk());
  DELTAMAP_CHECK(!layout->expandSlots().empty());
  return true;
}

}  // namespace deltamap::sim
