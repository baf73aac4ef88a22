#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "core/coverage/wavefront_planner.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "core/types/time.h"

namespace deltamap::core {

struct PathFollowerOptions {
  double max_v_mps = 0.5;
  double max_w_radps = 1.0;
  double max_accel_mps2 = 0.3;
  double max_decel_mps2 = 0.6;
  double max_angular_accel_radps2 = 2.0;
  double lookahead_m = 0.8;        // pure-pursuit carrot distance along the path
  double goal_tolerance_m = 0.4;   // reached when the robot is this close to the last point
  double turn_in_place_rad = 1.0;  // heading error above which the robot turns on the spot
  double heading_gain = 1.5;       // w = gain * heading error (rad/s per rad) when turning
  // Reactive avoidance: a laser return closer than robot_radius_m + avoid_margin_m to the disk
  // swept along a candidate arc blocks that arc from where it would be touched; a command is
  // admissible only if the robot can stop (max_decel_mps2) stop_buffer_m before that point.
  double robot_radius_m = 0.25;
  double avoid_margin_m = 0.08;
  // Returns the map does not explain (more than static_tolerance_m from its obstacles: another
  // robot, a person, a new container) are kept dynamic_margin_m clear instead, since they may
  // move towards the robot. Without a map (setStaticMap) every return counts as static.
  double dynamic_margin_m = 0.25;
  double static_tolerance_m = 0.10;
  double stop_buffer_m = 0.05;
  // The robot must stop within this share of the free distance: the rest is left for an
  // obstacle coming towards it at most as fast (another robot doing the same).
  double stop_share = 0.5;
  double horizon_s = 2.5;  // arcs are checked this long ahead (at least the stopping distance)
  // Returns within memory_radius_m are remembered (map frame) for memory_s and checked while
  // they are outside the laser's field of view (beside and behind the robot, where a turn
  // would sweep the disk into a corner it passed).
  double memory_s = 3.0;
  double memory_radius_m = 1.5;
  int v_samples = 5;  // candidate commands in the dynamic window
  int w_samples = 11;
  // Give up (kBlocked) when the desired motion stays inadmissible this long, or when the
  // remaining path has not shrunk by progress_min_m for progress_timeout_s.
  double blocked_timeout_s = 4.0;
  double progress_timeout_s = 20.0;
  double progress_min_m = 0.5;
  double min_speed_mps = 0.05;  // slower than this counts as not moving
  // Laser returns within this distance ahead of the robot are reported when it gives up, for the
  // planner's temporary obstacles.
  double blocking_report_m = 2.0;
  int max_path_points = 4096;  // path capacity reserved at construction
  Status validate() const;
};

enum class FollowerState : std::uint8_t { kIdle, kFollowing, kReached, kBlocked };
const char* followerStateName(FollowerState state);

// Drives a robot along a planned path (paper §4: the wavefront's path) with velocity and
// acceleration limits: pure pursuit towards a carrot on the path, and a dynamic window of
// commands reachable within one control period, each checked against the current laser scan
// (things the map does not know yet: a new container, another robot, a person). The command
// nearest to the pursuit command among those the robot can stop on in time is taken. When the
// wanted motion stays impossible, or the path stops shrinking, it gives up (kBlocked) and
// reports the laser returns that blocked it, so the caller replans around them. Allocation-free
// after construction (the path is copied into reserved storage).
class PathFollower {
 public:
  explicit PathFollower(const PathFollowerOptions& options);

  const PathFollowerOptions& options() const { return options_; }

  // The map's clearance (metres from each cell to the nearest obstacle, row-major over
  // geometry, e.g. WavefrontPlanner::clearance()) to tell static returns from the rest. The
  // pointer must stay valid; null: none.
  void setStaticMap(const GridGeometry& geometry, const float* clearance_m) {
    static_geometry_ = geometry;
    static_clearance_ = clearance_m;
  }

  // Starts following a path (map frame). Refuses an empty path or one longer than
  // max_path_points (state unchanged). Keeps the current command (no jump in speed).
  Status setPath(const Path& path, TimestampUs now_us);
  // Stops following (state kIdle); the next commands brake to zero.
  void clear();
  FollowerState state() const { return state_; }

  // One control step on a scan: pose estimate T_map_robot, the scan (laser frame) with the
  // laser mount T_robot_laser, the time of the scan. Writes the command and returns the state.
  // In states other than kFollowing the command brakes to a stop within the limits.
  FollowerState update(const Pose2& T_map_robot, const Scan& scan, const Pose2& T_robot_laser,
                       TimestampUs now_us, double* v_mps, double* w_radps);

  // A safe version of a command that some other policy wants (the wander when there is no
  // goal): the command of the dynamic window nearest to it among those the scan allows, with
  // the limits and checks of update(); reversing (blind: the laser looks ahead) becomes 0.
  // Does not change the follower's state.
  void filterCommand(double v_want, double w_want, const Pose2& T_map_robot, const Scan& scan,
                     const Pose2& T_robot_laser, TimestampUs now_us, double* v_mps,
                     double* w_radps);

  // Remaining path length from the robot's projection on the path (metres).
  double remainingM() const { return remaining_m_; }
  const PathPoint& goal() const { return path_[static_cast<std::size_t>(path_size_ - 1)]; }
  // Laser returns (map frame) that blocked the robot when it gave up: x0, y0, x1, y1, ...
  const double* blockingPoints() const { return blocking_.data(); }
  int blockingCount() const { return blocking_count_; }

  // Arc length (metres) a robot at the origin of its frame can drive on the arc (v, w) before
  // its disk of radius clearance_m touches one of the points (robot frame, x forward); capped at
  // max_m. A point already closer than clearance_m blocks motion that brings it more than 5 mm
  // closer or within hard_m. Rotation on the spot (v = 0) is always free. Exposed for tests.
  static double freeDistance(double v_mps, double w_radps, const double* points_xy, int count,
                             double clearance_m, double hard_m, double max_m);

 private:
  void projectOnPath(double x, double y);
  // The scan's returns and the remembered ones outside its field of view, in the robot frame.
  void loadScan(const Pose2& T_map_robot, const Scan& scan, const Pose2& T_robot_laser,
                TimestampUs now_us);
  // The dynamic window's command for a wanted (v_des, w_des): the wanted one when the scan
  // allows it (returns true), else the admissible one making most progress towards (lx, ly)
  // (robot frame) when dist > 0, or nearest the wanted one.
  bool chooseCommand(double v_des, double w_des, double dt, double lx, double ly, double dist,
                     double* v, double* w) const;
  void carrot(double* cx, double* cy) const;

  PathFollowerOptions options_;
  std::vector<PathPoint> path_;
  std::vector<double> cumulative_;  // path length up to each point
  int path_size_ = 0;
  int segment_ = 0;       // current segment (path_[segment_] -> path_[segment_ + 1])
  double along_m_ = 0.0;  // arc length of the robot's projection on the path
  double remaining_m_ = 0.0;
  FollowerState state_ = FollowerState::kIdle;
  double v_cmd_ = 0.0, w_cmd_ = 0.0;
  TimestampUs last_us_ = -1;
  double obstructed_s_ = 0.0;
  double best_remaining_m_ = 0.0;
  TimestampUs progress_us_ = 0;
  static constexpr int kMemory = 4096;
  // Obstacles in the robot frame: explained by the map (static) or not (dynamic).
  std::array<double, 2 * (kMaxBeams + kMemory)> points_{};
  int point_count_ = 0;
  std::array<double, 2 * (kMaxBeams + kMemory)> dynamic_points_{};
  int dynamic_count_ = 0;
  GridGeometry static_geometry_;
  const float* static_clearance_ = nullptr;
  bool isStatic(double map_x, double map_y) const;
  void addPoint(double x, double y, double map_x, double map_y);
  struct Remembered {
    double x_m = 0.0, y_m = 0.0;  // map frame
    TimestampUs stamp_us = -1;
  };
  std::array<Remembered, kMemory> memory_{};
  int memory_next_ = 0;
  std::array<double, 2 * kMaxBeams> blocking_{};
  int blocking_count_ = 0;
  Pose2 pose_;
};

}  // namespace deltamap::core
