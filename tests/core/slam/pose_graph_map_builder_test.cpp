#include "core/slam/pose_graph_map_builder.h"

#include <cmath>

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace deltamap::core
