#pragma once

#include <cstdint>
#include <string>

#include "core/types/status.h"
#include "simulator/world/forklift_planner.h"
#include "simulator/world/layout.h"

namespace YAML {
class Node;
}

namespace deltamap::sim {

// Parameters of the warehouse layout generator. A value left at its "draw" default is drawn
// from the seed within the stated band, so a seed alone gives a layout of the family.
struct LayoutGeneratorOptions {
  std::uint64_t seed = 1;
  std::string name;       // default "gen-<seed>"
  double width_m = 0.0;   // 0: drawn in [30, 46] m
  double height_m = 0.0;  // 0: drawn in [24, 36] m
  double resolution_m = 0.05;
  int rack_depth_min = 1;  // pallets per lane of a rack row (1-3)
  int rack_depth_max = 3;
  double gap_min_m = 0.0;  // between neighbouring pallets of a row
  double gap_max_m = 0.2;
  double aisle_min_m = 2.5;  // between rows, and the cross aisles
  double aisle_max_m = 5.0;
  double staging_fraction = -1.0;  // share of the length left open for staging (-1: [0.2, 0.4])
  double pillar_spacing_m = -1.0;  // building columns in the staging area (-1: [6, 10] m; 0: none)
  double partition_probability = 0.5;      // a wall with doorways between storage and staging
  double back_to_back_probability = 0.5;   // two rows back to back (lanes from both aisles)
  double staging_block_probability = 0.7;  // a floor-stacked block in the staging area
  double fill_min = 0.6;                   // initial fill drawn in [fill_min, fill_max]
  double fill_max = 0.85;
  core::Status validate() const;
};

// Generates a closed building of rack rows (1-3 pallets deep, rows alone against a wall or back
// to back, pallets of mixed standard sizes 0-0.2 m apart) separated by aisles of 2.5-5 m, cross
// aisles, an open staging area with pillars and maybe a floor-stacked block, maybe a partition
// wall with doorways; with start poses for robots in the staging area and a fork-lift dock.
// Every layout it returns has passed validateGeneratedLayout (it redraws until one does, from
// the seed). Deterministic from the options.
core::Result<Layout> generateLayout(const LayoutGeneratorOptions& options);

// The checks every generated layout passes: the building is closed (nothing free reaches the
// grid's edge), every robot start pose is free for a robot of robot_radius_m and all of them
// lie in one connected free space, and every slot the fork-lift may change is reachable from
// the dock through its lane.
core::Status validateGeneratedLayout(const Layout& layout, double robot_radius_m = 0.25,
                                     const ForkliftGeometry& forklift = ForkliftGeometry{});

// Reads generator options from a `generate:` mapping (unknown keys are errors).
core::Result<LayoutGeneratorOptions> parseGeneratorOptions(const YAML::Node& node);

}  // namespace deltamap::sim
