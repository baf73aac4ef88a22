#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/delta_mapper/delta_mapper.h"
#include "core/grid/occupancy_grid.h"
#include "core/slam/pose_graph_map_builder.h"
#include "core/slam/trajectory_evaluation.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "hal/carmen/carmen_log.h"

namespace deltamap::tools {

// The laser records of a CARMEN log, in order, with the log's own poses.
struct ReplayLog {
  std::vector<hal::CarmenRecord> lasers;
  std::int64_t odometry_records = 0;
  std::int64_t clamped_timestamps = 0;
};

// Reads every laser record (FLASER / ROBOTLASER1) of a log; stops after max_scans if > 0.
// Malformed lines are an error naming file and line.
core::Result<ReplayLog> loadReplayLog(const std::string& path, const hal::CarmenOptions& options,
                                      int max_scans);

// Laser mounting pose from the log: T_robot_laser = robot_pose⁻¹ ⊕ laser_pose of the first laser
// record (CARMEN writes both poses; identical poses mean a laser at the robot's origin).
core::Pose2 logLaserMount(const ReplayLog& log);

// Odometry for the replay: the log's robot poses, or, with noise, the same relative motions
// with multiplicative translation noise and additive rotation noise per step (seeded), so the
// result drifts like wheel odometry. The logs in shared/data are already corrected, which is
// why map building is tested against perturbed odometry.
std::vector<core::Pose2> replayOdometry(const ReplayLog& log, double translation_noise_fraction,
                                        double rotation_noise_rad_per_m, std::uint64_t seed);

// Trajectory error against a reference: core's (RMS, mean, max, gauge-free RMS, relative).
using core::TrajectoryError;
using core::trajectoryError;

// A relation of a benchmark file (Kümmerle et al. 2009, the Freiburg format: lines
// "FIXED t1 t2 x y z roll pitch yaw"; other lines are skipped): the reference relative pose
// from the robot at time t1 to the robot at time t2.
struct TimedRelation {
  double t1_s = 0.0, t2_s = 0.0;
  core::Pose2 relative;
};
// Parses one line of a relations file: kNotFound for lines that are not FIXED relations
// (comments, blank lines), kInvalidArgument for a FIXED line without eight finite numbers. Pure.
core::Status parseRelationLine(std::string_view line, TimedRelation* relation);
core::Result<std::vector<TimedRelation>> loadRelations(const std::string& path);
// The relations whose two times both lie within max_gap_s of a pose time (the nearest is
// taken), as index relations over `stamps_s` (sorted ascending). *unmatched counts the others.
std::vector<core::PoseRelation> relationsAtStamps(const std::vector<TimedRelation>& relations,
                                                  const std::vector<double>& stamps_s,
                                                  double max_gap_s, int* unmatched);

struct BuildMapOptions {
  double resolution_m = 0.05;
  double max_endpoint_range_m = 20.0;  // endpoints farther than this do not size the map
  double margin_m = 1.0;
  core::Pose2 T_robot_laser;                 // see logLaserMount(); copied into the builder
  core::PoseGraphMapBuilderOptions builder;  // the SLAM itself (core/slam)
};

// M0 by SLAM, as the paper assumes: core's PoseGraphMapBuilder over every laser record with
// the given odometry (node selection, sequential matches, verified loop closures), rendered
// into an occupancy grid that covers every endpoint.
struct BuiltMap {
  core::ProbabilityGrid map;
  std::vector<int> node_records;            // log record index of each graph node
  std::vector<core::Pose2> node_poses;      // optimised T_map_robot per node
  std::vector<core::Pose2> odometry_poses;  // the odometry of the same nodes
  int icp_edges = 0;                        // sequential scan-match edges + loop closures
  core::PoseGraphMapBuilderDiagnostics diagnostics;
  std::vector<core::LoopClosure> loop_closures;
};
core::Result<BuiltMap> buildMap(const ReplayLog& log, const std::vector<core::Pose2>& odometry,
                                const BuildMapOptions& options);

// The Δ-mapping pipeline run over a log against a map M0, local Δ-mapping inline.
struct PipelineRun {
  std::vector<core::TimestampUs> stamps_us;
  std::vector<core::Pose2> estimates;
  std::int64_t lost_scans = 0;
  std::vector<std::string> job_reasons;  // one line per local Δ-mapping: why merged / refused
  core::DeltaMapperCounters counters;
  std::unique_ptr<core::DeltaMapper> mapper;
};
// progress(done, total) is called now and then (may be empty).
core::Result<PipelineRun> runPipeline(
    const ReplayLog& log, const std::vector<core::Pose2>& odometry, const core::OccupancyGrid& m0,
    const core::DeltaMapperOptions& options,
    const std::function<void(std::size_t, std::size_t)>& progress);

// Writes "timestamp x y theta" lines.
core::Status writeTrajectory(const std::string& path, const std::vector<double>& stamps_s,
                             const std::vector<core::Pose2>& poses);

}  // namespace deltamap::tools
