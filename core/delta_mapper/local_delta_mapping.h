#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/alignment/delta_map_renderer.h"
#include "core/alignment/scan_graph_aligner.h"
#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "core/merge/map_aligner.h"
#include "core/scan/scan_store.h"
#include "core/types/grid_geometry.h"
#include "core/types/status.h"

namespace deltamap::core {

// The aligner for Δ-maps: the same calibrated decision as every other alignment
// (MapAlignerOptions: significance against chance, consistency, separation from rivals unless
// the prior is kept). A Δ-map disagrees with the old map wherever the environment changed, so
// the acceptance-index floor stays at 0.6; the search is local (bounded by the pose prior).
inline MapAlignerOptions deltaMappingAlignerOptions() {
  MapAlignerOptions o;
  o.min_acceptance = 0.6;
  return o;
}

// The scan graph for a Δ-map: every node softly anchored to the tracker's estimate (the robot
// is in position tracking, paper §2, so the Δ-map must land in the map frame), with scan
// matches refining the relative poses. A fixed first node alone lets the chain slide along
// corridors, where scan matching is degenerate.
inline ScanGraphAlignerOptions deltaMappingGraphOptions() {
  ScanGraphAlignerOptions o;
  o.fix_first_node = false;
  o.anchor_sigma_m = 0.05;
  o.anchor_sigma_rad = 0.02;
  return o;
}

struct LocalDeltaMappingOptions {
  ScanGraphAlignerOptions graph = deltaMappingGraphOptions();
  DeltaMapRendererOptions renderer;
  MapAlignerOptions aligner = deltaMappingAlignerOptions();
  // Local map alignment around the graph's estimate (the Δ-map comes with a pose prior).
  double search_radius_m = 0.30;
  double search_angle_rad = 0.05;
  // The graph's estimate is kept unless a shifted overlay scores this much better (see
  // AlignmentPrior::prior_margin).
  double prior_margin = 0.15;
  // Refuse the episode when an aligned pose strays this far from the tracker's estimate of the
  // same scan: the graph then found a wrong solution (e.g. slid along a corridor).
  double max_pose_deviation_m = 0.30;
  double max_pose_deviation_rad = 0.10;
  // Fewer stored scans than this: the episode is dropped (not enough to map a change).
  int min_scans = 1;
  // Beyond the paper: a Δ-map cell that disagrees with the map only by where a surface falls
  // within this many cells (discretisation, ±1 cell of pose error) is not a change and is left
  // out of the merge; 0 replaces every observed cell as the paper does. See
  // suppressSurfaceJitter().
  int surface_tolerance_cells = 1;
  // Beyond the paper: the merge writes only Δ-map cells within this distance of where the
  // change detector saw the scans disagree with the map (the endpoints of disagreeing beams,
  // and the map's occupied cells those beams passed through), so the Δ-map carries "only the
  // persistent variations" (paper, abstract) and re-observed static cells — grazing rays, a
  // few cm of pose error — cannot erode the map. 0 writes every observed cell as the paper does.
  double change_support_radius_m = 0.35;
  // The same support for removals, tighter: a map-occupied cell is cleared only within this
  // distance of a map-occupied cell that a disagreeing beam passed through. A removed
  // container's volume is crossed by those beams; its static neighbours are only grazed, by
  // rays that a few cm of pose error push into their corners. 0 uses change_support_radius_m.
  // Only beams that ran deep or through support removals (min_removal_depth_m), so 0.20 m is
  // safe: it covers the cells between the compared beams of a glimpse (seen changes mapped in
  // the single-robot 2 h runs, seeds 106-108 held out from tuning: 89.3 % at 0.10 m, 91.4 %
  // at 0.20 m; false changes with the 1-cell tolerance stayed <= 0.23 %).
  double removal_support_radius_m = 0.20;
  // Refuse the episode when more than this fraction of the Δ-map's occupied cells lie in
  // supported change: a moved container changes a small part of what the laser sees, a pose
  // error shifts all of it (and the static part left to align on would be too little to tell).
  double max_changed_structure_fraction = 0.5;
  // Beyond the paper: a removal empties a volume, a pose error overshoots a surface. A
  // disagreeing beam supports removals only when, past the first map-occupied cell, it runs
  // through a cell this deep inside the map's structure (no map-free cell that near: a removed
  // container's interior) or through at least this much map-free space beyond (a refilled
  // slot's thin mapped face, removed again). The overshoot of a pose error along a corridor
  // (0.1-0.3 m in the paper's world) mostly does neither: at 0.35 m the single-robot runs of
  // seeds 100-105 mapped 91 % of seen changes, at 0.25 m 93 %, and without the test one run
  // in six merged a 0.3 m pose error and lost track. 0 disables.
  double min_removal_depth_m = 0.25;
  // Beyond the paper: the episode's own evidence. The detector judges only every
  // beam_stride-th beam and skips grazing ones and short runs (its per-scan decision must not
  // flag pose error), so a glimpsed change leaves few judged beams. Off the real-time path the
  // job tests every beam of the stored scans at its aligned pose with the detector's two
  // pose-robust tests: a beam that ran through a map cell unflagged_removal_depth_m deep inside
  // solid structure (every cell that near map-occupied) supports a removal along its path, a
  // return lying in map-free space unflagged_addition_clearance_m clear of every map-occupied
  // cell supports a new surface. 0 disables either.
  double unflagged_removal_depth_m = 0.35;
  double unflagged_addition_clearance_m = 0.35;
  // Beyond the paper: merged cells get the time-map value of their last observation in the
  // episode rather than 1: a slot the episode's early scans saw empty and a container then hid
  // is not marked as freshly observed. DeltaMapper::createJob turns it into
  // renderer.recency_forgetting_time_s = the time-map's C_t, which is what the job reads.
  bool merge_recency = true;
  Status validate() const;
};

// Sets to unknown every known cell of `delta` whose disagreement with `map` is explained by a
// surface displaced by at most tolerance_cells: a Δ-occupied cell with a map-occupied cell
// within tolerance (the same surface re-observed), and a Δ-free cell over a map-occupied cell
// with a Δ-occupied cell within tolerance (the surface seen one cell further). Cells of delta
// map into `map` through T_map_delta (nearest neighbour). Returns the number of cells cleared.
std::int64_t suppressSurfaceJitter(const TriStateGrid& map, const Pose2& T_map_delta,
                                   int tolerance_cells, TriStateGrid* delta);

// One local Δ-mapping (paper §3.1: Scan Alignment + Map Merge) with every buffer owned and
// reserved at construction. load() copies a stored episode and a snapshot of the map in (loop
// thread); run() is pure over the job's own data and may run on a worker; the owner then
// applies the result with mergeInto() (DeltaMapper::applyJob) on the loop thread.
class LocalDeltaMappingJob {
 public:
  LocalDeltaMappingJob(const GridGeometry& geometry, const OccupancyGridOptions& grid_options,
                       const LocalDeltaMappingOptions& options, int capacity,
                       const Pose2& T_robot_laser);

  // Copies the episode and the map (O(stored scans + cells), memcpy).
  Status load(const ScanStore& store, const OccupancyGrid& map);
  // Scan graph alignment → Δ-map → local map alignment against the snapshot. Never throws;
  // the verdict is in accepted() / reason().
  Status run();
  // Applies an accepted result: observed Δ-map cells replace the map's, time-map set to 1
  // there (with merge_recency: to the value of their last observation, decayed from the last
  // stored scan to now_us); `changed` receives the window written.
  Status mergeInto(OccupancyGrid* map, TimeMap* time_map, CellWindow* changed,
                   TimestampUs now_us = 0) const;

  bool accepted() const { return accepted_; }
  const std::string& reason() const { return reason_; }
  const AlignmentResult& alignment() const { return alignment_; }
  const TriStateGrid& deltaMap() const { return delta_; }
  int scanCount() const { return count_; }
  // Δ-map cells left out of the merge by suppressSurfaceJitter().
  std::int64_t suppressedCells() const { return suppressed_cells_; }
  // Known Δ-map cells left out because no disagreeing beam supported a change there.
  std::int64_t unsupportedCells() const { return unsupported_cells_; }
  // Disagreeing beams whose overshoot was too shallow to support a removal (see
  // min_removal_depth_m).
  std::int64_t shallowBeams() const { return shallow_beams_; }
  // Beams the detector had not flagged that supported a change (see unflagged_removal_depth_m).
  std::int64_t unflaggedSupportBeams() const { return unflagged_support_beams_; }
  // Fraction of the Δ-map's occupied cells in supported change (-1 before a run got there).
  double changedStructureFraction() const { return changed_structure_fraction_; }
  // Aligned poses (map frame) of the stored scans, oldest first.
  const std::vector<Pose2>& alignedPoses() const { return aligned_; }
  // Poses of the stored scans as the tracker had them.
  const std::vector<Pose2>& trackedPoses() const { return tracked_; }
  // The i-th stored scan (oldest first).
  const Scan& scan(int i) const { return graph_.scan(i); }

 private:
  GridGeometry geometry_;
  LocalDeltaMappingOptions options_;
  Pose2 T_robot_laser_;
  int capacity_;
  std::vector<Pose2> tracked_;
  std::vector<Pose2> aligned_;
  OccupancyGrid snapshot_;
  TriStateGrid snapshot_tri_;
  ScanGraphAligner graph_;
  DeltaMapRenderer renderer_;
  MapAligner aligner_;
  TriStateGrid delta_full_;     // renderer output, map geometry
  TriStateGrid delta_;          // cropped to the observed window (+ margin)
  std::vector<float> recency_;  // per cell of delta_ (merge_recency)
  AlignmentResult alignment_;
  int count_ = 0;
  TimestampUs last_scan_stamp_us_ = 0;  // of the last stored scan
  std::int64_t suppressed_cells_ = 0;
  std::int64_t unsupported_cells_ = 0;
  std::int64_t shallow_beams_ = 0;
  std::int64_t unflagged_support_beams_ = 0;
  double changed_structure_fraction_ = -1.0;
  // Map-occupied cells one beam crossed (computeChangeSupport).
  std::array<CellIndex, 1024> path_{};
  int path_count_ = 0;
  int crop_x0_ = 0, crop_y0_ = 0;
  std::vector<std::uint8_t> support_;   // per cell of delta_: 1 where a new surface is supported
  std::vector<std::uint8_t> removal_;   // per cell of delta_: 1 where a removal is supported
  std::vector<std::uint8_t> scratch_;   // for growing the masks
  std::vector<std::uint8_t> verdicts_;  // per stored scan and beam
  bool accepted_ = false;
  std::string reason_;

  // The renderer keeps recency only when asked to (DeltaMapper does so for merge_recency).
  bool useRecency() const { return options_.renderer.recency_forgetting_time_s > 0.0; }
  // True when the map snapshot is occupied under cell (cx, cy) of delta_ (the crop).
  bool snapshotOccupied(int cx, int cy) const;
  // State of the map snapshot under crop cell (cx, cy); unknown outside the map.
  CellState snapshotState(int cx, int cy) const;
  // Fills support_ / removal_ from the disagreeing beams at the aligned poses.
  void computeChangeSupport();
  // Leaves out of delta_ the cells no change supports.
  void applyChangeSupport();
  // True when the map snapshot is free under crop cell (cx, cy).
  bool snapshotFree(int cx, int cy) const;
  // True when no snapshot cell in state `other` lies within r cells of crop cell (cx, cy).
  bool farInSnapshot(int cx, int cy, int r, std::uint8_t other) const;
  // Chebyshev distances (cells, saturated at 255) from every cell of the crop grown by
  // kDistanceMarginCells to the nearest snapshot-free and snapshot-occupied cell, so that
  // farInSnapshot is one lookup for r up to that margin.
  void computeSnapshotDistances();
  // Moves (x0, y0) along the segment to (x1, y1) (world) while it stays more than a cell from
  // every map-occupied cell; *sx, *sy receive where to start tracing. False when the whole
  // segment, its end cell included, is clear of map-occupied cells (each step stays inside a
  // square the distance transform says is clear, and the last one covers the end).
  bool skipToStructure(double x0, double y0, double x1, double y1, double* sx, double* sy) const;
  static constexpr int kDistanceMarginCells = 16;
  std::vector<std::uint8_t> dist_free_, dist_occupied_;
  int dist_x0_ = 0, dist_y0_ = 0, dist_w_ = 0, dist_h_ = 0;  // window, map cells
};

}  // namespace deltamap::core
