#pragma once

#include <Eigen/Core>

#include <array>
#include <cstdint>

#include "core/grid/occupancy_grid.h"
#include "core/matching/ceres_scan_matcher.h"
#include "core/matching/likelihood_field.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"

namespace deltamap::core {

// Sensor mounting, matching and lost / recovered thresholds of the pose tracker.
struct PoseTrackerOptions {
  Pose2 T_robot_laser;  // laser mounting pose on the robot
  int beam_stride = 3;  // use every n-th beam for matching (361 beams → 121)
  CeresScanMatcherOptions matcher;
  // A match whose near fraction is below this is "bad"; its correction is not applied
  // (odometry only) and it counts toward the lost state.
  double bad_quality = 0.35;
  int lost_after_bad_scans = 5;  // this many consecutive bad scans: lost
  // Hysteresis: while lost, this many consecutive matches at or above recover_quality recover.
  double recover_quality = 0.55;
  int recover_after_good_scans = 3;
  int min_points = 20;  // fewer endpoints than this: no correction (the scan counts as bad)
  // Beyond the paper: while tracking, with the map given, a beam is matched only when its
  // range agrees with the range expected at the predicted pose (ray cast in the map) within
  // consistency_abs_m + consistency_rel · expected. A moved container is exactly what the map
  // does not explain: its faces would drag the pose along a corridor, where the walls leave
  // that direction to odometry. 0 matches every beam.
  double consistency_abs_m = 0.25;
  double consistency_rel = 0.03;
  // Fewer consistent beams than this fraction of the candidates (the prediction itself is
  // off): every beam is matched.
  double min_consistent_fraction = 0.4;
  // Beyond the paper: relocalisation of a lost robot. Every relocalize_every_scans scans while
  // lost, the poses of a window around the estimate (±relocalize_window_m, ±relocalize_window_rad,
  // steps relocalize_step_m / relocalize_step_rad) are scored by the mean endpoint likelihood;
  // the best one seeds a match, which is taken when its quality reaches recover_quality and no
  // distinct pose (≥ 4 steps away) scores within relocalize_max_ambiguity of it. The
  // recovery hysteresis then runs as usual. 0 scans disables.
  int relocalize_every_scans = 20;
  double relocalize_window_m = 2.0;
  double relocalize_window_rad = 0.5;
  double relocalize_step_m = 0.20;
  double relocalize_step_rad = 0.05;
  double relocalize_max_ambiguity = 0.9;
  // Beyond the paper: odometry watchdog. Over the last odometry_window_scans scans, the
  // estimate's motion may differ from the odometry's by at most odometry_window_abs_m +
  // odometry_window_rel · distance and odometry_window_rad: wheel odometry is good over a few
  // seconds, so a larger difference means the matcher locked onto a wrong place (it can hold
  // the estimate still while the robot drives on, with a good match quality). The corrections
  // of the window are then dropped (the estimate continues from the window's start by
  // odometry) and the tracker reports itself lost. 0 scans disables.
  // Beyond the paper: degeneracy-aware correction (after Zhang et al., ICRA 2016). When the
  // scan's translational information in its weakest direction is below degeneracy_ratio of the
  // strongest (a corridor: walls fix the cross-track position, nothing fixes the along-track
  // one but a few stray endpoints), the correction along that direction is dropped and
  // odometry carries it. 0 disables. At 0.1 a filled notch or an opened hole in a block face
  // (10-30 % of the information) still dragged the pose 0.2-0.3 m along the corridors of the
  // paper's world; at 0.3 the 2 h single-robot runs' mean error fell from 0.037-0.039 m to
  // 0.025-0.028 m (seeds 100-102), and a spur corrects x only once it is a large share.
  double degeneracy_ratio = 0.3;
  int odometry_window_scans = 20;
  double odometry_window_abs_m = 0.15;
  double odometry_window_rel = 0.05;
  double odometry_window_rad = 0.10;
  Status validate() const;
};

// Whether the tracker has a pose and trusts it.
enum class TrackingState { kUninitialized, kTracking, kLost };

// Name of a tracking state ("uninitialized", "tracking", "lost").
const char* trackingStateName(TrackingState state);

// What the tracker knows after a scan.
struct TrackingEstimate {
  Pose2 T_map_robot;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  double quality = 0.0;          // near fraction of the endpoints at the estimate, [0, 1]
  double mean_likelihood = 0.0;  // mean endpoint likelihood at the estimate
  bool corrected = false;        // the scan match was applied (false: odometry only)
  TrackingState state = TrackingState::kUninitialized;
};

// Position tracking (the paper assumes it, DESIGN.md "Pose tracking"): the odometry delta since
// the previous scan predicts, a scan-to-map match on the likelihood field corrects; a robot
// whose match quality stays bad for several scans reports itself lost, and recovers after
// several good matches. Allocation-free after construction.
class PoseTracker {
 public:
  // options must validate (DELTAMAP_CHECK).
  explicit PoseTracker(const PoseTrackerOptions& options);

  // Sets (or resets) the pose: T_map_robot at the moment odometry read T_odom_robot.
  void initialize(const Pose2& T_map_robot, const Pose2& T_odom_robot);
  // Processes one scan with the odometry pose at the scan's time. Without a field or before
  // initialize() the estimate only follows odometry (state kUninitialized). With `map`, the
  // beams the map does not explain at the prediction are left out of the match (see
  // PoseTrackerOptions::consistency_abs_m).
  const TrackingEstimate& onScan(const LikelihoodField* field, const Scan& scan,
                                 const Pose2& T_odom_robot, const OccupancyGrid* map = nullptr);
  // Beams matched in the last scan, and how many the consistency gate left out.
  int matchedBeams() const { return points_.count; }
  // Relocalisation searches run and taken (see PoseTrackerOptions::relocalize_every_scans).
  int relocalizationSearches() const { return relocalize_searches_; }
  int relocalizations() const { return relocalizations_; }
  // Scans whose along-track correction was dropped as degenerate.
  int degenerateScans() const { return degenerate_scans_; }
  // Times the odometry watchdog dropped a window of corrections.
  int watchdogTrips() const { return watchdog_trips_; }
  int inconsistentBeams() const { return inconsistent_; }

  const TrackingEstimate& estimate() const { return estimate_; }
  TrackingState state() const { return estimate_.state; }
  int consecutiveBadScans() const { return bad_streak_; }
  const PoseTrackerOptions& options() const { return options_; }

 private:
  PoseTrackerOptions options_;
  CeresScanMatcher matcher_;
  ScanPoints points_;
  ScanMatchResult match_;
  TrackingEstimate estimate_;
  Pose2 last_odom_;
  bool initialized_ = false;
  int bad_streak_ = 0;
  int good_streak_ = 0;
  int inconsistent_ = 0;
  int lost_scans_ = 0;
  int relocalize_searches_ = 0;
  int relocalizations_ = 0;
  int watchdog_trips_ = 0;
  int degenerate_scans_ = 0;
  // Ring of (estimate, odometry) after each scan, for the odometry watchdog.
  static constexpr int kMaxWindow = 64;
  std::array<Pose2, kMaxWindow> window_est_{};
  std::array<Pose2, kMaxWindow> window_odom_{};
  int window_count_ = 0;
  int window_next_ = 0;
  // Checks the estimate's motion over the window against odometry; on a trip, resets the
  // estimate from the window's start by odometry and returns true.
  bool odometryWatchdog(const Pose2& T_odom_robot);

  // Searches the relocalisation window around `guess`; true with *found when a match there is
  // good and unambiguous.
  bool relocalize(const LikelihoodField& field, const Pose2& guess, ScanMatchResult* found);
  std::array<std::uint8_t, kMaxBeams> keep_{};

  // Marks in keep_ the beams consistent with the map at T_map_robot; returns how many of the
  // candidate beams (every beam_stride-th with a return) are.
  int markConsistentBeams(const OccupancyGrid& map, const Pose2& T_map_robot, const Scan& scan,
                          int* candidates);
};

}  // namespace deltamap::core
