#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/grid/acceptance_index.h"
#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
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
// robot's Δ-awareness), two ways:
//  - touched: a beam ends in, or passes through, the changed slot (grown by margin_m);
//  - seen: the change altered at least min_altered_beams beams of one scan by more than
//    altered_tolerance_m. A beam is altered by a removal when it now runs at least that far into
//    the vacated slot (the old world stopped it at the slot's surface), and by an addition when
//    it now ends on the new container's surface at least that far short of where the ray leaves
//    the container (the old world let it through at least that far). This is what "the laser
//    saw the change" can mean to a sensor: a beam that merely passes the slot's margin, or grazes
//    a corner, measures what it measured before.
// Both are recorded after the change and before the slot changes again. How well the laser saw
// a change is summed up over the window_s after it was seen: the most beams one scan had altered
// and the altered beams of all scans.
class ChangeObserver {
 public:
  explicit ChangeObserver(double margin_m = 0.05, int min_altered_beams = 3,
                          double altered_tolerance_m = 0.15, double window_s = 60.0)
      : margin_m_(margin_m),
        min_altered_beams_(min_altered_beams),
        altered_tolerance_m_(altered_tolerance_m),
        window_us_(core::secondsToUs(window_s)) {}
  // Registers a new change (index into the forklift's log); a pending change of the same slot
  // is superseded.
  void addChange(int change_index, const MapChange& change);
  // Checks a scan taken from T_world_laser at simulation time now_us against the pending
  // changes.
  void onScan(const core::Pose2& T_world_laser, const core::Scan& scan, core::TimestampUs now_us);

  // Simulation time each change was first seen (µs) or -1 if never; indexed like the forklift's
  // log.
  const std::vector<core::TimestampUs>& seenAt() const { return seen_at_; }
  // Simulation time each change was first touched by a beam, or -1.
  const std::vector<core::TimestampUs>& touchedAt() const { return touched_at_; }
  // Most beams of one scan the change altered, and the altered beams of all scans, until
  // window_s after it was seen.
  const std::vector<int>& peakAlteredBeams() const { return peak_altered_; }
  const std::vector<int>& totalAlteredBeams() const { return total_altered_; }
  int seenCount() const;
  int touchedCount() const;

 private:
  struct Pending {
    int index;
    int slot;
    bool added;
    RectM area;
  };
  double margin_m_;
  int min_altered_beams_;
  double altered_tolerance_m_;
  core::TimestampUs window_us_;
  std::vector<Pending> pending_;
  std::vector<core::TimestampUs> seen_at_;
  std::vector<core::TimestampUs> touched_at_;
  std::vector<int> peak_altered_;
  std::vector<int> total_altered_;
};

// Scores the paper's end-to-end claim for one robot: a change its laser saw is in its map,
// correctly, within a deadline of being seen. At seen + deadline, the cells of the changed
// slot (grown by one cell; ring cells inside another slot the fork-lift changed are left to
// that slot's own change) that the robot observed after the change (its time-map value is
// above exp(-(t - t_change) / C_t), i.e. a ray touched the cell since) are compared with the
// ground truth; the change counts as mapped when at least min_agreement of at least min_cells
// such cells agree. Cells the laser cannot see (a new container's interior) are not judged.
// Two verdicts: strict (cell by cell) and with a surface tolerance of surface_tolerance_cells:
// a map cell that disagrees only because a surface is mapped that many cells off (an occupied
// map cell with occupied truth that near, or a free map cell over occupied truth with an
// occupied map cell that near) agrees. One cell is 5 cm, about the localisation error.
struct ChangeScore {
  int change = -1;
  double seen_s = -1.0;
  double checked_s = -1.0;
  std::int64_t agree = 0;     // with the surface tolerance
  std::int64_t disagree = 0;  // with the surface tolerance
  bool mapped = false;        // with the surface tolerance
  std::int64_t agree_strict = 0;
  std::int64_t disagree_strict = 0;
  bool mapped_strict = false;
};
class ChangeMapScorer {
 public:
  ChangeMapScorer(double deadline_s, double forgetting_time_s, double min_agreement = 0.8,
                  int min_cells = 4, int surface_tolerance_cells = 1)
      : deadline_s_(deadline_s),
        forgetting_time_s_(forgetting_time_s),
        min_agreement_(min_agreement),
        min_cells_(min_cells),
        surface_tolerance_cells_(surface_tolerance_cells) {}
  // Scores every seen change whose deadline has passed (call often; cheap when nothing is due).
  // seen_at: ChangeObserver::seenAt(); changes: the forklift's log; truth: current ground truth.
  void check(core::TimestampUs now_us, const std::vector<core::TimestampUs>& seen_at,
             const std::vector<MapChange>& changes, const core::GridGeometry& geometry,
             const core::TriStateGrid& truth, const core::OccupancyGrid& map,
             const core::TimeMap& time_map);
  const std::vector<ChangeScore>& scores() const { return scores_; }
  int mappedCount() const;
  int mappedStrictCount() const;

 private:
  double deadline_s_, forgetting_time_s_, min_agreement_;
  int min_cells_;
  int surface_tolerance_cells_;
  std::vector<ChangeScore> scores_;  // one per scored change
  std::vector<std::uint8_t> done_;   // per change index
};

// Cells a robot's map changed relative to M0, and how many of those are false: the paper's
// "degradation" by Δ-mapping. A false change is a map cell that differs from M0 where the world
// never changed during the run (no fork-lift change covered the cell's centre). A cell the world
// changed and changed back (a container removed, then another put in the slot) is not a false
// change when the map still shows it empty: that is a stale cell, counted apart, as the interior
// of a re-filled slot is invisible to a laser.
struct FalseChangeCount {
  std::int64_t changed = 0;        // map cells whose tri-state differs from M0
  std::int64_t false_changes = 0;  // ... where the world never changed
  std::int64_t stale = 0;          // cells the world changed whose map state differs from truth
  // False changes that are a surface mapped one cell off (an occupied map cell next to occupied
  // truth, or a free map cell over occupied truth next to an occupied map cell) left out: the
  // same one-cell tolerance as ChangeMapScorer's.
  std::int64_t false_changes_tolerant = 0;
  double ratio() const { return changed == 0 ? 0.0 : double(false_changes) / double(changed); }
  double toleranceRatio() const {
    return changed == 0 ? 0.0 : double(false_changes_tolerant) / double(changed);
  }
};
// changes: the fork-lift's log (the areas the world changed); may be empty.
FalseChangeCount countFalseChanges(const core::OccupancyGrid& map, const core::TriStateGrid& m0,
                                   const core::TriStateGrid& truth_now,
                                   const std::vector<MapChange>& changes);

}  // namespace deltamap::sim
