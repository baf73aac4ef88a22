#pragma once

// Scenarios for the map builder's tests: paths through synthetic box worlds (the matching
// tests' warehouse helpers), a laser simulated along them, odometry corrupted the way issue
// #11 says, and the builder's result scored against the truth.

#include <cmath>
#include <memory>
#include <random>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "core/slam/pose_graph_map_builder.h"
#include "core/slam/trajectory_evaluation.h"
#include "tests/core/matching/synthetic_warehouse.h"

namespace deltamap::core::testing {

// A path through waypoints: straight legs sampled every step_m, turns in place in 10° steps
// (the first waypoint's heading faces the second).
inline std::vector<Pose2> waypointPath(const std::vector<std::pair<double, double>>& points,
                                       double step_m) {
  std::vector<Pose2> out;
  for (std::size_t s = 0; s + 1 < points.size(); ++s) {
    const double x0 = points[s].first, y0 = points[s].second;
    const double x1 = points[s + 1].first, y1 = points[s + 1].second;
    const double heading = std::atan2(y1 - y0, x1 - x0);
    if (!out.empty()) {
      const double from = out.back().theta_rad;
      const double turn = normalizeAngle(heading - from);
      const int k = static_cast<int>(std::ceil(std::abs(turn) / (10.0 * M_PI / 180.0)));
      for (int i = 1; i <= k; ++i) out.push_back({x0, y0, normalizeAngle(from + turn * i / k)});
    } else {
      out.push_back({x0, y0, heading});
    }
    const double length = std::hypot(x1 - x0, y1 - y0);
    const int n = std::max(1, static_cast<int>(std::round(length / step_m)));
    for (int i = 1; i <= n; ++i) {
      out.push_back({x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n, heading});
    }
  }
  return out;
}

// Odometry as hard as the corruption, plus heading noise while driving straight.
inline OdometryCorruptionOptions hardCorruption() {
  OdometryCorruptionOptions o;  // 5 % scale, 1 % lateral, 2 % of the turn
  o.rotation_per_m_sigma = 0.01;
  o.rotation_bias_per_m = 0.004;
  return o;
}

// A laser shorter-sighted and noisier than the LMS200 model, so that sequential matching drifts
// the way it does on real logs (in a perfect simulation it barely would).
inline LaserModel scenarioLaser() {
  LaserModel l;
  l.beam_count = 181;
  l.angle_increment_rad = M_PI / 180.0;
  l.range_max_m = 10.0;
  l.noise_sigma_m = 0.03;
  return l;
}

struct BuildRun {
  std::vector<Pose2> truth, estimate, odometry;  // per node
  PoseGraphMapBuilderDiagnostics diagnostics;
  std::vector<LoopClosure> closures;
  // Closures more than 0.5 m or 0.1 rad from the truth, beyond what their covariance allows
  // (χ² above 16.3); and those off only along a direction their covariance leaves open.
  int wrong_closures = 0;
  int loose_closures = 0;
  TrajectoryError error, odometry_error;
  std::unique_ptr<PoseGraphMapBuilder> builder;
};

// Simulates the laser along the path (a scan every record), corrupts the odometry of the
// records and builds the map.
inline BuildRun build(const std::vector<Box>& world, const std::vector<Pose2>& records,
                      const OdometryCorruptionOptions& corruption, std::uint64_t seed,
                      const PoseGraphMapBuilderOptions& options,
                      const LaserModel& laser = scenarioLaser()) {
  BuildRun run;
  const std::vector<Pose2> odometry = corruptOdometry(records, corruption, seed);
  std::mt19937 rng(static_cast<unsigned>(seed) + 100);
  run.builder = std::make_unique<PoseGraphMapBuilder>(options);
  for (std::size_t i = 0; i < records.size(); ++i) {
    Scan scan;
    simulateScan(world, records[i].compose(options.T_robot_laser), laser, &rng, &scan);
    scan.stamp_us = static_cast<TimestampUs>(i) * 100000;
    auto added = run.builder->addScan(odometry[i], scan);
    EXPECT_TRUE(added.isOk()) << added.status().toString();
  }
  EXPECT_TRUE(run.builder->finish().isOk());
  for (int k = 0; k < run.builder->nodeCount(); ++k) {
    run.truth.push_back(records[static_cast<std::size_t>(run.builder->nodeInput(k))]);
    run.estimate.push_back(run.builder->nodePose(k));
    run.odometry.push_back(run.builder->nodeOdometry(k));
  }
  run.diagnostics = run.builder->diagnostics();
  run.closures = run.builder->loopClosures();
  for (const LoopClosure& c : run.closures) {
    const Pose2 e = run.truth[static_cast<std::size_t>(c.from_node)]
                        .between(run.truth[static_cast<std::size_t>(c.to_node)])
                        .between(c.T_from_to);
    if (c.wrongBy(e, 0.5, 0.1, 16.3)) {
      ++run.wrong_closures;
    } else if (std::hypot(e.x_m, e.y_m) > 0.5 || std::abs(e.theta_rad) > 0.1) {
      ++run.loose_closures;
    }
  }
  run.error = trajectoryError(run.estimate, run.truth);
  run.odometry_error = trajectoryError(run.odometry, run.truth);
  return run;
}

inline PoseGraphMapBuilderOptions testOptions() {
  PoseGraphMapBuilderOptions o;
  o.T_robot_laser = Pose2{0.15, 0.0, 0.0};
  return o;
}

// The loop round the south-west block of the synthetic warehouse, and on along its first
// side: the drift of the corrupted odometry is only corrected by closing the loop.
inline std::vector<Pose2> loopRecords() {
  return waypointPath({{2.5, 2.5}, {17.5, 2.5}, {17.5, 17.5}, {2.5, 17.5}, {2.5, 2.5}, {12.0, 2.5}},
                      0.3);
}

}  // namespace deltamap::core::testing
