#include "tools/deltamap_replay/replay.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <utility>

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

core::Status parseRelationLine(std::string_view line, TimedRelation* relation) {
  std::istringstream fields{std::string(line)};
  std::string tag;
  if (!(fields >> tag) || tag != "FIXED") {
    return core::Status(core::StatusCode::kNotFound, "not a FIXED relation");
  }
  TimedRelation r;
  double z = 0.0, roll = 0.0, pitch = 0.0;
  std::string rest;
  if (!(fields >> r.t1_s >> r.t2_s >> r.relative.x_m >> r.relative.y_m >> z >> roll >> pitch >>
        r.relative.theta_rad) ||
      !std::isfinite(r.t1_s) || !std::isfinite(r.t2_s) || !r.relative.isFinite() ||
      !std::isfinite(z) || !std::isfinite(roll) || !std::isfinite(pitch)) {
    return core::invalidArgument("expected FIXED t1 t2 x y z roll pitch yaw (finite numbers)");
  }
  r.relative.theta_rad = core::normalizeAngle(r.relative.theta_rad);
  *relation = r;
  return core::Status::ok();
}

core::Result<std::vector<TimedRelation>> loadRelations(const std::string& path) {
  std::ifstream in(path);
  if (!in) return core::Status(core::StatusCode::kIoError, path + ": cannot read relations");
  std::vector<TimedRelation> out;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    TimedRelation r;
    const core::Status s = parseRelationLine(line, &r);
    if (s.code() == core::StatusCode::kNotFound) continue;
    if (!s.isOk()) {
      return core::invalidArgument(path + ":" + std::to_string(number) + ": " + s.message());
    }
    out.push_back(r);
  }
  if (out.empty()) return core::invalidArgument(path + ": no FIXED relation");
  return out;
}

std::vector<core::PoseRelation> relationsAtStamps(const std::vector<TimedRelation>& relations,
                                                  const std::vector<double>& stamps_s,
                                                  double max_gap_s, int* unmatched) {
  std::vector<core::PoseRelation> out;
  int missed = 0;
  const auto nearest = [&](double t) {
    const auto it = std::lower_bound(stamps_s.begin(), stamps_s.end(), t);
    int best = -1;
    double gap = max_gap_s;
    for (auto c : {it, it == stamps_s.begin() ? it : it - 1}) {
      if (c == stamps_s.end()) continue;
      if (std::abs(*c - t) <= gap) {
        gap = std::abs(*c - t);
        best = static_cast<int>(c - stamps_s.begin());
      }
    }
    return best;
  };
  for (const TimedRelation& r : relations) {
    const int a = nearest(r.t1_s), b = nearest(r.t2_s);
    if (a < 0 || b < 0 || a == b) {
      ++missed;
      continue;
    }
    out.push_back({a, b, r.relative});
  }
  if (unmatched) *unmatched = missed;
  return out;
}

core::Result<BuiltMap> buildMap(const ReplayLog& log, const std::vector<core::Pose2>& odometry,
                                const BuildMapOptions& options) {
  if (odometry.size() != log.lasers.size()) {
    return core::invalidArgument("buildMap: one odometry pose per laser record is needed");
  }
  std::vector<core::Scan> scans;
  scans.reserve(log.lasers.size());
  for (const hal::CarmenRecord& r : log.lasers) scans.push_back(r.scan);
  auto graph =
      core::buildPoseGraphMap(scans, odometry, options.T_robot_laser, options.builder,
                              options.resolution_m, options.max_endpoint_range_m, options.margin_m);
  if (!graph.isOk()) return graph.status();
  BuiltMap built;
  built.node_records = std::move(graph->node_inputs);
  built.node_poses = std::move(graph->node_poses);
  built.odometry_poses = std::move(graph->node_odometry);
  built.diagnostics = graph->diagnostics;
  built.loop_closures = std::move(graph->loop_closures);
  built.icp_edges = built.diagnostics.sequential_edges + built.diagnostics.loop_accepted;
  built.map = std::move(graph->map);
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
