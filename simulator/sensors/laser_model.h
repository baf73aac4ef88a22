#pragma once

#include <cstdint>

#include "core/grid/occupancy_grid.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "simulator/sensors/sim_random.h"

namespace deltamap::sim {

// SICK LMS200 model: 180° field of view at 1° (181 beams) or 0.5° (361 beams), ranges in mm
// (8.183 m limit) or cm mode, Gaussian noise, occasional invalid beams; and, each off unless
// set (simulator/sensors/profiles.h names sets of them; docs/simulator.md gives the sources):
// a per-scanner systematic range offset, no-return dropouts, mixed pixels where the beam's
// spot straddles a depth edge, spurious short returns.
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
  // Systematic error: every range of this scanner is off by one offset drawn uniformly in
  // [-range_bias_max_m, range_bias_max_m] when the scanner is made (0: none).
  double range_bias_max_m = 0.0;
  // Per beam: no echo came back; reported as the LMS200 reports it, range_max with the
  // overflow flag.
  double dropout_probability = 0.0;
  // Angular width of the beam's spot (rad; 0: an infinitely thin beam, no mixed pixels).
  double beam_divergence_rad = 0.0;
  // A spot whose two edges hit surfaces at least this far apart in depth straddles an edge.
  double mixed_pixel_separation_m = 0.05;
  // A straddling beam returns a range between the two surfaces (weighted by the spot's share on
  // each) with this probability, else the range of the surface holding more of the spot.
  double mixed_pixel_probability = 0.5;
  // Per beam: a spurious return short of the true range (dust, a reflection), its range drawn
  // from an exponential with rate short_return_rate_per_m truncated to the true range (the
  // p_short part of the beam model of Thrun, Burgard & Fox, Probabilistic Robotics §6.3).
  double short_return_probability = 0.0;
  double short_return_rate_per_m = 1.0;
  core::Status validate() const;
};

// A circular obstacle that is not in the grid (another robot).
struct DiskObstacle {
  double x_m = 0.0;
  double y_m = 0.0;
  double radius_m = 0.25;
};

// A rectangle in the world that is not in the grid (the fork-lift's body, its load), centred
// at (x, y), its length along heading theta.
struct BoxObstacle {
  double x_m = 0.0;
  double y_m = 0.0;
  double theta_rad = 0.0;
  double half_length_m = 0.5;
  double half_width_m = 0.5;
};

// Simulates LMS200 scans by casting rays on the ground-truth grid with core::castRay, plus
// bodies that are in no map: other robots as disks (the 8 nearest within range) and boxes (the
// 4 nearest within range). Never allocates.
class LaserModel {
 public:
  LaserModel(const LaserOptions& options, std::uint64_t seed);

  // Fills *scan for a robot at T_world_robot; disks are other robots (may be null if n = 0).
  void simulate(const core::TriStateGrid& truth, const core::Pose2& T_world_robot,
                const DiskObstacle* disks, int disk_count, core::TimestampUs stamp_us,
                core::Scan* scan) {
    simulate(truth, T_world_robot, disks, disk_count, nullptr, 0, stamp_us, scan);
  }
  // The same with boxes (the fork-lift) too.
  void simulate(const core::TriStateGrid& truth, const core::Pose2& T_world_robot,
                const DiskObstacle* disks, int disk_count, const BoxObstacle* boxes, int box_count,
                core::TimestampUs stamp_us, core::Scan* scan);
  // Laser pose in the robot frame.
  core::Pose2 mount() const {
    return {options_.mount_x_m, options_.mount_y_m, options_.mount_theta_rad};
  }
  const LaserOptions& options() const { return options_; }
  // The systematic offset drawn for this scanner (metres).
  double rangeBiasM() const { return range_bias_m_; }
  // Counters of the effects applied so far (beams).
  struct Counters {
    std::uint64_t beams = 0;
    std::uint64_t dropouts = 0;
    std::uint64_t mixed_pixels = 0;  // straddling beams (mixed or snapped to one surface)
    std::uint64_t short_returns = 0;
  };
  const Counters& counters() const { return counters_; }

 private:
  static constexpr int kMaxDisks = 8;
  static constexpr int kMaxBoxes = 4;
  // Range along a ray to the grid, the near disks and the near boxes (range_max: nothing).
  double trueRange(const core::TriStateGrid& truth, double x_m, double y_m, double angle_rad) const;

  LaserOptions options_;
  SimRandom random_;
  double range_bias_m_ = 0.0;
  Counters counters_;
  DiskObstacle near_disks_[kMaxDisks];
  int near_disk_count_ = 0;
  BoxObstacle near_boxes_[kMaxBoxes];
  int near_box_count_ = 0;
  double true_ranges_m_[core::kMaxBeams];
};

// Distance along a ray from (x, y) with unit direction (dx, dy) to a box, or a negative value
// if missed (0 when the ray starts inside).
double rayBoxDistance(double x_m, double y_m, double dx, double dy, const BoxObstacle& box);

// Distance along a ray from (x, y) at angle to a disk, or a negative value if missed.
double rayDiskDistance(double x_m, double y_m, double angle_rad, const DiskObstacle& disk);
// Same with the ray's unit direction (dx, dy) given.
double rayDiskDistance(double x_m, double y_m, double dx, double dy, const DiskObstacle& disk);

}  // namespace deltamap::sim
