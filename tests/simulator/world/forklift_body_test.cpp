// The fork-lift body (simulator/world/forklift.h, kBody) and its planner
// (simulator/world/forklift_planner.h): lanes into deep racks, paths in aisles, motion along a
// path, changes at drop and pick-up, stopping for robots.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <string>
#include <vector>

#include "simulator/world/forklift.h"
#include "simulator/world/forklift_planner.h"
#include "simulator/world/layout.h"
#include "simulator/world/world.h"

namespace deltamap::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// 20 × 12 m hall: a rack three pallets deep (6 lanes of 1 × 1 m, 0.1 m apart) against the
// bottom wall, reached from the aisle above it; a 2 × 4 block of perimeter slots in the middle
// of the floor; the dock at the right.
Layout rackLayout(double fill) {
  const std::string yaml = R"(
name: rack
width_m: 20
height_m: 12
resolution_m: 0.05
outer_wall_thickness_m: 0.25
initial_fill: )" + std::to_string(fill) +
                           R"(
forklift_dock: [17.5, 6, 90]
blocks:
  - {rect: [3, 0.25, 6.5, 3.2], slot_m: [1, 1], gap_m: 0.1, access: all}
  - {rect: [4, 7, 4, 2], slot_m: [1, 1], access: perimeter}
)";
  auto layout = parseLayout(YAML::Load(yaml), "");
  EXPECT_TRUE(layout.isOk()) << layout.status().toString();
  return *layout;
}

World makeWorld(const Layout& layout, std::uint64_t seed = 1) {
  auto w = World::create(layout, seed);
  EXPECT_TRUE(w.isOk()) << w.status().toString();
  return std::move(*w);
}

TEST(ForkliftPlannerTest, LanesReachInteriorSlotsThroughTheirFrontSlots) {
  const World world = makeWorld(rackLayout(0.0));
  auto planner = ForkliftPlanner::create(world, ForkliftGeometry{});
  ASSERT_TRUE(planner.isOk()) << planner.status().toString();
  // Rack slots: 6 per row, rows at y = 0.25 (back, against the wall), 1.35, 2.45 (front).
  // The four inner lanes are reached only from the aisle above; the end slots of each row
  // could also be reached from the end aisles (x < 3 and x > 9.5).
  int depth_count[3] = {0, 0, 0};
  for (int s = 0; s < 18; ++s) {
    const SlotLane& lane = planner->lane(s);
    ASSERT_TRUE(lane.reachable) << s;
    const int row = s / 6, column = s % 6;
    if (column == 0 || column == 5) {
      EXPECT_LE(static_cast<int>(lane.front.size()), 2 - row) << s;
      continue;
    }
    EXPECT_EQ(lane.direction, 1) << s;  // from the aisle above (+y)
    ASSERT_EQ(static_cast<int>(lane.front.size()), 2 - row) << s;
    ++depth_count[lane.front.size()];
    for (int f : lane.front) {
      EXPECT_EQ(f % 6, column);  // the slots in front are in its own lane
      EXPECT_GT(f / 6, row);
    }
    // The approach pose is in the aisle, facing the rack.
    EXPECT_GT(lane.approach.y_m, 3.45 + 1.0);
    EXPECT_NEAR(lane.approach.theta_rad, -kPi / 2, 1e-9);
    EXPECT_TRUE(planner->drivable(lane.approach.x_m, lane.approach.y_m));
  }
  EXPECT_EQ(depth_count[0], 4);
  EXPECT_EQ(depth_count[1], 4);
  EXPECT_EQ(depth_count[2], 4);
  // The middle block (perimeter access): every slot is on its edge and reached from outside.
  for (int s = 18; s < world.slotCount(); ++s) {
    EXPECT_TRUE(planner->lane(s).reachable) << s;
    EXPECT_TRUE(planner->lane(s).front.empty()) << s;
  }
}

TEST(ForkliftPlannerTest, PathsStayInTheAislesAroundStructure) {
  const World world = makeWorld(rackLayout(1.0));
  auto planner = ForkliftPlanner::create(world, ForkliftGeometry{});
  ASSERT_TRUE(planner.isOk());
  std::vector<PathPoint> path;
  path.reserve(static_cast<std::size_t>(planner->cellCount()));
  // From the dock to the far side of the middle block.
  ASSERT_TRUE(planner->plan(17.5, 6.0, 2.0, 8.0, &path));
  ASSERT_GE(path.size(), 2u);  // it has to turn round the block's corner
  EXPECT_DOUBLE_EQ(path.back().x_m, 2.0);
  double x = 17.5, y = 6.0, length = 0.0;
  for (const PathPoint& p : path) {
    const double d = std::hypot(p.x_m - x, p.y_m - y);
    length += d;
    for (double f = 0.0; f <= 1.0; f += 0.01) {
      const double sx = x + f * (p.x_m - x), sy = y + f * (p.y_m - y);
      ASSERT_TRUE(planner->drivable(sx, sy)) << sx << "," << sy;
      ASSERT_GT(planner->clearance(sx, sy), 0.5 * 0.8);
    }
    x = p.x_m;
    y = p.y_m;
  }
  EXPECT_GT(length, 15.5);  // longer than the straight line through the block...
  EXPECT_LT(length, 22.0);  // ...but shortened along lines of sight
  // Nothing leads into a wall or between two pallets.
  EXPECT_FALSE(planner->plan(17.5, 6.0, 0.1, 6.0, &path));
  EXPECT_FALSE(planner->plan(17.5, 6.0, 5.0, 8.0, &path));
}

// Steps the fork-lift alone (no robots) for seconds; returns the footprint centres per step.
std::vector<core::Pose2> drive(Forklift* f, World* world, double seconds,
                               std::vector<MapChange>* changes,
                               const std::vector<RobotDisk>& robots = {},
                               std::vector<std::vector<OrientedBox>>* at_change = nullptr) {
  std::vector<core::Pose2> poses;
  const int steps = static_cast<int>(seconds / 0.01);
  for (int k = 1; k <= steps; ++k) {
    MapChange c;
    if (f->step(core::secondsToUs(0.01 * k), robots, world, &c)) {
      changes->push_back(c);
      if (at_change != nullptr) {
        OrientedBox b[2];
        const int n = f->boxes(b);
        at_change->emplace_back(b, b + n);
      }
    }
    poses.push_back(f->pose());
  }
  return poses;
}

TEST(ForkliftBodyTest, DrivesAlongAPathAndChangesTheSlotWhenItDropsOrPicksUp) {
  World world = makeWorld(rackLayout(0.5), 3);
  ForkliftOptions o;
  o.period_s = 40.0;
  o.start_s = 5.0;
  o.mode = ForkliftMode::kBody;
  Forklift forklift(o, 7);
  ASSERT_TRUE(forklift.prepare(world, {}).isOk());
  ASSERT_TRUE(forklift.isBody());
  EXPECT_NEAR(forklift.dock().x_m, 17.5, 1e-9);
  const World initial = world;
  std::vector<MapChange> changes;
  std::vector<std::vector<OrientedBox>> boxes_at_change;
  const std::vector<core::Pose2> poses =
      drive(&forklift, &world, 600.0, &changes, {}, &boxes_at_change);
  ASSERT_GE(changes.size(), 8u);  // about one per 40 s period
  // It moves continuously (never faster than 1.5 m/s) and only along drivable aisles or
  // straight lanes; every change happens where it stands, long after the job began.
  for (std::size_t k = 1; k < poses.size(); ++k) {
    ASSERT_LE(std::hypot(poses[k].x_m - poses[k - 1].x_m, poses[k].y_m - poses[k - 1].y_m),
              1.5 * 0.01 * 1.001);
  }
  for (const core::Pose2& p : poses) {
    if (forklift.planner()->clearance(p.x_m, p.y_m) >= 0.5 * o.geometry.body_width_m) continue;
    // Closer to structure only inside a lane: heading along the lane axis.
    const double axis = std::remainder(p.theta_rad, kPi / 2);
    ASSERT_LT(std::abs(axis), 1e-6) << p.x_m << "," << p.y_m;
  }
  EXPECT_GT(changes.front().stamp_us, core::secondsToUs(5.0 + 5.0));
  EXPECT_GT(forklift.stats().distance_m, 100.0);
  for (std::size_t c = 0; c < changes.size(); ++c) {
    const MapChange& m = changes[c];
    const RectM& a = m.area;
    const double cx = a.x_m + 0.5 * a.w_m, cy = a.y_m + 0.5 * a.h_m;
    // At a drop, the load it carried sits exactly on the slot (the second box); at a pick-up it
    // now carries the slot's load there.
    ASSERT_EQ(boxes_at_change[c].size(), m.added ? 1u : 2u);
    if (!m.added) {
      const OrientedBox& load = boxes_at_change[c][1];
      EXPECT_NEAR(load.x_m, cx, 1e-6);
      EXPECT_NEAR(load.y_m, cy, 1e-6);
    }
    // The body stands right in front of the slot, in its lane: half the slot, the forks' part
    // beyond the 1 m pallet (0.15 m), half the 1.2 m body.
    const OrientedBox& body = boxes_at_change[c][0];
    EXPECT_NEAR(std::hypot(body.x_m - cx, body.y_m - cy), 0.5 + 0.15 + 0.6, 1e-6);
  }
  // The world changed only at the logged slots, each left as its last change made it.
  for (int s = 0; s < world.slotCount(); ++s) {
    bool expected = initial.slotFilled(s);
    for (const MapChange& m : changes) {
      if (m.slot == s) expected = m.added;
    }
    EXPECT_EQ(world.slotFilled(s), expected) << s;
  }
}

TEST(ForkliftBodyTest, ServesInteriorSlotsOfDeepRacksOnlyThroughEmptyFrontSlots) {
  World world = makeWorld(rackLayout(0.0), 5);
  ForkliftOptions o;
  o.period_s = 25.0;
  o.start_s = 1.0;
  o.add_probability = 0.8;
  o.mode = ForkliftMode::kBody;
  Forklift forklift(o, 11);
  ASSERT_TRUE(forklift.prepare(world, {}).isOk());
  std::vector<MapChange> changes;
  int interior = 0;
  for (int k = 1; k <= 150000; ++k) {  // 1500 s
    MapChange c;
    if (forklift.step(core::secondsToUs(0.01 * k), {}, &world, &c)) {
      const SlotLane& lane = forklift.planner()->lane(c.slot);
      for (int f : lane.front) ASSERT_FALSE(world.slotFilled(f)) << "drove through a pallet";
      interior += lane.front.empty() ? 0 : 1;
      changes.push_back(c);
    }
  }
  ASSERT_GE(changes.size(), 30u);
  EXPECT_GE(interior, 3);  // slots one and two deep were filled and emptied
}

TEST(ForkliftBodyTest, StopsForARobotInItsWayAndRobotsCannotEnterIt) {
  World world = makeWorld(rackLayout(0.5), 3);
  ForkliftOptions o;
  o.period_s = 1000.0;
  o.start_s = 1.0;
  o.mode = ForkliftMode::kBody;
  Forklift forklift(o, 7);
  ASSERT_TRUE(forklift.prepare(world, {}).isOk());
  EXPECT_TRUE(forklift.overlapsDisk(forklift.pose().x_m, forklift.pose().y_m, 0.25));
  EXPECT_FALSE(forklift.overlapsDisk(forklift.pose().x_m - 3.0, forklift.pose().y_m, 0.25));
  // Let it drive off on its first job, then put a robot 2.5 m ahead of it (its front is
  // 1.2 m ahead of its centre).
  std::vector<MapChange> changes;
  double t = 0.0;
  core::Pose2 last = forklift.pose();
  for (int k = 0; k < 200000; ++k) {
    t += 0.01;
    MapChange c;
    forklift.step(core::secondsToUs(t), {}, &world, &c);
    const core::Pose2 p = forklift.pose();
    const bool straight = std::string(forklift.phaseName()) == "driving" &&
                          p.theta_rad == last.theta_rad &&
                          std::hypot(p.x_m - last.x_m, p.y_m - last.y_m) > 0.01;
    last = p;
    if (straight && std::hypot(p.x_m - 17.5, p.y_m - 6.0) > 1.0) break;
  }
  ASSERT_EQ(std::string(forklift.phaseName()), "driving");
  const core::Pose2 p = forklift.pose();
  const std::vector<RobotDisk> robot = {
      {p.x_m + 2.5 * std::cos(p.theta_rad), p.y_m + 2.5 * std::sin(p.theta_rad)}};
  std::vector<core::Pose2> poses;
  for (int k = 1; k <= 1000; ++k) {  // 10 s with the robot there
    MapChange c;
    forklift.step(core::secondsToUs(t + 0.01 * k), robot, &world, &c);
    ASSERT_FALSE(forklift.overlapsDisk(robot[0].x_m, robot[0].y_m, o.robot_radius_m));
    poses.push_back(forklift.pose());
  }
  EXPECT_GT(forklift.stats().stops, 0u);
  EXPECT_GT(forklift.stats().waiting_s, 5.0);
  const core::Pose2 held = forklift.pose();
  // The robot leaves: it drives on.
  for (int k = 1; k <= 500; ++k) {
    MapChange c;
    forklift.step(core::secondsToUs(t + 10.0 + 0.01 * k), {}, &world, &c);
  }
  EXPECT_GT(std::hypot(forklift.pose().x_m - held.x_m, forklift.pose().y_m - held.y_m), 1.0);
}

TEST(ForkliftBodyTest, AutoModeKeepsThePapersTeleportingForkliftWithoutADock) {
  World world = makeWorld(defaultLayout());
  Forklift teleport(ForkliftOptions{}, 1);
  ASSERT_TRUE(teleport.prepare(world, {{2.5, 2.5}}).isOk());
  EXPECT_FALSE(teleport.isBody());
  OrientedBox b[2];
  EXPECT_EQ(teleport.boxes(b), 0);
  // The same world with a body: a dock is chosen off the robot, lanes reach the perimeter.
  ForkliftOptions o;
  o.mode = ForkliftMode::kBody;
  Forklift body(o, 1);
  ASSERT_TRUE(body.prepare(world, {{32.5, 2.5}}).isOk());
  EXPECT_TRUE(body.isBody());
  EXPECT_GT(std::hypot(body.dock().x_m - 32.5, body.dock().y_m - 2.5), 1.5);
  EXPECT_TRUE(body.planner()->drivable(body.dock().x_m, body.dock().y_m));
  int reachable = 0;
  for (int s = 0; s < world.slotCount(); ++s) reachable += body.planner()->lane(s).reachable;
  EXPECT_EQ(reachable, 4 * 36);  // the perimeter slots of the four blocks
  // A dock given in the layout that lies in a block is refused.
  Layout bad = defaultLayout();
  bad.has_forklift_dock = true;
  bad.forklift_dock = {10.0, 10.0, 0.0};
  World bad_world = makeWorld(bad);
  Forklift refused(o, 1);
  EXPECT_FALSE(refused.prepare(bad_world, {}).isOk());
}

}  // namespace
}  // namespace deltamap::sim
