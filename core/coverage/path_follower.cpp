#include "core/coverage/path_follower.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/common/check.h"

namespace deltamap::core {
namespace {

constexpr double kPi = 3.14159265358979323846;

bool positiveFinite(double v) { return std::isfinite(v) && v > 0.0; }

// Moves value towards target by at most step.
double approach(double value, double target, double step) {
  if (target > value) return std::min(target, value + step);
  return std::max(target, value - step);
}

}  // namespace

const char* followerStateName(FollowerState state) {
  switch (state) {
    case FollowerState::kIdle:
      return "idle";
    case FollowerState::kFollowing:
      return "following";
    case FollowerState::kReached:
      return "reached";
    case FollowerState::kBlocked:
      return "blocked";
  }
  return "unknown";
}

Status PathFollowerOptions::validate() const {
  const double positive[] = {
      max_v_mps,   max_w_radps,       max_accel_mps2,     max_decel_mps2, max_angular_accel_radps2,
      lookahead_m, goal_tolerance_m,  turn_in_place_rad,  heading_gain,   robot_radius_m,
      horizon_s,   blocked_timeout_s, progress_timeout_s, min_speed_mps};
  for (double v : positive) {
    if (!positiveFinite(v)) return invalidArgument("path follower options must be positive");
  }
  const double non_negative[] = {avoid_margin_m,    stop_buffer_m,    progress_min_m,
                                 blocking_report_m, dynamic_margin_m, static_tolerance_m};
  for (double v : non_negative) {
    if (!(std::isfinite(v) && v >= 0.0)) {
      return invalidArgument("path follower margins must be >= 0");
    }
  }
  if (v_samples < 2 || v_samples > 50 || w_samples < 2 || w_samples > 100) {
    return invalidArgument("path follower: v_samples in 2..50, w_samples in 2..100");
  }
  if (max_path_points < 2) return invalidArgument("max_path_points must be >= 2");
  if (!(stop_share > 0.0 && stop_share <= 1.0))
    return invalidArgument("stop_share must be in (0, 1]");
  if (!(std::isfinite(memory_s) && memory_s >= 0.0 && std::isfinite(memory_radius_m) &&
        memory_radius_m >= 0.0)) {
    return invalidArgument("memory_s and memory_radius_m must be >= 0");
  }
  if (turn_in_place_rad > kPi) return invalidArgument("turn_in_place_rad must be <= pi");
  return Status::ok();
}

PathFollower::PathFollower(const PathFollowerOptions& options) : options_(options) {
  DELTAMAP_CHECK(options.validate().isOk());
  path_.resize(static_cast<std::size_t>(options.max_path_points));
  cumulative_.resize(static_cast<std::size_t>(options.max_path_points));
}

Status PathFollower::setPath(const Path& path, TimestampUs now_us) {
  const int n = static_cast<int>(path.points.size());
  if (n < 1) return invalidArgument("path follower: empty path");
  if (n > options_.max_path_points) return outOfRange("path follower: path too long");
  for (int i = 0; i < n; ++i) {
    const PathPoint& p = path.points[static_cast<std::size_t>(i)];
    if (!std::isfinite(p.x_m) || !std::isfinite(p.y_m)) {
      return invalidArgument("path follower: non-finite path point");
    }
  }
  path_size_ = n;
  cumulative_[0] = 0.0;
  for (int i = 0; i < n; ++i) {
    path_[static_cast<std::size_t>(i)] = path.points[static_cast<std::size_t>(i)];
    if (i > 0) {
      const PathPoint& a = path_[static_cast<std::size_t>(i - 1)];
      const PathPoint& b = path_[static_cast<std::size_t>(i)];
      cumulative_[static_cast<std::size_t>(i)] =
          cumulative_[static_cast<std::size_t>(i - 1)] + std::hypot(b.x_m - a.x_m, b.y_m - a.y_m);
    }
  }
  segment_ = 0;
  along_m_ = 0.0;
  remaining_m_ = cumulative_[static_cast<std::size_t>(n - 1)];
  best_remaining_m_ = remaining_m_;
  progress_us_ = now_us;
  obstructed_s_ = 0.0;
  blocking_count_ = 0;
  state_ = FollowerState::kFollowing;
  return Status::ok();
}

void PathFollower::clear() { state_ = FollowerState::kIdle; }

void PathFollower::projectOnPath(double x, double y) {
  if (path_size_ < 2) {
    along_m_ = 0.0;
    remaining_m_ = std::hypot(path_[0].x_m - x, path_[0].y_m - y);
    return;
  }
  // Progress is monotone: look from the current segment a few segments ahead.
  double best_d2 = std::numeric_limits<double>::infinity();
  int best_seg = segment_;
  double best_t = 0.0;
  const int last = std::min(path_size_ - 2, segment_ + 8);
  for (int s = segment_; s <= last; ++s) {
    const PathPoint& a = path_[static_cast<std::size_t>(s)];
    const PathPoint& b = path_[static_cast<std::size_t>(s + 1)];
    const double dx = b.x_m - a.x_m, dy = b.y_m - a.y_m;
    const double len2 = dx * dx + dy * dy;
    double t = len2 > 0.0 ? ((x - a.x_m) * dx + (y - a.y_m) * dy) / len2 : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    const double px = a.x_m + t * dx - x, py = a.y_m + t * dy - y;
    const double d2 = px * px + py * py;
    if (d2 < best_d2 - 1e-12) {
      best_d2 = d2;
      best_seg = s;
      best_t = t;
    }
  }
  const double seg_len = cumulative_[static_cast<std::size_t>(best_seg + 1)] -
                         cumulative_[static_cast<std::size_t>(best_seg)];
  const double along = cumulative_[static_cast<std::size_t>(best_seg)] + best_t * seg_len;
  if (along >= along_m_ || best_seg > segment_) {
    segment_ = best_seg;
    along_m_ = std::max(along_m_, along);
  }
  remaining_m_ = cumulative_[static_cast<std::size_t>(path_size_ - 1)] - along_m_;
}

void PathFollower::carrot(double* cx, double* cy) const {
  const double target = along_m_ + options_.lookahead_m;
  const double total = cumulative_[static_cast<std::size_t>(path_size_ - 1)];
  if (path_size_ < 2 || target >= total) {
    *cx = path_[static_cast<std::size_t>(path_size_ - 1)].x_m;
    *cy = path_[static_cast<std::size_t>(path_size_ - 1)].y_m;
    return;
  }
  int s = segment_;
  while (s < path_size_ - 2 && cumulative_[static_cast<std::size_t>(s + 1)] < target) ++s;
  const PathPoint& a = path_[static_cast<std::size_t>(s)];
  const PathPoint& b = path_[static_cast<std::size_t>(s + 1)];
  const double len =
      cumulative_[static_cast<std::size_t>(s + 1)] - cumulative_[static_cast<std::size_t>(s)];
  const double t =
      len > 0.0 ? std::clamp((target - cumulative_[static_cast<std::size_t>(s)]) / len, 0.0, 1.0)
                : 1.0;
  *cx = a.x_m + t * (b.x_m - a.x_m);
  *cy = a.y_m + t * (b.y_m - a.y_m);
}

double PathFollower::freeDistance(double v_mps, double w_radps, const double* xy, int count,
                                  double clearance_m, double hard_m, double max_m) {
  if (v_mps <= 1e-9) return max_m;  // a disk turning on the spot sweeps nothing new
  double free = max_m;
  // A point already inside the clearance (a wall brushed, a robot that came close) may come at
  // most 5 mm closer (range noise) and never within hard_m, so motions that keep or grow the
  // distance stay allowed.
  auto effective = [&](double px, double py) {
    const double now = std::hypot(px, py);
    return now >= clearance_m ? clearance_m : std::max(hard_m, now - 0.005);
  };
  if (std::abs(w_radps) < 1e-4 * std::max(v_mps, 1e-3)) {
    // Straight ahead along +x.
    for (int k = 0; k < count; ++k) {
      const double px = xy[2 * k], py = xy[2 * k + 1];
      if (std::abs(py) >= clearance_m || px + clearance_m < 0.0 || px - clearance_m > free) {
        continue;
      }
      const double r = effective(px, py);
      if (std::abs(py) >= r) continue;
      const double h = std::sqrt(r * r - py * py);
      if (px - h <= 0.0) {
        if (px > 0.0) return 0.0;  // touching and closing in
        continue;                  // behind: moving away
      }
      free = std::min(free, px - h);
    }
    return std::max(0.0, free);
  }
  // Arc of signed radius R around the centre (0, R); the robot moves counter-clockwise around
  // it when R > 0 (left turn), clockwise when R < 0.
  const double radius = v_mps / w_radps;
  const double ra = std::abs(radius);
  const double sign = radius > 0.0 ? 1.0 : -1.0;
  for (int k = 0; k < count; ++k) {
    const double px = xy[2 * k], py = xy[2 * k + 1];
    const double qy = py - radius;
    const double d = std::hypot(px, qy);
    if (std::abs(d - ra) >= clearance_m) continue;  // never within the clearance of the circle
    const double r = effective(px, py);
    if (std::abs(d - ra) >= r) continue;
    // Travel angle from the robot's start (0, -R) relative to the centre to the point.
    const double cross = radius * px;  // (0, -R) x (px, qy)
    const double dot = -radius * qy;   // (0, -R) . (px, qy)
    double theta = std::atan2(sign * cross, dot);
    if (theta < 0.0) theta += 2.0 * kPi;
    double delta = kPi;  // a point at the centre is within r of the whole circle (ra < r)
    if (d > 1e-9) {
      const double c = (ra * ra + d * d - r * r) / (2.0 * ra * d);
      delta = c >= 1.0 ? 0.0 : (c <= -1.0 ? kPi : std::acos(c));
    }
    double start = theta - delta;  // first contact along the arc
    if (start <= 0.0) {
      if (theta < kPi) return 0.0;  // touching and closing in
      start += 2.0 * kPi;           // behind: next contact one turn later
    }
    free = std::min(free, ra * start);
  }
  return std::max(0.0, free);
}

bool PathFollower::isStatic(double map_x, double map_y) const {
  if (static_clearance_ == nullptr) return true;
  const CellIndex c = static_geometry_.worldToCell(map_x, map_y);
  if (!static_geometry_.contains(c)) return true;  // beyond the map: walls
  return static_clearance_[static_geometry_.linear(c)] <= options_.static_tolerance_m;
}

void PathFollower::addPoint(double x, double y, double map_x, double map_y) {
  if (isStatic(map_x, map_y)) {
    points_[static_cast<std::size_t>(2 * point_count_)] = x;
    points_[static_cast<std::size_t>(2 * point_count_ + 1)] = y;
    ++point_count_;
  } else {
    dynamic_points_[static_cast<std::size_t>(2 * dynamic_count_)] = x;
    dynamic_points_[static_cast<std::size_t>(2 * dynamic_count_ + 1)] = y;
    ++dynamic_count_;
  }
}

void PathFollower::loadScan(const Pose2& T_map_robot, const Scan& scan, const Pose2& T_robot_laser,
                            TimestampUs now_us) {
  // Laser returns in the robot frame; the near ones are remembered in the map frame.
  point_count_ = 0;
  dynamic_count_ = 0;
  const double r_mem = options_.memory_radius_m;
  for (int i = 0; i < scan.beam_count && i < kMaxBeams; ++i) {
    if (!scan.hasReturn(i)) continue;
    const double r = scan.ranges_m[static_cast<std::size_t>(i)];
    const double a = scan.angle(i);
    double x, y, mx, my;
    T_robot_laser.transformPoint(r * std::cos(a), r * std::sin(a), &x, &y);
    T_map_robot.transformPoint(x, y, &mx, &my);
    addPoint(x, y, mx, my);
    if (options_.memory_s > 0.0 && x * x + y * y <= r_mem * r_mem) {
      Remembered& m = memory_[static_cast<std::size_t>(memory_next_)];
      memory_next_ = (memory_next_ + 1) % kMemory;
      m.x_m = mx;
      m.y_m = my;
      m.stamp_us = now_us;
    }
  }
  if (!(options_.memory_s > 0.0) || scan.beam_count < 2) return;
  // Remembered returns that the laser cannot see now (outside its field of view).
  const double fov_lo = scan.angle_min_rad, fov_hi = scan.angle(scan.beam_count - 1);
  const Pose2 T_robot_map = T_map_robot.inverse();
  const Pose2 T_laser_robot = T_robot_laser.inverse();
  const TimestampUs oldest = now_us - secondsToUs(options_.memory_s);
  for (const Remembered& m : memory_) {
    if (m.stamp_us < oldest || m.stamp_us >= now_us) continue;
    double x, y;
    T_robot_map.transformPoint(m.x_m, m.y_m, &x, &y);
    if (x * x + y * y > r_mem * r_mem) continue;
    double lx, ly;
    T_laser_robot.transformPoint(x, y, &lx, &ly);
    const double bearing = std::atan2(ly, lx);
    if (bearing >= fov_lo && bearing <= fov_hi) continue;  // in view: the scan says what is there
    addPoint(x, y, m.x_m, m.y_m);
  }
}

bool PathFollower::chooseCommand(double v_des, double w_des, double dt, double lx, double ly,
                                 double dist, double* v_out, double* w_out) const {
  const PathFollowerOptions& o = options_;
  const double dv_up = o.max_accel_mps2 * dt, dv_down = o.max_decel_mps2 * dt;
  const double dw = o.max_angular_accel_radps2 * dt;
  // Dynamic window: commands reachable within dt, checked against the scan.
  const double v_lo = std::max(0.0, v_cmd_ - dv_down), v_hi = std::min(o.max_v_mps, v_cmd_ + dv_up);
  const double w_lo = std::max(-o.max_w_radps, w_cmd_ - dw);
  const double w_hi = std::min(o.max_w_radps, w_cmd_ + dw);
  const double clearance = o.robot_radius_m + o.avoid_margin_m;
  const double dynamic_clearance = o.robot_radius_m + o.dynamic_margin_m;
  auto admissible = [&](double v, double w, double* free_out) {
    const double stop = v * v / (2.0 * o.max_decel_mps2) + o.stop_buffer_m;
    const double check = std::max(v * o.horizon_s, stop / o.stop_share + 0.1);
    const double free = std::min(
        freeDistance(v, w, points_.data(), point_count_, clearance, o.robot_radius_m + 0.04, check),
        freeDistance(v, w, dynamic_points_.data(), dynamic_count_, dynamic_clearance,
                     o.robot_radius_m + 0.5 * o.dynamic_margin_m, check));
    *free_out = free;
    if (v <= 1e-9) return true;
    return v <=
           std::sqrt(2.0 * o.max_decel_mps2 * std::max(0.0, o.stop_share * free - o.stop_buffer_m));
  };
  const double v_want = std::clamp(v_des, v_lo, v_hi), w_want = std::clamp(w_des, w_lo, w_hi);
  double free_want = 0.0;
  if (admissible(v_want, w_want, &free_want)) {
    *v_out = v_want;
    *w_out = w_want;
    return true;
  }
  double best_v = v_lo, best_w = w_want, best_cost = std::numeric_limits<double>::infinity();
  for (int i = 0; i < o.v_samples; ++i) {
    const double v = v_lo + (v_hi - v_lo) * i / (o.v_samples - 1);
    for (int j = 0; j <= o.w_samples; ++j) {
      // The last sample is the wanted turn rate itself.
      const double w = j < o.w_samples ? w_lo + (w_hi - w_lo) * j / (o.w_samples - 1) : w_want;
      double free = 0.0;
      if (!admissible(v, w, &free)) continue;
      const double ev = (v - v_des) / o.max_v_mps, ew = (w - w_des) / o.max_w_radps;
      double cost = ev * ev + 0.5 * ew * ew;
      if (dist > 0.0) {
        // Progress towards the target along the arc, as far as the arc is free within the
        // horizon; closeness to the wanted command breaks ties.
        const double s = std::min(v * o.horizon_s, std::max(0.0, free - o.stop_buffer_m));
        double ex = s, ey = 0.0;
        if (std::abs(w) > 1e-6 && v > 1e-9) {
          const double radius = v / w, turn = s / radius;
          ex = radius * std::sin(turn);
          ey = radius * (1.0 - std::cos(turn));
        }
        cost = -(dist - std::hypot(lx - ex, ly - ey)) + 0.05 * cost;
      }
      if (cost < best_cost) {
        best_cost = cost;
        best_v = v;
        best_w = w;
      }
    }
  }
  *v_out = best_v;
  *w_out = best_w;
  return false;
}

void PathFollower::filterCommand(double v_want, double w_want, const Pose2& T_map_robot,
                                 const Scan& scan, const Pose2& T_robot_laser, TimestampUs now_us,
                                 double* v_mps, double* w_radps) {
  double dt = last_us_ >= 0 ? usToSeconds(now_us - last_us_) : 0.1;
  if (!(dt > 0.0)) dt = 0.1;
  dt = std::clamp(dt, 0.02, 0.5);
  last_us_ = now_us;
  loadScan(T_map_robot, scan, T_robot_laser, now_us);
  const double v = std::isfinite(v_want) ? std::max(0.0, v_want) : 0.0;  // no reversing blind
  const double w = std::isfinite(w_want) ? w_want : 0.0;
  chooseCommand(v, w, dt, 0.0, 0.0, 0.0, &v_cmd_, &w_cmd_);
  *v_mps = v_cmd_;
  *w_radps = w_cmd_;
}

FollowerState PathFollower::update(const Pose2& T_map_robot, const Scan& scan,
                                   const Pose2& T_robot_laser, TimestampUs now_us, double* v_mps,
                                   double* w_radps) {
  double dt = last_us_ >= 0 ? usToSeconds(now_us - last_us_) : 0.1;
  if (!(dt > 0.0)) dt = 0.1;
  dt = std::clamp(dt, 0.02, 0.5);
  last_us_ = now_us;
  pose_ = T_map_robot;
  const PathFollowerOptions& o = options_;
  const double dv_down = o.max_decel_mps2 * dt;
  const double dw = o.max_angular_accel_radps2 * dt;

  loadScan(T_map_robot, scan, T_robot_laser, now_us);

  auto brake = [&]() {
    v_cmd_ = approach(v_cmd_, 0.0, dv_down);
    w_cmd_ = approach(w_cmd_, 0.0, dw);
    *v_mps = v_cmd_;
    *w_radps = w_cmd_;
    return state_;
  };
  if (state_ != FollowerState::kFollowing) return brake();

  projectOnPath(T_map_robot.x_m, T_map_robot.y_m);
  const PathPoint& end = path_[static_cast<std::size_t>(path_size_ - 1)];
  const double to_goal = std::hypot(end.x_m - T_map_robot.x_m, end.y_m - T_map_robot.y_m);
  if (to_goal <= o.goal_tolerance_m) {
    state_ = FollowerState::kReached;
    return brake();
  }
  // Progress watchdog.
  const double remaining = std::max(remaining_m_, to_goal);
  if (remaining < best_remaining_m_ - o.progress_min_m) {
    best_remaining_m_ = remaining;
    progress_us_ = now_us;
  }

  // Pursuit command towards the carrot.
  double cx, cy;
  carrot(&cx, &cy);
  double lx, ly;
  T_map_robot.inverse().transformPoint(cx, cy, &lx, &ly);
  const double alpha = std::atan2(ly, lx);
  const double dist = std::max(1e-3, std::hypot(lx, ly));
  double v_des = 0.0, w_des = 0.0;
  if (std::abs(alpha) > o.turn_in_place_rad) {
    w_des = std::clamp(o.heading_gain * alpha, -o.max_w_radps, o.max_w_radps);
  } else {
    const double curvature = 2.0 * std::sin(alpha) / dist;
    v_des = o.max_v_mps * (1.0 - 0.5 * std::abs(alpha) / o.turn_in_place_rad);
    v_des = std::min(v_des, std::sqrt(2.0 * o.max_decel_mps2 * remaining));
    w_des = v_des * curvature;
    if (std::abs(w_des) > o.max_w_radps) {
      v_des *= o.max_w_radps / std::abs(w_des);
      w_des = std::copysign(o.max_w_radps, w_des);
    }
  }

  double best_v = 0.0, best_w = 0.0;
  const bool want_ok = chooseCommand(v_des, w_des, dt, lx, ly, dist, &best_v, &best_w);
  v_cmd_ = best_v;
  w_cmd_ = best_w;
  *v_mps = v_cmd_;
  *w_radps = w_cmd_;

  // Blocked: the wanted motion stays impossible and the robot is not getting anywhere.
  if (!want_ok && v_des >= o.min_speed_mps && best_v < o.min_speed_mps) {
    obstructed_s_ += dt;
  } else if (best_v >= o.min_speed_mps || want_ok) {
    obstructed_s_ = 0.0;
  }
  const bool stuck = obstructed_s_ >= o.blocked_timeout_s;
  const bool no_progress = usToSeconds(now_us - progress_us_) >= o.progress_timeout_s;
  if (stuck || no_progress) {
    state_ = FollowerState::kBlocked;
    blocking_count_ = 0;
    for (int k = 0; k < point_count_ + dynamic_count_; ++k) {
      const bool dyn = k >= point_count_;
      const int j = dyn ? k - point_count_ : k;
      const double px = (dyn ? dynamic_points_ : points_)[static_cast<std::size_t>(2 * j)];
      const double py = (dyn ? dynamic_points_ : points_)[static_cast<std::size_t>(2 * j + 1)];
      if (px < -0.1 || std::hypot(px, py) > o.blocking_report_m) continue;
      double mx, my;
      T_map_robot.transformPoint(px, py, &mx, &my);
      blocking_[static_cast<std::size_t>(2 * blocking_count_)] = mx;
      blocking_[static_cast<std::size_t>(2 * blocking_count_ + 1)] = my;
      ++blocking_count_;
      if (blocking_count_ >= kMaxBeams) break;
    }
    return brake();
  }
  return state_;
}

}  // namespace deltamap::core
