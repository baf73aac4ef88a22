#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/grid/segment_marker.h"
#include "core/grid/time_map.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"

namespace deltamap::core {

struct ScanInsertionOptions {
  // Beams without a return (overflow, beyond range_max) are traced as free up to this range,
  // never beyond the scan's own range_max_m; 0 disables. Invalid / dazzled beams are never traced.
  double max_free_range_m = 8.0;
  bool update_occupancy = true;  // false: only the time-map is touched
  // Where a return's hit falls: the cell containing the point this many cells beyond the
  // measured endpoint along the beam (cells on the way are misses). 0 is the usual "the
  // endpoint's cell"; 0.5 makes the map follow the cell-centre convention ("a cell is occupied
  // when its centre lies inside an obstacle"): a surface in the near half of a cell occupies
  // it, one in the far half leaves it free and occupies the next. A surface lying on a cell
  // boundary is then one cell thick on its solid side instead of two (noise puts endpoints on
  // both sides, and a hit outweighs a miss). In [0, 1].
  double hit_offset_cells = 0.0;
  Status validate() const;
};

// Inserts scans into a map and its time-map in one pass per ray: cells crossed are misses,
// the end cell a hit, every crossed cell (hit cell included) has its time-map set to 1
// (paper §3, eq. 3). A cell crossed by several rays of one scan gets one miss only, and a hit
// wins over misses of the same scan (Cartographer's "update once per scan"); a cell hit by
// several beams of one scan gets one hit. Rays are traced with the traversal of traverseRay
// (same cells, same corner rule), clipped to the grid.
// How (all exact, tested cell by cell against the obvious per-ray implementation):
//  1. every traced cell gets a byte mark (1 miss, 2 hit) in a per-cell array: the marks are the
//     once-per-scan dedup; SegmentMarker writes them per major-axis cell boundary (a fixed-point
//     add and a store, no per-cell branching);
//  2. near the laser, where beams overlap, the cells that every beam of a run of consecutive
//     beams must cross (inside a disc no beam ends in, and whose cells the 0.5° fan cannot
//     miss) are marked by rasterising that sector row by row; those beams are then traced only
//     outside it;
//  3. the scan's window is swept in 8-cell chunks: marked cells get their log-odds update and
//     time-map stamp (SSE2 for fully marked chunks), and the marks are cleared on the way.
// Reserves all its buffers at construction; insert() never allocates.
class ScanInserter {
 public:
  ScanInserter(const GridGeometry& geometry, const ScanInsertionOptions& options);

  // T_world_laser: laser pose in the grid's world frame. time_map may be null; grid may be
  // null too (time-map only). Both must have this inserter's geometry. Tracks the bounding
  // window of touched cells (dirtyWindow) until clearDirty(). A non-finite pose is refused
  // (nothing touched, counted in rejectedScans()).
  void insert(const Pose2& T_world_laser, const Scan& scan, OccupancyGrid* grid, TimeMap* time_map);

  // Bounding window of the cells touched since the last clearDirty() (empty if none).
  const CellWindow& dirtyWindow() const { return dirty_; }
  // Starts a new dirty window (e.g. after the touched tiles were dispatched).
  void clearDirty();

  const GridGeometry& geometry() const { return geometry_; }
  // Scans refused because of a non-finite pose.
  std::uint64_t rejectedScans() const { return rejected_scans_; }
  // Beams skipped (invalid, dazzled, too short, NaN, or no return with max_free_range_m = 0).
  std::uint64_t skippedBeams() const { return skipped_beams_; }
  // Cells of the last scan marked by the sector fill rather than by tracing (a statistic).
  std::int64_t lastFilledCells() const { return last_filled_cells_; }

 private:
  // Marks the cells of a grid-coordinate segment, clipped to the grid, leaving out those that
  // touch it only between skip_from and skip_to (points on it, or null).
  void traceClipped(double x0, double y0, double x1, double y1, const detail::SegmentMarker& marker,
                    CellWindow* win, const double* skip_from, const double* skip_to);
  // Beams first..last (consecutive, all traced, span <= π): fills the cells they all cross
  // near the laser and marks which beams need tracing only outside that sector. (Nested
  // narrower sectors of longer beams were tried: the extra fills cost what they saved.)
  void planSector(int first, int last, double increment, bool ccw, double ox, double oy);
  std::int64_t fillSector(double ox, double oy, double lo_x, double lo_y, double hi_x, double hi_y,
                          double radius);
  // Applies the marks of the scan window to the grid / time-map and clears them.
  template <bool kOccupancy, bool kTimeMap>
  void applyMarks(const CellWindow& window, OccupancyGrid* grid, TimeMap* time_map);

  GridGeometry geometry_;
  ScanInsertionOptions options_;
  // Per cell (row-major like the grid): 0 = untouched in this scan, 1 = crossed (miss),
  // 2 = hit. Cleared while applying, so there is no per-scan reset.
  std::vector<std::uint8_t> marks_;
  std::array<std::int64_t, kMaxBeams> hit_cells_{};  // grid linear indices of this scan's hits
  int hit_count_ = 0;
  // Per beam of the current scan: state, unit direction in the grid frame, length in cells,
  // and, when split_from_ > 0, the stretch [split_from_, split_to_] (cells) left to the fill.
  enum : std::uint8_t { kSkip = 0, kFree = 1, kHit = 2 };
  std::array<std::uint8_t, kMaxBeams> beam_state_{};
  std::array<double, kMaxBeams> beam_ux_{};
  std::array<double, kMaxBeams> beam_uy_{};
  std::array<double, kMaxBeams> beam_len_{};
  std::array<double, kMaxBeams> split_from_{};
  std::array<double, kMaxBeams> split_to_{};
  std::int64_t last_filled_cells_ = 0;
  // Beam directions in the laser frame, cached for the last scan layout seen.
  std::array<double, kMaxBeams> beam_cos_{};
  std::array<double, kMaxBeams> beam_sin_{};
  double cached_angle_min_rad_ = 0.0;
  double cached_increment_rad_ = 0.0;
  int cached_beam_count_ = -1;
  CellWindow dirty_;
  std::uint64_t rejected_scans_ = 0;
  std::uint64_t skipped_beams_ = 0;
};

}  // namespace deltamap::core
