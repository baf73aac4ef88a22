#pragma once

#include <cstdint>
#include <vector>

#include "core/types/pose2.h"
#include "core/types/status.h"
#include "simulator/world/world.h"

namespace deltamap::sim {

// Size of the fork-lift (a compact electric pallet stacker: ratings in docs/simulator.md).
struct ForkliftGeometry {
  double body_length_m = 1.2;  // chassis and mast, behind the fork heel
  double body_width_m = 0.8;
  double fork_length_m = 1.15;  // the load rides here
  double totalLength() const { return body_length_m + fork_length_m; }
};

// A point of a planned path (world metres).
struct PathPoint {
  double x_m = 0.0;
  double y_m = 0.0;
};

// How the fork-lift reaches one slot: from an approach pose in an aisle it drives straight in
// (along -direction) until its fork tips touch the slot's back face; the slots in `front` lie
// between that aisle and the slot and must be empty for it to pass (the lanes of block
// stacking and deep racks). The pose is of the fork-lift's footprint centre.
struct SlotLane {
  bool reachable = false;  // a clear lane and a free approach exist
  int direction = 0;       // 0 +x, 1 +y, 2 -x, 3 -y: from the slot towards its aisle
  std::vector<int> front;  // slots between it and the aisle
  core::Pose2 approach;    // footprint centre in the aisle, heading at the slot
  double enter_m = 0.0;    // distance the centre drives from the approach to the slot
};

// The fork-lift's view of a world: where its footprint may drive (a 0.1 m grid whose cells lie
// at least half its width plus a margin from static structure and from every slot, filled or
// not), the lane of every slot, and shortest paths between drivable points (Dijkstra with
// 8-neighbours, then shortened along lines of sight). Everything is sized at create(); plan()
// does not allocate.
class ForkliftPlanner {
 public:
  static core::Result<ForkliftPlanner> create(const World& world, const ForkliftGeometry& geometry);

  const SlotLane& lane(int slot) const { return lanes_[slot]; }
  int slotCount() const { return static_cast<int>(lanes_.size()); }
  // True when the footprint centre may stand at (x, y) while driving.
  bool drivable(double x_m, double y_m) const;
  // Connected component of the drivable cell at (x, y), or -1 where not drivable.
  int component(double x_m, double y_m) const;
  // Metres from (x, y) to the nearest structure or slot (0 outside the grid).
  double clearance(double x_m, double y_m) const;
  // Plans the footprint centre's way from (x0, y0) to (x1, y1): waypoints after the start,
  // ending with (x1, y1) exactly. False when either end is not drivable or they are not
  // connected. path must have capacity for cellCount() points (then nothing is allocated).
  bool plan(double x0_m, double y0_m, double x1_m, double y1_m, std::vector<PathPoint>* path);
  std::int64_t cellCount() const { return static_cast<std::int64_t>(width_) * height_; }
  // Cell size of the planning grid (metres).
  double resolution() const { return cell_m_; }
  // A parking place: the drivable cell with room to turn that lies nearest to the building's
  // lower right corner and at least keep_away_m from every point in `avoid`.
  core::Result<core::Pose2> chooseDock(const std::vector<PathPoint>& avoid,
                                       double keep_away_m) const;

 private:
  ForkliftPlanner() = default;
  bool cellOf(double x_m, double y_m, int* i, int* j) const;
  void centreOf(int i, int j, double* x_m, double* y_m) const;
  bool lineOfSight(int i0, int j0, int i1, int j1) const;
  void computeLanes(const World& world);

  core::GridGeometry world_geometry_;
  ForkliftGeometry geometry_;
  int block_ = 2;  // world cells per planning cell (per axis)
  double cell_m_ = 0.1;
  int width_ = 0, height_ = 0;
  double drive_clearance_m_ = 0.5;
  std::vector<float> clearance_m_;   // per planning cell
  std::vector<std::int32_t> label_;  // component per planning cell, -1: not drivable
  std::vector<SlotLane> lanes_;
  // Dijkstra buffers (reserved at create()).
  std::vector<float> cost_;
  std::vector<std::int32_t> parent_;
  std::vector<std::pair<float, std::int32_t>> heap_;
  std::vector<std::int32_t> cells_;
};

}  // namespace deltamap::sim
