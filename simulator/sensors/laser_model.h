#pragma once

#include <cstdint>

#include "core/grid/occupancy_grid.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "simulator/sensors/sim_random.h"

namespace deltamap::sim {

// SICK LMS200 model: 180° field of view at 1° (181 beams) or 0.5° (361 beams), ranges in mm
// (8.183 m limit) or cm mode, Gaussian noise, occasional invalid beams.
struct LaserOptions {
  int beam_count = 181;  // 181 (1°) or 361 (0.5°); any 2..kMaxBeams accepted
  double fov_deg = 180.0;
  double range_max_m = 8.183;  // mm mode; 81.83 in cm mode
  double range_min_m = 0.01;
  double range_unit_m = 0.001;  // quantisation of reported ranges (mm mode)
  double noise_sigma_m = 0.01;
  double invalid_probability = 0.001;  // per beam: reported as kBeamInvalid
  double rate_hz = 10.0;               // scans per second
  double mount_x_m = 0.16;             // laser pose on the robot (P3-DX top plate, forward)
  double mount_y_m = 0.0;
  double mount_theta_rad = 0.0;
  core::Status validate() const;
};

// A circular obstacle that is not in the grid (another robot).
struct DiskObstacle {
  double x_m = 0.0;
  double y_m = 0.0;
  double radius_m = 0.25;
};

// Simulates LMS200 scans by casting rays on the ground-truth grid with core::castRay (plus
// other robots as disks; the 8 nearest within range are considered). Never allocates.
class LaserModel {
 public:
  LaserModel(const LaserOptions& options, std::uint64_t seed);

  // Fills *scan for a robot at T_world_robot; disks are other robots (may be null if n = 0).
  void simulate(const core::TriStateGrid& truth, const core::Pose2& T_world_robot,
                const DiskObstacle* disks, int disk_count, core::TimestampUs stamp_us,
                core::Scan* scan);
  // Laser pose in the robot frame.
  core::Pose2 mount() const {
    return {options_.mount_x_m, options_.mount_y_m, options_.mount_theta_rad};
  }
  const LaserOptions& options() const { return options_; }

 private:
  LaserOptions options_;
  SimRandom random_;
};

// Distance along a ray from (x, y) at angle to a disk, or a negative value if missed.
double rayDiskDistance(double x_m, double y_m, double angle_rad, const DiskObstacle& disk);
// Same with the ray's unit direction (dx, dy) given.
double rayDiskDistance(double x_m, double y_m, double dx, double dy, const DiskObstacle& disk);

}  // namespace deltamap::sim
