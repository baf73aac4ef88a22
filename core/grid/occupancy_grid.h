#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/types/grid_geometry.h"
#include "core/types/status.h"

namespace deltamap::core {

// Tri-state view of a cell, used for merging, scoring and display.
enum class CellState : std::uint8_t { kFree = 0, kOccupied = 1, kUnknown = 2 };

// A map as map_server and nav_msgs/OccupancyGrid see it: per cell -1 (unknown) or an
// occupancy percentage 0..100. This is what map files load into and save from.
struct ProbabilityGrid {
  GridGeometry geometry;
  std::vector<std::int8_t> cells;  // row-major, row 0 at the origin; size = cellCount()
};

// A tri-state grid (one CellState per cell, stored as uint8_t for OpenCV interop).
struct TriStateGrid {
  GridGeometry geometry;
  std::vector<std::uint8_t> cells;  // values of CellState
};

// A tri-state grid as a probability grid (occupied 100, free 0, unknown -1), e.g. to save it
// as a ROS map.
ProbabilityGrid toProbabilityGrid(const TriStateGrid& grid);

// Parameters of the integer log-odds model. Units: 1 log-odds unit = 0.01 nats.
struct OccupancyGridOptions {
  std::int16_t hit_delta = 85;    // added on a hit  (p_hit 0.70 → 0.85 nats)
  std::int16_t miss_delta = -40;  // added on a miss (p_miss 0.40 → -0.40 nats)
  std::int16_t clamp_min = -500;  // cells never go below / above these
  std::int16_t clamp_max = 500;
  std::int16_t occupied_threshold = 100;  // value >= this: occupied (p >= 0.73)
  std::int16_t free_threshold = -100;     // value <= this: free     (p <= 0.27)

  // Checks ordering: clamp_min < free_threshold < 0 < occupied_threshold < clamp_max,
  // hit_delta > 0, miss_delta < 0.
  Status validate() const;
};

// Occupancy grid with clamped integer log-odds cells (0 = unknown, never observed).
// Storage is reserved once at construction; updates never allocate.
class OccupancyGrid {
 public:
  OccupancyGrid(const GridGeometry& geometry, const OccupancyGridOptions& options);

  const GridGeometry& geometry() const { return geometry_; }
  const OccupancyGridOptions& options() const { return options_; }

  // Log-odds of a cell (linear index, see GridGeometry::linear).
  std::int16_t logOdds(std::int64_t index) const { return cells_[index]; }
  // Sets a cell's log-odds, clamped to [clamp_min, clamp_max].
  void setLogOdds(std::int64_t index, std::int16_t value);
  // Hit / miss update of one cell (clamped).
  void applyHit(std::int64_t index);
  void applyMiss(std::int64_t index);

  // Tri-state of a cell: occupied at or above occupied_threshold, free at or below
  // free_threshold, unknown between (never-observed cells are 0, so unknown).
  CellState state(std::int64_t index) const;
  // Tri-state of a log-odds value under this grid's thresholds.
  CellState stateOf(std::int16_t log_odds) const;
  // Probability of occupancy of a cell.
  double probability(std::int64_t index) const;

  // Whole-grid conversions. fromProbability maps -1 to unknown (0), p% to the log-odds of p
  // clamped, so thresholds decide the tri-state view. toProbability writes -1 for cells never
  // observed (0) and otherwise the rounded percentage, nudged so that reading it back with
  // fromProbability gives the same tri-state (exhaustively tested). Both resize *out.
  void toTriState(TriStateGrid* out) const;
  void toProbability(ProbabilityGrid* out) const;
  // Refuses (leaving the map untouched) a grid whose geometry or cell count differs from this
  // grid's, or holding values outside -1..100.
  Status fromProbability(const ProbabilityGrid& in);
  // Sets every cell from a tri-state value (free → clamp_min, occupied → clamp_max, unknown →
  // 0); refuses mismatched geometry or values above 2, leaving the map untouched.
  Status fromTriState(const TriStateGrid& in);

  // Raw cells, row-major (cellCount() values). Writers keep them within the clamp range.
  const std::vector<std::int16_t>& data() const { return cells_; }
  std::vector<std::int16_t>& mutableData() { return cells_; }

  // Log-odds that fromProbability gives a map_server percentage (0..100), rounded away from 0.
  std::int16_t logOddsFromPercent(int percent) const;

 private:
  GridGeometry geometry_;
  OccupancyGridOptions options_;
  std::vector<std::int16_t> cells_;
  int pct_occupied_min_ = 101;  // smallest percentage that reads back as occupied
  int pct_free_max_ = -1;       // largest percentage that reads back as free
};

// One-line description of a geometry ("700x700 cells at 0.05 m, origin (x, y, yaw)"), for errors.
std::string describeGeometry(const GridGeometry& geometry);

}  // namespace deltamap::core
