#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/grid/scan_insertion.h"
#include "core/grid/time_map.h"
#include "simulator/batch_runner/robot_brain.h"
#include "simulator/sensors/sim_random.h"

namespace deltamap::sim {

// Parameters of the wander policy (from brain_options).
struct WanderOptions {
  double cruise_v_mps = 0.5;
  double turn_w_radps = 0.8;
  double avoid_distance_m = 1.2;  // start turning when something is this close ahead
  double stop_distance_m = 0.6;   // turn in place when something is this close ahead
  double front_half_angle_deg = 35.0;
  double wander_change_s = 8.0;  // mean time between random heading nudges
  bool keep_time_map = true;     // false: no map / time-map (pure policy, cheapest)
  core::Status validate() const;
};

// The paper's starting obstacle-avoidance policy on its own (shared by the brains): drive
// forward, turn away from near laser returns towards the side with more room, random nudges.
class WanderPolicy {
 public:
  WanderPolicy(const WanderOptions& options, std::uint64_t seed);
  // Updates the command from a scan.
  void onScan(const core::Scan& scan);
  // The base reported a stall: for a second, turn while backing off (way ahead blocked) or
  // creeping forward (way ahead clear).
  void onStall() { stall_escape_ = 10; }
  void command(double* v_mps, double* w_radps) const {
    *v_mps = v_;
    *w_radps = w_;
  }

 private:
  WanderOptions options_;
  SimRandom random_;
  double v_ = 0.0, w_ = 0.0;
  int turn_sign_ = 1;
  double nudge_w_ = 0.0;
  int nudge_scans_ = 0;
  int stall_escape_ = 0;
};

// Reads WanderOptions from a brain_options node (unknown keys are errors).
core::Result<WanderOptions> parseWanderOptions(const YAML::Node& node,
                                               const std::vector<std::string>& other_keys,
                                               YAML::Node* others);

// The paper's starting policy: drive forward, turn away from near laser returns. Estimated
// pose = odometry (no localization); keeps the initial map M0 unchanged and updates a time-map
// from its scans at the estimated pose, so maps, time-maps and acceptance can be scored before
// the Δ-mapping pipeline exists.
class WanderBrain final : public RobotBrain {
 public:
  WanderBrain(const BrainContext& context, const WanderOptions& options);
  static core::Result<std::unique_ptr<RobotBrain>> create(const BrainContext& context);

  void onScan(const core::Scan& scan, const core::Odometry& odometry) override;
  void onOdometry(const core::Odometry& odometry) override;
  core::Pose2 estimatedPose() const override;
  void velocityCommand(double* v_mps, double* w_radps) override;
  const core::OccupancyGrid* map() const override { return map_.get(); }
  const core::TimeMap* timeMap() const override { return time_map_.get(); }
  void onStall() override { policy_.onStall(); }

 private:
  BrainContext context_;
  WanderOptions options_;
  WanderPolicy policy_;
  core::Odometry last_odometry_;
  std::unique_ptr<core::OccupancyGrid> map_;
  std::unique_ptr<core::TimeMap> time_map_;
  std::unique_ptr<core::ScanInserter> inserter_;
  core::TimestampUs last_scan_us_ = -1;
};

}  // namespace deltamap::sim
