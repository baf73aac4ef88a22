#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/grid/acceptance_index.h"
#include "core/grid/occupancy_grid.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "simulator/world/forklift.h"

namespace deltamap::sim {

// Localization error of one robot (paper eq. 4): Euclidean distance between the ground-truth
// and the estimated position.
double localizationError(const core::Pose2& ground_truth, const core::Pose2& estimate);

// A time series averaged over several contributors per sample, e.g. eq. 5: the error of n
// robots over r runs, sample k at the same time in every run. mean(k) = Σ e / (n r).
class AveragedSeries {
 public:
  // Adds one contribution (one robot in one run) to sample k at time t_s.
  void add(int k, double t_s, double value);
  int size() const { return static_cast<int>(samples_.size()); }
  double time(int k) const { return samples_[k].t_s; }
  double mean(int k) const;
  int count(int k) const { return samples_[k].count; }
  // CSV with a header "t_s,<value_name>,contributors".
  std::string toCsv(const std::string& value_name) const;

 private:
  struct Sample {
    double t_s = 0.0;
    double sum = 0.0;
    int count = 0;
  };
  std::vector<Sample> samples_;
};

// Acceptance index (Birk & Carpin) of a robot's map against the ground truth; scratch holds
// the map's tri-state view (reused between calls).
core::Result<core::AcceptanceResult> mapAcceptance(const core::OccupancyGrid& map,
                                                   const core::TriStateGrid& truth,
                                                   core::TriStateGrid* scratch);

// True when the segment (x0, y0) → (x1, y1) passes through the rectangle grown by margin_m.
bool segmentHitsRect(double x0, double y0, double x1, double y1, const RectM& rect,
                     double margin_m);

// Records when each ground-truth change was first seen by one robot's laser (for scoring a
// robot's Δ-awareness): a change is seen when a beam ends in, or passes through, the changed
// slot after the change and before the slot changes again.
class ChangeObserver {
 public:
  explicit ChangeObserver(double margin_m = 0.05) : margin_m_(margin_m) {}
  // Registers a new change (index into the forklift's log); a pending change of the same slot
  // is superseded.
  void addChange(int change_index, const MapChange& change);
  // Checks a scan taken from T_world_laser at simulation time now_us against the pending
  // changes.
  void onScan(const core::Pose2& T_world_laser, const core::Scan& scan, core::TimestampUs now_us);

  // Simulation time each change was first seen (µs) or -1 if never; indexed like the forklift's
  // log.
  const std::vector<core::TimestampUs>& seenAt() const { return seen_at_; }
  int seenCount() const;

 private:
  struct Pending {
    int index;
    int slot;
    RectM area;
  };
  double margin_m_;
  std::vector<Pending> pending_;
  std::vector<core::TimestampUs> seen_at_;
};

}  // namespace deltamap::sim
