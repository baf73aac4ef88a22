#pragma once

#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <mutex>
#include <random>

#include "core/grid/occupancy_grid.h"
#include "core/grid/ray_tracer.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "hal/interfaces/clock.h"
#include "hal/interfaces/laser_scanner.h"
#include "hal/interfaces/mobile_base.h"

namespace deltamap::daemon::testing {

// A 20 m x 20 m hall with walls, racks and pillars (as tests/core/delta_mapper), in which a
// simulated robot moves: deterministic, in simulated time that advances only when the loop
// asks the laser for its next scan, so a test runs minutes of robot time in a second.
class FakeHall {
 public:
  static constexpr double kRes = 0.05;
  FakeHall()
      : grid_(*core::GridGeometry::create({0, 0, 0}, kRes, 400, 400),
              core::OccupancyGridOptions{}) {
    fill(0, 0, 20, 20, false);
    fill(0, 0, 20, 0.2, true);
    fill(0, 19.8, 20, 20, true);
    fill(0, 0, 0.2, 20, true);
    fill(19.8, 0, 20, 20, true);
    for (double x = 2.0; x < 19.0; x += 3.0) {
      fill(x, 14.0, x + 1.5, 15.0, true);
      fill(x + 0.5, 5.0, x + 0.9, 5.4, true);
    }
  }
  void fill(double x0, double y0, double x1, double y1, bool occupied) {
    const auto& o = grid_.options();
    for (int cy = int(std::lround(y0 / kRes)); cy < int(std::lround(y1 / kRes)); ++cy)
      for (int cx = int(std::lround(x0 / kRes)); cx < int(std::lround(x1 / kRes)); ++cx)
        grid_.setLogOdds(grid_.geometry().linear({cx, cy}), occupied ? o.clamp_max : o.clamp_min);
  }
  const core::OccupancyGrid& grid() const { return grid_; }
  bool occupiedAt(double x, double y) const {
    const core::CellIndex c = grid_.geometry().worldToCell(x, y);
    return !grid_.geometry().contains(c) ||
           grid_.state(grid_.geometry().linear(c)) == core::CellState::kOccupied;
  }

 private:
  core::OccupancyGrid grid_;
};

struct FakeWorldOptions {
  double scan_period_s = 0.1;
  int beam_count = 361;  // over 180 degrees
  double range_max_m = 8.0;
  core::Pose2 start{10.0, 10.0, 0.0};
  // Scripted motion: the robot shuttles along y = start.y between x0 and x1 at 0.5 m/s
  // whatever it is commanded (tests of Δ-mapping); otherwise it follows the commands.
  bool scripted = false;
  double scripted_x0 = 3.0, scripted_x1 = 17.0;
  std::int64_t scan_latency_us = 0;  // scans arrive this old (a late loop / slow link)
  std::uint32_t seed = 3;
};

// Clock, laser and base of one simulated robot in a FakeHall. Thread-safe (the supervisor may
// stop the base from another thread).
class FakeWorld final : public hal::Clock {
 public:
  FakeWorld(const FakeHall* hall, const FakeWorldOptions& options)
      : hall_(hall), options_(options), truth_(options.start), rng_(options.seed) {
    odometry_pose_ = {};
    queueOdometry();
  }

  core::TimestampUs now() const override { return now_us_.load(); }
  void sleepUntil(core::TimestampUs t) override {
    core::TimestampUs n = now_us_.load();
    while (n < t && !now_us_.compare_exchange_weak(n, t)) {
    }
  }

  class Laser final : public hal::LaserScanner {
   public:
    explicit Laser(FakeWorld* w) : w_(w) {}
    core::Status next(core::Scan* scan, std::int64_t timeout_us) override {
      return w_->nextScan(scan, timeout_us);
    }
    hal::LaserStats stats() const override { return w_->laserStats(); }

   private:
    FakeWorld* w_;
  };

  class Base final : public hal::MobileBase {
   public:
    explicit Base(FakeWorld* w) : w_(w) {}
    core::Status next(core::Odometry* odometry, std::int64_t) override {
      return w_->nextOdometry(odometry);
    }
    hal::BaseStatus status() const override { return w_->baseStatus(); }
    core::Status command(double v, double w) override { return w_->command(v, w, false); }
    core::Status stop() override { return w_->command(0.0, 0.0, true); }
    hal::BaseStats stats() const override { return {}; }

   private:
    FakeWorld* w_;
  };

  Laser* laser() { return &laser_; }
  Base* base() { return &base_; }

  // The laser cable: while unplugged, next() waits its timeout and says kUnavailable.
  void unplugLaser(bool unplugged) { unplugged_.store(unplugged); }
  // While mute, next() waits its timeout and says kTimeout (laser on, no data).
  void muteLaser(bool mute) { mute_.store(mute); }
  // Stops odometry (a base whose link is down).
  void muteBase(bool mute) { base_mute_.store(mute); }
  // Jams the base (wedged against something the laser cannot see): it reports a stall and does
  // not translate, whatever it is told; it can still turn.
  void jamBase(bool jammed) { jammed_.store(jammed); }
  // Moves the robot without odometry noticing (kidnapping).
  void teleport(const core::Pose2& pose) {
    std::lock_guard<std::mutex> lock(mutex_);
    truth_ = pose;
  }
  void setScanLatency(std::int64_t us) {
    std::lock_guard<std::mutex> lock(mutex_);
    options_.scan_latency_us = us;
  }

  core::Pose2 truth() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return truth_;
  }
  void lastCommand(double* v, double* w) const {
    std::lock_guard<std::mutex> lock(mutex_);
    *v = v_;
    *w = w_;
  }
  std::uint64_t commands() const { return commands_.load(); }
  std::uint64_t stops() const { return stops_.load(); }
  // Non-zero commands received since the last call.
  std::uint64_t takeMovingCommands() { return moving_commands_.exchange(0); }
  double travelled() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return travelled_m_;
  }

 private:
  core::Status nextScan(core::Scan* scan, std::int64_t timeout_us) {
    if (unplugged_.load() || mute_.load()) {
      now_us_.fetch_add(timeout_us);
      return core::Status(
          unplugged_.load() ? core::StatusCode::kUnavailable : core::StatusCode::kTimeout,
          "fake laser");
    }
    std::lock_guard<std::mutex> lock(mutex_);
    const std::int64_t dt_us = static_cast<std::int64_t>(options_.scan_period_s * 1e6);
    const core::TimestampUs t = now_us_.fetch_add(dt_us) + dt_us;
    step(options_.scan_period_s);
    queueOdometryLocked(t);
    scan->stamp_us = t - options_.scan_latency_us;
    scan->beam_count = options_.beam_count;
    scan->angle_min_rad = -M_PI / 2;
    scan->angle_increment_rad = M_PI / (options_.beam_count - 1);
    scan->range_min_m = 0.0;
    scan->range_max_m = options_.range_max_m;
    std::normal_distribution<double> noise(0.0, 0.01);
    for (int i = 0; i < scan->beam_count; ++i) {
      const auto r = core::castRay(hall_->grid(), truth_.x_m, truth_.y_m,
                                   truth_.theta_rad + scan->angle(i), options_.range_max_m);
      scan->ranges_m[i] = r.hit ? static_cast<float>(r.range_m + noise(rng_)) : 8.0f;
      scan->flags[i] = r.hit ? core::kBeamOk : core::kBeamOverflow;
    }
    ++scans_;
    return core::Status::ok();
  }

  void step(double dt) {
    double v = v_, w = w_;
    if (options_.scripted) {
      v = 0.5;
      w = 0.0;
      const double wanted = truth_.x_m > options_.scripted_x1   ? -1.0
                            : truth_.x_m < options_.scripted_x0 ? 1.0
                                                                : direction_;
      if (wanted != direction_) {
        // Turn on the spot at the end of the aisle (odometry sees the turn).
        direction_ = wanted;
        const core::Pose2 turn{0.0, 0.0, M_PI};
        truth_ = truth_.compose(turn);
        odometry_pose_ = odometry_pose_.compose(turn);
      }
    }
    const core::Pose2 motion{v * dt, 0.0, w * dt};
    const core::Pose2 next = truth_.compose(motion);
    // Collision: a point 0.3 m ahead (or behind when reversing) must be free.
    const double probe = v >= 0 ? 0.3 : -0.3;
    double px, py;
    next.transformPoint(probe, 0.0, &px, &py);
    stalled_ = jammed_.load() || hall_->occupiedAt(px, py);
    if (!stalled_) {
      travelled_m_ += std::abs(v * dt);
      truth_ = next;
      odometry_pose_ = odometry_pose_.compose(motion);
    } else {
      truth_.theta_rad = core::normalizeAngle(truth_.theta_rad + w * dt);
      odometry_pose_ = odometry_pose_.compose({0.0, 0.0, w * dt});
    }
  }

  void queueOdometry() {
    std::lock_guard<std::mutex> lock(mutex_);
    queueOdometryLocked(now_us_.load());
  }
  void queueOdometryLocked(core::TimestampUs t) {
    if (base_mute_.load()) return;
    core::Odometry o;
    o.stamp_us = t;
    o.pose = odometry_pose_;
    o.v_mps = v_;
    o.w_radps = w_;
    // A fixed ring (the fake runs on the loop thread, whose allocations a test counts).
    odometry_[(odometry_head_ + odometry_count_) % odometry_.size()] = o;
    if (odometry_count_ < odometry_.size()) {
      ++odometry_count_;
    } else {
      odometry_head_ = (odometry_head_ + 1) % odometry_.size();
    }
  }
  core::Status nextOdometry(core::Odometry* odometry) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (odometry_count_ == 0) return core::Status(core::StatusCode::kTimeout, "no odometry");
    *odometry = odometry_[odometry_head_];
    odometry_head_ = (odometry_head_ + 1) % odometry_.size();
    --odometry_count_;
    return core::Status::ok();
  }
  hal::BaseStatus baseStatus() const {
    std::lock_guard<std::mutex> lock(mutex_);
    hal::BaseStatus s;
    s.connected = !base_mute_.load();
    s.motors_enabled = true;
    s.left_stall = s.right_stall = stalled_;
    return s;
  }
  core::Status command(double v, double w, bool stop) {
    std::lock_guard<std::mutex> lock(mutex_);
    v_ = v;
    w_ = w;
    (stop ? stops_ : commands_).fetch_add(1);
    if (v != 0.0 || w != 0.0) moving_commands_.fetch_add(1);
    return core::Status::ok();
  }
  hal::LaserStats laserStats() const {
    std::lock_guard<std::mutex> lock(mutex_);
    hal::LaserStats s;
    s.scans = scans_;
    return s;
  }

  const FakeHall* hall_;
  FakeWorldOptions options_;
  Laser laser_{this};
  Base base_{this};
  std::atomic<core::TimestampUs> now_us_{1000000};
  mutable std::mutex mutex_;
  core::Pose2 truth_;
  core::Pose2 odometry_pose_;
  std::array<core::Odometry, 64> odometry_{};
  std::size_t odometry_head_ = 0, odometry_count_ = 0;
  double v_ = 0.0, w_ = 0.0;
  double direction_ = 1.0;
  bool stalled_ = false;
  std::atomic<bool> jammed_{false};
  double travelled_m_ = 0.0;
  std::uint64_t scans_ = 0;
  std::mt19937 rng_;
  std::atomic<bool> unplugged_{false}, mute_{false}, base_mute_{false};
  std::atomic<std::uint64_t> commands_{0}, stops_{0}, moving_commands_{0};
};

}  // namespace deltamap::daemon::testing
