#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include <yaml-cpp/yaml.h>

#include "core/grid/acceptance_index.h"
#include "hal/carmen/carmen_log.h"
#include "simulator/sensors/laser_model.h"
#include "simulator/world/world.h"
#include "tests/hal/files/temp_dir.h"
#include "tools/deltamap_replay/replay.h"

namespace deltamap::tools {
namespace {

// Writes a CARMEN log of a robot driving a loop around one storage block of the paper's
// warehouse (simulator world + LMS200 laser model), poses exact (like a corrected log), into
// `folder` (each test has its own: CTest runs tests in parallel).
std::string writeSimulatedLog(sim::World* world, const std::string& folder,
                              const std::string& name) {
  const std::string path = folder + "/" + name;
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
    ASSERT_FALSE(dir_.path().empty()) << "cannot make a temp folder";
    log_path_ = writeSimulatedLog(world_.get(), dir_.path(), "replay_static.log");
    carmen_.range_max_m = 8.0;
  }
  TempDir dir_;  // this test's own folder, removed afterwards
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
  log_path_ = writeSimulatedLog(world_.get(), dir_.path(), "replay_changed.log");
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
  const std::string out = dir_.file("replay_cli");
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

// The issue #11 corruption through the command line: the built trajectory beats the corrupted
// odometry, the summary and the search log are written, and the builder's options can be
// printed and read back (a misspelt key is an error naming it). (The loop round one block of
// the paper's warehouse of identical container rows only meets its start at its end; the
// closures proposed there alias to the next row and are refused.)
TEST_F(ReplayTest, CommandLineCorruptsOdometryAndReadsBuilderOptions) {
  const std::string bin = std::string(DELTAMAP_BINARY_DIR) + "/bin/deltamap-replay";
  const std::string out = dir_.file("corrupt");
  const std::string cmd = bin + " " + log_path_ + " --build-map --range-max 8 --corrupt " +
                          "--corrupt-rotation-per-m 0.05 --corrupt-rotation-bias-per-m 0.01 --seed "
                          "3 --search-log --out " +
                          out + " > " + out + ".txt 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << readAll(out + ".txt");
  YAML::Node summary = YAML::LoadFile(out + "/build_summary.yaml");
  const double odometry = summary["odometry_rms_m"].as<double>();
  const double built = summary["rms_m"].as<double>();
  EXPECT_GT(odometry, 0.3);
  EXPECT_LT(built, odometry / 3.0) << readAll(out + ".txt");
  EXPECT_LE(summary["aligned_rms_m"].as<double>(), built + 1e-9);
  EXPECT_EQ(summary["wrong_closures"].as<int>(), 0);
  EXPECT_GT(summary["loop_searches"].as<int>(), 0);
  const std::string searches = readAll(out + "/loop_searches.csv");
  EXPECT_EQ(searches.rfind("query,anchor,", 0), 0u);
  EXPECT_NE(searches.find(",runner_up"), std::string::npos);  // the warehouse's rows alias

  const std::string printed = dir_.file("printed.yaml");
  ASSERT_EQ(std::system((bin + " x --print-builder-config > " + printed).c_str()), 0);
  YAML::Node options = YAML::LoadFile(printed);
  ASSERT_TRUE(options["map_builder"]["loop"]["window_sigmas"].IsDefined());
  const std::string custom =
      dir_.write("custom.yaml", "map_builder:\n  loop:\n    window_sigmas: 2.5\n");
  const std::string reprinted = dir_.file("reprinted.yaml");
  ASSERT_EQ(
      std::system((bin + " x --print-builder-config --builder-config " + custom + " > " + reprinted)
                      .c_str()),
      0);
  EXPECT_DOUBLE_EQ(YAML::LoadFile(reprinted)["map_builder"]["loop"]["window_sigmas"].as<double>(),
                   2.5);
  const std::string bad = dir_.write("bad.yaml", "map_builder:\n  loop:\n    window_sigma: 2\n");
  const std::string err = dir_.file("bad.txt");
  EXPECT_NE(std::system((bin + " " + log_path_ + " --build-map --builder-config " + bad + " > " +
                         err + " 2>&1")
                            .c_str()),
            0);
  EXPECT_NE(readAll(err).find("window_sigma"), std::string::npos) << readAll(err);
}

TEST(ReplayRelationsTest, ReadsBenchmarkRelationsAndMatchesThemToPoses) {
  TempDir dir;
  const std::string path = dir.write("r.relations",
                                     "# comment\n"
                                     "FIXED 10.0 11.0 0.5 0.1 0 0 0 0.05\n"
                                     "FIXED 11.0 30.0 -1.0 2.0 0 0 0 1.0\n"
                                     "FIXED 10.0 99.0 0 0 0 0 0 0\n");
  auto relations = loadRelations(path);
  ASSERT_TRUE(relations.isOk()) << relations.status().toString();
  ASSERT_EQ(relations->size(), 3u);
  EXPECT_DOUBLE_EQ((*relations)[1].relative.y_m, 2.0);
  EXPECT_NEAR((*relations)[0].relative.theta_rad, 0.05, 1e-12);
  const std::vector<double> stamps = {9.0, 10.01, 11.0, 20.0, 29.98};
  int unmatched = 0;
  const auto at = relationsAtStamps(*relations, stamps, 0.05, &unmatched);
  ASSERT_EQ(at.size(), 2u);
  EXPECT_EQ(unmatched, 1);  // t = 99 has no pose
  EXPECT_EQ(at[0].from, 1);
  EXPECT_EQ(at[0].to, 2);
  EXPECT_EQ(at[1].from, 2);
  EXPECT_EQ(at[1].to, 4);
  const std::string broken = dir.write("b.relations", "FIXED 1 2 3\n");
  auto bad = loadRelations(broken);
  ASSERT_FALSE(bad.isOk());
  EXPECT_NE(bad.status().message().find(":1:"), std::string::npos) << bad.status().message();
  EXPECT_FALSE(loadRelations(dir.file("missing")).isOk());
}

}  // namespace
}  // namespace deltamap::tools
