#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"
#include "core/types/status.h"

namespace deltamap::core {

// A point of a planned path in the map frame (metres).
struct PathPoint {
  double x_m = 0.0;
  double y_m = 0.0;
};

// A path to follow: waypoints from the start to the end, and the planner's cost of it.
struct Path {
  std::vector<PathPoint> points;
  double cost_m = 0.0;  // wavefront cost (metres, clearance penalties included)
  double length_m() const;
  void clear() {
    points.clear();
    cost_m = 0.0;
  }
};

struct WavefrontPlannerOptions {
  double robot_radius_m = 0.25;     // the base's footprint (disk)
  double safety_margin_m = 0.10;    // cells closer than radius + margin to an obstacle are blocked
  bool unknown_is_obstacle = true;  // unknown cells of the map block (a SLAM map's interiors)
  // Cells whose clearance is below comfort_clearance_m cost more to cross, up to
  // (1 + clearance_penalty) times the step length at the blocked boundary, so paths keep to the
  // middle of corridors where the follower has room to avoid what the map does not show.
  double comfort_clearance_m = 0.8;
  double clearance_penalty = 2.0;
  // A start or goal inside blocked cells (a robot brushing a wall, a goal on a face) is moved to
  // the nearest traversable cell within this distance; farther: no path.
  double max_snap_m = 0.6;
  // Temporary obstacles (laser points the map does not have) block a disk of this radius, plus
  // the robot radius and the safety margin.
  double temporary_obstacle_radius_m = 0.15;
  Status validate() const;
};

// The wavefront planner of the paper's §4 ([11]): Dijkstra over the 8-connected grid of cells
// that keep radius + margin clear of obstacles (steps of 1 and sqrt(2) cells, no cutting of
// blocked corners, a clearance penalty near obstacles), from a source to every reachable cell.
// Step costs are integers (1/1024 cell per unit, so a field is within 0.011 % of the exact
// one: a diagonal step is 0.011 % short at worst), which lets Dial's bucket queue replace a heap.
// The field is symmetric (the same from A read at B as from B read at A), so one field from a
// robot prices every goal for its bids, and one field from a goal gives every robot's cost; the
// path is the steepest descent through the field, then shortened by line-of-sight that keeps at
// least the clearance the descent had. Buffers are reserved from the geometry at construction;
// setMap, computeField and extractPath allocate nothing (extractPath may grow the caller's Path
// once, see reservePath).
class WavefrontPlanner {
 public:
  static constexpr float kUnreachable = std::numeric_limits<float>::infinity();

  WavefrontPlanner(const GridGeometry& geometry, const WavefrontPlannerOptions& options);

  const GridGeometry& geometry() const { return geometry_; }
  const WavefrontPlannerOptions& options() const { return options_; }

  // Rebuilds obstacle clearance and traversability from a map of this geometry (O(cells), one
  // distance transform) and drops temporary obstacles. Refuses a different geometry.
  Status setMap(const OccupancyGrid& map);
  Status setMap(const TriStateGrid& map);
  // Blocks cells around laser points the map does not know (xy: x0, y0, x1, y1, ...), until the
  // next setMap or clearTemporaryObstacles. Returns the number of cells newly blocked.
  int addTemporaryObstacles(const double* xy, int count);
  void clearTemporaryObstacles();

  // True when a robot centred in the cell keeps radius + margin clear of obstacles.
  bool traversable(const CellIndex& c) const {
    return geometry_.contains(c) && traversable_[static_cast<std::size_t>(geometry_.linear(c))];
  }
  // Row-major traversability mask (1 = traversable), cellCount() bytes.
  const std::uint8_t* traversableMask() const { return traversable_.data(); }
  // Distance from each cell centre to the nearest obstacle cell's boundary (metres).
  const float* clearance() const { return clearance_.data(); }

  // The traversable cell nearest to a point within max_snap_m; false if none.
  bool snap(double x_m, double y_m, CellIndex* cell) const;

  // Computes the cost field from a source point. False (field all unreachable) when the
  // source has no traversable cell within max_snap_m.
  bool computeField(double x_m, double y_m);
  bool fieldValid() const { return field_valid_; }
  // Field value of a cell (metres), kUnreachable where the source cannot be reached.
  float fieldAt(const CellIndex& c) const {
    return geometry_.contains(c) ? toMetres(dist_[static_cast<std::size_t>(geometry_.linear(c))])
                                 : kUnreachable;
  }
  // Cost from the field's source to a point: field at its snapped cell plus the straight
  // distance from the point to that cell's centre; kUnreachable when unreachable.
  double costTo(double x_m, double y_m) const;
  // Path from the point (x, y) down the field to its source (waypoints start at the point's
  // snapped cell and end at the source's cell). With reverse, the same path from the source to
  // the point. False (path cleared) when the point is unreachable.
  bool extractPath(double x_m, double y_m, bool reverse, Path* path) const;
  // Reserves a Path so that extractPath never allocates.
  void reservePath(Path* path) const;
  // Cells settled by the last computeField (for benchmarks and tests).
  std::int64_t settledCells() const { return settled_; }

 private:
  static constexpr std::int32_t kNoDist = std::numeric_limits<std::int32_t>::max();
  float toMetres(std::int32_t d) const {
    return d == kNoDist ? kUnreachable : static_cast<float>(d) * unit_m_;
  }
  void rebuild();
  bool lineClear(std::int64_t a, std::int64_t b, float min_clearance) const;
  void bucketInsert(std::int32_t i);
  void bucketRemove(std::int32_t i);

  GridGeometry geometry_;
  WavefrontPlannerOptions options_;
  float block_clearance_m_ = 0.0f;
  float unit_m_ = 0.0f;                         // metres per cost unit (resolution / 1024)
  std::vector<std::uint8_t> obstacle_;          // 1 = occupied (or unknown when it blocks)
  std::vector<float> clearance_;                // metres
  std::vector<std::uint8_t> base_traversable_;  // from the map alone
  std::vector<std::uint8_t> traversable_;       // with temporary obstacles
  std::vector<std::int32_t> half_weight_;       // 512 x step-cost factor per cell
  std::vector<std::int32_t> dist_;              // cost units from the source
  std::vector<std::uint8_t> state_;             // 0 new, 1 queued, 2 settled
  std::vector<std::int32_t> next_, prev_;       // intrusive bucket lists
  std::vector<std::int32_t> buckets_;           // list heads, a power of two of them
  mutable std::vector<std::int32_t> raw_path_;
  bool field_valid_ = false;
  std::int64_t settled_ = 0;
  CellIndex source_;
};

}  // namespace deltamap::core
