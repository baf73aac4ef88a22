#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "core/types/time.h"

namespace deltamap::core {

struct ChangeDetectorOptions {
  // A beam disagrees when |measured - expected| > abs_tolerance_m + rel_tolerance * expected.
  double abs_tolerance_m = 0.15;
  double rel_tolerance = 0.03;
  // Only runs of at least this many adjacent disagreeing beams count (goods are extended
  // objects; isolated outliers are noise).
  int min_run_beams = 3;
  // Compare every n-th beam only (expected ranges are ray casts, the costly part of Δ-awareness);
  // runs (min_run_beams) count compared beams.
  int beam_stride = 2;
  // Beams whose expected range is beyond this are not compared.
  double max_compare_range_m = 8.1;
  // Weighted recency average Q += alpha (r - Q) (Sutton & Barto).
  double alpha = 0.35;
  // Hysteresis: changing when Q >= q_on, settled again when Q <= q_off.
  double q_on = 0.035;
  double q_off = 0.015;
  // Beams that graze a map surface (incidence beyond this angle from its normal, estimated from
  // the expected ranges of the neighbouring beams) or pass an object's edge (a neighbour's
  // expected ray misses it) are not compared: a few cm of pose error moves their hit by metres.
  double max_incidence_rad = 1.22;  // 70°
  // Fewer compared beams than this: the scan says nothing (Q is not updated).
  int min_compared_beams = 20;
  // Beyond the paper: pose-robust evidence. A beam disagrees "unambiguously" when no small pose
  // error can explain it, whatever its incidence: it is longer than expected by more than
  // unambiguous_margin_m and runs through map cells at least removal_depth_m inside solid
  // structure (every cell that near occupied: something left), or it is shorter by that margin
  // and ends in known free space at least addition_clearance_m from any map-occupied cell
  // (something appeared). Such beams count even when they graze a surface or pass an edge (a
  // removed container glimpsed along a block face), in runs of min_unambiguous_run_beams
  // compared beams (a lone mixed pixel is not a change). A scan with such a run is "strong";
  // strong scans in strong_scans_on of the last strong_window scans turn the detector on, and it
  // stays on while a strong scan is within the window or Q > q_off. strong_scans_on = 0 disables.
  double unambiguous_margin_m = 0.30;
  double removal_depth_m = 0.35;
  double addition_clearance_m = 0.35;
  double max_removal_walk_m = 2.0;  // how far past the expected surface the walk looks
  int min_unambiguous_run_beams = 2;
  int strong_scans_on = 2;
  int strong_window = 3;
  // Beyond the paper: persistence across scans. A slot glimpsed from afar, or along a block
  // face, falls on one or two compared beams per scan: too few for a run, but the same place
  // disagrees scan after scan while the robot drives past. Every disagreeing compared beam votes
  // for the persistence cell (persistence_cell_m square) of its evidence point (the measured
  // return when shorter, the expected surface when longer), once per scan; votes fade with
  // persistence_time_s. A beam outside any run still counts, and makes the scan strong, when
  // the 3×3 cells around its evidence point hold persistence_min_votes. Needs the map geometry
  // at construction; persistence_min_votes = 0 disables.
  double persistence_cell_m = 0.25;
  double persistence_time_s = 2.0;
  double persistence_min_votes = 3.0;
  Status validate() const;
};

// Per-scan comparison of measured against expected ranges.
struct ScanDiscrepancy {
  int compared = 0;  // beams with a known expected range
  int shorter = 0;   // counted beams shorter than expected: something appeared
  int longer = 0;    // counted beams longer than expected: something left
  // Beams not compared or not counted, and why (for logs and tuning).
  int unknown = 0;      // expected range runs into unknown map cells
  int edges = 0;        // at the edge of a mapped object
  int grazing = 0;      // beyond max_incidence_rad to the mapped surface
  int isolated = 0;     // disagreed, but in a run shorter than min_run_beams
  int unambiguous = 0;  // counted beams that passed the pose-robust test (also in shorter/longer)
  int persistent = 0;   // beams outside runs counted because their place kept disagreeing
  double ratio() const { return compared == 0 ? 0.0 : double(shorter + longer) / compared; }
};

// Δ-awareness (paper §3.1): detects persistent variations of the environment with a weighted
// recency average of the per-scan discrepancy between measured and expected ranges, turned into
// "changing" / "settled" by hysteresis thresholds. Pure; never allocates.
class ChangeDetector {
 public:
  explicit ChangeDetector(const ChangeDetectorOptions& options);
  // With the map's geometry: also reserves the persistence cells (see persistence_cell_m).
  ChangeDetector(const ChangeDetectorOptions& options, const GridGeometry& geometry);

  // Compares the scan, taken from T_world_laser, with the map; updates the average and the state.
  // Returns true while changing.
  bool update(const OccupancyGrid& map, const Pose2& T_world_laser, const Scan& scan);
  void reset();

  bool changing() const { return changing_; }
  double average() const { return average_; }
  const ScanDiscrepancy& lastDiscrepancy() const { return last_; }
  // Per beam of the last scan: 0 agrees or not compared, 1 counted shorter, 2 counted longer.
  const std::array<std::uint8_t, kMaxBeams>& beamVerdicts() const { return verdicts_; }
  const ChangeDetectorOptions& options() const { return options_; }

 private:
  // Calls fn(i, j) for every run [i, j) of consecutive compared beams (step stride) with a
  // non-zero mark.
  template <typename Fn>
  static void forEachRun(const std::array<std::uint8_t, kMaxBeams>& marks, int beam_count,
                         int stride, Fn&& fn);
  // Counts beam as disagreeing with `verdict` (1 shorter, 2 longer).
  void count(int beam, std::uint8_t verdict);
  // The pose-robust test for beam i (0 none, 1 shorter, 2 longer).
  std::uint8_t unambiguousVerdict(const OccupancyGrid& map, const Pose2& T_world_laser,
                                  const Scan& scan, int i) const;
  // Cell (cx, cy) is map-occupied with no free cell within r cells.
  bool deepInside(const OccupancyGrid& map, int cx, int cy, int r) const;
  // Cell (cx, cy) is map-free with no occupied cell within r cells.
  bool clearOfStructure(const OccupancyGrid& map, int cx, int cy, int r) const;

  ChangeDetectorOptions options_;
  std::uint32_t strong_history_ = 0;  // bit k: the scan k scans ago was strong
  double average_ = 0.0;
  bool changing_ = false;
  ScanDiscrepancy last_;
  std::array<std::uint8_t, kMaxBeams> raw_{};
  std::array<float, kMaxBeams> expected_m_{};
  std::array<std::uint8_t, kMaxBeams> expected_state_{};  // 0 unknown, 1 hit, 2 free to max
  std::array<std::uint8_t, kMaxBeams> verdicts_{};
  std::array<std::uint8_t, kMaxBeams> unambiguous_{};
  std::array<std::uint8_t, kMaxBeams> compared_{};
  // Persistence cells: faded vote count, time of the last vote and the scan that cast it.
  struct Votes {
    float count = 0.0f;
    TimestampUs last_us = 0;
    std::uint32_t scan = 0;
  };
  bool persistence_ = false;
  GridGeometry geometry_;
  int cells_x_ = 0, cells_y_ = 0, cell_factor_ = 1;
  std::vector<Votes> votes_;
  std::uint32_t scan_seq_ = 0;
  std::array<std::int32_t, kMaxBeams> vote_cell_{};  // per beam, -1 none
  // Persistence cell of a world point, -1 outside.
  std::int32_t voteCell(double x_m, double y_m) const;
  void vote(std::int32_t cell, TimestampUs now_us);
  double votesAround(std::int32_t cell, TimestampUs now_us) const;
};

}  // namespace deltamap::core
