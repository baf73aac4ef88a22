#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include "core/grid/acceptance_index.h"
#include "hal/carmen/carmen_log.h"
#include "simulator/sensors/laser_model.h"
#include "simulator/world/world.h"
#include "tools/deltamap_replay/replay.h"

namespace deltamap::tools {
namespace {

// Writes a CARMEN log of a robot driving a loop around one storage block of the paper's
// warehouse (simulator world + LMS200 laser model), poses exact (like a corrected log).
std::string writeSimulatedLog(sim::World* world, const std::string& name) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream out(path);
  sim::LaserOptions laser_options;
  laser_options.beam_count = 181;
  sim::LaserModel laser(laser_options, 5);
  const double corners[5][2] = {{2.5, 2.5}, {17.5, 2.5}, {17.5, 17.5}, {2.5, 17.5}, {2.5, 2.5}};
  core::Pose2 pose{2.5, 2.5, 0.0};
  double t = 10.0;
  core::Scan scan;
  auto emit = [&]() {
    laser.simulate(world->truth(), pose, nullptr, 0, core::secondsToUs(t), &scan);
    out << hal::formatCarmenOdomLine(pose, 0.5, 0.0, t) << "\n";
    out << hal::formatFlaserLine(scan, pose.compose(laser.mount()), pose, t) << "\n";
    t += 0.1;
  };
  for (int leg = 0; leg < 4; ++leg) {
    const double dx = corners[leg + 1][0] - corners[leg][0];
    const double dy = corners[leg + 1][1] - corners[leg][1];
    const double heading = std::atan2(dy, dx);
    while (std::abs(core::normalizeAngle(heading - pose.theta_rad)) > 0.05) {
      pose.theta_rad = core::normalizeAngle(pose.theta_rad + 0.1);
      emit();
    }
    pose.theta_rad = heading;
    const int steps = static_cast<int>(std::hypot(dx, dy) / 0.05);
    for (int k = 0; k < steps; ++k) {
      pose.x_m += 0.05 * std::cos(heading);
      pose.y_m += 0.05 * std::sin(heading);
      emit();
    }
  }
  out << "PARAM robot_use_laser on nohost 0\n";
  return path;
}

class ReplayTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto w = sim::World::create(sim::defaultLayout(), 3);
    ASSERT_TRUE(w.isOk()) << w.status().toString();
    world_ = std::make_unique<sim::World>(std::move(w).value());
    log_path_ = writeSimulatedLog(world_.get(), "replay_static.log");
    carmen_.range_max_m = 8.0;
  }
  std::unique_ptr<sim::World> world_;
  std::string log_path_;
  hal::CarmenOptions carmen_;
};

TEST_F(ReplayTest, BuildMapBeatsPerturbedOdometryAndMatchesTheWorld) {
  auto log = loadReplayLog(log_path_, carmen_, 0);
  ASSERT_TRUE(log.isOk()) << log.status().toString();
  ASSERT_GT(log->lasers.size(), 1000u);
  const auto odometry = replayOdometry(*log, 0.02, 0.01, 7);
  std::vector<core::Pose2> reference;
  for (const auto& r : log->lasers) reference.push_back(r.robot_pose);
  const auto odom_error = trajectoryError(odometry, reference);
  ASSERT_GT(odom_error.mean_position_m, 0.2) << "the perturbation should make odometry drift";

  BuildMapOptions options;
  options.T_robot_laser = logLaserMount(*log);
  EXPECT_GT(options.T_robot_laser.x_m, 0.0);  // the simulated LMS200 sits ahead of the axle
  auto built = buildMap(*log, odometry, options);
  ASSERT_TRUE(built.isOk()) << built.status().toString();
  std::vector<core::Pose2> node_reference;
  for (int i : built->node_records) node_reference.push_back(reference[std::size_t(i)]);
  const auto aligned = trajectoryError(built->node_poses, node_reference);
  const auto before = trajectoryError(built->odometry_poses, node_reference);
  EXPECT_LT(aligned.mean_position_m, before.mean_position_m / 2)
      << "odometry " << before.mean_position_m << " m, aligned " << aligned.mean_position_m;
  EXPECT_GT(built->icp_edges, 0);
  EXPECT_GT(built->map.geometry.width(), 300);
}

TEST_F(ReplayTest, PipelineTracksAndMapsRemovedContainers) {
  // M0 is the world now; then the forklift takes two containers from the row that faces the
  // first leg's corridor.
  core::OccupancyGrid m0(world_->geometry(), core::OccupancyGridOptions{});
  ASSERT_TRUE(m0.fromTriState(world_->truth()).isOk());
  int removed = 0;
  for (int i = 0; i < world_->slotCount(); ++i) {
    const auto& w = world_->slotWindow(i);
    double x, y;
    world_->geometry().cellCenter({w.x0, w.y0}, &x, &y);
    if (y < 5.6 && x > 8.9 && x < 11.0 && world_->slotFilled(i)) {
      world_->setSlotFilled(i, false);
      ++removed;
    }
  }
  ASSERT_GE(removed, 2);
  log_path_ = writeSimulatedLog(world_.get(), "replay_changed.log");
  auto log = loadReplayLog(log_path_, carmen_, 0);
  ASSERT_TRUE(log.isOk());
  const auto odometry = replayOdometry(*log, 0.01, 0.005, 9);
  core::DeltaMapperOptions options;
  options.tracker.T_robot_laser = logLaserMount(*log);
  auto run = runPipeline(*log, odometry, m0, options, {});
  ASSERT_TRUE(run.isOk()) << run.status().toString();
  std::vector<core::Pose2> reference;
  for (const auto& r : log->lasers) reference.push_back(r.robot_pose);
  const auto error = trajectoryError(run->estimates, reference);
  const auto& c = run->counters;
  EXPECT_LT(error.mean_position_m, 0.15)
      << "lost " << run->lost_scans << ", stored " << c.stored_scans << ", jobs " << c.jobs_started
      << ", merged " << c.merges_accepted << ", refused " << c.merges_refused;
  EXPECT_GE(run->counters.merges_accepted, 1u);
  // The updated map agrees with the world better than M0 does.
  core::TriStateGrid before, after;
  m0.toTriState(&before);
  run->mapper->map().toTriState(&after);
  const auto a0 = core::acceptanceIndex(before, world_->truth());
  const auto a1 = core::acceptanceIndex(after, world_->truth());
  ASSERT_TRUE(a0.isOk() && a1.isOk());
  EXPECT_LT(a1->disagree, a0->disagree) << a0->disagree << " -> " << a1->disagree;
}

TEST_F(ReplayTest, CommandLineBuildsAMapAndFailsClearly) {
  const std::string bin = std::string(DELTAMAP_BINARY_DIR) + "/bin/deltamap-replay";
  const std::string out = ::testing::TempDir() + "replay_cli";
  const std::string cmd = bin + " " + log_path_ + " --build-map --range-max 8 --out " + out +
                          " --odometry-noise 0.02 > " + out + ".txt 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  for (const char* f : {"/map.yaml", "/map.png", "/trajectory.txt"}) {
    std::ifstream in(out + f);
    EXPECT_TRUE(in.good()) << f;
  }
  std::ifstream traj(out + "/trajectory.txt");
  double t, x, y, th;
  ASSERT_TRUE(traj >> t >> x >> y >> th);
  EXPECT_NEAR(x, 2.5, 0.05);
  const std::string bad = bin + " /nonexistent.log --build-map > " + out + ".err 2>&1";
  EXPECT_NE(std::system(bad.c_str()), 0);
  std::ifstream err(out + ".err");
  std::string line;
  std::getline(err, line);
  EXPECT_NE(line.find("/nonexistent.log"), std::string::npos) << line;
}

}  // namespace
}  // namespace deltamap::tools
