#pragma once

#include <cstdint>

#include "core/alignment/scan_graph_aligner.h"
#include "core/grid/occupancy_grid.h"
#include "core/grid/scan_insertion.h"
#include "core/grid/time_map.h"
#include "core/types/grid_geometry.h"
#include "core/types/status.h"

namespace deltamap::core {

// Range limit, ray tracing and log-odds model of the rendered Δ-map.
struct DeltaMapRendererOptions {
  // Returns farther than this are not rendered as hits; like beams without a return they are
  // traced as free up to insertion.max_free_range_m. A Δ-map is local, and far endpoints
  // carry the most angular error.
  double max_range_m = 12.0;
  // How rays are traced (core's ScanInserter).
  ScanInsertionOptions insertion = deltaMapInsertionOptions();
  // Log-odds model of the Δ-map. Its scans are few, so one miss already says "free" and a hit
  // outweighs a miss; the defaults of the map's model would leave singly-seen cells unknown.
  OccupancyGridOptions occupancy = deltaMapOccupancyOptions();
  // Beyond the paper: when > 0, the renderer also keeps per cell how recently the scans
  // observed it, as a time-map value with this forgetting time (eq. 3 stepped by the stamps of
  // the scans, oldest first): 1 for cells the last scan saw, less for cells only earlier scans
  // saw (recency()). 0: every observed cell has recency 1.
  double recency_forgetting_time_s = 0.0;
  Status validate() const;

  // The default Δ-map log-odds model (free below -30, occupied from 40).
  static OccupancyGridOptions deltaMapOccupancyOptions() {
    OccupancyGridOptions o;
    o.free_threshold = -30;
    o.occupied_threshold = 40;
    return o;
  }
  // The default ray tracing: no-return beams free up to 12 m; hits by the cell-centre
  // convention of the maps it merges into (see ScanInsertionOptions::hit_offset_cells).
  static ScanInsertionOptions deltaMapInsertionOptions() {
    ScanInsertionOptions o;
    o.max_free_range_m = 12.0;
    o.hit_offset_cells = 0.5;
    return o;
  }
};

// Renders aligned scans into a Δ-map (paper Algorithm 1, "Scan Alignment"): a grid with the
// map's geometry holding the occupancy seen by the stored scans, plus the mask of cells the
// scans observed and its bounding window, so the merge touches only that window. Rays are
// traced by core's ScanInserter. All grids are reserved at construction; render() never
// allocates.
class DeltaMapRenderer {
 public:
  // options must validate (DELTAMAP_CHECK).
  DeltaMapRenderer(const GridGeometry& map_geometry, const DeltaMapRendererOptions& options);

  // Clears the previous Δ-map and renders every node of the aligner at its aligned pose
  // (the laser pose is the aligned robot pose composed with the aligner's T_robot_laser).
  void render(const ScanGraphAligner& aligner);
  // Same for explicit poses (T_map_robot) and scans.
  void render(const Pose2* T_map_robot, const Scan* scans, int count, const Pose2& T_robot_laser);

  const OccupancyGrid& deltaMap() const { return delta_map_; }
  // Bounding window of the observed cells (empty before the first render).
  const CellWindow& window() const { return window_; }
  // True when some ray of the rendered scans crossed or ended in the cell.
  bool observed(std::int64_t index) const { return observed_.value(index) > 0.0; }
  // Time-map value of the cell as of the last rendered scan (see recency_forgetting_time_s);
  // 0 where no ray passed.
  double recency(std::int64_t index) const { return observed_.value(index); }
  // Tri-state Δ-map: unobserved cells unknown, others by the occupancy thresholds.
  // out must have the map's geometry (its cells are resized only if the size differs).
  void toTriState(TriStateGrid* out) const;
  std::int64_t observedCellCount() const;

 private:
  void clearWindow();
  void insert(const Pose2& T_map_robot, const Pose2& T_robot_laser, const Scan& scan, bool first);

  GridGeometry geometry_;
  DeltaMapRendererOptions options_;
  OccupancyGrid delta_map_;
  // A time-map stepped between scans by their stamps (never, without recency): > 0 where a ray
  // passed, 0 elsewhere.
  TimeMap observed_;
  std::int64_t last_stamp_us_ = 0;
  ScanInserter inserter_;
  Scan clipped_;  // scratch: a scan with far returns turned into no-return beams
  CellWindow window_;
};

}  // namespace deltamap::core
