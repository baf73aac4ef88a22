// The warehouse layout family (simulator/world/layout_generator.h): every member valid,
// reproducible from its seed, within the stated bands, and the checks themselves.
#include "simulator/world/layout_generator.h"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "simulator/world/forklift.h"
#include "simulator/world/layout.h"
#include "simulator/world/world.h"

namespace deltamap::sim {
namespace {

Layout generate(std::uint64_t seed) {
  LayoutGeneratorOptions o;
  o.seed = seed;
  auto layout = generateLayout(o);
  EXPECT_TRUE(layout.isOk()) << seed << ": " << layout.status().toString();
  return layout.isOk() ? *layout : Layout{};
}

// Pallets into the lane and how many deep a row block is.
int depthOf(const StorageBlock& b, bool rows_along_x) {
  const double extent = rows_along_x ? b.area.h_m : b.area.w_m;
  const double into = rows_along_x ? b.slot_h_m : b.slot_w_m;
  return static_cast<int>(std::lround((extent + b.gap_m) / (into + b.gap_m)));
}

TEST(LayoutGeneratorTest, EveryMemberOfManySeedsIsValidAndInTheBands) {
  std::set<std::pair<long, long>> pallet_sizes;
  int partitions = 0, with_pillars = 0, interior_total = 0;
  for (std::uint64_t seed = 1; seed <= 24; ++seed) {
    const Layout layout = generate(seed);
    ASSERT_TRUE(layout.generated) << seed;
    // The checks, again from outside the generator.
    ASSERT_TRUE(validateGeneratedLayout(layout).isOk()) << seed;
    EXPECT_GE(layout.start_poses.size(), 3u);
    EXPECT_TRUE(layout.has_forklift_dock);
    EXPECT_GE(layout.width_m, 30.0);
    EXPECT_LE(layout.width_m, 46.0);
    EXPECT_GT(layout.outer_wall_thickness_m, 0.0);
    partitions += layout.walls.empty() ? 0 : 1;
    with_pillars += layout.solid_rects.empty() ? 0 : 1;
    const bool along_x = layout.width_m >= layout.height_m;
    std::vector<RectM> rows;
    for (const StorageBlock& b : layout.blocks) {
      const int d = depthOf(b, along_x);
      EXPECT_GE(d, 1) << seed;
      EXPECT_LE(d, 3) << seed;
      EXPECT_GE(b.gap_m, 0.0);
      EXPECT_LE(b.gap_m, 0.2 + 1e-9);
      pallet_sizes.insert({std::lround(100 * std::max(b.slot_w_m, b.slot_h_m)),
                           std::lround(100 * std::min(b.slot_w_m, b.slot_h_m))});
      rows.push_back(b.area);
    }
    // Aisles between neighbouring rows that face each other: 2.5-5 m (rows back to back touch).
    for (const RectM& a : rows) {
      double nearest = 1e9;
      for (const RectM& b : rows) {
        const bool overlap_along = along_x ? (a.x_m < b.x_m + b.w_m && b.x_m < a.x_m + a.w_m)
                                           : (a.y_m < b.y_m + b.h_m && b.y_m < a.y_m + a.h_m);
        if (&a == &b || !overlap_along) continue;
        const double a0 = along_x ? a.y_m : a.x_m, a1 = along_x ? a.y_m + a.h_m : a.x_m + a.w_m;
        const double b0 = along_x ? b.y_m : b.x_m;
        if (b0 >= a1 - 1e-9) nearest = std::min(nearest, b0 - a1);
        (void)a0;
      }
      if (nearest < 1e8 && nearest > 1e-6) {
        EXPECT_GE(nearest, 2.5 - 1e-6) << seed;
        EXPECT_LE(nearest, 5.0 + 1e-6) << seed;
      }
    }
    // Some slots lie behind others (deep lanes, rows against a wall or back to back).
    auto world = World::create(layout, seed);
    ASSERT_TRUE(world.isOk());
    ForkliftOptions fo;
    fo.mode = ForkliftMode::kBody;
    Forklift f(fo, 1);
    ASSERT_TRUE(f.prepare(*world, {}).isOk());
    for (int s = 0; s < world->slotCount(); ++s) {
      interior_total += f.planner()->lane(s).front.empty() ? 0 : 1;
    }
  }
  EXPECT_GE(pallet_sizes.size(), 3u);  // mixed pallet sizes across the family
  EXPECT_GT(partitions, 3);
  EXPECT_GT(with_pillars, 12);
  EXPECT_GT(interior_total, 24 * 10);
}

TEST(LayoutGeneratorTest, ReproducibleFromTheSeed) {
  const Layout a = generate(7), b = generate(7), c = generate(8);
  ASSERT_EQ(a.blocks.size(), b.blocks.size());
  for (std::size_t i = 0; i < a.blocks.size(); ++i) {
    EXPECT_EQ(a.blocks[i].area.x_m, b.blocks[i].area.x_m);
    EXPECT_EQ(a.blocks[i].area.h_m, b.blocks[i].area.h_m);
    EXPECT_EQ(a.blocks[i].gap_m, b.blocks[i].gap_m);
  }
  EXPECT_EQ(a.solid_rects.size(), b.solid_rects.size());
  EXPECT_EQ(a.walls.size(), b.walls.size());
  EXPECT_EQ(a.forklift_dock.x_m, b.forklift_dock.x_m);
  EXPECT_EQ(a.start_poses[0].y_m, b.start_poses[0].y_m);
  EXPECT_EQ(a.initial_fill, b.initial_fill);
  EXPECT_EQ(a.name, "gen-7");
  const bool same = a.width_m == c.width_m && a.height_m == c.height_m &&
                    a.blocks.size() == c.blocks.size() && a.initial_fill == c.initial_fill;
  EXPECT_FALSE(same);
}

TEST(LayoutGeneratorTest, OptionsAreHonoured) {
  LayoutGeneratorOptions o;
  o.seed = 3;
  o.width_m = 40.0;
  o.height_m = 30.0;
  o.rack_depth_min = o.rack_depth_max = 2;
  o.aisle_min_m = o.aisle_max_m = 3.0;
  o.gap_min_m = o.gap_max_m = 0.1;
  o.partition_probability = 1.0;
  o.pillar_spacing_m = 0.0;
  o.staging_block_probability = 0.0;
  o.fill_min = o.fill_max = 0.8;
  auto layout = generateLayout(o);
  ASSERT_TRUE(layout.isOk()) << layout.status().toString();
  EXPECT_DOUBLE_EQ(layout->width_m, 40.0);
  EXPECT_DOUBLE_EQ(layout->height_m, 30.0);
  EXPECT_DOUBLE_EQ(layout->initial_fill, 0.8);
  EXPECT_FALSE(layout->walls.empty());
  EXPECT_TRUE(layout->solid_rects.empty());
  for (const StorageBlock& b : layout->blocks) {
    EXPECT_EQ(depthOf(b, true), 2);
    EXPECT_DOUBLE_EQ(b.gap_m, 0.1);
  }
}

TEST(LayoutGeneratorTest, ParsedFromALayoutMappingAndBadOptionsAreRefused) {
  auto layout = parseLayout(YAML::Load("{name: north-hall, generate: {seed: 5, width_m: 36}}"), "");
  ASSERT_TRUE(layout.isOk()) << layout.status().toString();
  EXPECT_EQ(layout->name, "north-hall");
  EXPECT_DOUBLE_EQ(layout->width_m, 36.0);
  EXPECT_TRUE(layout->generated);
  struct Case {
    const char* yaml;
    const char* expect;
  };
  const Case cases[] = {
      {"{generate: {seed: 5, colour: red}}", "unknown key 'colour'"},
      {"{generate: {width_m: 500}}", "width_m"},
      {"{generate: {rack_depth_max: 4}}", "rack_depth"},
      {"{generate: {aisle_min_m: 2.0}}", "aisle_min_m"},
      {"{generate: {gap_min_m: 0.3, gap_max_m: 0.1}}", "gap_min_m"},
      {"{generate: {seed: 5}, blocks: []}", "unknown key 'blocks'"},
      {"{generate: [1, 2]}", "mapping"},
  };
  for (const Case& c : cases) {
    auto r = parseLayout(YAML::Load(c.yaml), "");
    ASSERT_FALSE(r.isOk()) << c.yaml;
    EXPECT_NE(r.status().message().find(c.expect), std::string::npos)
        << c.yaml << " -> " << r.status().message();
  }
}

TEST(LayoutGeneratorTest, TheChecksCatchBrokenLayouts) {
  Layout good = generate(4);
  ASSERT_TRUE(validateGeneratedLayout(good).isOk());
  // A robot starting in the outer wall.
  Layout start = good;
  start.start_poses[0] = {0.1, 5.0, 0.0};
  EXPECT_NE(validateGeneratedLayout(start).message().find("start"), std::string::npos);
  // No outer walls: the building is open.
  Layout open = good;
  open.outer_wall_thickness_m = 0.0;
  EXPECT_NE(validateGeneratedLayout(open).message().find("open"), std::string::npos);
  // A wall drawn right along a row's aisle face cuts the fork-lift off from its lanes.
  Layout blocked = good;
  const RectM& r = blocked.blocks[0].area;
  for (const double y : {r.y_m - 0.15, r.y_m + r.h_m + 0.15}) {
    blocked.walls.push_back({r.x_m - 0.2, y, r.x_m + r.w_m + 0.2, y, 0.1});
  }
  for (const double x : {r.x_m - 0.15, r.x_m + r.w_m + 0.15}) {
    blocked.walls.push_back({x, r.y_m - 0.2, x, r.y_m + r.h_m + 0.2, 0.1});
  }
  EXPECT_NE(validateGeneratedLayout(blocked).message().find("reach"), std::string::npos);
}

}  // namespace
}  // namespace deltamap::sim
