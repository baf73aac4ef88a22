#include "core/merge/delta_merge.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "tests/core/merge/merge_test_maps.h"

namespace deltamap::core {
namespace {

using testing::getCell;
using testing::kFree;
using testing::kOcc;
using testing::kUnk;
using testing::makeGrid;
using testing::setCell;

constexpr double kRes = 0.05;
constexpr double kPi = 3.14159265358979323846;

GridGeometry mapGeometry() { return GridGeometry::create({-1.0, 2.0, 0.0}, kRes, 80, 60).value(); }

// A 10 x 8 Δ-map: free with an occupied column at x = 3 and an unknown corner.
TriStateGrid makeDelta(const Pose2& origin) {
  TriStateGrid d = makeGrid(origin, kRes, 10, 8, kFree);
  for (int y = 0; y < 8; ++y) setCell(&d, 3, y, kOcc);
  for (int y = 5; y < 8; ++y) {
    for (int x = 7; x < 10; ++x) setCell(&d, x, y, kUnk);
  }
  return d;
}

// With per-cell recency the merged cells take that value (times the scale) instead of 1: a
// cell the episode saw only early is not made as fresh as one it saw last.
TEST(DeltaMergeTest, RecencyGivesEachMergedCellItsOwnTimeMapValue) {
  const GridGeometry g = mapGeometry();
  OccupancyGrid map(g, OccupancyGridOptions{});
  TimeMap time_map(g, TimeMapOptions{});
  time_map.step(200.0);
  const TriStateGrid delta = makeDelta({0.0, 0.0, 0.0});
  const Pose2 T_map_delta{-1.0 + 20 * kRes, 2.0 + 10 * kRes, 0.0};
  std::vector<float> recency(delta.cells.size());
  for (std::size_t k = 0; k < recency.size(); ++k) {
    recency[k] = static_cast<float>(0.5 + 0.05 * static_cast<double>(k % 10));  // by column
  }
  ASSERT_TRUE(mergeDeltaMap(delta, T_map_delta, &map, &time_map, &recency, 0.9).isOk());
  for (int y = 10; y < 18; ++y) {
    for (int x = 20; x < 30; ++x) {
      if (getCell(delta, x - 20, y - 10) == kUnk) continue;
      EXPECT_NEAR(time_map.value(g.linear({x, y})), 0.9 * (0.5 + 0.05 * (x - 20)), 1e-6)
          << x << "," << y;
    }
  }
  // A recency buffer of the wrong size, or a scale outside [0, 1], is refused untouched.
  OccupancyGrid before = map;
  std::vector<float> short_buffer(recency.size() - 1, 1.0f);
  EXPECT_FALSE(mergeDeltaMap(delta, T_map_delta, &map, &time_map, &short_buffer).isOk());
  EXPECT_FALSE(mergeDeltaMap(delta, T_map_delta, &map, &time_map, &recency, 1.5).isOk());
  EXPECT_FALSE(mergeDeltaMap(delta, T_map_delta, &map, &time_map, &recency, std::nan("")).isOk());
  EXPECT_EQ(map.data(), before.data());
}

TEST(DeltaMergeTest, KnownCellsReplaceTheMapAndRefreshTheTimeMap) {
  const GridGeometry g = mapGeometry();
  OccupancyGrid map(g, OccupancyGridOptions{});
  TimeMap time_map(g, TimeMapOptions{});
  time_map.step(200.0);
  const double decayed = time_map.value(0);
  ASSERT_LT(decayed, 0.9);
  // The Δ-map's own frame has its origin at the map cell (20, 10) corner.
  const TriStateGrid delta = makeDelta({0.0, 0.0, 0.0});
  const Pose2 T_map_delta{-1.0 + 20 * kRes, 2.0 + 10 * kRes, 0.0};
  const Result<CellWindow> w = mergeDeltaMap(delta, T_map_delta, &map, &time_map);
  ASSERT_TRUE(w.isOk()) << w.status().toString();
  EXPECT_EQ(w->x0, 20);
  EXPECT_EQ(w->y0, 10);
  EXPECT_EQ(w->x1, 30);
  EXPECT_EQ(w->y1, 18);
  for (int y = 0; y < g.height(); ++y) {
    for (int x = 0; x < g.width(); ++x) {
      const std::int64_t i = g.linear({x, y});
      const std::uint8_t d = getCell(delta, x - 20, y - 10);
      if (d == kUnk) {
        EXPECT_EQ(map.state(i), CellState::kUnknown) << x << "," << y;
        EXPECT_NEAR(time_map.value(i), decayed, 1e-12);
      } else {
        EXPECT_EQ(static_cast<std::uint8_t>(map.state(i)), d) << x << "," << y;
        EXPECT_NEAR(time_map.value(i), 1.0, 1e-12);
      }
    }
  }
  EXPECT_EQ(map.logOdds(g.linear({23, 12})), OccupancyGridOptions{}.clamp_max);
  EXPECT_EQ(map.logOdds(g.linear({22, 12})), OccupancyGridOptions{}.clamp_min);
}

TEST(DeltaMergeTest, AppliesRotationAndTheDeltaOrigin) {
  const GridGeometry g = mapGeometry();
  TriStateGrid map = makeGrid(g.origin(), kRes, g.width(), g.height(), kUnk);
  // Δ-map origin at (0.3, 0.2) in its frame; its frame is rotated 90° in the map's.
  const TriStateGrid delta = makeDelta({0.3, 0.2, 0.0});
  const Pose2 T_map_delta{0.5, 3.0, kPi / 2.0};
  const Result<CellWindow> w = mergeDeltaMap(delta, T_map_delta, &map);
  ASSERT_TRUE(w.isOk());
  EXPECT_FALSE(w->empty());
  int checked = 0;
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 10; ++x) {
      double dx, dy, mx, my;
      delta.geometry.cellCenter({x, y}, &dx, &dy);
      T_map_delta.transformPoint(dx, dy, &mx, &my);
      const CellIndex c = g.worldToCell(mx, my);
      ASSERT_TRUE(g.contains(c));
      EXPECT_EQ(getCell(map, c.cx, c.cy), getCell(delta, x, y)) << x << "," << y;
      EXPECT_GE(c.cx, w->x0);
      EXPECT_LT(c.cx, w->x1);
      EXPECT_GE(c.cy, w->y0);
      EXPECT_LT(c.cy, w->y1);
      ++checked;
    }
  }
  EXPECT_EQ(checked, 80);
}

TEST(DeltaMergeTest, NothingOutsideTheMap) {
  const GridGeometry g = mapGeometry();
  TriStateGrid map = makeGrid(g.origin(), kRes, g.width(), g.height(), kUnk);
  const Result<CellWindow> w = mergeDeltaMap(makeDelta({}), Pose2{100.0, 100.0, 0.0}, &map);
  ASSERT_TRUE(w.isOk());
  EXPECT_TRUE(w->empty());
  for (std::uint8_t v : map.cells) EXPECT_EQ(v, kUnk);
}

TEST(DeltaMergeTest, RefusesBadInput) {
  const GridGeometry g = mapGeometry();
  OccupancyGrid map(g, OccupancyGridOptions{});
  TimeMap other_time(GridGeometry::create({}, kRes, 10, 10).value(), TimeMapOptions{});
  const TriStateGrid coarse = makeGrid({}, 0.1, 10, 8, kFree);
  const Result<CellWindow> r1 = mergeDeltaMap(coarse, Pose2{}, &map, nullptr);
  ASSERT_FALSE(r1.isOk());
  EXPECT_NE(r1.status().message().find("resolution"), std::string::npos);
  EXPECT_FALSE(mergeDeltaMap(makeDelta({}), Pose2{}, &map, &other_time).isOk());
  EXPECT_FALSE(mergeDeltaMap(makeDelta({}), Pose2{NAN, 0.0, 0.0}, &map, nullptr).isOk());
  TriStateGrid broken = makeDelta({});
  broken.cells.pop_back();
  EXPECT_FALSE(mergeDeltaMap(broken, Pose2{}, &map, nullptr).isOk());
  EXPECT_FALSE(
      mergeDeltaMap(makeDelta({}), Pose2{}, static_cast<OccupancyGrid*>(nullptr), nullptr).isOk());
}

}  // namespace
}  // namespace deltamap::core
