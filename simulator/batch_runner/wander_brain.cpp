#include "simulator/batch_runner/wander_brain.h"

#include <algorithm>
#include <cmath>

#include "core/common/check.h"

namespace deltamap::sim {
namespace {
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
}

core::Status WanderOptions::validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(cruise_v_mps) || !positive(turn_w_radps) || !positive(stop_distance_m) ||
      !positive(avoid_distance_m) || !positive(front_half_angle_deg) ||
      !positive(wander_change_s)) {
    return core::invalidArgument("wander brain options must all be positive");
  }
  if (avoid_distance_m <= stop_distance_m) {
    return core::invalidArgument("wander: avoid_distance_m must exceed stop_distance_m");
  }
  return core::Status::ok();
}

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

WanderPolicy::WanderPolicy(const WanderOptions& options, std::uint64_t seed)
    : options_(options), random_(seed ^ 0x3a9d3ULL) {}

void WanderPolicy::onScan(const core::Scan& scan) {
  const double half = options_.front_half_angle_deg * kDegToRad;
  double front = scan.range_max_m, left_sum = 0.0, right_sum = 0.0;
  for (int i = 0; i < scan.beam_count; ++i) {
    if (scan.flags[i] & (core::kBeamInvalid | core::kBeamDazzle)) continue;
    const double r = scan.hasReturn(i) ? scan.ranges_m[i] : scan.range_max_m;
    const double a = scan.angle(i);
    if (std::abs(a) <= half) front = std::min(front, r);
    if (a > 0.0) left_sum += std::min(r, 4.0);
    if (a < 0.0) right_sum += std::min(r, 4.0);
  }

  if (stall_escape_ > 0) {
    // Blocked: back off only when the way ahead is blocked too (the laser cannot see behind,
    // and whatever stopped us may be there), otherwise creep forward away from it.
    --stall_escape_;
    v_ = front < options_.stop_distance_m ? -0.15 : 0.15;
    w_ = turn_sign_ * options_.turn_w_radps;
    return;
  }
  const bool obstacle = front < options_.avoid_distance_m;
  if (!obstacle) {
    // Pick the turning side afresh next time something comes up.
    turn_sign_ = left_sum >= right_sum ? 1 : -1;
    const double scan_period_s = 0.1;
    if (nudge_scans_ > 0) {
      --nudge_scans_;
    } else if (random_.uniform() < scan_period_s / options_.wander_change_s) {
      nudge_w_ = (random_.uniform() * 2.0 - 1.0) * 0.5 * options_.turn_w_radps;
      nudge_scans_ = 5 + static_cast<int>(random_.below(20));
    } else {
      nudge_w_ = 0.0;
    }
    v_ = options_.cruise_v_mps;
    w_ = nudge_w_;
    return;
  }
  if (front < options_.stop_distance_m) {
    v_ = 0.0;
    w_ = turn_sign_ * options_.turn_w_radps;
    return;
  }
  const double k =
      (front - options_.stop_distance_m) / (options_.avoid_distance_m - options_.stop_distance_m);
  v_ = options_.cruise_v_mps * std::clamp(k, 0.2, 1.0);
  w_ = turn_sign_ * options_.turn_w_radps;
}

void WanderBrain::velocityCommand(double* v_mps, double* w_radps) {
  policy_.command(v_mps, w_radps);
}

}  // namespace deltamap::sim
