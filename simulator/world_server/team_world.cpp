#include "simulator/world_server/team_world.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "hal/files/ros_map.h"

namespace deltamap::sim {

std::int64_t stepsOf(double period_s, double dt_s) {
  return std::max<std::int64_t>(1, std::llround(period_s / dt_s));
}

int formatChangeRow(int index, const MapChange& change, char* out, std::size_t capacity) {
  return std::snprintf(out, capacity, "%d,%.2f,%d,%s,%.3f,%.3f,%.3f,%.3f,%d\n", index,
                       core::usToSeconds(change.stamp_us), change.slot,
                       change.added ? "add" : "remove", change.area.x_m, change.area.y_m,
                       change.area.w_m, change.area.h_m, change.filled_after);
}

core::Result<std::unique_ptr<TeamWorld>> TeamWorld::create(const Scenario& scenario,
                                                           std::uint64_t seed) {
  core::Result<World> world = core::invalidArgument("unset");
  if (!scenario.layout.static_map_yaml.empty()) {
    auto map = hal::loadRosMap(scenario.layout.static_map_yaml);
    if (!map) return map.status();
    world = World::create(scenario.layout, seed, &*map);
  } else {
    world = World::create(scenario.layout, seed);
  }
  if (!world) return world.status();
  for (const RobotSpec& spec : scenario.robots) {
    if (world->diskCollides(spec.start.x_m, spec.start.y_m, scenario.dynamics.robot_radius_m)) {
      return core::invalidArgument("robot " + spec.name + " starts inside an obstacle");
    }
  }
  std::unique_ptr<TeamWorld> team(new TeamWorld(scenario, seed, std::move(*world)));
  // The fork-lift body (when the layout gets one) plans on the world and parks off the robots.
  core::Status forklift = team->forklift_.prepare(team->world_, team->robot_disks_);
  if (!forklift) return forklift;
  return team;
}

TeamWorld::TeamWorld(const Scenario& scenario, std::uint64_t seed, World world)
    : scenario_(scenario),
      world_(std::move(world)),
      initial_truth_(world_.truth()),
      forklift_(scenario.forklift, seed),
      dt_s_(scenario.physics_dt_s),
      dt_us_(core::secondsToUs(scenario.physics_dt_s)),
      odometry_every_(stepsOf(scenario.odometry_period_s, scenario.physics_dt_s)),
      laser_every_(stepsOf(1.0 / scenario.laser.rate_hz, scenario.physics_dt_s)) {
  const int n = static_cast<int>(scenario.robots.size());
  for (int i = 0; i < n; ++i) {
    const RobotSpec& spec = scenario.robots[i];
    auto r = std::make_unique<TeamRobot>();
    r->spec = spec;
    const std::uint64_t rs = seed * 1000003ULL + static_cast<std::uint64_t>(i) * 7919ULL;
    r->drive = std::make_unique<DiffDrive>(scenario.dynamics, spec.start);
    r->encoders = std::make_unique<WheelEncoders>(scenario.encoders, rs + 1);
    if (scenario.encoders.slip_model == SlipModel::kTraction) {
      r->slip = std::make_unique<WheelSlip>(scenario.encoders, rs + 4);
    }
    r->firmware = std::make_unique<FirmwareOdometry>(scenario.odometry);
    r->laser = std::make_unique<LaserModel>(scenario.laser, rs + 2);
    r->clock = SimClock(core::secondsToUs(spec.clock_offset_s));
    r->laser_phase_steps = (laser_every_ * i) / n;
    robots_.push_back(std::move(r));
    collisions_.emplace_back(this, i);
  }
  robot_disks_.resize(n);
  for (int i = 0; i < n; ++i)
    robot_disks_[i] = {scenario.robots[i].start.x_m, scenario.robots[i].start.y_m};
  disks_.reserve(n);
}

bool TeamWorld::Collisions::collides(double x_m, double y_m) const {
  const double radius_m = team_->scenario_.dynamics.robot_radius_m;
  if (team_->world_.diskCollides(x_m, y_m, radius_m)) return true;
  if (team_->forklift_.overlapsDisk(x_m, y_m, radius_m)) return true;
  for (int i = 0; i < team_->robotCount(); ++i) {
    if (i == self_) continue;
    const core::Pose2& p = team_->robots_[i]->drive->state().pose;
    if (std::hypot(p.x_m - x_m, p.y_m - y_m) < 2.0 * radius_m) return true;
  }
  return false;
}

bool TeamWorld::step(MapChange* change) {
  ++step_;
  now_us_ = step_ * dt_us_;
  const int n = robotCount();
  for (int i = 0; i < n; ++i) {
    TeamRobot& r = *robots_[i];
    if (r.slip) {
      r.drive->setTraction(r.slip->tractionLeft(), r.slip->tractionRight());
      const double left0 = r.drive->state().s_left_m, right0 = r.drive->state().s_right_m;
      r.drive->advance(dt_s_, &collisions_[i]);
      r.slip->step(dt_s_, r.drive->state().s_left_m - left0, r.drive->state().s_right_m - right0);
    } else {
      r.drive->advance(dt_s_, &collisions_[i]);
    }
    const DiffDriveState& st = r.drive->state();
    r.encoders->update(st.wheelLeftM(), st.wheelRightM());
    r.firmware->update(r.encoders->leftTicks(), r.encoders->rightTicks(), dt_s_);
    r.clock.advanceTo(now_us_);
  }
  for (int i = 0; i < n; ++i) {
    robot_disks_[i] = {robots_[i]->drive->state().pose.x_m, robots_[i]->drive->state().pose.y_m};
  }
  return forklift_.step(now_us_, robot_disks_, &world_, change);
}

void TeamWorld::simulateScan(int i, core::Scan* scan) {
  disks_.clear();
  for (int j = 0; j < robotCount(); ++j) {
    if (j == i) continue;
    disks_.push_back({robot_disks_[j].x_m, robot_disks_[j].y_m, scenario_.dynamics.robot_radius_m});
  }
  // The fork-lift body: in no map, seen by every laser.
  OrientedBox footprint[2];
  const int n_boxes = forklift_.boxes(footprint);
  BoxObstacle boxes[2];
  for (int k = 0; k < n_boxes; ++k) {
    boxes[k] = {footprint[k].x_m, footprint[k].y_m, footprint[k].theta_rad,
                footprint[k].half_length_m, footprint[k].half_width_m};
  }
  TeamRobot& r = *robots_[i];
  r.laser->simulate(world_.truth(), r.drive->state().pose, disks_.data(),
                    static_cast<int>(disks_.size()), boxes, n_boxes, r.clock.now(), scan);
}

core::Odometry TeamWorld::odometrySample(int i) const {
  const TeamRobot& r = *robots_[i];
  return r.firmware->sample(r.clock.now());
}

}  // namespace deltamap::sim
