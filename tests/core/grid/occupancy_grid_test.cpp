#include "core/grid/occupancy_grid.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace deltamap::core {
namespace {

GridGeometry geometry(int w = 20, int h = 10, double res = 0.05) {
  auto g = GridGeometry::create({1.0, -2.0, 0.3}, res, w, h);
  EXPECT_TRUE(g.isOk());
  return *g;
}

TEST(OccupancyGridTest, OptionsValidateRefusesDisorderedThresholds) {
  EXPECT_TRUE(OccupancyGridOptions{}.validate().isOk());
  auto refuse = [](auto edit) {
    OccupancyGridOptions o;
    edit(o);
    const Status s = o.validate();
    EXPECT_FALSE(s.isOk());
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
    EXPECT_FALSE(s.message().empty());
  };
  refuse([](OccupancyGridOptions& o) { o.free_threshold = 10; });
  refuse([](OccupancyGridOptions& o) { o.occupied_threshold = -10; });
  refuse([](OccupancyGridOptions& o) { o.occupied_threshold = 600; });
  refuse([](OccupancyGridOptions& o) { o.free_threshold = -600; });
  refuse([](OccupancyGridOptions& o) { o.clamp_min = 10; });
  refuse([](OccupancyGridOptions& o) { o.clamp_max = o.clamp_min; });
  refuse([](OccupancyGridOptions& o) { o.hit_delta = 0; });
  refuse([](OccupancyGridOptions& o) { o.miss_delta = 5; });
}

TEST(OccupancyGridTest, HitsAndMissesAreClamped) {
  OccupancyGridOptions o;
  OccupancyGrid g(geometry(), o);
  EXPECT_EQ(g.logOdds(7), 0);
  EXPECT_EQ(g.state(7), CellState::kUnknown);
  g.applyHit(7);
  EXPECT_EQ(g.logOdds(7), o.hit_delta);
  for (int i = 0; i < 20; ++i) g.applyHit(7);
  EXPECT_EQ(g.logOdds(7), o.clamp_max);
  for (int i = 0; i < 40; ++i) g.applyMiss(7);
  EXPECT_EQ(g.logOdds(7), o.clamp_min);
  g.applyMiss(8);
  EXPECT_EQ(g.logOdds(8), o.miss_delta);
  g.setLogOdds(9, 30000);
  EXPECT_EQ(g.logOdds(9), o.clamp_max);
  g.setLogOdds(9, -30000);
  EXPECT_EQ(g.logOdds(9), o.clamp_min);
}

TEST(OccupancyGridTest, TriStateFollowsThresholds) {
  OccupancyGridOptions o;
  o.occupied_threshold = 120;
  o.free_threshold = -80;
  OccupancyGrid g(geometry(), o);
  auto stateAt = [&](int l) {
    g.setLogOdds(0, static_cast<std::int16_t>(l));
    return g.state(0);
  };
  EXPECT_EQ(stateAt(120), CellState::kOccupied);
  EXPECT_EQ(stateAt(119), CellState::kUnknown);
  EXPECT_EQ(stateAt(-80), CellState::kFree);
  EXPECT_EQ(stateAt(-79), CellState::kUnknown);
  EXPECT_EQ(stateAt(0), CellState::kUnknown);
  g.setLogOdds(0, 0);
  EXPECT_DOUBLE_EQ(g.probability(0), 0.5);
  g.setLogOdds(0, 100);
  EXPECT_NEAR(g.probability(0), 1.0 / (1.0 + std::exp(-1.0)), 1e-12);
  TriStateGrid t;
  g.setLogOdds(1, 200);
  g.setLogOdds(2, -200);
  g.toTriState(&t);
  ASSERT_EQ(t.cells.size(), 200u);
  EXPECT_TRUE(t.geometry.sameAs(g.geometry()));
  EXPECT_EQ(t.cells[0], static_cast<std::uint8_t>(CellState::kUnknown));
  EXPECT_EQ(t.cells[1], static_cast<std::uint8_t>(CellState::kOccupied));
  EXPECT_EQ(t.cells[2], static_cast<std::uint8_t>(CellState::kFree));
}

TEST(OccupancyGridTest, ProbabilityRoundTripKeepsEveryTriState) {
  for (int variant = 0; variant < 3; ++variant) {
    OccupancyGridOptions o;
    if (variant == 1) {
      o.occupied_threshold = 101;
      o.free_threshold = -37;
    } else if (variant == 2) {
      o.occupied_threshold = 250;
      o.free_threshold = -250;
      o.clamp_min = -300;
      o.clamp_max = 450;
    }
    const int n = o.clamp_max - o.clamp_min + 1;
    OccupancyGrid g(geometry(n, 1), o);
    for (int i = 0; i < n; ++i) g.setLogOdds(i, static_cast<std::int16_t>(o.clamp_min + i));
    ProbabilityGrid p;
    g.toProbability(&p);
    OccupancyGrid back(geometry(n, 1), o);
    ASSERT_TRUE(back.fromProbability(p).isOk());
    for (int i = 0; i < n; ++i) {
      const int l = o.clamp_min + i;
      ASSERT_EQ(back.state(i), g.state(i)) << "log-odds " << l << " variant " << variant;
      if (l == 0) {
        EXPECT_EQ(p.cells[i], -1);
        EXPECT_EQ(back.logOdds(i), 0);
      } else {
        EXPECT_GE(p.cells[i], 0);
        EXPECT_LE(p.cells[i], 100);
        // Probabilities stay within a few percent of the true one.
        EXPECT_NEAR(p.cells[i], 100.0 * g.probability(i), 8.0) << l;
      }
    }
  }
}

TEST(OccupancyGridTest, TriStateToProbabilityGridAndBack) {
  const GridGeometry g = *GridGeometry::create({0, 0, 0}, 0.1, 3, 1);
  TriStateGrid t{
      g,
      {static_cast<std::uint8_t>(CellState::kFree), static_cast<std::uint8_t>(CellState::kOccupied),
       static_cast<std::uint8_t>(CellState::kUnknown)}};
  const ProbabilityGrid p = toProbabilityGrid(t);
  EXPECT_TRUE(p.geometry.sameAs(g));
  ASSERT_EQ(p.cells.size(), 3u);
  EXPECT_EQ(p.cells[0], 0);
  EXPECT_EQ(p.cells[1], 100);
  EXPECT_EQ(p.cells[2], -1);
  // Loaded into a grid, it gives the same tri-state back.
  OccupancyGrid grid(g, OccupancyGridOptions{});
  ASSERT_TRUE(grid.fromProbability(p).isOk());
  TriStateGrid back;
  grid.toTriState(&back);
  EXPECT_EQ(back.cells, t.cells);
}

TEST(OccupancyGridTest, FromProbabilityRefusesBadInputAndKeepsTheMap) {
  OccupancyGrid g(geometry(), OccupancyGridOptions{});
  g.setLogOdds(3, 77);
  ProbabilityGrid other;
  other.geometry = geometry(21, 10);
  other.cells.assign(210, 50);
  Status s = g.fromProbability(other);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("21x10"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("20x10"), std::string::npos) << s.message();
  ProbabilityGrid bad;
  bad.geometry = geometry();
  bad.cells.assign(200, 0);
  bad.cells[150] = 101;
  s = g.fromProbability(bad);
  EXPECT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("150"), std::string::npos) << s.message();
  bad.cells.resize(199);
  EXPECT_FALSE(g.fromProbability(bad).isOk());
  EXPECT_EQ(g.logOdds(3), 77);
  EXPECT_EQ(g.logOdds(0), 0);
  ProbabilityGrid good;
  good.geometry = geometry();
  good.cells.assign(200, -1);
  good.cells[0] = 0;
  good.cells[1] = 100;
  good.cells[2] = 50;
  ASSERT_TRUE(g.fromProbability(good).isOk());
  EXPECT_EQ(g.logOdds(0), g.options().clamp_min);
  EXPECT_EQ(g.logOdds(1), g.options().clamp_max);
  EXPECT_EQ(g.logOdds(2), 0);
  EXPECT_EQ(g.logOdds(3), 0);
}

TEST(OccupancyGridTest, FromTriStateSetsExtremesAndRefusesBadValues) {
  OccupancyGrid g(geometry(), OccupancyGridOptions{});
  TriStateGrid t;
  t.geometry = geometry();
  t.cells.assign(200, 2);
  t.cells[0] = 0;
  t.cells[1] = 1;
  ASSERT_TRUE(g.fromTriState(t).isOk());
  EXPECT_EQ(g.logOdds(0), g.options().clamp_min);
  EXPECT_EQ(g.logOdds(1), g.options().clamp_max);
  EXPECT_EQ(g.logOdds(2), 0);
  t.cells[5] = 7;
  EXPECT_FALSE(g.fromTriState(t).isOk());
  EXPECT_EQ(g.logOdds(1), g.options().clamp_max);
  t.geometry = geometry(20, 10, 0.1);
  EXPECT_FALSE(g.fromTriState(t).isOk());
}

}  // namespace
}  // namespace deltamap::core
