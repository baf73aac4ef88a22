#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/grid/occupancy_grid.h"
#include "core/grid/scan_insertion.h"
#include "core/grid/time_map.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/time.h"

namespace deltamap::sim {

// The team's coverage as the ground truth sees it, for the coverage-versus-wander comparison
// (issue #14): every robot's scans at its true pose stamp one team time-map (the scenario's
// forgetting time), which gives each free cell's time-map value and its age, the time since any
// robot's laser last saw it, or since it became free when the fork-lift took a container away
// (from the time-map's log stamps: age = (stamp - G) * C_t, within 1e-4 for steps of 0.1 s).
// Statistics run over the free cells a robot can see at all: those connected (8-neighbours, through
// free cells of the current ground truth) to where the robots are, so a sealed pocket of free cells
// does not pin the largest age at the run's length. Also the closest approach between robots (true
// poses), the contacts (disks within 5 mm) and the close calls (gap under 10 cm), each counted once
// per approach. Sampled every `sample()`; written as coverage.csv and coverage_team.yaml. Robots'
// decisions never see any of it.
class TeamCoverageRecorder {
 public:
  TeamCoverageRecorder(const core::GridGeometry& geometry, const core::TimeMapOptions& time_map,
                       int robot_count, double robot_radius_m);

  // A scan of any robot, at its true laser pose, stamped with simulated time.
  void onScan(const core::Pose2& T_world_laser, const core::Scan& scan, core::TimestampUs now_us);
  // The fork-lift changed a slot: its cells' age (if free now) counts from now, since no robot
  // can have seen the free cell before it was free.
  void onWorldChange(const core::CellWindow& window, core::TimestampUs now_us);
  // Every physics step: the robots' true poses.
  void onStep(const core::Pose2* poses, int count);
  // One row: statistics over the free cells of the current ground truth; robot_time_maps are
  // the robots' own time-maps (null entries skipped) for their mean.
  void sample(core::TimestampUs now_us, const core::TriStateGrid& truth,
              const std::vector<const core::TimeMap*>& robot_time_maps);

  std::string csv() const { return csv_; }
  // A picture of the ages now (as of the last sample): observable free cells from white (just
  // seen) through yellow and red to black (not seen for age_scale_s or more), never-seen cells
  // blue, the rest grey; row 0 = the top of the map.
  cv::Mat ageImage(const core::TriStateGrid& truth, double age_scale_s) const;
  // Means over the samples at or after warmup_s (and over all), worst values, contacts.
  std::string summaryYaml(double warmup_s) const;

 private:
  struct Row {
    double t_s;
    double mean_value;
    double max_age_s;
    double p95_age_s;
    double mean_age_s;
    std::int64_t never_seen;
  };
  core::TimeMap time_map_;
  core::ScanInserter inserter_;
  core::TimestampUs last_us_ = 0;  // simulated time starts at 0
  int robots_;
  double contact_m_;
  double close_m_;
  std::vector<std::uint8_t> touching_;  // per pair, for contact events
  std::vector<std::uint8_t> close_;     // per pair, for close calls
  std::int64_t contacts_ = 0;
  std::int64_t close_calls_ = 0;
  double min_distance_m_ = 1e9;         // since the start
  double min_distance_window_m_ = 1e9;  // since the last sample
  std::vector<float> ages_;
  std::vector<core::Pose2> poses_;   // latest true poses (onStep)
  std::vector<float> cell_age_;      // per cell at the last sample, -1: not observable free
  std::vector<float> free_since_s_;  // per cell: when it last became free (0: at the start)
  std::vector<double> g_since_;      // ... and the time-map's accumulator G then
  std::vector<std::uint8_t> never_;  // per cell at the last sample: not seen since free
  double last_sample_s_ = 0.0;
  std::vector<Row> rows_;
  std::string csv_;
};

}  // namespace deltamap::sim
