#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/auction/auction_agent.h"
#include "core/coverage/coverage_goals.h"
#include "core/coverage/path_follower.h"
#include "core/coverage/wavefront_planner.h"
#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "core/types/time.h"

namespace deltamap::core {

struct CoverageMotionOptions {
  CoverageGoalsOptions goals;
  WavefrontPlannerOptions planner;
  PathFollowerOptions follower;
  AuctionOptions auction;  // self_id and team_ids: the robot and the rotation
  // The planner's copy of the map is refreshed this often (the map changes as Δ-mapping merges),
  // and before every new path.
  double map_refresh_s = 10.0;
  // A goal counts as covered before the robot arrives once, with the robot within
  // covered_reach_m, at least covered_fraction of the free cells within covered_radius_m of it
  // have a time-map value of covered_value or more (the laser has just seen the place, not only
  // the point); queued goals that another robot covered are released the same way.
  double covered_value = 0.95;
  double covered_reach_m = 3.0;
  double covered_radius_m = 2.5;
  double covered_fraction = 0.8;
  // When the follower gives up: add what blocked it to the planner and plan again, up to
  // max_replans times per goal; then the goal is abandoned.
  int max_replans = 3;
  // Temporary obstacles (laser returns that blocked the robot) are kept this long.
  double temporary_obstacle_s = 60.0;
  // A goal not reached within (path cost / max speed) * goal_time_factor + goal_time_slack_s is
  // abandoned.
  double goal_time_factor = 3.0;
  double goal_time_slack_s = 30.0;
  // While idle (no goal), the robot checks every idle_probe_s whether its own time-map has goals
  // nobody holds (for the "waiting while there are goals" figure).
  double idle_probe_s = 5.0;
  // A robot whose pose is not trusted for this long gives its goals back (abandons them).
  double lost_release_s = 20.0;
  Status validate() const;
};

// What the robot should do this scan.
enum class MotionMode : std::uint8_t {
  kFallback,  // no goal, no path, not started or not localized: the caller's own policy drives
  kCoverage,  // the command comes from the path follower
};

// Figures of one robot's coverage.
struct CoverageMotionStats {
  std::uint64_t goals_started = 0;
  std::uint64_t goals_reached = 0;    // the follower arrived
  std::uint64_t goals_covered = 0;    // seen from within covered_reach_m before arriving
  std::uint64_t goals_released = 0;   // queued goals another robot covered
  std::uint64_t goals_abandoned = 0;  // no path, blocked too often, or too slow
  std::uint64_t replans = 0;
  std::uint64_t paths_planned = 0;
  double idle_s = 0.0;                 // time without a goal since start()
  double max_idle_s = 0.0;             // longest stretch without a goal
  double max_idle_with_goals_s = 0.0;  // ... while the robot's own time-map had unheld goals
  double coverage_s = 0.0;             // time driven by the follower
};

// The paper's coverage motion (§4) for one robot: the auction (AuctionAgent) shares out goals
// from the time-map skeleton (CoverageGoals); the wavefront (WavefrontPlanner) plans a path to
// the active goal and prices bids; the PathFollower drives it with reactive avoidance, and when
// it is blocked the blocking returns become temporary obstacles for a new plan. With no goal,
// no path or no trusted pose the caller's fallback policy (the wander) drives. Pure: time,
// map, time-map, pose and scan come in as arguments; the auction's messages go through
// auction() (onCall / onBid / ... in, outbox out). Buffers are reserved at creation from the map
// geometry; the per-scan path allocates nothing (planning allocates only inside OpenCV).
class CoverageMotion final : private AuctionPlanner {
 public:
  static Result<std::unique_ptr<CoverageMotion>> create(const CoverageMotionOptions& options,
                                                        const GridGeometry& geometry);

  const CoverageMotionOptions& options() const { return options_; }
  AuctionAgent& auction() { return *auction_; }
  const AuctionAgent& auction() const { return *auction_; }

  // Starts covering (joins the auction's rotation).
  void start(TimestampUs now_us);
  bool started() const { return auction_->started(); }

  // One control step per scan: the robot's current map and time-map (the same geometry), its
  // pose estimate (pose_trusted false while tracking is lost: no bids, fallback motion), the
  // scan and laser mount, and the command the caller's fallback policy wants. Drives the
  // auction's timeouts too. Writes the command: the path follower's (kCoverage) or the
  // fallback's passed through the follower's safety filter (kFallback).
  MotionMode onScan(const OccupancyGrid& map, const TimeMap& time_map, const Pose2& T_map_robot,
                    bool pose_trusted, const Scan& scan, const Pose2& T_robot_laser,
                    TimestampUs now_us, double fallback_v_mps, double fallback_w_radps,
                    double* v_mps, double* w_radps);
  // The safety filter alone (before start()): the admissible command nearest to the wanted one,
  // with the map telling its static returns from the rest.
  void filter(const OccupancyGrid& map, double v_want, double w_want, const Pose2& T_map_robot,
              const Scan& scan, const Pose2& T_robot_laser, TimestampUs now_us, double* v_mps,
              double* w_radps);
  // The base reported a stall (the follower's plan did not foresee it): counts as blocked.
  void onStall(TimestampUs now_us);

  const CoverageMotionStats& stats() const { return stats_; }
  // The path being followed (empty when none), for pictures.
  const Path& path() const { return path_; }
  FollowerState followerState() const { return follower_.state(); }

 private:
  CoverageMotion(const CoverageMotionOptions& options, const GridGeometry& geometry);

  // AuctionPlanner: bids from the wavefront through the queue; goals from the time-map.
  double bidCost(const HeldGoal* queue, int queue_length, double x_m, double y_m) override;
  int proposeGoals(const double* held_xy, int held_count, int max_goals, double* xy) override;

  void refreshMap(TimestampUs now_us, bool force);
  bool planTo(const HeldGoal& goal, TimestampUs now_us);
  void finishActive(bool reached, TimestampUs now_us);
  void releaseCoveredQueue(TimestampUs now_us);
  void noteIdle(bool idle, TimestampUs now_us);
  // The share of free cells within covered_radius_m of (x, y) with value >= covered_value.
  double freshFraction(double x_m, double y_m) const;
  // Cells traversable and reachable from the robot (field from its pose): into reachable_.
  bool buildReachable();
  MotionMode step(const Scan& scan, const Pose2& T_robot_laser, TimestampUs now_us, double* v_mps,
                  double* w_radps);

  CoverageMotionOptions options_;
  GridGeometry geometry_;
  WavefrontPlanner planner_;
  CoverageGoals goals_;
  PathFollower follower_;
  std::unique_ptr<AuctionAgent> auction_;
  // The latest inputs (valid during onScan and the auction calls it makes).
  const OccupancyGrid* map_ = nullptr;
  const TimeMap* time_map_ = nullptr;
  Pose2 pose_;
  bool pose_trusted_ = false;
  std::vector<std::uint8_t> free_cells_;
  TimestampUs map_refreshed_us_ = -1;
  bool map_set_ = false;
  // The field currently in the planner (bids reuse it): its source, and map refresh count.
  bool field_cached_ = false;
  double field_x_ = 0.0, field_y_ = 0.0;
  std::uint64_t map_version_ = 0, field_version_ = 0;
  // The goal being driven to.
  bool has_active_ = false;
  std::int32_t active_owner_ = -1, active_goal_ = -1;
  TimestampUs active_since_us_ = 0;
  double active_limit_s_ = 0.0;
  int replans_ = 0;
  Path path_;
  // Temporary obstacles: a ring of (x, y, until).
  struct Blocked {
    double x_m = 0.0, y_m = 0.0;
    TimestampUs until_us = 0;
  };
  std::array<Blocked, 4 * kMaxBeams> blocked_{};
  int blocked_next_ = 0;
  std::vector<double> blocked_xy_;
  std::vector<CoverageGoal> proposal_;
  std::vector<std::uint8_t> reachable_;
  std::vector<CoverageGoal> probe_;
  // Idle bookkeeping.
  TimestampUs last_us_ = -1;
  bool idle_ = false;
  TimestampUs idle_since_us_ = 0;
  TimestampUs idle_goals_since_us_ = -1;  // since when goals were waiting while idle
  TimestampUs idle_probe_us_ = -1;
  bool stall_pending_ = false;
  TimestampUs untrusted_since_us_ = -1;
  CoverageMotionStats stats_;
};

}  // namespace deltamap::core
