#include "simulator/world/forklift.h"

#include <algorithm>
#include <cmath>

namespace deltamap::sim {
namespace {

// Distance from a point to a box (0 inside).
double pointBoxDistance(double x_m, double y_m, const OrientedBox& b) {
  const double c = std::cos(b.theta_rad), s = std::sin(b.theta_rad);
  const double ox = x_m - b.x_m, oy = y_m - b.y_m;
  const double px = c * ox + s * oy, py = -s * ox + c * oy;
  const double dx = std::max(std::abs(px) - b.half_length_m, 0.0);
  const double dy = std::max(std::abs(py) - b.half_width_m, 0.0);
  return std::hypot(dx, dy);
}

bool positive(double v) { return std::isfinite(v) && v > 0.0; }

}  // namespace

core::Status ForkliftOptions::validate() const {
  if (!std::isfinite(period_s) || period_s <= 0.0) {
    return core::invalidArgument("forklift.period_s: must be positive");
  }
  if (!std::isfinite(start_s) || start_s < 0.0) {
    return core::invalidArgument("forklift.start_s: must be >= 0");
  }
  if (!std::isfinite(clearance_m) || clearance_m < 0.0) {
    return core::invalidArgument("forklift.clearance_m: must be >= 0");
  }
  if (!std::isfinite(add_probability) || add_probability > 1.0) {
    return core::invalidArgument("forklift.add_probability: must be <= 1 (negative: balanced)");
  }
  if (!positive(geometry.body_length_m) || !positive(geometry.body_width_m) ||
      !positive(geometry.fork_length_m) || geometry.totalLength() > 20.0 ||
      geometry.body_width_m > 10.0) {
    return core::invalidArgument(
        "forklift.body_length_m/body_width_m/fork_length_m: must be positive (length <= 20 m)");
  }
  if (!positive(speed_mps) || speed_mps > 10.0 || !positive(approach_speed_mps) ||
      approach_speed_mps > 10.0 || !positive(turn_rate_radps) || turn_rate_radps > 10.0) {
    return core::invalidArgument(
        "forklift.speed_mps/approach_speed_mps/turn_rate_radps: must be in (0, 10]");
  }
  if (!std::isfinite(dwell_s) || dwell_s < 0.0 || !std::isfinite(dock_dwell_s) ||
      dock_dwell_s < 0.0 || !std::isfinite(robot_margin_m) || robot_margin_m < 0.0 ||
      !positive(max_wait_s)) {
    return core::invalidArgument(
        "forklift.dwell_s/dock_dwell_s/robot_margin_m: must be >= 0, max_wait_s > 0");
  }
  return core::Status::ok();
}

Forklift::Forklift(const ForkliftOptions& options, std::uint64_t seed)
    : options_(options), rng_(seed ^ 0xf0f1c1f7ULL), next_us_(core::secondsToUs(options.start_s)) {}

bool Forklift::clearOfRobots(const RectM& a, const std::vector<RobotDisk>& robots) const {
  const double keep = options_.clearance_m + options_.robot_radius_m;
  for (const RobotDisk& r : robots) {
    const double px = std::clamp(r.x_m, a.x_m, a.x_m + a.w_m);
    const double py = std::clamp(r.y_m, a.y_m, a.y_m + a.h_m);
    if (std::hypot(px - r.x_m, py - r.y_m) < keep) return false;
  }
  return true;
}

bool Forklift::step(core::TimestampUs now_us, const std::vector<RobotDisk>& robots, World* world,
                    MapChange* change) {
  if (!body_) return stepTeleport(now_us, robots, world, change);
  const double dt = core::usToSeconds(now_us - last_us_);
  last_us_ = now_us;
  while (next_us_ <= now_us) {
    ++pending_jobs_;
    next_us_ += core::secondsToUs(options_.period_s);
  }
  bool changed = false;
  switch (phase_) {
    case Phase::kParked: {
      if (pending_jobs_ > 0) {
        --pending_jobs_;
        if (!startJob(robots, *world)) ++skipped_;
      } else if (!stranded_ && std::hypot(pose_.x_m - dock_.x_m, pose_.y_m - dock_.y_m) > 0.05) {
        stranded_ = !driveTo(dock_.x_m, dock_.y_m, Goal::kPark);  // retried with the next job
      }
      break;
    }
    case Phase::kDriving: {
      if (goal_ == Goal::kPark && pending_jobs_ > 0) {
        phase_ = Phase::kParked;  // a job came in on the way home: take it from here
        break;
      }
      if (path_index_ >= path_.size()) {
        const Goal goal = goal_;
        goal_ = Goal::kNone;
        if (goal == Goal::kApproach) {
          phase_ = Phase::kTurning;
          target_heading_ = planner_->lane(job_slot_).approach.theta_rad;
        } else if (goal == Goal::kDock) {
          phase_ = Phase::kAtDock;
          phase_s_ = 0.0;
        } else if (loaded_) {
          phase_ = Phase::kAtDock;  // home with a load: leave it at the dock
          phase_s_ = 0.0;
        } else {
          phase_ = Phase::kParked;
        }
        break;
      }
      const PathPoint& w = path_[path_index_];
      const double dx = w.x_m - pose_.x_m, dy = w.y_m - pose_.y_m;
      const double dist = std::hypot(dx, dy);
      if (dist < 1e-6) {
        ++path_index_;
        break;
      }
      const double heading = std::atan2(dy, dx);
      const double err = core::normalizeAngle(heading - pose_.theta_rad);
      core::Pose2 next = pose_;
      double moved = 0.0;
      if (std::abs(err) > 1e-3) {
        const double turn = options_.turn_rate_radps * dt;
        next.theta_rad = core::normalizeAngle(pose_.theta_rad + std::clamp(err, -turn, turn));
      } else {
        moved = std::min(dist, options_.speed_mps * dt);
        next = {pose_.x_m + moved * dx / dist, pose_.y_m + moved * dy / dist, heading};
      }
      if (tryMove(next, robots, dt)) {
        stats_.distance_m += moved;
        if (moved > 0.0 && moved >= dist - 1e-12) ++path_index_;
      } else if (waited_s_ > options_.max_wait_s && goal_ == Goal::kApproach) {
        // A robot blocks the aisle: give the job up and go home another way.
        ++skipped_;
        ++stats_.aborted;
        job_slot_ = -1;
        waited_s_ = 0.0;
        if (!driveTo(dock_.x_m, dock_.y_m, Goal::kPark)) phase_ = Phase::kParked;
      }
      break;
    }
    case Phase::kTurning: {
      const double err = core::normalizeAngle(target_heading_ - pose_.theta_rad);
      if (std::abs(err) <= 1e-3) {
        pose_.theta_rad = target_heading_;
        phase_ = Phase::kEntering;
        travelled_m_ = 0.0;
        waited_s_ = 0.0;
        break;
      }
      const double turn = options_.turn_rate_radps * dt;
      core::Pose2 next = pose_;
      next.theta_rad = core::normalizeAngle(pose_.theta_rad + std::clamp(err, -turn, turn));
      tryMove(next, robots, dt);
      break;
    }
    case Phase::kEntering: {
      const double enter_m = planner_->lane(job_slot_).enter_m;
      const double moved = std::min(enter_m - travelled_m_, options_.approach_speed_mps * dt);
      const core::Pose2 next{pose_.x_m + moved * std::cos(pose_.theta_rad),
                             pose_.y_m + moved * std::sin(pose_.theta_rad), pose_.theta_rad};
      if (tryMove(next, robots, dt)) {
        travelled_m_ += moved;
        stats_.distance_m += moved;
        if (travelled_m_ >= enter_m - 1e-9) {
          phase_ = Phase::kDwelling;
          phase_s_ = 0.0;
        }
      } else if (waited_s_ > options_.max_wait_s) {
        ++skipped_;  // a robot sits in the lane: back out, job given up
        ++stats_.aborted;
        job_slot_ = -1;
        phase_ = Phase::kLeaving;
        waited_s_ = 0.0;
      }
      break;
    }
    case Phase::kDwelling: {
      phase_s_ += dt;
      if (phase_s_ + 1e-9 >= options_.dwell_s) {
        finishAtSlot(now_us, world, change);
        changed = true;
        phase_ = Phase::kLeaving;
        waited_s_ = 0.0;
      }
      break;
    }
    case Phase::kLeaving: {
      const double moved = std::min(travelled_m_, options_.approach_speed_mps * dt);
      const core::Pose2 next{pose_.x_m - moved * std::cos(pose_.theta_rad),
                             pose_.y_m - moved * std::sin(pose_.theta_rad), pose_.theta_rad};
      if (tryMove(next, robots, dt)) {
        travelled_m_ -= moved;
        stats_.distance_m += moved;
        if (travelled_m_ <= 1e-9) {
          travelled_m_ = 0.0;
          job_slot_ = -1;
          phase_ = Phase::kParked;
        }
      }
      break;
    }
    case Phase::kAtDock: {
      phase_s_ += dt;
      if (phase_s_ + 1e-9 >= options_.dock_dwell_s) {
        loaded_ = !loaded_;  // took the job's load, or left the one it carried
        ++stats_.dock_visits;
        if (job_slot_ < 0) {
          phase_ = Phase::kParked;
          break;
        }
        const SlotLane& lane = planner_->lane(job_slot_);
        if (!driveTo(lane.approach.x_m, lane.approach.y_m, Goal::kApproach)) {
          ++skipped_;
          ++stats_.aborted;
          job_slot_ = -1;
          phase_ = Phase::kParked;
        }
      }
      break;
    }
  }
  return changed;
}

bool Forklift::stepTeleport(core::TimestampUs now_us, const std::vector<RobotDisk>& robots,
                            World* world, MapChange* change) {
  if (now_us < next_us_) return false;
  while (next_us_ <= now_us) next_us_ += core::secondsToUs(options_.period_s);

  int accessible = 0, accessible_filled = 0;
  for (int i = 0; i < world->slotCount(); ++i) {
    if (!world->slot(i).forklift_access) continue;
    ++accessible;
    accessible_filled += world->slotFilled(i) ? 1 : 0;
  }
  if (accessible == 0) {
    ++skipped_;
    return false;
  }
  const double p_add =
      options_.add_probability >= 0.0
          ? options_.add_probability
          : 1.0 - static_cast<double>(accessible_filled) / static_cast<double>(accessible);
  const double u = static_cast<double>(rng_() >> 11) * (1.0 / 9007199254740992.0);
  bool add = u < p_add;
  for (int attempt = 0; attempt < 2; ++attempt, add = !add) {
    candidates_.clear();
    for (int i = 0; i < world->slotCount(); ++i) {
      const SlotSpec& s = world->slot(i);
      if (!s.forklift_access || world->slotFilled(i) == add) continue;
      if (!clearOfRobots(s.area, robots)) continue;
      candidates_.push_back(i);
    }
    if (candidates_.empty()) continue;
    const int slot = candidates_[rng_() % candidates_.size()];
    world->setSlotFilled(slot, add);
    MapChange c;
    c.stamp_us = now_us;
    c.slot = slot;
    c.added = add;
    c.area = world->slot(slot).area;
    c.filled_after = world->filledCount();
    log_.push_back(c);
    if (change != nullptr) *change = c;
    return true;
  }
  ++skipped_;
  return false;
}

core::Status Forklift::prepare(const World& world, const std::vector<RobotDisk>& robots) {
  core::Status valid = options_.validate();
  if (!valid) return valid;
  ForkliftMode mode = options_.mode;
  if (mode == ForkliftMode::kAuto) {
    mode = world.layout().generated || world.layout().has_forklift_dock ? ForkliftMode::kBody
                                                                        : ForkliftMode::kTeleport;
  }
  body_ = mode == ForkliftMode::kBody;
  if (!body_) return core::Status::ok();
  auto planner = ForkliftPlanner::create(world, options_.geometry);
  if (!planner) return planner.status();
  planner_ = std::make_unique<ForkliftPlanner>(std::move(*planner));
  const double reach =
      0.5 * std::hypot(options_.geometry.totalLength(), options_.geometry.body_width_m);
  if (world.layout().has_forklift_dock) {
    dock_ = world.layout().forklift_dock;
    if (!planner_->drivable(dock_.x_m, dock_.y_m)) {
      return core::invalidArgument("forklift dock: not in an aisle the fork-lift can drive");
    }
    for (const RobotDisk& r : robots) {
      if (std::hypot(r.x_m - dock_.x_m, r.y_m - dock_.y_m) < reach + options_.robot_radius_m) {
        return core::invalidArgument("forklift dock: a robot starts on it");
      }
    }
  } else {
    std::vector<PathPoint> avoid;
    for (const RobotDisk& r : robots) avoid.push_back({r.x_m, r.y_m});
    auto dock = planner_->chooseDock(avoid, reach + options_.robot_radius_m + 0.5);
    if (!dock) return dock.status();
    dock_ = *dock;
  }
  const int home = planner_->component(dock_.x_m, dock_.y_m);
  int reachable = 0;
  for (int s = 0; s < planner_->slotCount(); ++s) {
    const SlotLane& lane = planner_->lane(s);
    if (lane.reachable && planner_->component(lane.approach.x_m, lane.approach.y_m) == home) {
      ++reachable;
    }
  }
  if (reachable == 0) return core::invalidArgument("forklift: no slot is reachable from the dock");
  pose_ = dock_;
  phase_ = Phase::kParked;
  path_.reserve(static_cast<std::size_t>(planner_->cellCount()));
  log_.reserve(4096);  // the change log grows without allocating for a few days of changes
  candidates_.reserve(static_cast<std::size_t>(world.slotCount()));
  return core::Status::ok();
}

bool Forklift::startJob(const std::vector<RobotDisk>& robots, const World& world) {
  const int home = planner_->component(dock_.x_m, dock_.y_m);
  auto usable = [&](int s) {
    const SlotLane& lane = planner_->lane(s);
    return world.slot(s).forklift_access && lane.reachable &&
           planner_->component(lane.approach.x_m, lane.approach.y_m) == home;
  };
  int accessible = 0, accessible_filled = 0;
  for (int s = 0; s < world.slotCount(); ++s) {
    if (!usable(s)) continue;
    ++accessible;
    accessible_filled += world.slotFilled(s) ? 1 : 0;
  }
  if (accessible == 0) return false;
  const double p_add =
      options_.add_probability >= 0.0
          ? options_.add_probability
          : 1.0 - static_cast<double>(accessible_filled) / static_cast<double>(accessible);
  const double u = static_cast<double>(rng_() >> 11) * (1.0 / 9007199254740992.0);
  bool add = u < p_add;
  for (int attempt = 0; attempt < 2; ++attempt, add = !add) {
    candidates_.clear();
    for (int s = 0; s < world.slotCount(); ++s) {
      if (!usable(s) || world.slotFilled(s) == add) continue;
      bool lane_clear = true;
      for (int f : planner_->lane(s).front) lane_clear = lane_clear && !world.slotFilled(f);
      if (!lane_clear || !clearOfRobots(world.slot(s).area, robots)) continue;
      candidates_.push_back(s);
    }
    if (candidates_.empty()) continue;
    job_slot_ = candidates_[rng_() % candidates_.size()];
    job_add_ = add;
    ++stats_.jobs;
    const SlotLane& lane = planner_->lane(job_slot_);
    if (add) {  // the load it will carry has the slot's size
      const RectM& a = world.slot(job_slot_).area;
      load_along_m_ = lane.direction % 2 == 0 ? a.w_m : a.h_m;
      load_across_m_ = lane.direction % 2 == 0 ? a.h_m : a.w_m;
    }
    const bool via_dock = add != loaded_;  // fetch a load, or leave the one it carries first
    const bool ok = via_dock ? driveTo(dock_.x_m, dock_.y_m, Goal::kDock)
                             : driveTo(lane.approach.x_m, lane.approach.y_m, Goal::kApproach);
    if (!ok) {
      ++stats_.aborted;
      job_slot_ = -1;
      return false;
    }
    return true;
  }
  return false;
}

bool Forklift::driveTo(double x_m, double y_m, Goal goal) {
  if (!planner_->plan(pose_.x_m, pose_.y_m, x_m, y_m, &path_)) return false;
  stranded_ = false;
  path_index_ = 0;
  goal_ = goal;
  phase_ = Phase::kDriving;
  waited_s_ = 0.0;
  return true;
}

int Forklift::boxesAt(const core::Pose2& c, bool loaded, OrientedBox out[2]) const {
  const ForkliftGeometry& g = options_.geometry;
  const double L = g.totalLength();
  const double hx = std::cos(c.theta_rad), hy = std::sin(c.theta_rad);
  const double body_offset = -0.5 * L + 0.5 * g.body_length_m;
  out[0] = {c.x_m + body_offset * hx, c.y_m + body_offset * hy, c.theta_rad, 0.5 * g.body_length_m,
            0.5 * g.body_width_m};
  if (!loaded) return 1;
  const double load_offset = 0.5 * L - 0.5 * load_along_m_;  // front flush with the fork tips
  out[1] = {c.x_m + load_offset * hx, c.y_m + load_offset * hy, c.theta_rad, 0.5 * load_along_m_,
            0.5 * load_across_m_};
  return 2;
}

int Forklift::boxes(OrientedBox out[2]) const {
  if (!body_) return 0;
  return boxesAt(pose_, loaded_, out);
}

bool Forklift::overlapsDisk(double x_m, double y_m, double radius_m) const {
  if (!body_) return false;
  OrientedBox b[2];
  const int n = boxesAt(pose_, loaded_, b);
  for (int k = 0; k < n; ++k) {
    if (pointBoxDistance(x_m, y_m, b[k]) < radius_m) return true;
  }
  return false;
}

bool Forklift::blockedAt(const core::Pose2& next, const std::vector<RobotDisk>& robots) const {
  OrientedBox now[2], then[2];
  const int n_now = boxesAt(pose_, loaded_, now);
  const int n_then = boxesAt(next, loaded_, then);
  const double r = options_.robot_radius_m;
  for (const RobotDisk& robot : robots) {
    double d_now = 1e300, d_then = 1e300;
    for (int k = 0; k < n_now; ++k)
      d_now = std::min(d_now, pointBoxDistance(robot.x_m, robot.y_m, now[k]));
    for (int k = 0; k < n_then; ++k) {
      d_then = std::min(d_then, pointBoxDistance(robot.x_m, robot.y_m, then[k]));
    }
    if (d_then < r) return true;  // would touch the robot
    // Inside the margin only moves that open the gap are made.
    if (d_then < r + options_.robot_margin_m && d_then < d_now - 1e-9) return true;
  }
  return false;
}

bool Forklift::tryMove(const core::Pose2& next, const std::vector<RobotDisk>& robots, double dt_s) {
  if (blockedAt(next, robots)) {
    // A stop is a wait of half a second or more (not a step held while a robot turns away).
    if (waited_s_ < 0.5 && waited_s_ + dt_s >= 0.5) ++stats_.stops;
    waited_s_ += dt_s;
    stats_.waiting_s += dt_s;
    return false;
  }
  waited_s_ = 0.0;
  pose_ = next;
  return true;
}

void Forklift::finishAtSlot(core::TimestampUs now_us, World* world, MapChange* change) {
  const int slot = job_slot_;
  world->setSlotFilled(slot, job_add_);
  loaded_ = !job_add_;  // dropped the load, or picked the slot's up
  if (!job_add_) {
    const SlotLane& lane = planner_->lane(slot);
    const RectM& a = world->slot(slot).area;
    load_along_m_ = lane.direction % 2 == 0 ? a.w_m : a.h_m;
    load_across_m_ = lane.direction % 2 == 0 ? a.h_m : a.w_m;
  }
  MapChange c;
  c.stamp_us = now_us;
  c.slot = slot;
  c.added = job_add_;
  c.area = world->slot(slot).area;
  c.filled_after = world->filledCount();
  log_.push_back(c);
  if (change != nullptr) *change = c;
}

const char* Forklift::phaseName() const {
  switch (phase_) {
    case Phase::kParked:
      return "parked";
    case Phase::kDriving:
      return "driving";
    case Phase::kTurning:
      return "turning";
    case Phase::kEntering:
      return "entering";
    case Phase::kDwelling:
      return "dwelling";
    case Phase::kLeaving:
      return "leaving";
    case Phase::kAtDock:
      return "at_dock";
  }
  return "?";
}

}  // namespace deltamap::sim
