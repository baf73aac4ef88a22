#pragma once

#include <string>
#include <vector>

#include "core/types/pose2.h"
#include "core/types/status.h"

namespace YAML {
class Node;
}

namespace deltamap::sim {

// An axis-aligned rectangle in world metres (x, y = lower-left corner).
struct RectM {
  double x_m = 0.0;
  double y_m = 0.0;
  double w_m = 0.0;
  double h_m = 0.0;
  bool contains(double px, double py) const {
    return px >= x_m && px < x_m + w_m && py >= y_m && py < y_m + h_m;
  }
};

// A straight wall of given thickness between two points (metres).
struct WallSegment {
  double x0_m = 0.0, y0_m = 0.0, x1_m = 0.0, y1_m = 0.0;
  double thickness_m = 0.2;
};

// Which slots of a storage block the forklift may change.
enum class SlotAccess { kAll, kPerimeter };

// A storage block (paper Fig. 4, green areas) divided into a grid of container slots.
struct StorageBlock {
  RectM area;
  double slot_w_m = 1.0;  // container footprint
  double slot_h_m = 1.0;
  double gap_m = 0.0;  // free space between neighbouring slots
  SlotAccess access = SlotAccess::kPerimeter;
};

// One container slot: its footprint and whether the forklift may change it.
struct SlotSpec {
  RectM area;
  bool forklift_access = true;
};

// Static description of a warehouse world, parsed from YAML (or the default of paper Fig. 4).
struct Layout {
  std::string name = "unnamed";
  double width_m = 35.0;  // ignored when static_map_yaml is set (the map decides)
  double height_m = 35.0;
  double resolution_m = 0.05;
  double outer_wall_thickness_m = 0.0;  // 0: no outer walls
  std::vector<WallSegment> walls;
  std::vector<RectM> solid_rects;  // fixed obstacles (filled rectangles)
  std::vector<StorageBlock> blocks;
  std::vector<SlotSpec> extra_slots;  // slots given one by one (e.g. over a ROS map)
  double initial_fill = 1.0;          // fraction of slots holding a container at t = 0
  std::string static_map_yaml;        // optional ROS map (YAML + PGM) as the static part
  // Where the fork-lift body parks and takes or leaves loads (its footprint centre); a layout
  // that names one gets the fork-lift body by default (ForkliftMode::kAuto).
  bool has_forklift_dock = false;
  core::Pose2 forklift_dock;
  // Start poses a scenario's robots may take (`start: auto`), in order.
  std::vector<core::Pose2> start_poses;
  bool generated = false;  // made by generateLayout (simulator/world/layout_generator.h)

  // Checks sizes, resolution, fill fraction and that rectangles are non-degenerate.
  core::Status validate() const;
  // Every slot of every block followed by the extra slots, in a fixed order.
  std::vector<SlotSpec> expandSlots() const;
};

// The paper's Figure 4 world: 35 × 35 m, outer walls, four 10 × 10 m blocks of 1 × 1 m
// containers separated by 5 m corridors (5 + 10 + 5 + 10 + 5 = 35).
Layout defaultLayout();

// Parses a layout from a YAML node (the `layout:` mapping); relative static_map paths are
// resolved against base_dir. Errors name the offending key.
core::Result<Layout> parseLayout(const YAML::Node& node, const std::string& base_dir);
// Loads a layout file: either a mapping with a `layout:` key or the layout mapping itself.
core::Result<Layout> loadLayoutFile(const std::string& path);

}  // namespace deltamap::sim
