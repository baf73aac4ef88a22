#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "core/types/time.h"
#include "simulator/batch_runner/scenario.h"
#include "simulator/dynamics/diff_drive.h"
#include "simulator/sensors/encoder_model.h"
#include "simulator/sensors/laser_model.h"
#include "simulator/sensors/wheel_slip.h"
#include "simulator/sim_hal/sim_clock.h"
#include "simulator/world/forklift.h"
#include "simulator/world/world.h"

namespace deltamap::sim {

// The simulated hardware of one robot: CVODE base, wheel encoders, firmware odometry, laser
// and the robot's local clock (with the scenario's clock offset).
struct TeamRobot {
  RobotSpec spec;
  std::unique_ptr<DiffDrive> drive;
  std::unique_ptr<WheelEncoders> encoders;
  std::unique_ptr<WheelSlip> slip;  // slips that last (encoders.slip_model traction), else null
  std::unique_ptr<FirmwareOdometry> firmware;
  std::unique_ptr<LaserModel> laser;
  SimClock clock;
  std::int64_t laser_phase_steps = 0;  // scans of the robots are spread over the laser period
};

// The team's world stepped in lockstep, without any robot software: the warehouse with its
// forklift, and per robot the dynamics (collisions with the world and the other robots),
// encoders, firmware odometry and laser. The batch runner and the world server both drive it;
// deterministic from the seed. No allocation per step after create() (the forklift's change
// log grows by one entry per change).
class TeamWorld {
 public:
  // Builds the world (over the layout's ROS map when it names one), the forklift and every
  // robot of a validated scenario (Scenario::validate; errors: unreadable map, bad layout, robot
  // starting in an obstacle). Robot i's models are seeded from seed and i as the batch runner's.
  static core::Result<std::unique_ptr<TeamWorld>> create(const Scenario& scenario,
                                                         std::uint64_t seed);
  TeamWorld(const TeamWorld&) = delete;
  TeamWorld& operator=(const TeamWorld&) = delete;

  // Advances one physics step of physics_dt_s: dynamics, encoders, firmware and clocks of every
  // robot, then the forklift. Returns true and fills *change when the forklift changed a slot.
  bool step(MapChange* change);

  // Steps taken so far; simulated time is step() * dt.
  std::int64_t stepCount() const { return step_; }
  core::TimestampUs nowUs() const { return now_us_; }
  core::TimestampUs dtUs() const { return dt_us_; }
  double dtS() const { return dt_s_; }
  // Physics steps per odometry sample and per laser scan.
  std::int64_t odometryEverySteps() const { return odometry_every_; }
  std::int64_t laserEverySteps() const { return laser_every_; }
  // True when robot i's odometry sample / laser scan falls on the current step.
  bool odometryDue() const { return step_ % odometry_every_ == 0; }
  bool laserDue(int i) const { return (step_ + robots_[i]->laser_phase_steps) % laser_every_ == 0; }

  // Simulates robot i's scan now (stamped on its local clock); the other robots are disks.
  void simulateScan(int i, core::Scan* scan);
  // Robot i's firmware odometry sample now, stamped on its local clock.
  core::Odometry odometrySample(int i) const;
  // Sets robot i's commanded forward speed and turn rate.
  void command(int i, double v_mps, double w_radps) { robots_[i]->drive->command(v_mps, w_radps); }

  int robotCount() const { return static_cast<int>(robots_.size()); }
  const TeamRobot& robot(int i) const { return *robots_[i]; }
  TeamRobot& robot(int i) { return *robots_[i]; }
  const World& world() const { return world_; }
  // The ground truth at time 0 (M0 of the robots' maps).
  const core::TriStateGrid& initialTruth() const { return initial_truth_; }
  const Forklift& forklift() const { return forklift_; }
  const Scenario& scenario() const { return scenario_; }

 private:
  TeamWorld(const Scenario& scenario, std::uint64_t seed, World world);

  // Collision test for one robot: the world's occupied cells and the other robots' disks.
  class Collisions final : public CollisionChecker {
   public:
    Collisions(const TeamWorld* team, int self) : team_(team), self_(self) {}
    bool collides(double x_m, double y_m) const override;

   private:
    const TeamWorld* team_;
    int self_;
  };

  Scenario scenario_;
  World world_;
  core::TriStateGrid initial_truth_;
  Forklift forklift_;
  double dt_s_;
  core::TimestampUs dt_us_;
  std::int64_t odometry_every_;
  std::int64_t laser_every_;
  std::int64_t step_ = 0;
  core::TimestampUs now_us_ = 0;
  std::vector<std::unique_ptr<TeamRobot>> robots_;
  std::vector<Collisions> collisions_;
  std::vector<RobotDisk> robot_disks_;
  std::vector<DiskObstacle> disks_;
};

// Physics steps in one period (at least 1).
std::int64_t stepsOf(double period_s, double dt_s);
// Header of changes.csv, the forklift's log.
inline constexpr const char kChangesCsvHeader[] =
    "index,t_s,slot,action,x_m,y_m,w_m,h_m,filled_after\n";
// One changes.csv row (with newline) for change number index; returns the characters written.
int formatChangeRow(int index, const MapChange& change, char* out, std::size_t capacity);

}  // namespace deltamap::sim
