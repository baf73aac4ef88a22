#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <string>

#include "simulator/world/forklift.h"
#include "simulator/world/layout.h"
#include "simulator/world/world.h"

namespace deltamap::sim {
namespace {

using core::CellState;

bool occupiedAt(const World& w, double x, double y) {
  return w.occupied(w.geometry().worldToCell(x, y));
}

std::string writeTemp(const std::string& name, const std::string& text) {
  const std::string path = std::string(DELTAMAP_BINARY_DIR) + "/" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(LayoutTest, ParsesWallsRectsBlocksAndSlots) {
  const YAML::Node n = YAML::Load(R"(
name: small
width_m: 12
height_m: 8
resolution_m: 0.1
outer_wall_thickness_m: 0.2
initial_fill: 0.5
walls:
  - {from: [2, 1], to: [2, 7], thickness_m: 0.3}
rects:
  - [9, 1, 1, 1]
blocks:
  - {rect: [4, 2, 2.4, 3.6], slot_m: [1.2, 1.2], access: all}
slots:
  - [7, 6, 1, 1]
)");
  auto layout = parseLayout(n, "");
  ASSERT_TRUE(layout.isOk()) << layout.status().toString();
  EXPECT_EQ(layout->name, "small");
  EXPECT_DOUBLE_EQ(layout->width_m, 12.0);
  ASSERT_EQ(layout->walls.size(), 1u);
  EXPECT_DOUBLE_EQ(layout->walls[0].thickness_m, 0.3);
  ASSERT_EQ(layout->solid_rects.size(), 1u);
  ASSERT_EQ(layout->blocks.size(), 1u);
  const auto slots = layout->expandSlots();
  ASSERT_EQ(slots.size(), 2u * 3u + 1u);  // 2 × 3 containers of 1.2 m plus one extra slot
  EXPECT_NEAR(slots[1].area.x_m, 5.2, 1e-12);
  EXPECT_NEAR(slots.back().area.x_m, 7.0, 1e-12);

  auto world = World::create(*layout, 7);
  ASSERT_TRUE(world.isOk()) << world.status().toString();
  EXPECT_EQ(world->geometry().width(), 120);
  EXPECT_EQ(world->geometry().height(), 80);
  EXPECT_TRUE(occupiedAt(*world, 2.0, 4.0));   // the wall
  EXPECT_FALSE(occupiedAt(*world, 2.4, 4.0));  // beside it
  EXPECT_TRUE(occupiedAt(*world, 9.5, 1.5));   // solid rect
  EXPECT_TRUE(occupiedAt(*world, 0.05, 4.0));  // outer wall
  EXPECT_EQ(world->filledCount(), 4);          // round(0.5 * 7)
}

TEST(LayoutTest, BadYamlGivesClearErrors) {
  struct Case {
    const char* yaml;
    const char* expect;
  };
  const Case cases[] = {
      {"width_m: -3", "width_m"},
      {"resolution_m: 0", "resolution_m"},
      {"initial_fill: 1.5", "initial_fill"},
      {"walls: [{from: [0, 0]}]", "walls[0]"},
      {"walls: [{from: [0, 0], to: [1, 1], thickness_m: -1}]", "thickness_m"},
      {"rects: [[1, 2, 3]]", "rects[0]"},
      {"blocks: [{rect: [0, 0, 1, 1], slot_m: [2, 2]}]", "slot_m"},
      {"blocks: [{rect: [0, 0, 5, 5], access: sometimes}]", "access"},
      {"colour: green", "unknown key 'colour'"},
      {"width_m: abc", "layout"},
      {"[1, 2]", "mapping"},
  };
  for (const Case& c : cases) {
    auto r = parseLayout(YAML::Load(c.yaml), "");
    ASSERT_FALSE(r.isOk()) << c.yaml;
    EXPECT_EQ(r.status().code(), core::StatusCode::kInvalidArgument) << c.yaml;
    EXPECT_NE(r.status().message().find(c.expect), std::string::npos)
        << c.yaml << " -> " << r.status().message();
  }
}

TEST(LayoutTest, LoadLayoutFileReportsMissingAndSyntaxErrors) {
  auto missing = loadLayoutFile("/nonexistent/dir/layout.yaml");
  ASSERT_FALSE(missing.isOk());
  EXPECT_EQ(missing.status().code(), core::StatusCode::kNotFound);
  const std::string bad = writeTemp("sim_world_bad.yaml", "layout: {width_m: [1,\n");
  auto syntax = loadLayoutFile(bad);
  ASSERT_FALSE(syntax.isOk());
  EXPECT_NE(syntax.status().message().find(bad), std::string::npos);
  const std::string good =
      writeTemp("sim_world_good.yaml", "layout:\n  width_m: 6\n  height_m: 4\n");
  auto ok = loadLayoutFile(good);
  ASSERT_TRUE(ok.isOk()) << ok.status().toString();
  EXPECT_DOUBLE_EQ(ok->height_m, 4.0);
}

TEST(LayoutTest, ShippedDefaultLayoutFileMatchesBuiltInDefault) {
  auto file = loadLayoutFile(std::string(DELTAMAP_SOURCE_DIR) + "/config/layouts/fig4.yaml");
  ASSERT_TRUE(file.isOk()) << file.status().toString();
  const Layout def = defaultLayout();
  EXPECT_DOUBLE_EQ(file->width_m, def.width_m);
  ASSERT_EQ(file->blocks.size(), def.blocks.size());
  for (std::size_t i = 0; i < def.blocks.size(); ++i) {
    EXPECT_DOUBLE_EQ(file->blocks[i].area.x_m, def.blocks[i].area.x_m);
    EXPECT_DOUBLE_EQ(file->blocks[i].area.y_m, def.blocks[i].area.y_m);
  }
  EXPECT_EQ(file->expandSlots().size(), def.expandSlots().size());
}

TEST(WorldTest, DefaultWorldMatchesPaperFigure4) {
  auto world = World::create(defaultLayout(), 1);
  ASSERT_TRUE(world.isOk()) << world.status().toString();
  const core::GridGeometry& g = world->geometry();
  EXPECT_NEAR(g.widthMeters(), 35.0, 1e-9);
  EXPECT_NEAR(g.heightMeters(), 35.0, 1e-9);
  EXPECT_EQ(world->slotCount(), 4 * 100);
  EXPECT_EQ(world->filledCount(), 400);
  // Blocks at [5, 15] and [20, 30] in x and y.
  for (double c : {5.2, 10.0, 14.8, 20.2, 25.0, 29.8}) {
    for (double d : {5.2, 14.8, 20.2, 29.8}) {
      EXPECT_TRUE(occupiedAt(*world, c, d)) << c << "," << d;
      EXPECT_TRUE(occupiedAt(*world, d, c)) << d << "," << c;
    }
  }
  // Every cell of the three 5 m corridors in each direction is free (away from the walls).
  for (double corridor : {2.5, 17.5, 32.5}) {
    for (double off = -2.2; off <= 2.2; off += 0.05) {
      for (double along = 0.5; along <= 34.5; along += 0.05) {
        ASSERT_FALSE(occupiedAt(*world, corridor + off, along)) << corridor + off << "," << along;
        ASSERT_FALSE(occupiedAt(*world, along, corridor + off)) << along << "," << corridor + off;
      }
    }
  }
  // Outer walls.
  for (double along = 0.1; along < 35.0; along += 0.5) {
    EXPECT_TRUE(occupiedAt(*world, along, 0.1));
    EXPECT_TRUE(occupiedAt(*world, along, 34.9));
    EXPECT_TRUE(occupiedAt(*world, 0.1, along));
    EXPECT_TRUE(occupiedAt(*world, 34.9, along));
  }
  // Only the 36 perimeter slots of each 10 × 10 block are forklift-accessible.
  int accessible = 0;
  for (int i = 0; i < world->slotCount(); ++i) accessible += world->slot(i).forklift_access;
  EXPECT_EQ(accessible, 4 * 36);
  // No unknown cells in the ground truth.
  for (std::uint8_t c : world->truth().cells) {
    ASSERT_NE(c, static_cast<std::uint8_t>(CellState::kUnknown));
  }
}

TEST(WorldTest, SlotChangesUpdateTruthIncrementally) {
  auto world = World::create(defaultLayout(), 1);
  ASSERT_TRUE(world.isOk());
  const SlotSpec s = world->slot(0);
  const double cx = s.area.x_m + 0.5 * s.area.w_m, cy = s.area.y_m + 0.5 * s.area.h_m;
  EXPECT_TRUE(occupiedAt(*world, cx, cy));
  const std::uint64_t v0 = world->version();
  world->setSlotFilled(0, false);
  EXPECT_FALSE(occupiedAt(*world, cx, cy));
  EXPECT_EQ(world->filledCount(), 399);
  EXPECT_GT(world->version(), v0);
  const core::CellWindow& w = world->slotWindow(0);
  EXPECT_EQ(w.width(), 20);
  EXPECT_EQ(w.height(), 20);
  world->setSlotFilled(0, true);
  EXPECT_TRUE(occupiedAt(*world, cx, cy));
  EXPECT_EQ(world->truth().cells, [] {
    auto fresh = World::create(defaultLayout(), 1);
    return fresh->truth().cells;
  }());
}

TEST(WorldTest, DiskCollisionAgainstWalls) {
  auto world = World::create(defaultLayout(), 1);
  ASSERT_TRUE(world.isOk());
  EXPECT_FALSE(world->diskCollides(2.5, 17.5, 0.25));
  EXPECT_TRUE(world->diskCollides(4.8, 10.0, 0.25));   // 0.2 m from block edge at x = 5
  EXPECT_FALSE(world->diskCollides(4.7, 10.0, 0.25));  // 0.3 m away
  EXPECT_TRUE(world->diskCollides(0.4, 17.5, 0.25));   // outer wall is 0.25 m thick
  EXPECT_TRUE(world->diskCollides(-5.0, -5.0, 0.25));  // outside the grid
}

TEST(WorldTest, StaticMapFromProbabilityGrid) {
  core::ProbabilityGrid map;
  map.geometry = *core::GridGeometry::create({1.0, 2.0, 0.0}, 0.1, 50, 40);
  map.cells.assign(50 * 40, 0);
  map.cells[5 * 50 + 7] = 100;
  map.cells[6 * 50 + 7] = -1;
  Layout layout;
  layout.static_map_yaml = "given";
  layout.extra_slots.push_back({{3.0, 3.0, 1.0, 1.0}, true});
  layout.initial_fill = 1.0;
  auto world = World::create(layout, 3, &map);
  ASSERT_TRUE(world.isOk()) << world.status().toString();
  EXPECT_TRUE(world->occupied({7, 5}));
  EXPECT_TRUE(world->occupied({7, 6}));
  EXPECT_FALSE(world->occupied({8, 5}));
  EXPECT_TRUE(occupiedAt(*world, 3.5, 3.5));
  EXPECT_FALSE(occupiedAt(*world, 4.5, 3.5));
  map.cells.pop_back();
  EXPECT_FALSE(World::create(layout, 3, &map).isOk());
}

TEST(ForkliftTest, NeverChangesASlotNearARobotAndLogsChanges) {
  auto world = World::create(defaultLayout(), 2);
  ASSERT_TRUE(world.isOk());
  ForkliftOptions options;
  options.period_s = 10.0;
  options.start_s = 10.0;
  options.clearance_m = 1.0;
  Forklift forklift(options, 42);
  // Robots parked next to blocks; they move every step.
  std::vector<RobotDisk> robots = {{4.5, 10.0}, {17.5, 17.5}, {25.0, 19.5}};
  int changes = 0;
  for (int k = 0; k <= 400; ++k) {
    const core::TimestampUs t = core::secondsToUs(k * 5.0);
    robots[0].y_m = 5.0 + std::fmod(k * 0.7, 10.0);
    robots[2].x_m = 20.0 + std::fmod(k * 1.3, 10.0);
    MapChange c;
    const int before = world->filledCount();
    if (forklift.step(t, robots, &*world, &c)) {
      ++changes;
      EXPECT_EQ(c.stamp_us, t);
      EXPECT_EQ(world->slotFilled(c.slot), c.added);
      EXPECT_EQ(world->filledCount(), before + (c.added ? 1 : -1));
      EXPECT_TRUE(world->slot(c.slot).forklift_access);
      for (const RobotDisk& r : robots) {
        const double px = std::clamp(r.x_m, c.area.x_m, c.area.x_m + c.area.w_m);
        const double py = std::clamp(r.y_m, c.area.y_m, c.area.y_m + c.area.h_m);
        EXPECT_GE(std::hypot(px - r.x_m, py - r.y_m), 1.25 - 1e-9);
      }
      // No robot disk overlaps an occupied cell after an addition.
      for (const RobotDisk& r : robots) EXPECT_FALSE(world->diskCollides(r.x_m, r.y_m, 0.25));
    } else {
      EXPECT_EQ(world->filledCount(), before);
    }
  }
  EXPECT_EQ(changes, 200);  // every 10 s over 2000 s, starting at 10 s
  ASSERT_EQ(forklift.log().size(), 200u);
  for (std::size_t i = 1; i < forklift.log().size(); ++i) {
    EXPECT_EQ(forklift.log()[i].stamp_us - forklift.log()[i - 1].stamp_us, 10000000);
  }
  int added = 0;
  for (const MapChange& c : forklift.log()) added += c.added;
  EXPECT_GT(added, 0);
  EXPECT_LT(added, 200);
}

TEST(ForkliftTest, SkipsWhenEverySlotIsNearARobot) {
  Layout layout;
  layout.width_m = 6;
  layout.height_m = 6;
  layout.extra_slots.push_back({{2.0, 2.0, 1.0, 1.0}, true});
  auto world = World::create(layout, 1);
  ASSERT_TRUE(world.isOk());
  Forklift forklift(ForkliftOptions{}, 1);
  MapChange c;
  EXPECT_FALSE(forklift.step(core::secondsToUs(60.0), {{2.5, 3.6}}, &*world, &c));
  EXPECT_EQ(forklift.skipped(), 1u);
  EXPECT_TRUE(forklift.step(core::secondsToUs(120.0), {{5.0, 5.0}}, &*world, &c));
  EXPECT_FALSE(c.added);
}

TEST(ForkliftTest, SameSeedSameChanges) {
  auto run = [](std::uint64_t seed) {
    auto world = World::create(defaultLayout(), 5);
    Forklift f(ForkliftOptions{}, seed);
    for (int k = 1; k <= 50; ++k) f.step(core::secondsToUs(60.0 * k), {}, &*world, nullptr);
    std::vector<int> slots;
    for (const MapChange& c : f.log()) slots.push_back(c.slot);
    return slots;
  };
  EXPECT_EQ(run(9), run(9));
  EXPECT_NE(run(9), run(10));
}

}  // namespace
}  // namespace deltamap::sim
