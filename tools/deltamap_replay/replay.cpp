#include "tools/deltamap_replay/replay.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <random>

#include "core/alignment/delta_map_renderer.h"
#include "core/alignment/scan_graph_aligner.h"

namespace deltamap::tools {

core::Result<ReplayLog> loadReplayLog(const std::string& path, const hal::CarmenOptions& options,
                                      int max_scans) {
  auto reader = hal::CarmenLogReader::open(path, options);
  if (!reader.isOk()) return reader.status();
  ReplayLog log;
  hal::CarmenRecord record;
  while (true) {
    const core::Status s = (*reader)->next(&record);
    if (s.code() == core::StatusCode::kNotFound) break;
    if (!s.isOk()) return s;
    if (record.kind == hal::CarmenRecord::Kind::kOdometry) {
      ++log.odometry_records;
      continue;
    }
    log.lasers.push_back(record);
    if (max_scans > 0 && static_cast<int>(log.lasers.size()) >= max_scans) break;
  }
  log.clamped_timestamps = (*reader)->clampedTimestamps();
  if (log.lasers.empty()) {
    return core::invalidArgument(path + ": no FLASER or ROBOTLASER1 record in the log");
  }
  return log;
}

core::Pose2 logLaserMount(const ReplayLog& log) {
  if (log.lasers.empty()) return {};
  return log.lasers.front().robot_pose.between(log.lasers.front().laser_pose);
}

std::vector<core::Pose2> replayOdometry(const ReplayLog& log, double translation_noise_fraction,
                                        double rotation_noise_rad_per_m, std::uint64_t seed) {
  std::vector<core::Pose2> odometry;
  odometry.reserve(log.lasers.size());
  if (log.lasers.empty()) return odometry;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> unit(0.0, 1.0);
  odometry.push_back(log.lasers.front().robot_pose);
  for (std::size_t i = 1; i < log.lasers.size(); ++i) {
    core::Pose2 step = log.lasers[i - 1].robot_pose.between(log.lasers[i].robot_pose);
    const double distance = std::hypot(step.x_m, step.y_m);
    if (translation_noise_fraction > 0.0 || rotation_noise_rad_per_m > 0.0) {
      const double scale = 1.0 + translation_noise_fraction * unit(rng);
      step.x_m *= scale;
      step.y_m *= scale;
      step.theta_rad = core::normalizeAngle(
          step.theta_rad +
          rotation_noise_rad_per_m * std::sqrt(std::max(distance, 1e-3)) * unit(rng) +
          0.01 * rotation_noise_rad_per_m * distance);  // and a small systematic bias
    }
    odometry.push_back(odometry.back().compose(step));
  }
  return odometry;
}

TrajectoryError trajectoryError(const std::vector<core::Pose2>& estimate,
                                const std::vector<core::Pose2>& reference) {
  TrajectoryError e;
  const std::size_t n = std::min(estimate.size(), reference.size());
  if (n == 0) return e;
  for (std::size_t i = 0; i < n; ++i) {
    const double d =
        std::hypot(estimate[i].x_m - reference[i].x_m, estimate[i].y_m - reference[i].y_m);
    e.mean_position_m += d / n;
    e.max_position_m = std::max(e.max_position_m, d);
  }
  if (n < 2) return e;
  for (std::size_t i = 1; i < n; ++i) {
    const core::Pose2 de = estimate[i - 1].between(estimate[i]);
    const core::Pose2 dr = reference[i - 1].between(reference[i]);
    const core::Pose2 err = dr.between(de);
    e.mean_relative_translation_m += std::hypot(err.x_m, err.y_m) / (n - 1);
    e.mean_relative_rotation_rad += std::abs(err.theta_rad) / (n - 1);
  }
  return e;
}

core::Result<BuiltMap> buildMap(const ReplayLog& log, const std::vector<core::Pose2>& odometry,
                                const BuildMapOptions& options) {
  if (odometry.size() != log.lasers.size()) {
    return core::invalidArgument("buildMap: one odometry pose per laser record is needed");
  }
  BuiltMap built;
  // Graph nodes after a motion gate on odometry.
  for (std::size_t i = 0; i < log.lasers.size(); ++i) {
    if (!built.node_records.empty()) {
      const core::Pose2 d = odometry[built.node_records.back()].between(odometry[i]);
      if (std::hypot(d.x_m, d.y_m) < options.min_travel_m &&
          std::abs(d.theta_rad) < options.min_rotation_rad) {
        continue;
      }
    }
    built.node_records.push_back(static_cast<int>(i));
  }
  const int nodes = static_cast<int>(built.node_records.size());
  if (nodes < 2) return core::invalidArgument("buildMap: the log has fewer than 2 poses apart");

  core::ScanGraphAlignerOptions graph_options;
  graph_options.capacity = nodes;
  graph_options.T_robot_laser = options.T_robot_laser;
  graph_options.fix_first_node = true;
  graph_options.incremental = true;
  // Sequential matches in the log disagree with its corrected poses by ~9 mrad per step, as
  // much as perturbed odometry: weak sequential edges, strong loop closures (5×) instead.
  graph_options.icp.information_scale = 0.02;
  graph_options.loop_information_factor = 5.0;
  graph_options.loop_candidates_per_node = 2;
  graph_options.loop_final_passes = 2;
  graph_options.loop_query_stride = 2;
  graph_options.correlative.window_m = 1.3;
  graph_options.correlative.window_rad = 0.25;
  graph_options.correlative.angle_step_rad = 0.02;
  graph_options.solver_max_iterations = 100;
  if (auto s = graph_options.validate(); !s.isOk()) return s;
  core::ScanGraphAligner graph(graph_options);
  for (int k = 0; k < nodes; ++k) {
    const int i = built.node_records[static_cast<std::size_t>(k)];
    const core::Pose2& odom = odometry[static_cast<std::size_t>(i)];
    if (auto s = graph.addScan(odom, odom, log.lasers[static_cast<std::size_t>(i)].scan);
        !s.isOk()) {
      return s;
    }
  }
  if (auto s = graph.align(); !s.isOk()) return s;
  built.icp_edges = graph.stats().icp_accepted;
  for (int k = 0; k < nodes; ++k) {
    built.node_poses.push_back(graph.alignedPose(k));
    built.odometry_poses.push_back(odometry[static_cast<std::size_t>(built.node_records[k])]);
  }

  // Map extent: every endpoint within max_endpoint_range_m, plus a margin.
  double x0 = std::numeric_limits<double>::max(), y0 = x0, x1 = -x0, y1 = -x0;
  for (int k = 0; k < nodes; ++k) {
    const core::Pose2 laser =
        built.node_poses[static_cast<std::size_t>(k)].compose(options.T_robot_laser);
    const core::Scan& scan = log.lasers[static_cast<std::size_t>(built.node_records[k])].scan;
    x0 = std::min(x0, laser.x_m);
    x1 = std::max(x1, laser.x_m);
    y0 = std::min(y0, laser.y_m);
    y1 = std::max(y1, laser.y_m);
    for (int b = 0; b < scan.beam_count; ++b) {
      if (!scan.hasReturn(b) || scan.ranges_m[b] > options.max_endpoint_range_m) continue;
      double px, py;
      laser.transformPoint(scan.ranges_m[b] * std::cos(scan.angle(b)),
                           scan.ranges_m[b] * std::sin(scan.angle(b)), &px, &py);
      x0 = std::min(x0, px);
      x1 = std::max(x1, px);
      y0 = std::min(y0, py);
      y1 = std::max(y1, py);
    }
  }
  x0 -= options.margin_m;
  y0 -= options.margin_m;
  x1 += options.margin_m;
  y1 += options.margin_m;
  auto geometry =
      core::GridGeometry::create({x0, y0, 0.0}, options.resolution_m,
                                 static_cast<int>(std::ceil((x1 - x0) / options.resolution_m)),
                                 static_cast<int>(std::ceil((y1 - y0) / options.resolution_m)));
  if (!geometry.isOk()) return geometry.status();
  core::DeltaMapRendererOptions render_options;
  // No-return beams are not traced: in real logs they are open doors, glass and sky.
  render_options.insertion.max_free_range_m = 0.0;
  render_options.occupancy = core::OccupancyGridOptions();
  core::DeltaMapRenderer renderer(*geometry, render_options);
  renderer.render(graph);
  renderer.deltaMap().toProbability(&built.map);
  // Cells no ray observed stay unknown (-1).
  for (std::int64_t i = 0; i < geometry->cellCount(); ++i) {
    if (!renderer.observed(i)) built.map.cells[static_cast<std::size_t>(i)] = -1;
  }
  return built;
}

core::Result<PipelineRun> runPipeline(
    const ReplayLog& log, const std::vector<core::Pose2>& odometry, const core::OccupancyGrid& m0,
    const core::DeltaMapperOptions& options,
    const std::function<void(std::size_t, std::size_t)>& progress) {
  if (odometry.size() != log.lasers.size()) {
    return core::invalidArgument("runPipeline: one odometry pose per laser record is needed");
  }
  auto created = core::DeltaMapper::create(options, m0);
  if (!created.isOk()) return created.status();
  PipelineRun run;
  run.mapper = std::move(created).value();
  core::DeltaMapper& mapper = *run.mapper;
  auto job = mapper.createJob();
  // The replay starts localised at the log's first (corrected) pose.
  core::Odometry first;
  first.stamp_us = log.lasers.front().scan.stamp_us;
  first.pose = odometry.front();
  mapper.initialize(log.lasers.front().robot_pose, first);
  for (std::size_t i = 0; i < log.lasers.size(); ++i) {
    if (progress && i % 50 == 0) progress(i, log.lasers.size());
    core::Odometry o;
    o.stamp_us = log.lasers[i].scan.stamp_us;
    o.pose = odometry[i];
    mapper.onOdometry(o);
    const core::ScanOutcome out = mapper.onScan(log.lasers[i].scan);
    if (!out.processed) continue;
    run.stamps_us.push_back(log.lasers[i].scan.stamp_us);
    run.estimates.push_back(out.estimate.T_map_robot);
    if (out.estimate.state == core::TrackingState::kLost) ++run.lost_scans;
    if (mapper.phase() == core::DeltaMapperPhase::kJobReady) {
      if (auto s = mapper.takeJob(job.get()); !s.isOk()) return s;
      if (auto s = job->run(); !s.isOk()) return s;
      run.job_reasons.push_back(std::string(job->accepted() ? "merged: " : "refused: ") +
                                job->reason());
      if (auto s = mapper.applyJob(*job); !s.isOk()) return s;
    }
  }
  run.counters = mapper.counters();
  if (progress) progress(log.lasers.size(), log.lasers.size());
  return run;
}

core::Status writeTrajectory(const std::string& path, const std::vector<double>& stamps_s,
                             const std::vector<core::Pose2>& poses) {
  std::ofstream out(path);
  if (!out) return core::Status(core::StatusCode::kIoError, path + ": cannot write trajectory");
  out.precision(9);
  for (std::size_t i = 0; i < poses.size() && i < stamps_s.size(); ++i) {
    out << stamps_s[i] << ' ' << poses[i].x_m << ' ' << poses[i].y_m << ' ' << poses[i].theta_rad
        << '\n';
  }
  if (!out) return core::Status(core::StatusCode::kIoError, path + ": write failed");
  return core::Status::ok();
}

}  // namespace deltamap::tools
