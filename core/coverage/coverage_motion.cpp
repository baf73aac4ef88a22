#include "core/coverage/coverage_motion.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/common/check.h"

namespace deltamap::core {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

bool positiveFinite(double v) { return std::isfinite(v) && v > 0.0; }

}  // namespace

Status CoverageMotionOptions::validate() const {
  Status s = goals.validate();
  if (!s) return invalidArgument("coverage goals: " + s.message());
  s = planner.validate();
  if (!s) return invalidArgument("coverage planner: " + s.message());
  s = follower.validate();
  if (!s) return invalidArgument("coverage follower: " + s.message());
  s = auction.validate();
  if (!s) return invalidArgument("coverage auction: " + s.message());
  if (!positiveFinite(map_refresh_s) || !positiveFinite(covered_reach_m) ||
      !positiveFinite(temporary_obstacle_s) || !positiveFinite(goal_time_factor) ||
      !positiveFinite(idle_probe_s) || !positiveFinite(lost_release_s) ||
      !(std::isfinite(goal_time_slack_s) && goal_time_slack_s >= 0.0)) {
    return invalidArgument("coverage motion: periods, reach and time limits must be positive");
  }
  if (!(covered_value > 0.0 && covered_value <= 1.0) ||
      !(covered_fraction > 0.0 && covered_fraction <= 1.0) ||
      !(std::isfinite(covered_radius_m) && covered_radius_m >= 0.0)) {
    return invalidArgument(
        "coverage motion: covered_value and covered_fraction in (0, 1], covered_radius_m >= 0");
  }
  if (max_replans < 0 || max_replans > 100) {
    return invalidArgument("coverage motion: max_replans must be in 0..100");
  }
  return Status::ok();
}

Result<std::unique_ptr<CoverageMotion>> CoverageMotion::create(const CoverageMotionOptions& options,
                                                               const GridGeometry& geometry) {
  Status s = options.validate();
  if (!s) return s;
  if (geometry.cellCount() <= 0) return invalidArgument("coverage motion: empty geometry");
  return std::unique_ptr<CoverageMotion>(new CoverageMotion(options, geometry));
}

CoverageMotion::CoverageMotion(const CoverageMotionOptions& options, const GridGeometry& geometry)
    : options_(options),
      geometry_(geometry),
      planner_(geometry, options.planner),
      goals_(geometry, options.goals),
      follower_(options.follower) {
  auction_ = std::make_unique<AuctionAgent>(options.auction, static_cast<AuctionPlanner*>(this));
  free_cells_.resize(static_cast<std::size_t>(geometry.cellCount()));
  reachable_.resize(static_cast<std::size_t>(geometry.cellCount()));
  blocked_xy_.reserve(2 * blocked_.size() + 2 * (kMaxLeases + kMaxQueue + 32));
  proposal_.reserve(kMaxEpochGoals);
  probe_.reserve(4);
  planner_.reservePath(&path_);
  follower_.setStaticMap(geometry, planner_.clearance());
}

void CoverageMotion::filter(const OccupancyGrid& map, double v_want, double w_want,
                            const Pose2& T_map_robot, const Scan& scan, const Pose2& T_robot_laser,
                            TimestampUs now_us, double* v_mps, double* w_radps) {
  DELTAMAP_CHECK(map.geometry().sameAs(geometry_));
  map_ = &map;
  refreshMap(now_us, false);
  follower_.filterCommand(v_want, w_want, T_map_robot, scan, T_robot_laser, now_us, v_mps, w_radps);
}

void CoverageMotion::start(TimestampUs now_us) {
  auction_->start(now_us);
  idle_ = false;
  last_us_ = now_us;
}

void CoverageMotion::refreshMap(TimestampUs now_us, bool force) {
  if (map_ == nullptr) return;
  if (!force && map_set_ && now_us - map_refreshed_us_ < secondsToUs(options_.map_refresh_s)) {
    return;
  }
  if (!planner_.setMap(*map_).isOk()) return;
  CoverageGoals::freeCells(*map_, &free_cells_);
  // Laser returns that blocked the robot lately stay obstacles for the plans.
  blocked_xy_.clear();
  for (const Blocked& b : blocked_) {
    if (b.until_us <= now_us) continue;
    blocked_xy_.push_back(b.x_m);
    blocked_xy_.push_back(b.y_m);
  }
  if (!blocked_xy_.empty()) {
    planner_.addTemporaryObstacles(blocked_xy_.data(), static_cast<int>(blocked_xy_.size() / 2));
  }
  map_set_ = true;
  map_refreshed_us_ = now_us;
  ++map_version_;
  field_cached_ = false;
}

double CoverageMotion::bidCost(const HeldGoal* queue, int queue_length, double x_m, double y_m) {
  if (!pose_trusted_ || map_ == nullptr) return kInf;
  refreshMap(last_us_, false);
  // Path cost of the queue: robot -> q0 -> q1 ... (fields from each goal, read where the queue
  // comes from), then from its end to the goal. The last field is kept for the next bid.
  double queue_cost = 0.0;
  double sx = pose_.x_m, sy = pose_.y_m;
  for (int k = 0; k < queue_length; ++k) {
    const double px = k == 0 ? pose_.x_m : queue[k - 1].x_m;
    const double py = k == 0 ? pose_.y_m : queue[k - 1].y_m;
    sx = queue[k].x_m;
    sy = queue[k].y_m;
    if (!(field_cached_ && field_version_ == map_version_ && field_x_ == sx && field_y_ == sy)) {
      field_cached_ = planner_.computeField(sx, sy);
      field_x_ = sx;
      field_y_ = sy;
      field_version_ = map_version_;
      if (!field_cached_) return kInf;
    }
    queue_cost += planner_.costTo(px, py);
  }
  if (!(field_cached_ && field_version_ == map_version_ && field_x_ == sx && field_y_ == sy)) {
    field_cached_ = planner_.computeField(sx, sy);
    field_x_ = sx;
    field_y_ = sy;
    field_version_ = map_version_;
    if (!field_cached_) return kInf;
  }
  return queue_cost + planner_.costTo(x_m, y_m);
}

bool CoverageMotion::buildReachable() {
  if (!pose_trusted_) return false;
  if (!(field_cached_ && field_version_ == map_version_ && field_x_ == pose_.x_m &&
        field_y_ == pose_.y_m)) {
    field_cached_ = planner_.computeField(pose_.x_m, pose_.y_m);
    field_x_ = pose_.x_m;
    field_y_ = pose_.y_m;
    field_version_ = map_version_;
    if (!field_cached_) return false;
  }
  const int w = geometry_.width(), h = geometry_.height();
  for (int cy = 0; cy < h; ++cy) {
    for (int cx = 0; cx < w; ++cx) {
      reachable_[static_cast<std::size_t>(cy) * w + cx] =
          planner_.fieldAt({cx, cy}) != WavefrontPlanner::kUnreachable;
    }
  }
  return true;
}

int CoverageMotion::proposeGoals(const double* held_xy, int held_count, int max_goals, double* xy) {
  if (map_ == nullptr || time_map_ == nullptr) return 0;
  refreshMap(last_us_, false);
  // Only goals the auctioneer itself can reach: a skeleton point in a pocket the robots cannot
  // enter (a vacated slot narrower than the robot) would be auctioned for nothing.
  if (!buildReachable()) return 0;
  const int team = static_cast<int>(options_.auction.team_ids.size());
  const int count = std::min(max_goals, team * options_.goals.goals_per_robot);
  auto n = goals_.compute(*time_map_, free_cells_.data(), reachable_.data(), count, held_xy,
                          held_count, &proposal_);
  if (!n) return 0;
  for (int i = 0; i < *n; ++i) {
    xy[2 * i] = proposal_[static_cast<std::size_t>(i)].x_m;
    xy[2 * i + 1] = proposal_[static_cast<std::size_t>(i)].y_m;
  }
  return *n;
}

double CoverageMotion::freshFraction(double x_m, double y_m) const {
  const double res = geometry_.resolution();
  const int rc = static_cast<int>(std::ceil(options_.covered_radius_m / res));
  const CellIndex c = geometry_.worldToCell(x_m, y_m);
  const double r2 = options_.covered_radius_m * options_.covered_radius_m;
  std::int64_t free = 0, fresh = 0;
  for (int dy = -rc; dy <= rc; ++dy) {
    for (int dx = -rc; dx <= rc; ++dx) {
      const CellIndex n{c.cx + dx, c.cy + dy};
      if (!geometry_.contains(n) || (dx * dx + dy * dy) * res * res > r2) continue;
      const std::int64_t i = geometry_.linear(n);
      if (!free_cells_[static_cast<std::size_t>(i)]) continue;
      ++free;
      if (time_map_->value(i) >= options_.covered_value) ++fresh;
    }
  }
  return free > 0 ? static_cast<double>(fresh) / static_cast<double>(free) : 1.0;
}

bool CoverageMotion::planTo(const HeldGoal& goal, TimestampUs now_us) {
  refreshMap(now_us, true);
  field_cached_ = planner_.computeField(goal.x_m, goal.y_m);
  field_x_ = goal.x_m;
  field_y_ = goal.y_m;
  field_version_ = map_version_;
  if (!field_cached_) return false;
  if (!planner_.extractPath(pose_.x_m, pose_.y_m, false, &path_)) return false;
  if (!follower_.setPath(path_, now_us).isOk()) return false;
  ++stats_.paths_planned;
  active_limit_s_ = path_.cost_m / options_.follower.max_v_mps * options_.goal_time_factor +
                    options_.goal_time_slack_s;
  active_since_us_ = now_us;
  return true;
}

void CoverageMotion::finishActive(bool reached, TimestampUs now_us) {
  if (reached) {
    auction_->completeGoal(0, now_us);
  } else {
    auction_->abandonGoal(0, now_us);
    ++stats_.goals_abandoned;
  }
  follower_.clear();
  path_.clear();
  has_active_ = false;
}

void CoverageMotion::releaseCoveredQueue(TimestampUs now_us) {
  if (!map_set_) return;
  for (int i = auction_->queueLength() - 1; i >= 1; --i) {
    const HeldGoal& g = auction_->queued(i);
    if (freshFraction(g.x_m, g.y_m) >= options_.covered_fraction) {
      auction_->completeGoal(i, now_us);  // someone (maybe we, on the way) just saw the place
      ++stats_.goals_released;
    }
  }
}

void CoverageMotion::noteIdle(bool idle, TimestampUs now_us) {
  if (!idle) {
    idle_ = false;
    idle_goals_since_us_ = -1;
    return;
  }
  if (!idle_) {
    idle_ = true;
    idle_since_us_ = now_us;
    idle_probe_us_ = -1;
    idle_goals_since_us_ = -1;
  }
  stats_.max_idle_s = std::max(stats_.max_idle_s, usToSeconds(now_us - idle_since_us_));
  // Are there goals nobody holds, as this robot's own time-map sees it?
  if (idle_probe_us_ < 0 || now_us - idle_probe_us_ >= secondsToUs(options_.idle_probe_s)) {
    idle_probe_us_ = now_us;
    if (map_ != nullptr && time_map_ != nullptr) {
      refreshMap(now_us, false);
      blocked_xy_.resize(2 * (kMaxLeases + kMaxQueue + 32));
      const int held =
          auction_->heldGoals(now_us, blocked_xy_.data(), static_cast<int>(blocked_xy_.size() / 2));
      // Goals this robot could drive to (reachable from where it is) and nobody holds.
      bool waiting = false;
      if (buildReachable()) {
        auto n = goals_.compute(*time_map_, free_cells_.data(), reachable_.data(), 1,
                                blocked_xy_.data(), held, &probe_);
        waiting = n.isOk() && *n > 0;
      }
      if (!waiting) {
        idle_goals_since_us_ = -1;
      } else if (idle_goals_since_us_ < 0) {
        idle_goals_since_us_ = now_us;
      }
    }
  }
  if (idle_goals_since_us_ >= 0) {
    stats_.max_idle_with_goals_s =
        std::max(stats_.max_idle_with_goals_s, usToSeconds(now_us - idle_goals_since_us_));
  }
}

void CoverageMotion::onStall(TimestampUs /*now_us*/) { stall_pending_ = true; }

MotionMode CoverageMotion::onScan(const OccupancyGrid& map, const TimeMap& time_map,
                                  const Pose2& T_map_robot, bool pose_trusted, const Scan& scan,
                                  const Pose2& T_robot_laser, TimestampUs now_us,
                                  double fallback_v_mps, double fallback_w_radps, double* v_mps,
                                  double* w_radps) {
  DELTAMAP_CHECK(map.geometry().sameAs(geometry_) && time_map.geometry().sameAs(geometry_));
  map_ = &map;
  time_map_ = &time_map;
  pose_ = T_map_robot;
  pose_trusted_ = pose_trusted;
  const MotionMode mode = step(scan, T_robot_laser, now_us, v_mps, w_radps);
  if (mode == MotionMode::kFallback) {
    follower_.filterCommand(fallback_v_mps, fallback_w_radps, T_map_robot, scan, T_robot_laser,
                            now_us, v_mps, w_radps);
  }
  return mode;
}

MotionMode CoverageMotion::step(const Scan& scan, const Pose2& T_robot_laser, TimestampUs now_us,
                                double* v_mps, double* w_radps) {
  const bool pose_trusted = pose_trusted_;
  const double dt = last_us_ >= 0 ? std::max(0.0, usToSeconds(now_us - last_us_)) : 0.0;
  last_us_ = now_us;
  const bool stall = stall_pending_;
  stall_pending_ = false;
  if (!auction_->started()) return MotionMode::kFallback;
  if (idle_) stats_.idle_s += dt;
  auction_->tick(now_us);
  releaseCoveredQueue(now_us);

  // Lost for long: give the goals back, others can take them.
  if (pose_trusted) {
    untrusted_since_us_ = -1;
  } else if (untrusted_since_us_ < 0) {
    untrusted_since_us_ = now_us;
  } else if (usToSeconds(now_us - untrusted_since_us_) >= options_.lost_release_s) {
    while (auction_->queueLength() > 0) {
      auction_->abandonGoal(0, now_us);
      ++stats_.goals_abandoned;
    }
  }
  const HeldGoal* g = auction_->activeGoal();
  if (!pose_trusted || g == nullptr) {
    if (has_active_) {
      follower_.clear();
      path_.clear();
      has_active_ = false;
    }
    noteIdle(g == nullptr, now_us);
    return MotionMode::kFallback;
  }
  noteIdle(false, now_us);
  if (!has_active_ || g->owner_id != active_owner_ || g->goal_id != active_goal_) {
    has_active_ = true;
    active_owner_ = g->owner_id;
    active_goal_ = g->goal_id;
    replans_ = 0;
    ++stats_.goals_started;
    if (!planTo(*g, now_us)) {
      finishActive(false, now_us);
      return MotionMode::kFallback;
    }
  }
  // Covered before arriving: the laser has just seen the place around the goal from close by.
  const double to_goal = std::hypot(g->x_m - pose_.x_m, g->y_m - pose_.y_m);
  if (to_goal <= options_.covered_reach_m &&
      freshFraction(g->x_m, g->y_m) >= options_.covered_fraction) {
    ++stats_.goals_covered;
    finishActive(true, now_us);
    follower_.update(pose_, scan, T_robot_laser, now_us, v_mps, w_radps);  // brakes
    return MotionMode::kCoverage;
  }
  FollowerState state = follower_.update(pose_, scan, T_robot_laser, now_us, v_mps, w_radps);
  stats_.coverage_s += dt;
  if (state == FollowerState::kReached) {
    ++stats_.goals_reached;
    finishActive(true, now_us);
    return MotionMode::kCoverage;
  }
  if (state == FollowerState::kBlocked || stall) {
    ++replans_;
    ++stats_.replans;
    for (int k = 0; k < follower_.blockingCount(); ++k) {
      Blocked& b = blocked_[static_cast<std::size_t>(blocked_next_)];
      blocked_next_ = (blocked_next_ + 1) % static_cast<int>(blocked_.size());
      b.x_m = follower_.blockingPoints()[2 * k];
      b.y_m = follower_.blockingPoints()[2 * k + 1];
      b.until_us = now_us + secondsToUs(options_.temporary_obstacle_s);
    }
    const TimestampUs since = active_since_us_;
    const double limit = active_limit_s_;
    if (replans_ > options_.max_replans || !planTo(*g, now_us)) {
      finishActive(false, now_us);
      return MotionMode::kFallback;
    }
    // A replan does not restart the goal's time limit.
    active_since_us_ = since;
    active_limit_s_ = std::max(limit, active_limit_s_);
    return MotionMode::kCoverage;
  }
  if (usToSeconds(now_us - active_since_us_) > active_limit_s_) {
    finishActive(false, now_us);
    return MotionMode::kFallback;
  }
  return MotionMode::kCoverage;
}

}  // namespace deltamap::core
