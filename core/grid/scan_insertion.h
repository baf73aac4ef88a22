#pragma once

#include <cstdint>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"

namespace deltamap::core {

struct ScanInsertionOptions {
  // Beams without a return (overflow, beyond range_max) are traced as free up to this range;
  // 0 disables. Invalid / dazzled beams are never traced.
  double max_free_range_m = 8.0;
  bool update_occupancy = true;  // false: only the time-map is touched
  Status validate() const;
};

// Inserts scans into a map and its time-map in one pass per ray: cells crossed are misses,
// the end cell a hit, every crossed cell (hit cell included) has its time-map set to 1
// (paper §3, eq. 3). A cell crossed by several rays of one scan gets one miss only, and a hit
// wins over misses of the same scan (Cartographer's "update once per scan").
// Reserves all its buffers at construction; insert() never allocates.
class ScanInserter {
 public:
  ScanInserter(const GridGeometry& geometry, const ScanInsertionOptions& options);

  // T_world_laser: laser pose in the grid's world frame. time_map may be null. Tracks the
  // bounding window of touched cells (dirtyWindow) until clearDirty().
  void insert(const Pose2& T_world_laser, const Scan& scan, OccupancyGrid* grid,
              TimeMap* time_map);

  const CellWindow& dirtyWindow() const { return dirty_; }
  void clearDirty();

 private:
  GridGeometry geometry_;
  ScanInsertionOptions options_;
  std::vector<std::uint32_t> scan_marker_;  // per cell: id of the last scan that missed it
  std::uint32_t scan_id_ = 0;
  CellWindow dirty_;
};

}  // namespace deltamap::core
