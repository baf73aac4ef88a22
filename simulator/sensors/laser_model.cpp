#include "simulator/sensors/laser_model.h"

#include <cmath>

#include "core/common/check.h"
#include "core/grid/ray_tracer.h"

namespace deltamap::sim {
namespace {
constexpr double kPi = 3.14159265358979323846;
}

core::Status LaserOptions::validate() const {
  if (beam_count < 2 || beam_count > core::kMaxBeams) {
    return core::invalidArgument("laser.beam_count: must be in [2, 401] (181 or 361 for LMS200)");
  }
  if (!std::isfinite(fov_deg) || fov_deg <= 0.0 || fov_deg > 360.0) {
    return core::invalidArgument("laser.fov_deg: must be in (0, 360]");
  }
  if (!std::isfinite(range_max_m) || range_max_m <= 0.0 || !std::isfinite(range_min_m) ||
      range_min_m < 0.0 || range_min_m >= range_max_m) {
    return core::invalidArgument("laser.range_min_m/range_max_m: need 0 <= min < max");
  }
  if (!std::isfinite(range_unit_m) || range_unit_m < 0.0) {
    return core::invalidArgument("laser.range_unit_m: must be >= 0");
  }
  if (!std::isfinite(noise_sigma_m) || noise_sigma_m < 0.0) {
    return core::invalidArgument("laser.noise_sigma_m: must be >= 0");
  }
  if (!std::isfinite(invalid_probability) || invalid_probability < 0.0 ||
      invalid_probability > 1.0) {
    return core::invalidArgument("laser.invalid_probability: must be in [0, 1]");
  }
  if (!std::isfinite(rate_hz) || rate_hz <= 0.0 || rate_hz > 100.0) {
    return core::invalidArgument("laser.rate_hz: must be in (0, 100]");
  }
  if (!std::isfinite(mount_x_m) || !std::isfinite(mount_y_m) || !std::isfinite(mount_theta_rad)) {
    return core::invalidArgument("laser.mount_*: must be finite");
  }
  return core::Status::ok();
}

double rayDiskDistance(double x_m, double y_m, double angle_rad, const DiskObstacle& d) {
  return rayDiskDistance(x_m, y_m, std::cos(angle_rad), std::sin(angle_rad), d);
}

double rayDiskDistance(double x_m, double y_m, double dx, double dy, const DiskObstacle& d) {
  const double ox = x_m - d.x_m, oy = y_m - d.y_m;
  const double b = ox * dx + oy * dy;
  const double c = ox * ox + oy * oy - d.radius_m * d.radius_m;
  const double disc = b * b - c;
  if (disc < 0.0) return -1.0;
  const double s = std::sqrt(disc);
  const double t0 = -b - s;
  if (t0 >= 0.0) return t0;
  return c < 0.0 ? 0.0 : -1.0;  // inside the disk: immediate return; behind: miss
}

LaserModel::LaserModel(const LaserOptions& options, std::uint64_t seed)
    : options_(options), random_(seed ^ 0x1a5e7ULL) {
  DELTAMAP_CHECK(options.validate().isOk());
}

void LaserModel::simulate(const core::TriStateGrid& truth, const core::Pose2& T_world_robot,
                          const DiskObstacle* disks, int disk_count, core::TimestampUs stamp_us,
                          core::Scan* scan) {
  const core::Pose2 T_world_laser = T_world_robot.compose(mount());
  const double fov = options_.fov_deg * kPi / 180.0;
  scan->stamp_us = stamp_us;
  scan->beam_count = options_.beam_count;
  scan->angle_min_rad = -0.5 * fov;
  scan->angle_increment_rad = fov / (options_.beam_count - 1);
  scan->range_min_m = options_.range_min_m;
  scan->range_max_m = options_.range_max_m;
  // Only disks that some beam can reach are tested per beam.
  DiskObstacle near[8];
  int near_count = 0;
  for (int k = 0; k < disk_count && near_count < 8; ++k) {
    const double d = std::hypot(disks[k].x_m - T_world_laser.x_m, disks[k].y_m - T_world_laser.y_m);
    if (d - disks[k].radius_m < options_.range_max_m) near[near_count++] = disks[k];
  }
  for (int i = 0; i < options_.beam_count; ++i) {
    const double a = T_world_laser.theta_rad + scan->angle(i);
    const core::RayCastResult hit =
        core::castRay(truth, T_world_laser.x_m, T_world_laser.y_m, a, options_.range_max_m);
    double r = hit.hit ? hit.range_m : options_.range_max_m;
    if (near_count > 0) {
      const double dx = std::cos(a), dy = std::sin(a);
      for (int k = 0; k < near_count; ++k) {
        const double d = rayDiskDistance(T_world_laser.x_m, T_world_laser.y_m, dx, dy, near[k]);
        if (d >= 0.0 && d < r) r = d;
      }
    }
    if (random_.uniform() < options_.invalid_probability) {
      scan->ranges_m[i] = 0.0f;
      scan->flags[i] = core::kBeamInvalid;
      continue;
    }
    if (r >= options_.range_max_m) {
      scan->ranges_m[i] = static_cast<float>(options_.range_max_m);
      scan->flags[i] = core::kBeamOverflow;
      continue;
    }
    if (options_.noise_sigma_m > 0.0) r += options_.noise_sigma_m * random_.normal();
    if (options_.range_unit_m > 0.0)
      r = std::round(r / options_.range_unit_m) * options_.range_unit_m;
    if (r < options_.range_min_m) r = options_.range_min_m;
    if (r >= options_.range_max_m) {
      scan->ranges_m[i] = static_cast<float>(options_.range_max_m);
      scan->flags[i] = core::kBeamOverflow;
      continue;
    }
    scan->ranges_m[i] = static_cast<float>(r);
    scan->flags[i] = core::kBeamOk;
  }
}

}  // namespace deltamap::sim
