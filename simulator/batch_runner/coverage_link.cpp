#include "simulator/batch_runner/coverage_link.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>

#include "deltamap/auction_call_t.hpp"
#include "deltamap/award_ack_t.hpp"
#include "deltamap/award_t.hpp"
#include "deltamap/bid_t.hpp"
#include "deltamap/goal_t.hpp"
#include "deltamap/header_t.hpp"
#include "hal/lcm/checked_decode.h"
#include "simulator/dynamics/diff_drive.h"

namespace deltamap::sim {
namespace {

constexpr std::size_t kMaxMessageBytes = 256;  // every auction type is < 100 bytes encoded

// The 8-byte type fingerprint LCM writes first (big-endian).
std::int64_t fingerprint(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return static_cast<std::int64_t>(v);
}

std::int8_t goalStateToWire(core::GoalState s) {
  switch (s) {
    case core::GoalState::kAssigned:
      return deltamap::goal_t::STATE_ASSIGNED;
    case core::GoalState::kActive:
      return deltamap::goal_t::STATE_ACTIVE;
    case core::GoalState::kReached:
      return deltamap::goal_t::STATE_REACHED;
    case core::GoalState::kAbandoned:
      return deltamap::goal_t::STATE_ABANDONED;
  }
  return deltamap::goal_t::STATE_ABANDONED;
}

core::GoalState goalStateFromWire(std::int8_t s) {
  switch (s) {
    case deltamap::goal_t::STATE_ASSIGNED:
      return core::GoalState::kAssigned;
    case deltamap::goal_t::STATE_ACTIVE:
      return core::GoalState::kActive;
    case deltamap::goal_t::STATE_REACHED:
      return core::GoalState::kReached;
    default:
      return core::GoalState::kAbandoned;
  }
}

}  // namespace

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
  buffer_.resize(kMaxMessageBytes);
}

CoverageLink::~CoverageLink() = default;

template <typename T>
void CoverageLink::publish(T* msg, int to, std::int64_t* seq, core::TimestampUs now_us) {
  msg->header.schema_version = deltamap::header_t::SCHEMA_VERSION;
  msg->header.sender_id = context_.robot_index;
  msg->header.seq = (*seq)++;
  msg->header.stamp_us = now_us;
  const int n = msg->encode(buffer_.data(), 0, static_cast<int>(buffer_.size()));
  if (n <= 0) return;
  if (to >= 0) {
    context_.peers->send(to, buffer_.data(), static_cast<std::size_t>(n));
  } else {
    context_.peers->broadcast(buffer_.data(), static_cast<std::size_t>(n));
  }
  ++sent_;
}

void CoverageLink::flush(core::TimestampUs now_us) {
  core::AuctionAgent& a = motion_->auction();
  for (int i = 0; i < a.outboxSize(); ++i) {
    const core::AuctionMessage& m = a.outboxMessage(i);
    switch (m.type) {
      case core::AuctionMessageType::kCall: {
        deltamap::auction_call_t w{};
        w.auction_id = m.call.auction_id;
        w.goal_id = m.call.goal_id;
        w.goal_x_m = m.call.x_m;
        w.goal_y_m = m.call.y_m;
        w.bid_timeout_ms = m.call.bid_timeout_ms;
        w.round = m.call.round;
        w.epoch = m.call.epoch;
        publish(&w, -1, &seq_call_, now_us);
        break;
      }
      case core::AuctionMessageType::kBid: {
        deltamap::bid_t w{};
        w.auctioneer_id = m.bid.auctioneer_id;
        w.auction_id = m.bid.auction_id;
        w.goal_id = m.bid.goal_id;
        w.cost_m = m.bid.cost_m;
        w.round = m.bid.round;
        w.queue_length = m.bid.queue_length;
        publish(&w, m.to, &seq_bid_, now_us);
        break;
      }
      case core::AuctionMessageType::kAward: {
        deltamap::award_t w{};
        w.auction_id = m.award.auction_id;
        w.goal_id = m.award.goal_id;
        w.goal_x_m = m.award.x_m;
        w.goal_y_m = m.award.y_m;
        w.winner_id = m.award.winner_id;
        w.winning_cost_m = m.award.cost_m;
        w.ack_timeout_ms = m.award.ack_timeout_ms;
        w.epoch = m.award.epoch;
        w.round = m.award.round;
        publish(&w, -1, &seq_award_, now_us);
        break;
      }
      case core::AuctionMessageType::kAck: {
        deltamap::award_ack_t w{};
        w.auctioneer_id = m.ack.auctioneer_id;
        w.auction_id = m.ack.auction_id;
        w.goal_id = m.ack.goal_id;
        w.accepted = m.ack.accepted;
        w.round = m.ack.round;
        publish(&w, m.to, &seq_ack_, now_us);
        break;
      }
      case core::AuctionMessageType::kGoalStatus: {
        deltamap::goal_t w{};
        w.robot_id = m.status.robot_id;
        w.owner_id = m.status.owner_id;
        w.goal_id = m.status.goal_id;
        w.x_m = m.status.x_m;
        w.y_m = m.status.y_m;
        w.source = deltamap::goal_t::SOURCE_AUCTION;
        w.state = goalStateToWire(m.status.state);
        w.round = m.status.round;
        w.epoch = m.status.epoch;
        publish(&w, -1, &seq_goal_, now_us);
        break;
      }
    }
  }
  a.clearOutbox();
}

bool CoverageLink::onPeerMessage(int from, const std::uint8_t* data, std::size_t size) {
  if (data == nullptr || size < 8) return false;
  const std::int64_t hash = fingerprint(data);
  const core::TimestampUs now = context_.clock->now();
  core::AuctionAgent& a = motion_->auction();
  // The sender in the header must be the robot the network says it came from.
  auto sender_ok = [&](const deltamap::header_t& h) { return h.sender_id == from; };
  if (hash == deltamap::auction_call_t::getHash()) {
    deltamap::auction_call_t w;
    if (!hal::checkedDecode(data, size, &w).isOk() || !sender_ok(w.header)) {
      ++malformed_;
      return true;
    }
    core::AuctionCall c;
    c.auctioneer_id = w.header.sender_id;
    c.epoch = w.epoch;
    c.auction_id = w.auction_id;
    c.goal_id = w.goal_id;
    c.round = w.round;
    c.x_m = w.goal_x_m;
    c.y_m = w.goal_y_m;
    c.bid_timeout_ms = w.bid_timeout_ms;
    a.onCall(c, now);
  } else if (hash == deltamap::bid_t::getHash()) {
    deltamap::bid_t w;
    if (!hal::checkedDecode(data, size, &w).isOk() || !sender_ok(w.header)) {
      ++malformed_;
      return true;
    }
    core::AuctionBid b;
    b.bidder_id = w.header.sender_id;
    b.auctioneer_id = w.auctioneer_id;
    b.auction_id = w.auction_id;
    b.goal_id = w.goal_id;
    b.round = w.round;
    b.cost_m = w.cost_m;
    b.queue_length = w.queue_length;
    a.onBid(b, now);
  } else if (hash == deltamap::award_t::getHash()) {
    deltamap::award_t w;
    if (!hal::checkedDecode(data, size, &w).isOk() || !sender_ok(w.header)) {
      ++malformed_;
      return true;
    }
    core::AuctionAward aw;
    aw.auctioneer_id = w.header.sender_id;
    aw.epoch = w.epoch;
    aw.auction_id = w.auction_id;
    aw.goal_id = w.goal_id;
    aw.round = w.round;
    aw.x_m = w.goal_x_m;
    aw.y_m = w.goal_y_m;
    aw.winner_id = w.winner_id;
    aw.cost_m = w.winning_cost_m;
    aw.ack_timeout_ms = w.ack_timeout_ms;
    a.onAward(aw, now);
  } else if (hash == deltamap::award_ack_t::getHash()) {
    deltamap::award_ack_t w;
    if (!hal::checkedDecode(data, size, &w).isOk() || !sender_ok(w.header)) {
      ++malformed_;
      return true;
    }
    core::AuctionAck k;
    k.sender_id = w.header.sender_id;
    k.auctioneer_id = w.auctioneer_id;
    k.auction_id = w.auction_id;
    k.goal_id = w.goal_id;
    k.round = w.round;
    k.accepted = w.accepted;
    a.onAck(k, now);
  } else if (hash == deltamap::goal_t::getHash()) {
    deltamap::goal_t w;
    if (!hal::checkedDecode(data, size, &w).isOk() || !sender_ok(w.header) ||
        w.robot_id != w.header.sender_id) {
      ++malformed_;
      return true;
    }
    if (w.source != deltamap::goal_t::SOURCE_AUCTION) return true;  // operator goals: not ours
    core::GoalStatus g;
    g.robot_id = w.robot_id;
    g.owner_id = w.owner_id;
    g.goal_id = w.goal_id;
    g.round = w.round;
    g.epoch = w.epoch;
    g.x_m = w.x_m;
    g.y_m = w.y_m;
    g.state = goalStateFromWire(w.state);
    a.onGoalStatus(g, now);
  } else {
    return false;
  }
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
