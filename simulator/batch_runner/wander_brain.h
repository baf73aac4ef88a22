#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/grid/scan_insertion.h"
#include "core/grid/time_map.h"
#include "core/motion/wander_policy.h"
#include "simulator/batch_runner/robot_brain.h"

namespace deltamap::sim {

// The wander policy lives in core/motion (shared with deltamapd); the brains use it by these
// names.
using WanderOptions = core::WanderOptions;
using WanderPolicy = core::WanderPolicy;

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
