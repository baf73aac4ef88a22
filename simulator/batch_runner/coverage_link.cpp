#include "simulator/batch_runner/coverage_link.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>

#include "hal/lcm/auction_codec.h"
#include "simulator/dynamics/diff_drive.h"

namespace deltamap::sim {
core::Result<CoverageBrainOptions> parseCoverageOptions(const YAML::Node& node,
                                                        const BrainContext& context) {
  CoverageBrainOptions o;
  core::CoverageMotionOptions& m = o.motion;
  m.planner.robot_radius_m = DiffDriveOptions{}.robot_radius_m;
  m.auction.self_id = context.robot_index;
  m.auction.team_ids.clear();
  for (int i = 0; i < context.robot_count; ++i) m.auction.team_ids.push_back(i);
  try {
    if (node && !node.IsNull()) {
      if (!node.IsMap()) return core::invalidArgument("coverage: expected a mapping");
      // One table of the keys a scenario may set (name -> where it goes).
      std::map<std::string, std::function<void(const YAML::Node&)>> keys = {
          {"enabled", [&](const YAML::Node& v) { o.enabled = v.as<bool>(); }},
          {"robot_radius_m",
           [&](const YAML::Node& v) { m.planner.robot_radius_m = v.as<double>(); }},
          {"start_s", [&](const YAML::Node& v) { o.start_s = v.as<double>(); }},
          {"reliability_threshold",
           [&](const YAML::Node& v) { m.goals.reliability_threshold = v.as<double>(); }},
          {"threshold_quantile",
           [&](const YAML::Node& v) { m.goals.threshold_quantile = v.as<double>(); }},
          {"max_threshold", [&](const YAML::Node& v) { m.goals.max_threshold = v.as<double>(); }},
          {"goal_snap_m", [&](const YAML::Node& v) { m.goals.goal_snap_m = v.as<double>(); }},
          {"min_goal_separation_m",
           [&](const YAML::Node& v) { m.goals.min_goal_separation_m = v.as<double>(); }},
          {"goals_per_robot", [&](const YAML::Node& v) { m.goals.goals_per_robot = v.as<int>(); }},
          {"opening_radius_cells",
           [&](const YAML::Node& v) { m.goals.opening_radius_cells = v.as<int>(); }},
          {"safety_margin_m",
           [&](const YAML::Node& v) { m.planner.safety_margin_m = v.as<double>(); }},
          {"comfort_clearance_m",
           [&](const YAML::Node& v) { m.planner.comfort_clearance_m = v.as<double>(); }},
          {"max_v_mps", [&](const YAML::Node& v) { m.follower.max_v_mps = v.as<double>(); }},
          {"max_w_radps", [&](const YAML::Node& v) { m.follower.max_w_radps = v.as<double>(); }},
          {"max_accel_mps2",
           [&](const YAML::Node& v) { m.follower.max_accel_mps2 = v.as<double>(); }},
          {"max_decel_mps2",
           [&](const YAML::Node& v) { m.follower.max_decel_mps2 = v.as<double>(); }},
          {"avoid_margin_m",
           [&](const YAML::Node& v) { m.follower.avoid_margin_m = v.as<double>(); }},
          {"epoch_interval_s",
           [&](const YAML::Node& v) { m.auction.epoch_interval_s = v.as<double>(); }},
          {"bid_timeout_ms", [&](const YAML::Node& v) { m.auction.bid_timeout_ms = v.as<int>(); }},
          {"ack_timeout_ms", [&](const YAML::Node& v) { m.auction.ack_timeout_ms = v.as<int>(); }},
          {"max_queue", [&](const YAML::Node& v) { m.auction.max_queue = v.as<int>(); }},
          {"lease_s", [&](const YAML::Node& v) { m.auction.lease_s = v.as<double>(); }},
          {"recently_reached_s",
           [&](const YAML::Node& v) { m.auction.recently_reached_s = v.as<double>(); }},
          {"covered_value", [&](const YAML::Node& v) { m.covered_value = v.as<double>(); }},
          {"covered_reach_m", [&](const YAML::Node& v) { m.covered_reach_m = v.as<double>(); }},
          {"covered_radius_m", [&](const YAML::Node& v) { m.covered_radius_m = v.as<double>(); }},
          {"covered_fraction", [&](const YAML::Node& v) { m.covered_fraction = v.as<double>(); }},
          {"no_taker_cooldown_s",
           [&](const YAML::Node& v) { m.auction.no_taker_cooldown_s = v.as<double>(); }},
          {"max_replans", [&](const YAML::Node& v) { m.max_replans = v.as<int>(); }},
      };
      for (const auto& kv : node) {
        const std::string key = kv.first.as<std::string>();
        auto it = keys.find(key);
        if (it == keys.end()) return core::invalidArgument("coverage: unknown key '" + key + "'");
        it->second(kv.second);
      }
    }
  } catch (const YAML::Exception& e) {
    return core::invalidArgument(std::string("coverage: ") + e.what());
  }
  if (!(std::isfinite(o.start_s) && o.start_s >= 0.0)) {
    return core::invalidArgument("coverage: start_s must be >= 0");
  }
  m.follower.robot_radius_m = m.planner.robot_radius_m;
  m.planner.comfort_clearance_m =
      std::max(m.planner.comfort_clearance_m, m.planner.robot_radius_m + m.planner.safety_margin_m);
  core::Status s = m.validate();
  if (!s) return core::invalidArgument("coverage: " + s.message());
  return o;
}

core::Result<std::unique_ptr<CoverageLink>> CoverageLink::create(
    const BrainContext& context, const CoverageBrainOptions& options,
    const core::GridGeometry& geometry) {
  if (context.peers == nullptr || context.clock == nullptr) {
    return core::invalidArgument("coverage: needs the peer link and the robot's clock");
  }
  auto motion = core::CoverageMotion::create(options.motion, geometry);
  if (!motion) return motion.status();
  return std::unique_ptr<CoverageLink>(new CoverageLink(context, options, std::move(*motion)));
}

CoverageLink::CoverageLink(const BrainContext& context, const CoverageBrainOptions& options,
                           std::unique_ptr<core::CoverageMotion> motion)
    : context_(context), options_(options), motion_(std::move(motion)) {
  buffer_.resize(hal::kMaxAuctionMessageBytes);
}

CoverageLink::~CoverageLink() = default;

void CoverageLink::flush(core::TimestampUs now_us) {
  core::AuctionAgent& a = motion_->auction();
  for (int i = 0; i < a.outboxSize(); ++i) {
    const core::AuctionMessage& m = a.outboxMessage(i);
    const int n = hal::encodeAuctionMessage(m, context_.robot_index, now_us, &seq_, buffer_.data(),
                                            static_cast<int>(buffer_.size()));
    if (n <= 0) continue;
    if (m.to >= 0) {
      context_.peers->send(m.to, buffer_.data(), static_cast<std::size_t>(n));
    } else {
      context_.peers->broadcast(buffer_.data(), static_cast<std::size_t>(n));
    }
    ++sent_;
  }
  a.clearOutbox();
}

bool CoverageLink::onPeerMessage(int from, const std::uint8_t* data, std::size_t size) {
  // The sender in the header must be the robot the network says it came from.
  const hal::AuctionDecodeResult r =
      hal::decodeAuctionMessage(data, size, from, context_.robot_index, &inbound_);
  switch (r) {
    case hal::AuctionDecodeResult::kNotAuction:
      return false;
    case hal::AuctionDecodeResult::kMalformed:
      ++malformed_;
      return true;
    case hal::AuctionDecodeResult::kIgnored:
      return true;  // operator goals: not ours
    case hal::AuctionDecodeResult::kOk:
      break;
  }
  const core::TimestampUs now = context_.clock->now();
  hal::deliverAuctionMessage(inbound_, now, &motion_->auction());
  ++received_;
  flush(now);  // bids and acks go out at once
  return true;
}

bool CoverageLink::onScan(const core::OccupancyGrid& map, const core::TimeMap& time_map,
                          const core::Pose2& T_map_robot, bool pose_trusted, const core::Scan& scan,
                          double fallback_v_mps, double fallback_w_radps) {
  driving_ = false;
  if (!options_.enabled) return false;
  if (first_scan_us_ < 0) first_scan_us_ = scan.stamp_us;
  if (!started_ && core::usToSeconds(scan.stamp_us - first_scan_us_) >= options_.start_s) {
    motion_->start(scan.stamp_us);
    started_ = true;
  }
  if (!started_) {
    motion_->filter(map, fallback_v_mps, fallback_w_radps, T_map_robot, scan,
                    context_.T_robot_laser, scan.stamp_us, &v_, &w_);
    return false;
  }
  const core::MotionMode mode =
      motion_->onScan(map, time_map, T_map_robot, pose_trusted, scan, context_.T_robot_laser,
                      scan.stamp_us, fallback_v_mps, fallback_w_radps, &v_, &w_);
  flush(scan.stamp_us);
  driving_ = mode == core::MotionMode::kCoverage;
  return driving_;
}

void CoverageLink::onStall() {
  if (driving_) motion_->onStall(context_.clock->now());
}

std::string CoverageLink::summaryYaml() const {
  const core::CoverageMotionStats& s = motion_->stats();
  const core::AuctionCounters& c = motion_->auction().counters();
  char text[2048];
  std::snprintf(
      text, sizeof(text),
      "robot: %s\n"
      "coverage_started: %s\n"
      "goals_started: %llu\n"
      "goals_reached: %llu\n"
      "goals_covered_on_approach: %llu\n"
      "goals_released_covered_by_others: %llu\n"
      "goals_abandoned: %llu\n"
      "replans: %llu\n"
      "paths_planned: %llu\n"
      "idle_s: %.1f\n"
      "max_idle_s: %.1f\n"
      "max_idle_with_goals_waiting_s: %.1f\n"
      "coverage_driving_s: %.1f\n"
      "auction:\n"
      "  epochs_run: %llu\n"
      "  epochs_aborted: %llu\n"
      "  goals_announced: %llu\n"
      "  goals_assigned: %llu\n"
      "  goals_unassigned: %llu\n"
      "  awards_resent: %llu\n"
      "  bids_sent: %llu\n"
      "  goals_won: %llu\n"
      "  goals_declined: %llu\n"
      "  goals_superseded: %llu\n"
      "  messages_ignored: %llu\n"
      "  messages_sent: %llu\n"
      "  messages_received: %llu\n"
      "  messages_malformed: %llu\n",
      context_.robot_name.c_str(), started_ ? "true" : "false",
      static_cast<unsigned long long>(s.goals_started),
      static_cast<unsigned long long>(s.goals_reached),
      static_cast<unsigned long long>(s.goals_covered),
      static_cast<unsigned long long>(s.goals_released),
      static_cast<unsigned long long>(s.goals_abandoned),
      static_cast<unsigned long long>(s.replans), static_cast<unsigned long long>(s.paths_planned),
      s.idle_s, s.max_idle_s, s.max_idle_with_goals_s, s.coverage_s,
      static_cast<unsigned long long>(c.epochs_run),
      static_cast<unsigned long long>(c.epochs_aborted),
      static_cast<unsigned long long>(c.goals_announced),
      static_cast<unsigned long long>(c.goals_assigned),
      static_cast<unsigned long long>(c.goals_unassigned),
      static_cast<unsigned long long>(c.awards_resent),
      static_cast<unsigned long long>(c.bids_sent), static_cast<unsigned long long>(c.goals_won),
      static_cast<unsigned long long>(c.goals_declined),
      static_cast<unsigned long long>(c.goals_superseded),
      static_cast<unsigned long long>(c.messages_ignored), static_cast<unsigned long long>(sent_),
      static_cast<unsigned long long>(received_), static_cast<unsigned long long>(malformed_));
  return text;
}

}  // namespace deltamap::sim
