// TeamWorld with the fork-lift body (simulator/world_server/team_world.h): every robot's laser
// sees it, though it is in no map, and the robots' dynamics collide with it.
#include "simulator/world_server/team_world.h"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <string>

#include "core/grid/ray_tracer.h"
#include "simulator/batch_runner/scenario.h"
#include "tests/support/allocation_counter.h"

namespace deltamap::sim {
namespace {

Scenario forkliftScenario(const std::string& robots) {
  const std::string yaml = R"(
scenario:
  layout:
    width_m: 20
    height_m: 12
    resolution_m: 0.05
    outer_wall_thickness_m: 0.25
    initial_fill: 0.5
    forklift_dock: [17.5, 6, 90]
    blocks:
      - {rect: [3, 0.25, 6.5, 3.2], slot_m: [1, 1], gap_m: 0.1, access: all}
  forklift: {start_s: 10000, period_s: 60}
  laser: {noise_sigma_m: 0.0, invalid_probability: 0.0, range_max_m: 8.183}
)" + robots;
  auto s = parseScenario(YAML::Load(yaml), "");
  EXPECT_TRUE(s.isOk()) << s.status().toString();
  return *s;
}

TEST(TeamWorldForkliftTest, EveryLaserSeesTheBodyThatNoMapHolds) {
  // r1 looks at the parked fork-lift's side from the left, r2 at its rear from above.
  const Scenario sc = forkliftScenario(R"(
  robots:
    - {name: r1, start: [14.0, 6.0, 0]}
    - {name: r2, start: [17.5, 9.5, -90]}
)");
  auto team_or = TeamWorld::create(sc, 3);
  ASSERT_TRUE(team_or.isOk()) << team_or.status().toString();
  TeamWorld& team = **team_or;
  ASSERT_TRUE(team.forklift().isBody());
  // Parked at the dock facing +y: 2.35 m long along y, 0.8 m wide (x in [17.1, 17.9]).
  core::Scan scan;
  team.simulateScan(0, &scan);
  const int centre = scan.beam_count / 2;
  const double laser_x = 14.0 + sc.laser.mount_x_m;
  EXPECT_NEAR(scan.ranges_m[centre], 17.1 - laser_x, 0.002);
  // The truth grid has nothing there: the ray would reach the far wall.
  const core::RayCastResult ray =
      core::castRay(team.world().truth(), laser_x, 6.0, 0.0, sc.laser.range_max_m);
  EXPECT_NEAR(ray.range_m, 19.75 - laser_x, 0.06);
  // r2 sees the mast face: unloaded, the forks are below the laser's plane, the 1.2 m body ends
  // 1.15 m short of the footprint's front.
  team.simulateScan(1, &scan);
  EXPECT_NEAR(scan.ranges_m[centre], (9.5 - sc.laser.mount_x_m) - (6.0 - 0.5 * 2.35 + 1.2), 0.002);
}

TEST(TeamWorldForkliftTest, RobotsStopAgainstTheBody) {
  const Scenario sc = forkliftScenario(R"(
  robots:
    - {name: r1, start: [14.0, 6.0, 0]}
)");
  auto team_or = TeamWorld::create(sc, 3);
  ASSERT_TRUE(team_or.isOk()) << team_or.status().toString();
  TeamWorld& team = **team_or;
  bool stalled = false;
  MapChange change;
  for (int k = 0; k < 1500; ++k) {  // 15 s at 0.5 m/s: 7.5 m if nothing stopped it
    team.command(0, 0.5, 0.0);
    team.step(&change);
    stalled = stalled || team.robot(0).drive->stalled();
    const core::Pose2& p = team.robot(0).drive->state().pose;
    ASSERT_FALSE(team.forklift().overlapsDisk(p.x_m, p.y_m, sc.dynamics.robot_radius_m));
  }
  EXPECT_TRUE(stalled);
  const double x = team.robot(0).drive->state().pose.x_m;
  EXPECT_LT(x, 17.1 - sc.dynamics.robot_radius_m);
  EXPECT_GT(x, 17.1 - sc.dynamics.robot_radius_m - 0.1);  // it got there, and no further
}

TEST(TeamWorldForkliftTest, StepsWithTheBodyAllocateNothingAfterStartUp) {
  // A generated layout: fork-lift jobs (planning, lanes, drops and pick-ups), robots driving,
  // scans with the body in view.
  auto s = parseScenario(YAML::Load(R"(
scenario:
  layout: {generate: {seed: 5}}
  forklift: {start_s: 2, period_s: 20}
  encoders: {profile: p3dx}
  laser: {profile: lms200}
  robots: [{start: auto}, {start: auto}]
)"),
                         "");
  ASSERT_TRUE(s.isOk()) << s.status().toString();
  auto team_or = TeamWorld::create(*s, 4);
  ASSERT_TRUE(team_or.isOk()) << team_or.status().toString();
  TeamWorld& team = **team_or;
  ASSERT_TRUE(team.forklift().isBody());
  core::Scan scan;
  MapChange change;
  auto run = [&](int steps) {
    int changes = 0;
    for (int k = 0; k < steps; ++k) {
      team.command(0, 0.4, 0.3);
      team.command(1, 0.3, -0.2);
      changes += team.step(&change) ? 1 : 0;
      for (int i = 0; i < team.robotCount(); ++i) {
        if (team.laserDue(i)) team.simulateScan(i, &scan);
      }
    }
    return changes;
  };
  run(500);  // warm-up: the first job has started
  std::int64_t allocations = 0;
  int changes = 0;
  {
    testing_support::AllocationScope scope;
    changes = run(20000);  // 200 s
    allocations = scope.count();
  }
  EXPECT_GE(changes, 3);
  EXPECT_EQ(allocations, 0);
}

TEST(TeamWorldForkliftTest, ADockOnARobotIsAnError) {
  const Scenario sc = forkliftScenario(R"(
  robots:
    - {name: r1, start: [17.5, 6.5, 0]}
)");
  auto team = TeamWorld::create(sc, 3);
  ASSERT_FALSE(team.isOk());
  EXPECT_NE(team.status().message().find("dock"), std::string::npos);
}

}  // namespace
}  // namespace deltamap::sim
