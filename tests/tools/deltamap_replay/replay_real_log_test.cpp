#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/slam/trajectory_evaluation.h"
#include "tools/deltamap_replay/replay.h"

// The map builder on the shared real CARMEN logs with the issue #11 odometry corruption, seed 1
// (the tuning set's; the evaluation seeds 100-109 are run only for docs/results.md). Tens of
// seconds each in Release: labelled slow.
namespace deltamap::tools {
namespace {

struct RealRun {
  core::TrajectoryError odometry, built;
  core::PoseGraphMapBuilderDiagnostics diagnostics;
  int wrong_closures = 0;
  double largest_correction_m = 0.0;
};

// Builds M0 from the first max_scans records (0: all) with corrupted odometry.
RealRun buildFromLog(const std::string& name, int max_scans, std::uint64_t seed) {
  RealRun run;
  const std::string path = std::string(DELTAMAP_SHARED_DIR) + "/data/carmen/" + name;
  hal::CarmenOptions carmen;
  auto log = loadReplayLog(path, carmen, max_scans);
  EXPECT_TRUE(log.isOk()) << log.status().toString();
  if (!log.isOk()) return run;
  std::vector<core::Pose2> reference;
  for (const auto& r : log->lasers) reference.push_back(r.robot_pose);
  const auto odometry = core::corruptOdometry(reference, core::OdometryCorruptionOptions(), seed);
  BuildMapOptions options;
  options.T_robot_laser = logLaserMount(*log);
  auto built = buildMap(*log, odometry, options);
  EXPECT_TRUE(built.isOk()) << built.status().toString();
  if (!built.isOk()) return run;
  std::vector<core::Pose2> node_reference;
  for (int i : built->node_records) node_reference.push_back(reference[std::size_t(i)]);
  run.odometry = core::trajectoryError(built->odometry_poses, node_reference);
  run.built = core::trajectoryError(built->node_poses, node_reference);
  run.diagnostics = built->diagnostics;
  for (const auto& c : built->loop_closures) {
    const core::Pose2 e = node_reference[std::size_t(c.from_node)]
                              .between(node_reference[std::size_t(c.to_node)])
                              .between(c.T_from_to);
    if (c.wrongBy(e, 0.5, 0.1, 16.3)) ++run.wrong_closures;
    run.largest_correction_m = std::max(run.largest_correction_m, c.correction_m);
  }
  std::printf(
      "%s (%d scans): odometry RMS %.3f m; built RMS %.3f m, gauge-free %.3f m, max %.3f m; "
      "%d closures accepted of %d verified, %d wrong, largest correction %.2f m\n",
      name.c_str(), max_scans, run.odometry.rms_position_m, run.built.rms_position_m,
      run.built.aligned_rms_position_m, run.built.max_position_m, run.diagnostics.loop_accepted,
      run.diagnostics.loop_verified, run.wrong_closures, run.largest_correction_m);
  return run;
}

// Intel's first 400 scans hold several loops through the lab's rooms and corridor.
TEST(ReplayRealLogTest, IntelSliceWithCorruptedOdometryIsClosed) {
  const RealRun run = buildFromLog("intel.gfs.log", 400, 1);
  EXPECT_GT(run.odometry.rms_position_m, 1.5);
  EXPECT_LT(run.built.rms_position_m, 0.15);
  EXPECT_LT(run.built.aligned_rms_position_m, 0.10);
  EXPECT_EQ(run.wrong_closures, 0);
  EXPECT_GT(run.diagnostics.loop_accepted, 20);
}

// ACES: corridors round a square building, loops of 150 m, closed metres off.
TEST(ReplayRealLogTest, AcesWithCorruptedOdometryClosesItsLargeLoops) {
  const RealRun run = buildFromLog("aces-corrected.log.gz", 0, 1);
  EXPECT_GT(run.odometry.rms_position_m, 2.0);
  EXPECT_LT(run.built.aligned_rms_position_m, 0.20);
  EXPECT_LT(run.built.rms_position_m, 0.50);
  EXPECT_EQ(run.wrong_closures, 0);
  EXPECT_GT(run.largest_correction_m, 1.0);  // a large loop was closed
}

}  // namespace
}  // namespace deltamap::tools
