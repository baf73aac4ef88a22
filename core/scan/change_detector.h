#pragma once

#include <array>
#include <cstdint>

#include "core/grid/occupancy_grid.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"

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
  double max_compare_range_m = 7.5;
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
  Status validate() const;
};

// Per-scan comparison of measured against expected ranges.
struct ScanDiscrepancy {
  int compared = 0;  // beams with a known expected range
  int shorter = 0;   // counted beams shorter than expected: something appeared
  int longer = 0;    // counted beams longer than expected: something left
  double ratio() const { return compared == 0 ? 0.0 : double(shorter + longer) / compared; }
};

// Δ-awareness (paper §3.1): detects persistent variations of the environment with a weighted
// recency average of the per-scan discrepancy between measured and expected ranges, turned into
// "changing" / "settled" by hysteresis thresholds. Pure; never allocates.
class ChangeDetector {
 public:
  explicit ChangeDetector(const ChangeDetectorOptions& options);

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
  ChangeDetectorOptions options_;
  double average_ = 0.0;
  bool changing_ = false;
  ScanDiscrepancy last_;
  std::array<std::uint8_t, kMaxBeams> raw_{};
  std::array<float, kMaxBeams> expected_m_{};
  std::array<std::uint8_t, kMaxBeams> expected_state_{};  // 0 unknown, 1 hit, 2 free to max
  std::array<std::uint8_t, kMaxBeams> verdicts_{};
};

}  // namespace deltamap::core
