#include "core/matching/pose_tracker.h"

#include <algorithm>
#include <cmath>

#include "core/common/check.h"
#include "core/grid/ray_tracer.h"

namespace deltamap::core {

Status PoseTrackerOptions::validate() const {
  if (!T_robot_laser.isFinite()) return invalidArgument("pose_tracker.T_robot_laser is not finite");
  if (beam_stride < 1 || beam_stride > kMaxBeams) {
    return invalidArgument("pose_tracker.beam_stride must be in [1, 401]");
  }
  Status s = matcher.validate();
  if (!s) return s;
  if (!(bad_quality >= 0.0 && bad_quality <= 1.0 && recover_quality >= bad_quality &&
        recover_quality <= 1.0)) {
    return invalidArgument(
        "pose_tracker quality thresholds must satisfy 0 <= bad_quality <= recover_quality <= 1");
  }
  if (lost_after_bad_scans < 1 || recover_after_good_scans < 1) {
    return invalidArgument("pose_tracker lost / recover scan counts must be >= 1");
  }
  if (!std::isfinite(consistency_abs_m) || consistency_abs_m < 0.0 ||
      !std::isfinite(consistency_rel) || consistency_rel < 0.0 ||
      !(min_consistent_fraction >= 0.0 && min_consistent_fraction <= 1.0)) {
    return invalidArgument(
        "pose_tracker consistency gate: consistency_abs_m, consistency_rel >= 0 and "
        "min_consistent_fraction in [0, 1]");
  }
  if (min_points < 3 || min_points > kMaxBeams) {
    return invalidArgument("pose_tracker.min_points must be in [3, 401]");
  }
  return Status::ok();
}

const char* trackingStateName(TrackingState state) {
  switch (state) {
    case TrackingState::kUninitialized:
      return "uninitialized";
    case TrackingState::kTracking:
      return "tracking";
    case TrackingState::kLost:
      return "lost";
  }
  return "unknown";
}

PoseTracker::PoseTracker(const PoseTrackerOptions& options)
    : options_(options), matcher_(options.matcher) {
  DELTAMAP_CHECK(options_.validate().isOk());
}

void PoseTracker::initialize(const Pose2& T_map_robot, const Pose2& T_odom_robot) {
  estimate_ = TrackingEstimate();
  estimate_.T_map_robot = T_map_robot;
  estimate_.state = TrackingState::kTracking;
  last_odom_ = T_odom_robot;
  initialized_ = true;
  bad_streak_ = 0;
  good_streak_ = 0;
}

int PoseTracker::markConsistentBeams(const OccupancyGrid& map, const Pose2& T_map_robot,
                                     const Scan& scan, int* candidates) {
  const Pose2 laser = T_map_robot.compose(options_.T_robot_laser);
  const int step = std::max(1, options_.beam_stride);
  const int n = std::min(scan.beam_count, kMaxBeams);
  int consistent = 0;
  *candidates = 0;
  for (int i = 0; i < n; i += step) {
    keep_[static_cast<std::size_t>(i)] = 0;
    if (!scan.hasReturn(i)) continue;
    ++*candidates;
    const double r = scan.ranges_m[static_cast<std::size_t>(i)];
    const RayCastResult expected =
        castRay(map, laser.x_m, laser.y_m, laser.theta_rad + scan.angle(i), scan.range_max_m);
    bool ok;
    if (expected.hit) {
      ok = std::abs(r - expected.range_m) <=
           options_.consistency_abs_m + options_.consistency_rel * expected.range_m;
    } else {
      // No surface expected: a return out of known free space is something new; out of unknown
      // space or beyond the map it cannot be judged.
      ok = !expected.all_known || expected.left_grid;
    }
    if (ok) {
      keep_[static_cast<std::size_t>(i)] = 1;
      ++consistent;
    }
  }
  return consistent;
}

const TrackingEstimate& PoseTracker::onScan(const LikelihoodField* field, const Scan& scan,
                                            const Pose2& T_odom_robot, const OccupancyGrid* map) {
  if (!T_odom_robot.isFinite()) return estimate_;
  // Prediction: apply the odometry delta since the previous scan to the last estimate.
  const Pose2 delta = last_odom_.between(T_odom_robot);
  last_odom_ = T_odom_robot;
  const Pose2 predicted = estimate_.T_map_robot.compose(delta);
  estimate_.T_map_robot = predicted;
  estimate_.corrected = false;
  if (!initialized_ || field == nullptr) return estimate_;

  inconsistent_ = 0;
  const bool gate = map != nullptr && options_.consistency_abs_m > 0.0 &&
                    estimate_.state == TrackingState::kTracking;
  int candidates = 0;
  const int consistent = gate ? markConsistentBeams(*map, predicted, scan, &candidates) : 0;
  if (gate && consistent >= options_.min_points &&
      consistent >= options_.min_consistent_fraction * candidates) {
    points_.fromScan(scan, options_.T_robot_laser, options_.beam_stride, keep_.data());
    inconsistent_ = candidates - consistent;
  } else {
    points_.fromScan(scan, options_.T_robot_laser, options_.beam_stride);
  }
  bool good = false;
  if (points_.count >= options_.min_points && matcher_.match(*field, predicted, points_, &match_)) {
    const bool acceptable = match_.near_fraction >= options_.bad_quality;
    if (acceptable) {
      estimate_.T_map_robot = match_.T_map_robot;
      estimate_.covariance = match_.covariance;
      estimate_.corrected = true;
      estimate_.quality = match_.near_fraction;
      estimate_.mean_likelihood = match_.mean_likelihood;
    } else {
      // Keep the prediction; report the quality found there.
      matcher_.score(*field, predicted, points_, &estimate_.mean_likelihood, &estimate_.quality);
    }
    good = acceptable;
  } else {
    estimate_.quality = 0.0;
    estimate_.mean_likelihood = 0.0;
  }
  if (!estimate_.corrected) {
    // Odometry only: grow the uncertainty with the distance travelled (a crude 5 % / 2° per m).
    const double travel = std::hypot(delta.x_m, delta.y_m);
    const double sxy = 0.05 * travel, sth = 0.035 * travel + 0.05 * std::abs(delta.theta_rad);
    estimate_.covariance(0, 0) += sxy * sxy;
    estimate_.covariance(1, 1) += sxy * sxy;
    estimate_.covariance(2, 2) += sth * sth;
  }

  // Lost / recovered with hysteresis.
  bad_streak_ = good ? 0 : bad_streak_ + 1;
  const bool recovering = good && estimate_.quality >= options_.recover_quality;
  good_streak_ = recovering ? good_streak_ + 1 : 0;
  if (estimate_.state == TrackingState::kTracking && bad_streak_ >= options_.lost_after_bad_scans) {
    estimate_.state = TrackingState::kLost;
  } else if (estimate_.state == TrackingState::kLost &&
             good_streak_ >= options_.recover_after_good_scans) {
    estimate_.state = TrackingState::kTracking;
  }
  return estimate_;
}

}  // namespace deltamap::core
