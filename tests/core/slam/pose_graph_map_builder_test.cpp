#include "core/slam/pose_graph_map_builder.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "core/grid/acceptance_index.h"
#include "tests/core/slam/builder_scenarios.h"

namespace deltamap::core {
namespace {

using testing::testOptions;

TEST(PoseGraphMapBuilderTest, OptionsValidate) {
  PoseGraphMapBuilderOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.window_max_m = 0.1;  // below the minimum
  EXPECT_FALSE(o.validate().isOk());
  o = PoseGraphMapBuilderOptions();
  o.loop_max_runner_up_ratio = 0.0;
  EXPECT_FALSE(o.validate().isOk());
  o = PoseGraphMapBuilderOptions();
  o.loop_matcher.levels = 0;
  EXPECT_FALSE(o.validate().isOk());
}

TEST(PoseGraphMapBuilderTest, RefusesBadInputAndTooFewNodes) {
  PoseGraphMapBuilder builder(testOptions());
  Scan scan;
  testing::simulateScan(testing::warehouseBoxes(), Pose2{2.5, 2.5, 0.0}, testing::LaserModel(),
                        nullptr, &scan);
  EXPECT_EQ(builder.addScan(Pose2{std::nan(""), 0.0, 0.0}, scan).status().code(),
            StatusCode::kInvalidArgument);
  Scan empty;
  EXPECT_EQ(builder.addScan(Pose2{}, empty).status().code(), StatusCode::kInvalidArgument);
  auto first = builder.addScan(Pose2{2.5, 2.5, 0.0}, scan);
  ASSERT_TRUE(first.isOk());
  EXPECT_TRUE(*first);
  auto still = builder.addScan(Pose2{2.55, 2.5, 0.0}, scan);  // 5 cm: not a node
  ASSERT_TRUE(still.isOk());
  EXPECT_FALSE(*still);
  EXPECT_EQ(builder.nodeCount(), 1);
  EXPECT_EQ(builder.finish().code(), StatusCode::kFailedPrecondition);
  PoseGraphMapBuilderOptions small = testOptions();
  small.max_nodes = 2;
  PoseGraphMapBuilder full(small);
  ASSERT_TRUE(full.addScan(Pose2{2.5, 2.5, 0.0}, scan).isOk());
  ASSERT_TRUE(full.addScan(Pose2{3.0, 2.5, 0.0}, scan).isOk());
  EXPECT_EQ(full.addScan(Pose2{3.5, 2.5, 0.0}, scan).status().code(), StatusCode::kOutOfRange);
  ASSERT_TRUE(full.finish().isOk());
  EXPECT_EQ(full.addScan(Pose2{4.0, 2.5, 0.0}, scan).status().code(),
            StatusCode::kFailedPrecondition);
}

// The one-call build the simulator uses for `prior_map: slam`: scans, odometry in the world's
// frame and the laser mount in, nodes (the first at its odometry pose), diagnostics and a map
// rendered into the world's geometry out; the same nodes as the builder driven scan by scan.
TEST(PoseGraphMapBuilderTest, BuildsInOneCallIntoAGivenGeometry) {
  const std::vector<testing::Box> world = testing::warehouseBoxes();
  const std::vector<Pose2> records = testing::waypointPath({{2.5, 2.5}, {9.0, 2.5}}, 0.3);
  const std::vector<Pose2> odometry =
      corruptOdometry(records, testing::hardCorruption(), /*seed=*/5);
  const Pose2 mount{0.15, 0.0, 0.0};
  std::mt19937 rng(5);
  std::vector<Scan> scans(records.size());
  for (std::size_t i = 0; i < records.size(); ++i) {
    testing::simulateScan(world, records[i].compose(mount), testing::scenarioLaser(), &rng,
                          &scans[i]);
  }
  PoseGraphMapBuilderOptions options;  // its T_robot_laser (identity) is replaced by `mount`
  const GridGeometry geometry = testing::warehouseGeometry();
  auto built = buildPoseGraphMap(scans, odometry, mount, options, geometry);
  ASSERT_TRUE(built.isOk()) << built.status().toString();
  ASSERT_GE(built->node_poses.size(), 15u);
  ASSERT_EQ(built->node_inputs.size(), built->node_poses.size());
  ASSERT_EQ(built->node_odometry.size(), built->node_poses.size());
  EXPECT_EQ(built->node_inputs.front(), 0);
  EXPECT_NEAR(built->node_poses.front().x_m, odometry.front().x_m, 1e-9);
  EXPECT_NEAR(built->node_poses.front().y_m, odometry.front().y_m, 1e-9);
  EXPECT_EQ(built->diagnostics.nodes, static_cast<int>(built->node_poses.size()));
  double worst_m = 0.0;
  for (std::size_t k = 0; k < built->node_poses.size(); ++k) {
    const Pose2& truth = records[static_cast<std::size_t>(built->node_inputs[k])];
    worst_m = std::max(worst_m, std::hypot(built->node_poses[k].x_m - truth.x_m,
                                           built->node_poses[k].y_m - truth.y_m));
  }
  EXPECT_LT(worst_m, 0.15);
  ASSERT_TRUE(built->map.geometry.sameAs(geometry));
  OccupancyGrid map(geometry, OccupancyGridOptions());
  ASSERT_TRUE(map.fromProbability(built->map).isOk());
  TriStateGrid map_states, truth_states;
  map.toTriState(&map_states);
  testing::rasterize(world, geometry).toTriState(&truth_states);
  const auto agreement = acceptanceIndex(map_states, truth_states);
  ASSERT_TRUE(agreement.isOk());
  EXPECT_GT(agreement->agree, 5000);
  EXPECT_GT(agreement->index(), 0.95);

  // Driven scan by scan, the builder gives the same nodes.
  options.T_robot_laser = mount;
  PoseGraphMapBuilder builder(options);
  for (std::size_t i = 0; i < scans.size(); ++i)
    ASSERT_TRUE(builder.addScan(odometry[i], scans[i]).isOk());
  ASSERT_TRUE(builder.finish().isOk());
  ASSERT_EQ(builder.nodeCount(), static_cast<int>(built->node_poses.size()));
  EXPECT_NEAR(builder.nodePose(builder.nodeCount() - 1).x_m, built->node_poses.back().x_m, 1e-9);

  // Its own geometry covers the run; mismatched inputs are refused with the sizes.
  auto own = buildPoseGraphMap(scans, odometry, mount, options, 0.05, 20.0, 1.0);
  ASSERT_TRUE(own.isOk()) << own.status().toString();
  EXPECT_GT(own->map.geometry.widthMeters(), 6.0);
  std::vector<Pose2> short_odometry(odometry.begin(), odometry.end() - 1);
  auto bad = buildPoseGraphMap(scans, short_odometry, mount, options, geometry);
  ASSERT_FALSE(bad.isOk());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("scans"), std::string::npos) << bad.status().message();
  options.window_sigmas = -1.0;
  EXPECT_FALSE(buildPoseGraphMap(scans, odometry, mount, options, geometry).isOk());
}

}  // namespace
}  // namespace deltamap::core
