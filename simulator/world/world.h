#pragma once

#include <cstdint>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"
#include "core/types/status.h"
#include "simulator/world/layout.h"

namespace deltamap::sim {

// The simulated warehouse: a static part (walls, fixed obstacles, optionally a ROS map) plus
// container slots that the forklift fills and empties. Keeps the ground-truth TriStateGrid
// (free / occupied, no unknown) up to date incrementally on every slot change.
class World {
 public:
  // Builds the world from a layout. static_map (already loaded from layout.static_map_yaml
  // by the caller) gives geometry and static cells when non-null: unknown (-1) and cells at
  // or above 50 % become occupied. Initial containers: a seeded random subset of
  // round(initial_fill * slots) slots.
  static core::Result<World> create(const Layout& layout, std::uint64_t seed,
                                    const core::ProbabilityGrid* static_map = nullptr);

  const core::GridGeometry& geometry() const { return truth_.geometry; }
  // Ground truth at the current time (for scoring and for the sensors).
  const core::TriStateGrid& truth() const { return truth_; }
  // The static part only (no containers).
  const core::TriStateGrid& staticPart() const { return static_; }
  const Layout& layout() const { return layout_; }

  int slotCount() const { return static_cast<int>(slots_.size()); }
  const SlotSpec& slot(int i) const { return slots_[i]; }
  bool slotFilled(int i) const { return filled_[i] != 0; }
  int filledCount() const { return filled_count_; }
  // Adds (filled = true) or removes a container; updates the truth cells of that slot only.
  void setSlotFilled(int i, bool filled);
  // Cell window covered by a slot's container.
  const core::CellWindow& slotWindow(int i) const { return slot_windows_[i]; }

  // True when the cell is inside the grid and occupied; outside the grid counts as occupied.
  bool occupied(const core::CellIndex& c) const;
  // True when a disk of radius_m centred at (x, y) overlaps an occupied cell.
  bool diskCollides(double x_m, double y_m, double radius_m) const;
  // Incremented on every change of the truth grid.
  std::uint64_t version() const { return version_; }

 private:
  World() = default;
  void paintRect(const RectM& r, core::TriStateGrid* grid) const;
  void paintWall(const WallSegment& w, core::TriStateGrid* grid) const;
  core::CellWindow rectWindow(const RectM& r) const;

  Layout layout_;
  core::TriStateGrid static_;
  core::TriStateGrid truth_;
  std::vector<SlotSpec> slots_;
  std::vector<core::CellWindow> slot_windows_;
  std::vector<std::uint8_t> filled_;
  int filled_count_ = 0;
  std::uint64_t version_ = 0;
};

}  // namespace deltamap::sim
