#include "simulator/sensors/laser_model.h"

#include <algorithm>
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
  if (!std::isfinite(range_bias_max_m) || range_bias_max_m < 0.0 || range_bias_max_m > 1.0) {
    return core::invalidArgument("laser.range_bias_max_m: must be in [0, 1] m");
  }
  auto probability = [](double p) { return std::isfinite(p) && p >= 0.0 && p <= 1.0; };
  if (!probability(dropout_probability) || !probability(mixed_pixel_probability) ||
      !probability(short_return_probability)) {
    return core::invalidArgument(
        "laser.dropout_probability/mixed_pixel_probability/short_return_probability: must be "
        "in [0, 1]");
  }
  if (!std::isfinite(beam_divergence_rad) || beam_divergence_rad < 0.0 ||
      beam_divergence_rad > 0.1) {
    return core::invalidArgument("laser.beam_divergence_rad: must be in [0, 0.1] rad");
  }
  if (!std::isfinite(mixed_pixel_separation_m) || mixed_pixel_separation_m <= 0.0) {
    return core::invalidArgument("laser.mixed_pixel_separation_m: must be > 0");
  }
  if (!std::isfinite(short_return_rate_per_m) || short_return_rate_per_m <= 0.0) {
    return core::invalidArgument("laser.short_return_rate_per_m: must be > 0");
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

double rayBoxDistance(double x_m, double y_m, double dx, double dy, const BoxObstacle& box) {
  // Slab test in the box's frame.
  const double c = std::cos(box.theta_rad), s = std::sin(box.theta_rad);
  const double ox = x_m - box.x_m, oy = y_m - box.y_m;
  const double px = c * ox + s * oy, py = -s * ox + c * oy;  // ray origin in the box frame
  const double ux = c * dx + s * dy, uy = -s * dx + c * dy;  // ray direction in the box frame
  double t0 = -1e300, t1 = 1e300;
  const double half[2] = {box.half_length_m, box.half_width_m};
  const double p[2] = {px, py}, u[2] = {ux, uy};
  for (int k = 0; k < 2; ++k) {
    if (std::abs(u[k]) < 1e-15) {
      if (p[k] < -half[k] || p[k] > half[k]) return -1.0;
      continue;
    }
    double a = (-half[k] - p[k]) / u[k], b = (half[k] - p[k]) / u[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return -1.0;
  }
  if (t1 < 0.0) return -1.0;
  return t0 >= 0.0 ? t0 : 0.0;
}

LaserModel::LaserModel(const LaserOptions& options, std::uint64_t seed)
    : options_(options), random_(seed ^ 0x1a5e7ULL) {
  DELTAMAP_CHECK(options.validate().isOk());
  // Drawn only when the option is on, so scanners without it keep their random stream.
  if (options_.range_bias_max_m > 0.0) {
    range_bias_m_ = options_.range_bias_max_m * (2.0 * random_.uniform() - 1.0);
  }
}

double LaserModel::trueRange(const core::TriStateGrid& truth, double x_m, double y_m,
                             double angle_rad) const {
  const core::RayCastResult hit = core::castRay(truth, x_m, y_m, angle_rad, options_.range_max_m);
  double r = hit.hit ? hit.range_m : options_.range_max_m;
  if (near_disk_count_ > 0 || near_box_count_ > 0) {
    const double dx = std::cos(angle_rad), dy = std::sin(angle_rad);
    for (int k = 0; k < near_disk_count_; ++k) {
      const double d = rayDiskDistance(x_m, y_m, dx, dy, near_disks_[k]);
      if (d >= 0.0 && d < r) r = d;
    }
    for (int k = 0; k < near_box_count_; ++k) {
      const double d = rayBoxDistance(x_m, y_m, dx, dy, near_boxes_[k]);
      if (d >= 0.0 && d < r) r = d;
    }
  }
  return r;
}

void LaserModel::simulate(const core::TriStateGrid& truth, const core::Pose2& T_world_robot,
                          const DiskObstacle* disks, int disk_count, const BoxObstacle* boxes,
                          int box_count, core::TimestampUs stamp_us, core::Scan* scan) {
  const core::Pose2 T_world_laser = T_world_robot.compose(mount());
  const double fov = options_.fov_deg * kPi / 180.0;
  scan->stamp_us = stamp_us;
  scan->beam_count = options_.beam_count;
  scan->angle_min_rad = -0.5 * fov;
  scan->angle_increment_rad = fov / (options_.beam_count - 1);
  scan->range_min_m = options_.range_min_m;
  scan->range_max_m = options_.range_max_m;
  const double lx = T_world_laser.x_m, ly = T_world_laser.y_m;
  // Only bodies that some beam can reach are tested per beam.
  near_disk_count_ = 0;
  for (int k = 0; k < disk_count && near_disk_count_ < kMaxDisks; ++k) {
    const double d = std::hypot(disks[k].x_m - lx, disks[k].y_m - ly);
    if (d - disks[k].radius_m < options_.range_max_m) near_disks_[near_disk_count_++] = disks[k];
  }
  near_box_count_ = 0;
  for (int k = 0; k < box_count && near_box_count_ < kMaxBoxes; ++k) {
    const double d = std::hypot(boxes[k].x_m - lx, boxes[k].y_m - ly);
    const double reach = std::hypot(boxes[k].half_length_m, boxes[k].half_width_m);
    if (d - reach < options_.range_max_m) near_boxes_[near_box_count_++] = boxes[k];
  }
  const int n = options_.beam_count;
  for (int i = 0; i < n; ++i) {
    true_ranges_m_[i] = trueRange(truth, lx, ly, T_world_laser.theta_rad + scan->angle(i));
  }
  const double r_max = options_.range_max_m;
  for (int i = 0; i < n; ++i) {
    double r = true_ranges_m_[i];
    ++counters_.beams;
    if (random_.uniform() < options_.invalid_probability) {
      scan->ranges_m[i] = 0.0f;
      scan->flags[i] = core::kBeamInvalid;
      continue;
    }
    if (options_.dropout_probability > 0.0 && random_.uniform() < options_.dropout_probability) {
      ++counters_.dropouts;
      r = r_max;  // no echo
    } else if (options_.beam_divergence_rad > 0.0) {
      // A depth edge inside the spot: only where a neighbouring beam's range differs.
      const double sep = options_.mixed_pixel_separation_m;
      const bool edge = (i > 0 && std::abs(true_ranges_m_[i - 1] - r) > sep) ||
                        (i + 1 < n && std::abs(true_ranges_m_[i + 1] - r) > sep);
      if (edge) {
        const double a = T_world_laser.theta_rad + scan->angle(i);
        const double half = 0.5 * options_.beam_divergence_rad;
        const double ra = trueRange(truth, lx, ly, a - half);
        const double rb = trueRange(truth, lx, ly, a + half);
        const double near = std::min(ra, rb), far = std::max(ra, rb);
        // A depth edge, not a sloped surface: the spot's centre lies on one of the two
        // surfaces (on a slope it lies halfway between the spot's edges).
        const double spread = far - near;
        const bool step = std::min(std::abs(r - near), std::abs(r - far)) < 0.25 * spread;
        if (spread > sep && step) {
          ++counters_.mixed_pixels;
          // Share of the spot on the near surface: more than half when the centre hits it.
          const double u = random_.uniform();
          const double f = std::abs(r - near) <= std::abs(r - far) ? 0.5 + 0.5 * u : 0.5 * u;
          if (far < r_max && random_.uniform() < options_.mixed_pixel_probability) {
            r = f * near + (1.0 - f) * far;  // the echoes of both surfaces merge
          } else {
            r = f >= 0.5 ? near : far;
          }
        }
      }
    }
    if (options_.short_return_probability > 0.0 && r > options_.range_min_m &&
        random_.uniform() < options_.short_return_probability) {
      ++counters_.short_returns;
      // Exponential truncated to [0, r) by inverting its CDF.
      const double lambda = options_.short_return_rate_per_m;
      const double u = random_.uniform();
      r = -std::log(1.0 - u * (1.0 - std::exp(-lambda * r))) / lambda;
    }
    if (r >= options_.range_max_m) {
      scan->ranges_m[i] = static_cast<float>(options_.range_max_m);
      scan->flags[i] = core::kBeamOverflow;
      continue;
    }
    if (options_.noise_sigma_m > 0.0) r += options_.noise_sigma_m * random_.normal();
    if (range_bias_m_ != 0.0) r += range_bias_m_;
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
