#pragma once

// Test fixture shared by the matching and alignment tests and benches: a synthetic warehouse
// made of axis-aligned boxes, rasterised into an occupancy grid, and a laser simulated against
// the continuous geometry (analytic ray/box intersection, so the map's quantisation is not
// baked into the scans), plus a noisy odometry model.

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"

namespace deltamap::core::testing {

struct Box {
  double x0, y0, x1, y1;  // metres, x0 < x1, y0 < y1
};

// A 35 × 35 m warehouse: 0.2 m outer walls, four 10 × 10 m blocks, 5 m corridors.
inline std::vector<Box> warehouseBoxes() {
  return {{0.0, 0.0, 35.0, 0.2},   {0.0, 34.8, 35.0, 35.0}, {0.0, 0.0, 0.2, 35.0},
          {34.8, 0.0, 35.0, 35.0}, {5.0, 5.0, 15.0, 15.0},  {20.0, 5.0, 30.0, 15.0},
          {5.0, 20.0, 15.0, 30.0}, {20.0, 20.0, 30.0, 30.0}};
}

// 700 × 700 cells of 5 cm; cell centres on multiples of 5 cm, so box faces run through cell
// centres (as in a map built from scans, the cell holding a surface is the occupied one).
inline GridGeometry warehouseGeometry() {
  return GridGeometry::create(Pose2{-0.025, -0.025, 0.0}, 0.05, 700, 700).value();
}

// Rasterises boxes the way a laser-built map looks: cells on a box's surface occupied, cells
// inside a box unknown (never seen), all others free; with `solid`, the way ground truth and
// M0 maps look: cells inside a box occupied as well.
inline OccupancyGrid rasterize(const std::vector<Box>& boxes, const GridGeometry& geometry,
                               bool solid = false) {
  OccupancyGrid grid(geometry, OccupancyGridOptions());
  const OccupancyGridOptions& o = grid.options();
  const double half = 0.5 * geometry.resolution() - 1e-9;
  for (int cy = 0; cy < geometry.height(); ++cy) {
    for (int cx = 0; cx < geometry.width(); ++cx) {
      double wx, wy;
      geometry.cellCenter({cx, cy}, &wx, &wy);
      bool surface = false, inside = false;
      for (const Box& b : boxes) {
        if (wx < b.x0 - half || wx > b.x1 + half || wy < b.y0 - half || wy > b.y1 + half) {
          continue;
        }
        const double depth = std::min({wx - b.x0, b.x1 - wx, wy - b.y0, b.y1 - wy});
        if (depth < half) {
          surface = true;
        } else {
          inside = true;
        }
      }
      const std::int64_t i = geometry.linear({cx, cy});
      if (surface) {
        grid.setLogOdds(i, o.clamp_max);
      } else if (inside) {
        grid.setLogOdds(i, solid ? o.clamp_max : 0);
      } else {
        grid.setLogOdds(i, o.clamp_min);
      }
    }
  }
  return grid;
}

// Distance along the ray (ox, oy) + t (dx, dy) to the first box, or +inf.
inline double intersect(const std::vector<Box>& boxes, double ox, double oy, double dx, double dy) {
  double best = std::numeric_limits<double>::infinity();
  for (const Box& b : boxes) {
    double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
    const double o[2] = {ox, oy}, d[2] = {dx, dy}, lo[2] = {b.x0, b.y0}, hi[2] = {b.x1, b.y1};
    bool miss = false;
    for (int k = 0; k < 2; ++k) {
      if (std::abs(d[k]) < 1e-12) {
        if (o[k] < lo[k] || o[k] > hi[k]) miss = true;
        continue;
      }
      double ta = (lo[k] - o[k]) / d[k], tb = (hi[k] - o[k]) / d[k];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (!miss && t0 <= t1 && t0 < best) best = t0;
  }
  return best;
}

// SICK LMS200-like laser: 361 beams over 180° at 0.5°, 30 m range, 1 cm noise.
struct LaserModel {
  int beam_count = 361;
  double angle_min_rad = -M_PI / 2.0;
  double angle_increment_rad = M_PI / 360.0;
  double range_min_m = 0.05;
  double range_max_m = 30.0;  // LMS200 at 10 % reflectivity (80 m maximum)
  double noise_sigma_m = 0.01;
};

inline void simulateScan(const std::vector<Box>& boxes, const Pose2& T_world_laser,
                         const LaserModel& laser, std::mt19937* rng, Scan* scan) {
  std::normal_distribution<double> noise(0.0, laser.noise_sigma_m);
  scan->beam_count = laser.beam_count;
  scan->angle_min_rad = laser.angle_min_rad;
  scan->angle_increment_rad = laser.angle_increment_rad;
  scan->range_min_m = laser.range_min_m;
  scan->range_max_m = laser.range_max_m;
  for (int i = 0; i < laser.beam_count; ++i) {
    const double a = T_world_laser.theta_rad + scan->angle(i);
    const double t =
        intersect(boxes, T_world_laser.x_m, T_world_laser.y_m, std::cos(a), std::sin(a));
    const double r = t + (rng ? noise(*rng) : 0.0);
    if (!(r < laser.range_max_m)) {
      scan->ranges_m[static_cast<std::size_t>(i)] = static_cast<float>(laser.range_max_m);
      scan->flags[static_cast<std::size_t>(i)] = kBeamOverflow;
    } else {
      scan->ranges_m[static_cast<std::size_t>(i)] = static_cast<float>(std::max(r, 0.0));
      scan->flags[static_cast<std::size_t>(i)] = kBeamOk;
    }
  }
}

// Odometry error model: random walks (σ grows with the square root of the distance travelled)
// on distance, lateral slip and heading, heading noise on turns, and a systematic heading drift
// (wheel-base error) and scale error (wheel-radius error).
struct OdometryNoise {
  double translation_sigma_per_sqrt_m = 0.02;  // m per √m
  double lateral_sigma_per_sqrt_m = 0.01;      // m per √m
  double rotation_sigma_per_sqrt_m = 0.02;     // rad per √m
  double rotation_sigma_fraction = 0.03;       // of the turned angle
  double rotation_bias_per_m = 0.01;           // rad per metre (0.6°/m)
  double scale_bias = 0.01;                    // odometry reads 1 % long
};

inline Pose2 noisyDelta(const Pose2& delta, const OdometryNoise& n, std::mt19937* rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  const double d = std::hypot(delta.x_m, delta.y_m);
  const double sd = std::sqrt(d);
  Pose2 out = delta;
  out.x_m = delta.x_m * (1.0 + n.scale_bias) + n.translation_sigma_per_sqrt_m * sd * g(*rng);
  out.y_m = delta.y_m * (1.0 + n.scale_bias) + n.lateral_sigma_per_sqrt_m * sd * g(*rng);
  out.theta_rad += n.rotation_sigma_per_sqrt_m * sd * g(*rng) +
                   n.rotation_sigma_fraction * std::abs(delta.theta_rad) * g(*rng) +
                   n.rotation_bias_per_m * d;
  return out;
}

// A closed loop along the corridor centre lines around the south-west block, sampled every
// step_m metres (with turns in place interpolated at the corners).
inline std::vector<Pose2> loopTrajectory(double step_m) {
  const double pts[5][2] = {{2.5, 2.5}, {17.5, 2.5}, {17.5, 17.5}, {2.5, 17.5}, {2.5, 2.5}};
  std::vector<Pose2> out;
  for (int s = 0; s < 4; ++s) {
    const double x0 = pts[s][0], y0 = pts[s][1], x1 = pts[s + 1][0], y1 = pts[s + 1][1];
    const double heading = std::atan2(y1 - y0, x1 - x0);
    const double len = std::hypot(x1 - x0, y1 - y0);
    // Turn in place toward the new heading in 10° steps.
    if (!out.empty()) {
      const double from = out.back().theta_rad;
      const double turn = normalizeAngle(heading - from);
      const int k = static_cast<int>(std::ceil(std::abs(turn) / (10.0 * M_PI / 180.0)));
      for (int i = 1; i <= k; ++i) out.push_back({x0, y0, normalizeAngle(from + turn * i / k)});
    }
    const int n = static_cast<int>(std::round(len / step_m));
    for (int i = (out.empty() ? 0 : 1); i <= n; ++i) {
      out.push_back({x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n, heading});
    }
  }
  return out;
}

}  // namespace deltamap::core::testing
