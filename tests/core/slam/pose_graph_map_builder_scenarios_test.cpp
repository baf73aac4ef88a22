#include <cmath>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>

#include "core/grid/acceptance_index.h"
#include "core/slam/pose_graph_map_builder.h"
#include "tests/core/slam/builder_scenarios.h"

// Scenario tests of the map builder (seconds each in Release): loops with corrupted odometry,
// aliased worlds, rendering into a given geometry.
namespace deltamap::core {
namespace {

using testing::Box;
using testing::build;
using testing::BuildRun;
using testing::hardCorruption;
using testing::loopRecords;
using testing::testOptions;
using testing::waypointPath;

// The corruption (and heading drift on straight runs) over a 60 m loop: odometry ends
// metres off; the builder closes the loop with verified closures and ends centimetres off.
TEST(PoseGraphMapBuilderTest, ClosesASyntheticLoopWithCorruptedOdometry) {
  const std::vector<Box> world = testing::warehouseBoxes();
  const std::vector<Pose2> records = loopRecords();
  for (std::uint64_t seed : {11u, 12u}) {
    const BuildRun run = build(world, records, hardCorruption(), seed, testOptions());
    const auto& d = run.diagnostics;
    std::printf(
        "seed %llu: %d nodes, odometry RMS %.3f m (max %.3f), built RMS %.3f m (gauge-free "
        "%.3f, max %.3f); closures: %d searches, %d proposed, %d verified, %d accepted, %d wrong, "
        "%d off only along what they leave open\n",
        static_cast<unsigned long long>(seed), run.builder->nodeCount(),
        run.odometry_error.rms_position_m, run.odometry_error.max_position_m,
        run.error.rms_position_m, run.error.aligned_rms_position_m, run.error.max_position_m,
        d.loop_searches, d.loop_proposed, d.loop_verified, d.loop_accepted, run.wrong_closures,
        run.loose_closures);
    EXPECT_GT(run.odometry_error.max_position_m, 1.0);  // the drift is real
    EXPECT_GT(d.loop_accepted, 5);
    EXPECT_EQ(run.wrong_closures, 0);
    EXPECT_LT(run.error.rms_position_m, 0.10);
    EXPECT_LT(run.error.max_position_m, 0.25);
    // The last node is back on the first side: within centimetres of the truth.
    EXPECT_LT(std::hypot(run.estimate.back().x_m - run.truth.back().x_m,
                         run.estimate.back().y_m - run.truth.back().y_m),
              0.15);
  }
}

// Without closures the same run keeps the drift of sequential matching: it is the closures
// that remove it.
TEST(PoseGraphMapBuilderTest, WithoutLoopClosuresTheDriftStays) {
  PoseGraphMapBuilderOptions o = testOptions();
  o.loop_max_submaps_per_query = 0;
  o.final_passes = 0;
  const BuildRun open = build(testing::warehouseBoxes(), loopRecords(), hardCorruption(), 11, o);
  const BuildRun closed =
      build(testing::warehouseBoxes(), loopRecords(), hardCorruption(), 11, testOptions());
  std::printf("without closures: RMS %.3f m (max %.3f); with: %.3f m (max %.3f)\n",
              open.error.rms_position_m, open.error.max_position_m, closed.error.rms_position_m,
              closed.error.max_position_m);
  EXPECT_EQ(open.diagnostics.loop_searches, 0);
  EXPECT_GT(open.error.max_position_m, 0.2);
  EXPECT_LT(closed.error.max_position_m, open.error.max_position_m / 2.0);
}

// The built map, rendered into the world's own geometry, agrees with the world: surfaces where
// the boxes are, free corridors, and block interiors unknown (no ray reaches them).
TEST(PoseGraphMapBuilderTest, RendersIntoAGivenGeometryAndAgreesWithTheWorld) {
  const std::vector<Box> world = testing::warehouseBoxes();
  const BuildRun run = build(world, loopRecords(), hardCorruption(), 13, testOptions());
  const GridGeometry geometry = testing::warehouseGeometry();
  ProbabilityGrid map;
  ASSERT_TRUE(run.builder->renderMap(geometry, &map).isOk());
  ASSERT_TRUE(map.geometry.sameAs(geometry));
  OccupancyGrid built(geometry, OccupancyGridOptions());
  ASSERT_TRUE(built.fromProbability(map).isOk());
  TriStateGrid built_states, truth_states;
  built.toTriState(&built_states);
  testing::rasterize(world, geometry).toTriState(&truth_states);
  const auto agreement = acceptanceIndex(built_states, truth_states);
  ASSERT_TRUE(agreement.isOk());
  EXPECT_GT(agreement->agree, 40000);
  EXPECT_GT(agreement->index(), 0.97)
      << agreement->agree << " agree, " << agreement->disagree << " disagree";
  // The centre of the south-west block (10, 10) was never seen.
  EXPECT_EQ(map.cells[static_cast<std::size_t>(geometry.linear(geometry.worldToCell(10.0, 10.0)))],
            -1);
  // Its own geometry covers every node and return.
  auto own = run.builder->mapGeometry(0.05, 20.0, 1.0);
  ASSERT_TRUE(own.isOk());
  EXPECT_GT(own->widthMeters(), 17.0);
  EXPECT_GT(own->heightMeters(), 17.0);
}

// Two identical corridors off one hall. The robot maps corridor A, then drives into corridor
// B, whose scans match A's perfectly once the hall is out of view; then back into A. Corridor
// A lies 15 m from B: far outside what the graph's uncertainty allows, so no closure between
// them is searched, and every closure accepted is right. A builder that searches a window
// wide enough for both and trusts the best score alone closes B onto A.
std::vector<Box> twoIdenticalCorridors() {
  std::vector<Box> w = {
      // Hall x 0..10, y 0..28, with its own pillars.
      {-0.2, -0.2, 0.0, 28.2}, {0.0, -0.2, 10.0, 0.0},  {0.0, 28.0, 10.0, 28.2},
      {10.0, -0.2, 10.2, 4.0}, {10.0, 7.0, 10.2, 19.0}, {10.0, 22.0, 10.2, 28.2},
      {2.5, 2.5, 3.1, 3.1},    {6.0, 10.0, 6.6, 10.8},  {1.5, 14.0, 2.3, 14.5},
      {7.2, 24.0, 7.8, 25.0},  {3.0, 21.5, 3.4, 22.2},  {8.0, 16.0, 8.5, 16.3},
  };
  for (const double y0 : {4.0, 19.0}) {  // corridors A (y 4..7) and B (y 19..22), identical
    const std::vector<Box> corridor = {
        {10.2, y0 - 0.2, 30.0, y0},       {10.2, y0 + 3.0, 30.0, y0 + 3.2},
        {30.0, y0 - 0.2, 30.2, y0 + 3.2}, {14.0, y0, 14.6, y0 + 0.5},
        {18.5, y0 + 2.6, 19.5, y0 + 3.0}, {23.0, y0, 23.4, y0 + 0.4},
        {26.0, y0 + 2.5, 27.2, y0 + 3.0}, {20.5, y0, 21.0, y0 + 0.25},
    };
    w.insert(w.end(), corridor.begin(), corridor.end());
  }
  return w;
}

std::vector<Pose2> twoCorridorRecords() {
  return waypointPath({{5.0, 1.5},
                       {5.0, 5.5},
                       {28.5, 5.5},
                       {12.0, 5.5},
                       {5.0, 5.5},
                       {5.0, 20.5},
                       {28.5, 20.5},
                       {12.0, 20.5},
                       {5.0, 20.5},
                       {5.0, 5.5},
                       {22.0, 5.5}},
                      0.3);
}

TEST(PoseGraphMapBuilderTest, DoesNotCloseOneOfTwoIdenticalCorridorsOntoTheOther) {
  const std::vector<Box> world = twoIdenticalCorridors();
  const std::vector<Pose2> records = twoCorridorRecords();
  const BuildRun run = build(world, records, hardCorruption(), 21, testOptions());
  std::printf("default: %d accepted, %d wrong; RMS %.3f m (odometry %.3f m)\n",
              run.diagnostics.loop_accepted, run.wrong_closures, run.error.rms_position_m,
              run.odometry_error.rms_position_m);
  EXPECT_EQ(run.wrong_closures, 0);
  EXPECT_GT(run.diagnostics.loop_accepted, 0);  // corridor A is closed onto itself
  EXPECT_LT(run.error.rms_position_m, 0.15);

  // A naive builder: one window for all, the best score decides.
  PoseGraphMapBuilderOptions naive = testOptions();
  naive.window_min_m = 16.0;
  naive.window_max_m = 16.0;
  naive.loop_max_distance_m = 20.0;
  naive.loop_max_runner_up_ratio = 1.0;
  naive.loop_min_significance = 0.0;
  naive.loop_group_size = 1;
  naive.loop_max_residual_m = 100.0;  // and keeps what it accepted
  naive.loop_max_residual_rad = 3.0;
  naive.final_passes = 0;
  const BuildRun fooled = build(world, records, hardCorruption(), 21, naive);
  std::printf("naive: %d accepted, %d wrong; RMS %.3f m\n", fooled.diagnostics.loop_accepted,
              fooled.wrong_closures, fooled.error.rms_position_m);
  EXPECT_GT(fooled.wrong_closures, 0);
}

// A corridor with a pillar every 3 m on both sides looks the same 3 m further on. The robot
// comes back into it after a loop with its estimate off along the corridor; the closures it
// accepts must be the right ones (the runner-up at the next pillar is as good as the best
// until the corridor's end comes into view).
TEST(PoseGraphMapBuilderTest, APeriodicCorridorIsNotClosedOnePeriodOff) {
  std::vector<Box> world = {{-0.2, -0.2, 0.0, 16.2},
                            {0.0, -0.2, 40.0, 0.0},
                            {0.0, 16.0, 40.0, 16.2},
                            {40.0, -0.2, 40.2, 16.2},
                            {4.0, 4.0, 36.0, 12.0}};  // a block: corridors all round it
  for (double x = 6.0; x < 34.0; x += 3.0) {          // pillars along the south corridor
    world.push_back({x, 0.0, x + 0.3, 0.3});
    world.push_back({x, 3.7, x + 0.3, 4.0});
  }
  world.push_back({1.0, 13.0, 2.0, 14.5});  // something in the north-west corner
  const std::vector<Pose2> records = waypointPath(
      {{2.0, 2.0}, {38.0, 2.0}, {38.0, 14.0}, {2.0, 14.0}, {2.0, 2.0}, {30.0, 2.0}}, 0.3);
  OdometryCorruptionOptions along = hardCorruption();
  along.scale_sigma = 0.08;  // the estimate comes back off along the corridor
  const BuildRun run = build(world, records, along, 31, testOptions());
  std::printf(
      "periodic: %d accepted, %d wrong, %d runner-up rejections; RMS %.3f m (odometry %.3f)\n",
      run.diagnostics.loop_accepted, run.wrong_closures, run.diagnostics.loop_rejected_runner_up,
      run.error.rms_position_m, run.odometry_error.rms_position_m);
  EXPECT_EQ(run.wrong_closures, 0);
  EXPECT_GT(run.diagnostics.loop_accepted, 0);
  EXPECT_LT(run.error.rms_position_m, 0.2);

  // Trusting the best score alone (no runner-up, no confirmation, no residual check) closes
  // the corridor a period off.
  PoseGraphMapBuilderOptions trusting = testOptions();
  trusting.loop_max_runner_up_ratio = 1.0;
  trusting.loop_group_size = 1;
  trusting.loop_max_residual_m = 100.0;
  trusting.loop_max_residual_rad = 3.0;
  const BuildRun fooled = build(world, records, along, 31, trusting);
  std::printf("trusting: %d accepted, %d wrong; RMS %.3f m\n", fooled.diagnostics.loop_accepted,
              fooled.wrong_closures, fooled.error.rms_position_m);
  EXPECT_GT(fooled.wrong_closures, 0);
}

}  // namespace
}  // namespace deltamap::core
