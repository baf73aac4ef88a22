#include "simulator/batch_runner/wander_brain.h"

#include <algorithm>
#include <cmath>

#include "core/common/check.h"

namespace deltamap::sim {

WanderBrain::WanderBrain(const BrainContext& context, const WanderOptions& options)
    : context_(context), options_(options), policy_(options, context.seed) {
  last_odometry_.pose = {};
  if (context.initial_map != nullptr && options.keep_time_map) {
    const core::GridGeometry& g = context.initial_map->geometry;
    map_ = std::make_unique<core::OccupancyGrid>(g, core::OccupancyGridOptions{});
    DELTAMAP_CHECK(map_->fromTriState(*context.initial_map).isOk());
    time_map_ = std::make_unique<core::TimeMap>(g, context.time_map);
    core::ScanInsertionOptions insertion;
    insertion.update_occupancy = false;  // M0 is kept as it is; only the time-map learns
    inserter_ = std::make_unique<core::ScanInserter>(g, insertion);
  }
}

core::Result<WanderOptions> parseWanderOptions(const YAML::Node& n,
                                               const std::vector<std::string>& other_keys,
                                               YAML::Node* others) {
  WanderOptions o;
  try {
    if (n && n.IsMap()) {
      for (const auto& kv : n) {
        const std::string key = kv.first.as<std::string>();
        if (key == "keep_time_map") {
          o.keep_time_map = kv.second.as<bool>();
          continue;
        }
        if (std::find(other_keys.begin(), other_keys.end(), key) != other_keys.end()) {
          if (others != nullptr) (*others)[key] = kv.second;
          continue;
        }
        double* field = key == "cruise_v_mps"           ? &o.cruise_v_mps
                        : key == "turn_w_radps"         ? &o.turn_w_radps
                        : key == "avoid_distance_m"     ? &o.avoid_distance_m
                        : key == "stop_distance_m"      ? &o.stop_distance_m
                        : key == "front_half_angle_deg" ? &o.front_half_angle_deg
                        : key == "wander_change_s"      ? &o.wander_change_s
                        : key == "scan_period_s"        ? &o.scan_period_s
                                                        : nullptr;
        if (field == nullptr) {
          return core::invalidArgument("brain_options: unknown key '" + key + "'");
        }
        *field = kv.second.as<double>();
      }
    } else if (n && !n.IsNull()) {
      return core::invalidArgument("brain_options: expected a mapping");
    }
  } catch (const YAML::Exception& e) {
    return core::invalidArgument(std::string("brain_options: ") + e.what());
  }
  core::Status v = o.validate();
  if (!v) return v;
  return o;
}

core::Result<std::unique_ptr<RobotBrain>> WanderBrain::create(const BrainContext& context) {
  auto o = parseWanderOptions(context.options, {}, nullptr);
  if (!o) return core::invalidArgument("wander " + o.status().message());
  return std::unique_ptr<RobotBrain>(new WanderBrain(context, *o));
}

void WanderBrain::onOdometry(const core::Odometry& odometry) { last_odometry_ = odometry; }

core::Pose2 WanderBrain::estimatedPose() const {
  return context_.T_world_odom.compose(last_odometry_.pose);
}

void WanderBrain::onScan(const core::Scan& scan, const core::Odometry& odometry) {
  last_odometry_ = odometry;
  if (time_map_ != nullptr) {
    if (last_scan_us_ >= 0 && scan.stamp_us > last_scan_us_) {
      time_map_->step(core::usToSeconds(scan.stamp_us - last_scan_us_));
    }
    last_scan_us_ = scan.stamp_us;
    inserter_->insert(estimatedPose().compose(context_.T_robot_laser), scan, map_.get(),
                      time_map_.get());
  }
  policy_.onScan(scan);
}

void WanderBrain::velocityCommand(double* v_mps, double* w_radps) {
  policy_.command(v_mps, w_radps);
}

}  // namespace deltamap::sim
