#include "core/matching/pose_tracker.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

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
  if (relocalize_every_scans < 0 || !(relocalize_window_m >= 0.0 && relocalize_window_m <= 20.0) ||
      !(relocalize_window_rad >= 0.0 && relocalize_window_rad <= 3.2) ||
      !(relocalize_step_m > 0.0 && relocalize_step_m <= 5.0) ||
      !(relocalize_step_rad > 0.0 && relocalize_step_rad <= 1.0) ||
      !(relocalize_max_ambiguity > 0.0 && relocalize_max_ambiguity <= 1.0)) {
    return invalidArgument(
        "pose_tracker relocalisation: every_scans >= 0, window_m in [0, 20], window_rad in [0, "
        "3.2], steps > 0, max_ambiguity in (0, 1]");
  }
  if (relocalize_every_scans > 0 && (relocalize_window_m / relocalize_step_m > 100.0 ||
                                     relocalize_window_rad / relocalize_step_rad > 100.0)) {
    return invalidArgument("pose_tracker relocalisation: more than 100 steps each side");
  }
  if (!(degeneracy_ratio >= 0.0 && degeneracy_ratio < 1.0)) {
    return invalidArgument("pose_tracker.degeneracy_ratio must be in [0, 1)");
  }
  if (odometry_window_scans < 0 || odometry_window_scans > 64 || !(odometry_window_abs_m > 0.0) ||
      !(odometry_window_rel >= 0.0) || !(odometry_window_rad > 0.0) ||
      !std::isfinite(odometry_window_abs_m) || !std::isfinite(odometry_window_rel) ||
      !std::isfinite(odometry_window_rad)) {
    return invalidArgument(
        "pose_tracker odometry watchdog: window_scans in [0, 64], abs_m > 0, rel >= 0, rad > 0");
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
  window_count_ = 0;
  window_next_ = 0;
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

bool PoseTracker::odometryWatchdog(const Pose2& T_odom_robot) {
  const int n = options_.odometry_window_scans;
  if (n <= 0) return false;
  window_est_[static_cast<std::size_t>(window_next_)] = estimate_.T_map_robot;
  window_odom_[static_cast<std::size_t>(window_next_)] = T_odom_robot;
  window_next_ = (window_next_ + 1) % n;
  if (window_count_ < n) {
    ++window_count_;
    if (window_count_ < n) return false;
  }
  // The oldest entry of the full ring is the next slot to be written.
  const Pose2& est0 = window_est_[static_cast<std::size_t>(window_next_)];
  const Pose2& odo0 = window_odom_[static_cast<std::size_t>(window_next_)];
  const Pose2 odo_delta = odo0.between(T_odom_robot);
  const Pose2 est_delta = est0.between(estimate_.T_map_robot);
  const Pose2 diff = odo_delta.between(est_delta);
  const double distance = std::hypot(odo_delta.x_m, odo_delta.y_m);
  if (std::hypot(diff.x_m, diff.y_m) <=
          options_.odometry_window_abs_m + options_.odometry_window_rel * distance &&
      std::abs(diff.theta_rad) <= options_.odometry_window_rad) {
    return false;
  }
  estimate_.T_map_robot = est0.compose(odo_delta);
  estimate_.corrected = false;
  ++watchdog_trips_;
  window_count_ = 0;
  window_next_ = 0;
  return true;
}

bool PoseTracker::relocalize(const LikelihoodField& field, const Pose2& guess,
                             ScanMatchResult* found) {
  ++relocalize_searches_;
  const int nx =
      static_cast<int>(std::floor(options_.relocalize_window_m / options_.relocalize_step_m));
  const int na =
      static_cast<int>(std::floor(options_.relocalize_window_rad / options_.relocalize_step_rad));
  // Best and best distinct (≥ 4 steps away in translation or heading) scores.
  double best = -1.0, rival = -1.0;
  Pose2 best_pose = guess;
  int bi = 0, bj = 0, bk = 0;
  // Two passes: the first finds the best pose, the second the best distinct from it.
  for (int pass = 0; pass < 2; ++pass) {
    for (int k = -na; k <= na; ++k) {
      const double theta = guess.theta_rad + k * options_.relocalize_step_rad;
      const double c = std::cos(theta), sn = std::sin(theta);
      for (int j = -nx; j <= nx; ++j) {
        for (int i = -nx; i <= nx; ++i) {
          if (pass == 1 && std::abs(i - bi) < 4 && std::abs(j - bj) < 4 && std::abs(k - bk) < 4) {
            continue;
          }
          const double x = guess.x_m + i * options_.relocalize_step_m;
          const double y = guess.y_m + j * options_.relocalize_step_m;
          double sum = 0.0;
          for (int p = 0; p < points_.count; ++p) {
            const double px = points_.x_m[static_cast<std::size_t>(p)];
            const double py = points_.y_m[static_cast<std::size_t>(p)];
            sum += field.likelihood(x + c * px - sn * py, y + sn * px + c * py);
          }
          const double score = sum / points_.count;
          if (pass == 0 && score > best) {
            best = score;
            best_pose = {x, y, theta};
            bi = i;
            bj = j;
            bk = k;
          } else if (pass == 1 && score > rival) {
            rival = score;
          }
        }
      }
    }
  }
  if (!(best > 0.0) || rival >= options_.relocalize_max_ambiguity * best) return false;
  if (!matcher_.match(field, best_pose, points_, found)) return false;
  return found->near_fraction >= options_.recover_quality;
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
    if (acceptable && options_.degeneracy_ratio > 0.0) {
      // Weakest translational direction of the scan's own information.
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(
          match_.point_information.topLeftCorner<2, 2>());
      if (eig.info() == Eigen::Success && eig.eigenvalues()(1) > 0.0 &&
          eig.eigenvalues()(0) < options_.degeneracy_ratio * eig.eigenvalues()(1)) {
        const Eigen::Vector2d v = eig.eigenvectors().col(0);
        const Eigen::Vector2d d(match_.T_map_robot.x_m - predicted.x_m,
                                match_.T_map_robot.y_m - predicted.y_m);
        const double along = v.dot(d);
        match_.T_map_robot.x_m -= along * v.x();
        match_.T_map_robot.y_m -= along * v.y();
        ++degenerate_scans_;
      }
    }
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

  // A lost robot searches a window around its estimate now and then.
  if (estimate_.state == TrackingState::kLost && options_.relocalize_every_scans > 0 &&
      points_.count >= options_.min_points &&
      ++lost_scans_ % options_.relocalize_every_scans == 0) {
    ScanMatchResult found;
    if (relocalize(*field, estimate_.T_map_robot, &found)) {
      estimate_.T_map_robot = found.T_map_robot;
      estimate_.covariance = found.covariance;
      estimate_.corrected = true;
      estimate_.quality = found.near_fraction;
      estimate_.mean_likelihood = found.mean_likelihood;
      good = true;
      ++relocalizations_;
    }
  }
  if (estimate_.state != TrackingState::kLost) lost_scans_ = 0;
  // The watchdog's window holds tracked scans only: a relocalisation or recovery starts anew.
  if (estimate_.state != TrackingState::kTracking) {
    window_count_ = 0;
    window_next_ = 0;
  }

  if (estimate_.state == TrackingState::kTracking && odometryWatchdog(T_odom_robot)) {
    good = false;
    bad_streak_ = options_.lost_after_bad_scans;  // lost now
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
