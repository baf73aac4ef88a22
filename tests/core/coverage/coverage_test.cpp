// core/coverage: Zhang–Suen thinning (identical to OpenCV's), the wavefront planner, coverage
// goals from the time-map skeleton, and the path follower with reactive avoidance.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <queue>
#include <random>
#include <vector>

#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc.hpp>

#include "core/coverage/coverage_goals.h"
#include "core/coverage/coverage_motion.h"
#include "core/coverage/path_follower.h"
#include "core/coverage/thinning.h"
#include "core/coverage/wavefront_planner.h"
#include "core/grid/ray_tracer.h"
#include "core/grid/scan_insertion.h"
#include "core/grid/time_map.h"
#include "tests/support/allocation_counter.h"

namespace deltamap::core {
namespace {

constexpr double kRes = 0.05;
constexpr double kPi = 3.14159265358979323846;
const auto kFree = static_cast<std::uint8_t>(CellState::kFree);
const auto kOcc = static_cast<std::uint8_t>(CellState::kOccupied);

// A free grid of w x h cells with a one-cell wall around it.
TriStateGrid makeRoom(int w, int h) {
  TriStateGrid g;
  g.geometry = GridGeometry::create({}, kRes, w, h).value();
  g.cells.assign(static_cast<std::size_t>(w) * h, kFree);
  for (int x = 0; x < w; ++x) {
    g.cells[static_cast<std::size_t>(x)] = kOcc;
    g.cells[static_cast<std::size_t>((h - 1) * w + x)] = kOcc;
  }
  for (int y = 0; y < h; ++y) {
    g.cells[static_cast<std::size_t>(y * w)] = kOcc;
    g.cells[static_cast<std::size_t>(y * w + w - 1)] = kOcc;
  }
  return g;
}

// Fills the world rectangle [x0, x1) x [y0, y1) (metres) with a state.
void fillRect(TriStateGrid* g, double x0, double y0, double x1, double y1, std::uint8_t state) {
  for (int cy = 0; cy < g->geometry.height(); ++cy) {
    for (int cx = 0; cx < g->geometry.width(); ++cx) {
      double x, y;
      g->geometry.cellCenter({cx, cy}, &x, &y);
      if (x >= x0 && x < x1 && y >= y0 && y < y1) {
        g->cells[static_cast<std::size_t>(g->geometry.linear({cx, cy}))] = state;
      }
    }
  }
}

// The paper's Fig. 4 warehouse at 0.05 m: 35 x 35 m, four 10 x 10 m blocks, 5 m corridors.
TriStateGrid makeWarehouse() {
  TriStateGrid g = makeRoom(700, 700);
  for (double bx : {5.0, 20.0}) {
    for (double by : {5.0, 20.0}) fillRect(&g, bx, by, bx + 10.0, by + 10.0, kOcc);
  }
  return g;
}

// ---------------------------------------------------------------------------------------------
// Zhang–Suen thinning

cv::Mat randomBlobs(int rows, int cols, std::mt19937* rng) {
  cv::Mat m(rows, cols, CV_8UC1, cv::Scalar(0));
  std::uniform_int_distribution<int> ux(0, cols - 1), uy(0, rows - 1), us(2, 25);
  for (int k = 0; k < 12; ++k) {
    const cv::Point p(ux(*rng), uy(*rng));
    if (k % 3 == 0) {
      cv::circle(m, p, us(*rng), cv::Scalar(255), cv::FILLED);
    } else {
      cv::rectangle(m, p, p + cv::Point(us(*rng) * 2, us(*rng)), cv::Scalar(255), cv::FILLED);
    }
  }
  // Salt and pepper, holes and spurs included.
  for (int k = 0; k < rows * cols / 40; ++k) m.at<std::uint8_t>(uy(*rng), ux(*rng)) ^= 255;
  return m;
}

TEST(ZhangSuenThinningTest, MatchesOpenCvOnRandomShapes) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 40; ++trial) {
    const int rows = 20 + trial * 3, cols = 30 + (trial * 7) % 90;
    const cv::Mat src = randomBlobs(rows, cols, &rng);
    cv::Mat expected;
    cv::ximgproc::thinning(src, expected, cv::ximgproc::THINNING_ZHANGSUEN);
    ZhangSuenThinning thinning(rows, cols);
    cv::Mat ours;
    thinning.thin(src, &ours);
    ASSERT_EQ(cv::countNonZero(ours != expected), 0) << "trial " << trial;
  }
}

TEST(ZhangSuenThinningTest, MatchesOpenCvOnWarehouseFreeSpace) {
  const TriStateGrid w = makeWarehouse();
  // Half resolution keeps OpenCV's reference under a second.
  cv::Mat full(700, 700, CV_8UC1);
  for (int i = 0; i < 700 * 700; ++i) full.data[i] = w.cells[static_cast<std::size_t>(i)] ? 0 : 255;
  cv::Mat src;
  cv::resize(full, src, cv::Size(350, 350), 0, 0, cv::INTER_NEAREST);
  cv::Mat expected, ours;
  cv::ximgproc::thinning(src, expected, cv::ximgproc::THINNING_ZHANGSUEN);
  ZhangSuenThinning thinning(350, 350);
  const int passes = thinning.thin(src, &ours);
  EXPECT_GT(passes, 10);
  EXPECT_GT(cv::countNonZero(ours), 100);
  EXPECT_EQ(cv::countNonZero(ours != expected), 0);
}

TEST(ZhangSuenThinningTest, SkeletonOfABarIsItsCentreLine) {
  cv::Mat bar(40, 80, CV_8UC1, cv::Scalar(0));
  bar(cv::Rect(5, 15, 70, 11)).setTo(255);  // rows 15..25: centre row 20
  ZhangSuenThinning thinning(40, 80);
  cv::Mat skeleton;
  thinning.thin(bar, &skeleton);
  int count = 0;
  for (int y = 0; y < 40; ++y) {
    for (int x = 0; x < 80; ++x) {
      if (!skeleton.at<std::uint8_t>(y, x)) continue;
      ++count;
      if (x > 12 && x < 68) {
        EXPECT_NEAR(y, 20, 1) << "x " << x;
      }
    }
  }
  EXPECT_GT(count, 50);
}

TEST(ZhangSuenThinningTest, ThinningAgainAllocatesNothing) {
  std::mt19937 rng(3);
  const cv::Mat src = randomBlobs(120, 160, &rng);
  ZhangSuenThinning thinning(120, 160);
  cv::Mat out(120, 160, CV_8UC1);
  thinning.thin(src, &out);
  testing_support::AllocationScope scope;
  thinning.thin(src, &out);
  EXPECT_EQ(scope.count(), 0);
}

// ---------------------------------------------------------------------------------------------
// Wavefront planner

WavefrontPlannerOptions openOptions() {
  WavefrontPlannerOptions o;
  o.robot_radius_m = 0.05;
  o.safety_margin_m = 0.0;
  o.comfort_clearance_m = 0.05;
  o.clearance_penalty = 0.0;
  return o;
}

// Reference Dijkstra with std::priority_queue over the same graph as the planner.
std::vector<double> referenceField(const WavefrontPlanner& p, CellIndex source) {
  const GridGeometry& g = p.geometry();
  const int w = g.width();
  std::vector<double> dist(static_cast<std::size_t>(g.cellCount()),
                           std::numeric_limits<double>::infinity());
  using Item = std::pair<double, std::int64_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  const std::int64_t s = g.linear(source);
  dist[static_cast<std::size_t>(s)] = 0.0;
  queue.push({0.0, s});
  const std::uint8_t* t = p.traversableMask();
  while (!queue.empty()) {
    auto [d, i] = queue.top();
    queue.pop();
    if (d > dist[static_cast<std::size_t>(i)]) continue;
    const int x = static_cast<int>(i % w), y = static_cast<int>(i / w);
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        if (dx == 0 && dy == 0) continue;
        const CellIndex n{x + dx, y + dy};
        if (!p.traversable(n)) continue;
        if (dx != 0 && dy != 0 && (!t[i + dx] || !t[i + dy * w])) continue;
        const double step = (dx != 0 && dy != 0 ? std::sqrt(2.0) : 1.0) * g.resolution();
        const std::int64_t j = g.linear(n);
        if (d + step < dist[static_cast<std::size_t>(j)]) {
          dist[static_cast<std::size_t>(j)] = d + step;
          queue.push({d + step, j});
        }
      }
    }
  }
  return dist;
}

TEST(WavefrontPlannerTest, FieldMatchesReferenceDijkstra) {
  std::mt19937 rng(11);
  TriStateGrid map = makeRoom(90, 70);
  std::uniform_real_distribution<double> ux(0.2, 4.3), uy(0.2, 3.3);
  for (int k = 0; k < 25; ++k) {
    const double x = ux(rng), y = uy(rng);
    fillRect(&map, x, y, x + 0.3, y + 0.2, kOcc);
  }
  WavefrontPlanner planner(map.geometry, openOptions());
  ASSERT_TRUE(planner.setMap(map).isOk());
  ASSERT_TRUE(planner.computeField(0.52, 0.52));
  CellIndex source;
  ASSERT_TRUE(planner.snap(0.52, 0.52, &source));
  const std::vector<double> ref = referenceField(planner, source);
  int reached = 0;
  for (int y = 0; y < 70; ++y) {
    for (int x = 0; x < 90; ++x) {
      const double r = ref[static_cast<std::size_t>(map.geometry.linear({x, y}))];
      const float f = planner.fieldAt({x, y});
      if (std::isinf(r)) {
        EXPECT_TRUE(std::isinf(f)) << x << "," << y;
      } else {
        ++reached;
        // Integer step costs (1/1024 cell): a diagonal step is 0.011 % short at worst.
        EXPECT_NEAR(f, r, 1.2e-4 * r + 1e-6) << x << "," << y;
      }
    }
  }
  EXPECT_GT(reached, 3000);
  EXPECT_EQ(planner.settledCells(), reached);
}

TEST(WavefrontPlannerTest, OpenFloorCostIsOctileDistance) {
  const TriStateGrid map = makeRoom(60, 60);
  WavefrontPlanner planner(map.geometry, openOptions());
  ASSERT_TRUE(planner.setMap(map).isOk());
  double sx, sy;
  map.geometry.cellCenter({30, 30}, &sx, &sy);
  ASSERT_TRUE(planner.computeField(sx, sy));
  for (const CellIndex c : {CellIndex{40, 33}, CellIndex{5, 50}, CellIndex{31, 2}}) {
    const int dx = std::abs(c.cx - 30), dy = std::abs(c.cy - 30);
    const double octile = (std::max(dx, dy) - std::min(dx, dy) + std::sqrt(2.0) * std::min(dx, dy));
    EXPECT_NEAR(planner.fieldAt(c), octile * kRes, 1.2e-4 * octile * kRes);
  }
}

TEST(WavefrontPlannerTest, FieldIsSymmetric) {
  const TriStateGrid map = makeWarehouse();
  WavefrontPlanner planner(map.geometry, WavefrontPlannerOptions{});
  ASSERT_TRUE(planner.setMap(map).isOk());
  const double a[2] = {2.5, 2.5}, b[2] = {17.5, 32.0};
  ASSERT_TRUE(planner.computeField(a[0], a[1]));
  const double ab = planner.costTo(b[0], b[1]);
  ASSERT_TRUE(planner.computeField(b[0], b[1]));
  const double ba = planner.costTo(a[0], a[1]);
  EXPECT_TRUE(std::isfinite(ab));
  EXPECT_NEAR(ab, ba, 1e-3);
  // Around a block: longer than the straight line, shorter than a detour round the map.
  EXPECT_GT(ab, std::hypot(15.0, 29.5));
  EXPECT_LT(ab, 1.6 * (15.0 + 29.5));
}

TEST(WavefrontPlannerTest, UnreachableGoalHasNoCostAndNoPath) {
  TriStateGrid map = makeRoom(100, 100);
  // A closed box around (3.5, 3.5).
  fillRect(&map, 2.5, 2.5, 4.5, 2.6, kOcc);
  fillRect(&map, 2.5, 4.4, 4.5, 4.5, kOcc);
  fillRect(&map, 2.5, 2.5, 2.6, 4.5, kOcc);
  fillRect(&map, 4.4, 2.5, 4.5, 4.5, kOcc);
  WavefrontPlanner planner(map.geometry, WavefrontPlannerOptions{});
  ASSERT_TRUE(planner.setMap(map).isOk());
  ASSERT_TRUE(planner.computeField(1.0, 1.0));
  EXPECT_TRUE(std::isinf(planner.costTo(3.5, 3.5)));
  Path path;
  EXPECT_FALSE(planner.extractPath(3.5, 3.5, true, &path));
  EXPECT_TRUE(path.points.empty());
  // A source inside a wall beyond the snap distance: no field at all.
  fillRect(&map, 0.0, 0.0, 2.0, 5.0, kOcc);
  ASSERT_TRUE(planner.setMap(map).isOk());
  EXPECT_FALSE(planner.computeField(1.0, 1.0));
  EXPECT_TRUE(std::isinf(planner.costTo(3.5, 1.0)));
  EXPECT_FALSE(planner.extractPath(3.5, 1.0, false, &path));
  // Out of the map and non-finite queries.
  EXPECT_TRUE(std::isinf(planner.costTo(-100.0, 3.0)));
  EXPECT_TRUE(std::isinf(planner.costTo(std::nan(""), 3.0)));
}

TEST(WavefrontPlannerTest, InflationClosesGapsNarrowerThanTheRobot) {
  // A wall across the room with one gap; the robot (0.25 + 0.10 m) needs 0.70 m.
  for (const double gap : {0.6, 0.9}) {
    TriStateGrid map = makeRoom(120, 120);
    fillRect(&map, 0.0, 3.0, 3.0 - gap / 2.0, 3.2, kOcc);
    fillRect(&map, 3.0 + gap / 2.0, 3.0, 6.0, 3.2, kOcc);
    WavefrontPlanner planner(map.geometry, WavefrontPlannerOptions{});
    ASSERT_TRUE(planner.setMap(map).isOk());
    ASSERT_TRUE(planner.computeField(3.0, 1.0));
    const double cost = planner.costTo(3.0, 5.0);
    if (gap < 0.7) {
      EXPECT_TRUE(std::isinf(cost)) << gap;
    } else {
      EXPECT_TRUE(std::isfinite(cost)) << gap;
    }
  }
}

TEST(WavefrontPlannerTest, PathIsTraversableShortAndEndsAtTheSource) {
  const TriStateGrid map = makeWarehouse();
  WavefrontPlanner planner(map.geometry, WavefrontPlannerOptions{});
  ASSERT_TRUE(planner.setMap(map).isOk());
  ASSERT_TRUE(planner.computeField(17.5, 17.5));  // field from the goal
  Path path;
  planner.reservePath(&path);
  ASSERT_TRUE(planner.extractPath(2.5, 33.0, false, &path));
  ASSERT_GE(path.points.size(), 2u);
  EXPECT_NEAR(path.points.front().x_m, 2.5, 0.05);
  EXPECT_NEAR(path.points.front().y_m, 33.0, 0.05);
  EXPECT_NEAR(path.points.back().x_m, 17.5, 0.05);
  EXPECT_NEAR(path.points.back().y_m, 17.5, 0.05);
  // Every segment keeps the robot clear of the blocks.
  for (std::size_t i = 1; i < path.points.size(); ++i) {
    const PathPoint& a = path.points[i - 1];
    const PathPoint& b = path.points[i];
    traverseRay(map.geometry, a.x_m, a.y_m, b.x_m, b.y_m, [&](int cx, int cy) {
      EXPECT_TRUE(planner.traversable({cx, cy})) << cx << "," << cy;
    });
  }
  // Shortened: no longer than the cost (factors >= 1), no shorter than the straight line.
  EXPECT_LE(path.length_m(), path.cost_m + 1e-6);
  EXPECT_GE(path.length_m(), std::hypot(15.0, 15.5) - 0.1);
  EXPECT_LT(path.points.size(), 20u);
  // The same path reversed when the field comes from the robot.
  ASSERT_TRUE(planner.computeField(2.5, 33.0));
  Path forward;
  ASSERT_TRUE(planner.extractPath(17.5, 17.5, true, &forward));
  EXPECT_NEAR(forward.points.front().x_m, 2.5, 0.05);
  EXPECT_NEAR(forward.points.back().x_m, 17.5, 0.05);
  EXPECT_NEAR(forward.cost_m, path.cost_m, 1e-2);
}

TEST(WavefrontPlannerTest, ClearancePenaltyKeepsPathsMidCorridor) {
  const TriStateGrid map = makeWarehouse();
  WavefrontPlanner planner(map.geometry, WavefrontPlannerOptions{});
  ASSERT_TRUE(planner.setMap(map).isOk());
  // Along the corridor x in [15, 20] between two blocks.
  ASSERT_TRUE(planner.computeField(17.5, 6.0));
  Path path;
  ASSERT_TRUE(planner.extractPath(15.6, 14.0, false, &path));
  for (const PathPoint& p : path.points) {
    if (p.y_m > 7.0 && p.y_m < 13.5) {
      EXPECT_GT(p.x_m, 15.0 + 0.75) << p.y_m;
      EXPECT_LT(p.x_m, 20.0 - 0.75) << p.y_m;
    }
  }
}

TEST(WavefrontPlannerTest, TemporaryObstaclesForceADetourUntilCleared) {
  const TriStateGrid map = makeWarehouse();
  WavefrontPlanner planner(map.geometry, WavefrontPlannerOptions{});
  ASSERT_TRUE(planner.setMap(map).isOk());
  ASSERT_TRUE(planner.computeField(17.5, 2.0));
  const double direct = planner.costTo(17.5, 18.0);
  // A line of laser points across the corridor between the lower blocks.
  std::vector<double> xy;
  for (double x = 15.0; x <= 20.0; x += 0.1) {
    xy.push_back(x);
    xy.push_back(10.0);
  }
  EXPECT_GT(planner.addTemporaryObstacles(xy.data(), static_cast<int>(xy.size() / 2)), 100);
  ASSERT_TRUE(planner.computeField(17.5, 2.0));
  const double detour = planner.costTo(17.5, 18.0);
  EXPECT_TRUE(std::isfinite(detour));
  EXPECT_GT(detour, direct + 10.0);
  planner.clearTemporaryObstacles();
  ASSERT_TRUE(planner.computeField(17.5, 2.0));
  EXPECT_NEAR(planner.costTo(17.5, 18.0), direct, 1e-6);
}

TEST(WavefrontPlannerTest, FieldAndPathAllocateNothing) {
  const TriStateGrid map = makeWarehouse();
  WavefrontPlanner planner(map.geometry, WavefrontPlannerOptions{});
  ASSERT_TRUE(planner.setMap(map).isOk());
  Path path;
  planner.reservePath(&path);
  double cost = 0.0;
  bool ok = false;
  std::int64_t allocations = 0;
  {
    testing_support::AllocationScope scope;
    ok = planner.computeField(2.5, 2.5) && planner.extractPath(32.5, 32.5, true, &path);
    cost = planner.costTo(32.5, 17.5);
    allocations = scope.count();
  }
  EXPECT_TRUE(ok);
  EXPECT_TRUE(std::isfinite(cost));
  EXPECT_EQ(allocations, 0);
}

// ---------------------------------------------------------------------------------------------
// Coverage goals

struct GoalsWorld {
  TriStateGrid map = makeWarehouse();
  TimeMap time_map{map.geometry, TimeMapOptions{}};
  WavefrontPlanner planner{map.geometry, WavefrontPlannerOptions{}};
  std::vector<std::uint8_t> free_cells;
  GoalsWorld() {
    EXPECT_TRUE(planner.setMap(map).isOk());
    free_cells.resize(map.cells.size());
    for (std::size_t i = 0; i < map.cells.size(); ++i) free_cells[i] = map.cells[i] == kFree;
  }
  // Sets the time-map value of a world rectangle.
  void setValue(double x0, double y0, double x1, double y1, double value) {
    for (int cy = 0; cy < map.geometry.height(); ++cy) {
      for (int cx = 0; cx < map.geometry.width(); ++cx) {
        double x, y;
        map.geometry.cellCenter({cx, cy}, &x, &y);
        if (x >= x0 && x < x1 && y >= y0 && y < y1) {
          time_map.setValue(map.geometry.linear({cx, cy}), value);
        }
      }
    }
  }
};

TEST(CoverageGoalsTest, GoalsLieOnTheSkeletonOfStaleAreasLeastReliableFirst) {
  GoalsWorld w;
  // Everything fresh but the top corridor (stale) and the left corridor (staler).
  w.setValue(0.0, 30.0, 35.0, 35.0, 0.2);
  w.setValue(0.0, 0.0, 5.0, 30.0, 0.1);
  CoverageGoalsOptions o;
  o.min_goal_separation_m = 5.0;
  CoverageGoals goals(w.map.geometry, o);
  std::vector<CoverageGoal> out;
  auto n = goals.compute(w.time_map, w.free_cells.data(), w.planner.traversableMask(), 3, nullptr,
                         0, &out);
  ASSERT_TRUE(n.isOk());
  ASSERT_EQ(*n, 3);
  // The staler left corridor first; all goals on the corridors' centre lines.
  EXPECT_LT(out[0].x_m, 5.0);
  EXPECT_NEAR(out[0].reliability, 0.1, 1e-3);
  for (const CoverageGoal& g : out) {
    const bool left = g.x_m < 5.0 && g.y_m < 30.0;
    const bool top = g.y_m >= 30.0;
    EXPECT_TRUE(left || top) << g.x_m << "," << g.y_m;
    if (left && g.y_m < 28.0) {
      EXPECT_NEAR(g.x_m, 2.5, 0.3);
    }
    if (top && g.x_m > 7.0) {
      EXPECT_NEAR(g.y_m, 32.5, 0.3);
    }
    EXPECT_TRUE(w.planner.traversable(g.cell));
    EXPECT_NE(goals.skeleton().at<std::uint8_t>(g.cell.cy, g.cell.cx), 0);
  }
  for (std::size_t i = 0; i < out.size(); ++i) {
    for (std::size_t j = i + 1; j < out.size(); ++j) {
      EXPECT_GE(std::hypot(out[i].x_m - out[j].x_m, out[i].y_m - out[j].y_m), 5.0);
    }
    if (i > 0) {
      EXPECT_LE(out[i - 1].reliability, out[i].reliability);
    }
  }
}

TEST(CoverageGoalsTest, FreshMapHasNoGoalsAndNoiseIsOpenedAway) {
  GoalsWorld w;
  CoverageGoals goals(w.map.geometry, CoverageGoalsOptions{});
  std::vector<CoverageGoal> out;
  auto n = goals.compute(w.time_map, w.free_cells.data(), w.planner.traversableMask(), 5, nullptr,
                         0, &out);
  ASSERT_TRUE(n.isOk());
  EXPECT_EQ(*n, 0);
  // Scattered single stale cells: removed by the opening.
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> u(20, 679);
  for (int k = 0; k < 300; ++k) w.time_map.setValue(w.map.geometry.linear({u(rng), u(rng)}), 0.0);
  n = goals.compute(w.time_map, w.free_cells.data(), w.planner.traversableMask(), 5, nullptr, 0,
                    &out);
  ASSERT_TRUE(n.isOk());
  EXPECT_EQ(*n, 0);
}

TEST(CoverageGoalsTest, ExclusionsAndSeparationAreRespected) {
  GoalsWorld w;
  w.time_map.step(2000.0);  // everything stale
  w.time_map.step(2000.0);
  CoverageGoalsOptions o;
  o.min_goal_separation_m = 8.0;
  CoverageGoals goals(w.map.geometry, o);
  std::vector<CoverageGoal> out;
  const double held[4] = {2.5, 2.5, 32.5, 32.5};
  auto n = goals.compute(w.time_map, w.free_cells.data(), w.planner.traversableMask(), 10, held, 2,
                         &out);
  ASSERT_TRUE(n.isOk());
  EXPECT_GE(*n, 6);
  for (const CoverageGoal& g : out) {
    EXPECT_GE(std::hypot(g.x_m - 2.5, g.y_m - 2.5), 8.0);
    EXPECT_GE(std::hypot(g.x_m - 32.5, g.y_m - 32.5), 8.0);
  }
  // Geometry mismatch is an error, not a crash.
  const GridGeometry other = GridGeometry::create({}, kRes, 10, 10).value();
  TimeMap small(other, TimeMapOptions{});
  EXPECT_FALSE(
      goals.compute(small, w.free_cells.data(), w.planner.traversableMask(), 3, nullptr, 0, &out)
          .isOk());
}

TEST(CoverageGoalsTest, ThresholdRisesToTheQuantileWhenLittleIsStale) {
  GoalsWorld w;
  // Nothing below 0.3: the left corridor at 0.5 (18 % of the free space), the top at 0.7.
  w.setValue(0.0, 0.0, 5.0, 30.0, 0.5);
  w.setValue(0.0, 30.0, 35.0, 35.0, 0.7);
  std::vector<CoverageGoal> out;
  CoverageGoalsOptions fixed;
  fixed.threshold_quantile = 0.0;  // the paper's rule alone
  CoverageGoals paper(w.map.geometry, fixed);
  ASSERT_TRUE(paper
                  .compute(w.time_map, w.free_cells.data(), w.planner.traversableMask(), 3, nullptr,
                           0, &out)
                  .isOk());
  EXPECT_TRUE(out.empty());
  CoverageGoals calibrated(w.map.geometry, CoverageGoalsOptions{});
  auto n = calibrated.compute(w.time_map, w.free_cells.data(), w.planner.traversableMask(), 3,
                              nullptr, 0, &out);
  ASSERT_TRUE(n.isOk());
  EXPECT_NEAR(calibrated.lastThreshold(), 0.7, 1e-6);  // the value at the 20 % quantile
  ASSERT_GE(*n, 2);
  for (const CoverageGoal& g : out) {
    EXPECT_LT(g.x_m, 5.0);  // only the stalest region (below 0.7) has goals
    EXPECT_NEAR(g.reliability, 0.5, 1e-3);
  }
}

TEST(CoverageGoalsTest, AGoalInAPocketNoRobotFitsIsMovedToItsMouth) {
  GoalsWorld w;
  // A vacated slot 0.6 m wide and deep in the face of the lower-left block (x = 5 m): too
  // narrow for the robot (0.7 m); only it is stale.
  fillRect(&w.map, 5.0, 9.2, 5.6, 9.8, kFree);
  ASSERT_TRUE(w.planner.setMap(w.map).isOk());
  for (std::size_t i = 0; i < w.map.cells.size(); ++i) w.free_cells[i] = w.map.cells[i] == kFree;
  w.setValue(5.0, 9.2, 5.6, 9.8, 0.0);
  CoverageGoals goals(w.map.geometry, CoverageGoalsOptions{});
  std::vector<CoverageGoal> out;
  auto n = goals.compute(w.time_map, w.free_cells.data(), w.planner.traversableMask(), 3, nullptr,
                         0, &out);
  ASSERT_TRUE(n.isOk());
  ASSERT_EQ(*n, 1);
  EXPECT_TRUE(w.planner.traversable(out[0].cell));
  EXPECT_LT(std::hypot(out[0].x_m - 5.3, out[0].y_m - 9.5), 2.0);
  EXPECT_LT(out[0].x_m, 5.0);  // in the corridor, at the slot's mouth
  // Without snapping there is no goal at all.
  CoverageGoalsOptions strict;
  strict.goal_snap_m = 0.0;
  CoverageGoals none(w.map.geometry, strict);
  ASSERT_TRUE(none.compute(w.time_map, w.free_cells.data(), w.planner.traversableMask(), 3, nullptr,
                           0, &out)
                  .isOk());
  EXPECT_TRUE(out.empty());
}

// ---------------------------------------------------------------------------------------------
// Path follower

// Brute-force reference for freeDistance: step along the arc and find the first contact.
double bruteFreeDistance(double v, double w, double px, double py, double r, double max_m) {
  const double step = 0.0005;
  double x = 0.0, y = 0.0, th = 0.0;
  const double d0 = std::hypot(px, py);
  for (double s = 0.0; s <= max_m; s += step) {
    const double d = std::hypot(px - x, py - y);
    if (d0 >= r && d < r) return s;
    if (d0 < r && d < d0 - 0.005) return s;
    const double k = w / v;
    x += step * std::cos(th + 0.5 * k * step);
    y += step * std::sin(th + 0.5 * k * step);
    th += k * step;
  }
  return max_m;
}

TEST(PathFollowerTest, FreeDistanceMatchesBruteForce) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> up(-3.0, 3.0), uw(-1.0, 1.0), uv(0.1, 0.6);
  int contacts = 0;
  for (int k = 0; k < 400; ++k) {
    const double v = uv(rng), w = k % 10 == 0 ? 0.0 : uw(rng);
    const double p[2] = {up(rng), up(rng)};
    if (std::hypot(p[0], p[1]) < 0.35) continue;  // starting inside: tested below
    const double expected = bruteFreeDistance(v, w, p[0], p[1], 0.33, 4.0);
    const double got = PathFollower::freeDistance(v, w, p, 1, 0.33, 0.27, 4.0);
    EXPECT_NEAR(got, expected, 0.002) << v << " " << w << " " << p[0] << " " << p[1];
    if (expected < 4.0) ++contacts;
  }
  EXPECT_GT(contacts, 20);
  // Straight at a point 2 m ahead: contact after 2 - 0.33.
  const double ahead[2] = {2.0, 0.0};
  EXPECT_NEAR(PathFollower::freeDistance(0.5, 0.0, ahead, 1, 0.33, 0.27, 5.0), 1.67, 1e-9);
  EXPECT_DOUBLE_EQ(PathFollower::freeDistance(0.0, 0.8, ahead, 1, 0.33, 0.27, 5.0), 5.0);
  // A point already inside the clearance blocks motion towards it, not away from it.
  // A point 0.30 m to the right: driving on or turning away keeps the distance, turning into it
  // closes in.
  const double beside[2] = {0.0, -0.30};
  EXPECT_GT(PathFollower::freeDistance(0.3, 0.0, beside, 1, 0.33, 0.27, 5.0), 1.0);
  EXPECT_GT(PathFollower::freeDistance(0.3, 1.0, beside, 1, 0.33, 0.27, 5.0), 1.0);
  EXPECT_LT(PathFollower::freeDistance(0.3, -2.0, beside, 1, 0.33, 0.27, 5.0), 0.1);
  const double behind[2] = {-0.2, 0.1};
  EXPECT_DOUBLE_EQ(PathFollower::freeDistance(0.3, 0.0, behind, 1, 0.33, 0.27, 5.0), 5.0);
}

// A robot driving the follower's commands in a tri-state world, with a simulated laser.
struct FollowerSim {
  TriStateGrid world;
  Pose2 pose;
  Pose2 T_robot_laser{0.16, 0.0, 0.0};
  double min_clearance_m = 1e9;
  double max_dv = 0.0, max_dw = 0.0, max_v = 0.0, max_w = 0.0;

  void scanAt(Scan* scan) const {
    scan->beam_count = 181;
    scan->angle_min_rad = -kPi / 2.0;
    scan->angle_increment_rad = kPi / 180.0;
    scan->range_min_m = 0.01;
    scan->range_max_m = 8.0;
    const Pose2 laser = pose.compose(T_robot_laser);
    for (int i = 0; i < scan->beam_count; ++i) {
      const RayCastResult r =
          castRay(world, laser.x_m, laser.y_m, laser.theta_rad + scan->angle(i), 8.0);
      scan->ranges_m[static_cast<std::size_t>(i)] = static_cast<float>(r.hit ? r.range_m : 8.0);
      scan->flags[static_cast<std::size_t>(i)] = r.hit ? kBeamOk : kBeamOverflow;
    }
  }
  // Distance from the robot centre to the nearest occupied cell's boundary.
  double clearance() const {
    double best = 1e9;
    const CellIndex c = world.geometry.worldToCell(pose.x_m, pose.y_m);
    for (int dy = -20; dy <= 20; ++dy) {
      for (int dx = -20; dx <= 20; ++dx) {
        const CellIndex n{c.cx + dx, c.cy + dy};
        if (!world.geometry.contains(n) ||
            world.cells[static_cast<std::size_t>(world.geometry.linear(n))] != kOcc) {
          continue;
        }
        double x, y;
        world.geometry.cellCenter(n, &x, &y);
        const double ex = std::max(0.0, std::abs(x - pose.x_m) - kRes / 2);
        const double ey = std::max(0.0, std::abs(y - pose.y_m) - kRes / 2);
        best = std::min(best, std::hypot(ex, ey));
      }
    }
    return best;
  }
  // Runs until the follower leaves kFollowing or max_s passes; returns the final state.
  FollowerState run(PathFollower* f, double max_s) {
    Scan scan;
    double v_prev = 0.0, w_prev = 0.0;
    FollowerState s = f->state();
    for (int k = 0; k < static_cast<int>(max_s / 0.1); ++k) {
      scanAt(&scan);
      double v = 0.0, w = 0.0;
      s = f->update(pose, scan, T_robot_laser, secondsToUs(0.1 * k), &v, &w);
      max_dv = std::max(max_dv, std::abs(v - v_prev));
      max_dw = std::max(max_dw, std::abs(w - w_prev));
      max_v = std::max(max_v, std::abs(v));
      max_w = std::max(max_w, std::abs(w));
      v_prev = v;
      w_prev = w;
      // Unicycle for 0.1 s in small steps.
      for (int j = 0; j < 10; ++j) {
        pose.x_m += 0.01 * v * std::cos(pose.theta_rad);
        pose.y_m += 0.01 * v * std::sin(pose.theta_rad);
        pose.theta_rad = normalizeAngle(pose.theta_rad + 0.01 * w);
      }
      min_clearance_m = std::min(min_clearance_m, clearance());
      if (s != FollowerState::kFollowing) break;
    }
    return s;
  }
};

Path straightPath(double x0, double y0, double x1, double y1) {
  Path p;
  p.points = {{x0, y0}, {0.5 * (x0 + x1), 0.5 * (y0 + y1)}, {x1, y1}};
  return p;
}

TEST(PathFollowerTest, FollowsAPlannedPathWithinItsLimits) {
  FollowerSim sim;
  sim.world = makeWarehouse();
  WavefrontPlanner planner(sim.world.geometry, WavefrontPlannerOptions{});
  ASSERT_TRUE(planner.setMap(sim.world).isOk());
  ASSERT_TRUE(planner.computeField(32.0, 32.0));
  Path path;
  ASSERT_TRUE(planner.extractPath(2.5, 2.5, false, &path));
  sim.pose = {2.5, 2.5, kPi / 2.0};
  PathFollowerOptions o;
  PathFollower follower(o);
  ASSERT_TRUE(follower.setPath(path, 0).isOk());
  EXPECT_EQ(sim.run(&follower, 400.0), FollowerState::kReached);
  EXPECT_LT(std::hypot(sim.pose.x_m - 32.0, sim.pose.y_m - 32.0), o.goal_tolerance_m + 0.05);
  EXPECT_LE(sim.max_v, o.max_v_mps + 1e-9);
  EXPECT_LE(sim.max_w, o.max_w_radps + 1e-9);
  EXPECT_LE(sim.max_dv, o.max_decel_mps2 * 0.1 + 1e-9);
  EXPECT_LE(sim.max_dw, o.max_angular_accel_radps2 * 0.1 + 1e-9);
  EXPECT_GT(sim.min_clearance_m, o.robot_radius_m);
}

TEST(PathFollowerTest, SqueezesPastAnObstacleBesideThePath) {
  // A box the map does not know, its edge 0.3 m from the path: closer than radius + margin.
  FollowerSim sim;
  sim.world = makeRoom(200, 120);
  fillRect(&sim.world, 4.7, 3.3, 5.3, 3.9, kOcc);
  sim.pose = {1.0, 3.0, 0.0};
  PathFollowerOptions o;
  PathFollower follower(o);
  ASSERT_TRUE(follower.setPath(straightPath(1.0, 3.0, 9.0, 3.0), 0).isOk());
  EXPECT_EQ(sim.run(&follower, 60.0), FollowerState::kReached);
  EXPECT_GT(sim.min_clearance_m, o.robot_radius_m + 0.02);
}

TEST(PathFollowerTest, ReplansAroundAnObstacleTheMapDoesNotKnow) {
  // The path runs straight through a 0.6 m box only the laser sees: the follower stops short of
  // it and gives up, the planner adds what blocked it and plans round.
  FollowerSim sim;
  sim.world = makeRoom(200, 120);
  const TriStateGrid map = sim.world;  // without the box
  fillRect(&sim.world, 4.7, 2.7, 5.3, 3.3, kOcc);
  sim.pose = {1.0, 3.0, 0.0};
  WavefrontPlanner planner(map.geometry, WavefrontPlannerOptions{});
  ASSERT_TRUE(planner.setMap(map).isOk());
  PathFollowerOptions o;
  PathFollower follower(o);
  Path path;
  int plans = 0;
  FollowerState s = FollowerState::kBlocked;
  while (s == FollowerState::kBlocked && plans < 4) {
    if (follower.blockingCount() > 0) {
      planner.addTemporaryObstacles(follower.blockingPoints(), follower.blockingCount());
    }
    ASSERT_TRUE(planner.computeField(9.0, 3.0));
    ASSERT_TRUE(planner.extractPath(sim.pose.x_m, sim.pose.y_m, false, &path));
    ++plans;
    ASSERT_TRUE(follower.setPath(path, 0).isOk());
    s = sim.run(&follower, 120.0);
  }
  EXPECT_EQ(s, FollowerState::kReached);
  EXPECT_EQ(plans, 2);
  EXPECT_GT(sim.min_clearance_m, o.robot_radius_m + 0.02);
}

TEST(PathFollowerTest, GivesUpWhenTheWayIsBlockedAndReportsWhy) {
  // A wall across the whole room: no way round.
  FollowerSim sim;
  sim.world = makeRoom(200, 120);
  fillRect(&sim.world, 5.0, 0.0, 5.2, 6.0, kOcc);
  sim.pose = {1.0, 3.0, 0.0};
  PathFollowerOptions o;
  PathFollower follower(o);
  ASSERT_TRUE(follower.setPath(straightPath(1.0, 3.0, 9.0, 3.0), 0).isOk());
  EXPECT_EQ(sim.run(&follower, 60.0), FollowerState::kBlocked);
  EXPECT_GT(sim.min_clearance_m, o.robot_radius_m);
  ASSERT_GT(follower.blockingCount(), 5);
  for (int k = 0; k < follower.blockingCount(); ++k) {
    EXPECT_NEAR(follower.blockingPoints()[2 * k], 5.0, 0.1);
  }
  // Not following: the command brakes to zero.
  Scan scan;
  sim.scanAt(&scan);
  double v = 1.0, w = 1.0;
  for (int k = 0; k < 20; ++k) follower.update(sim.pose, scan, sim.T_robot_laser, 0, &v, &w);
  EXPECT_EQ(v, 0.0);
  EXPECT_EQ(w, 0.0);
}

TEST(PathFollowerTest, RefusesBadPathsAndUpdatesWithoutAllocating) {
  PathFollowerOptions o;
  o.max_path_points = 8;
  PathFollower follower(o);
  Path empty;
  EXPECT_FALSE(follower.setPath(empty, 0).isOk());
  Path too_long;
  too_long.points.resize(9);
  EXPECT_FALSE(follower.setPath(too_long, 0).isOk());
  Path bad = straightPath(0.0, 0.0, 1.0, std::nan(""));
  EXPECT_FALSE(follower.setPath(bad, 0).isOk());
  EXPECT_EQ(follower.state(), FollowerState::kIdle);

  FollowerSim sim;
  sim.world = makeRoom(200, 120);
  fillRect(&sim.world, 4.7, 2.7, 5.3, 3.3, kOcc);
  sim.pose = {1.0, 3.0, 0.0};
  const Path path = straightPath(1.0, 3.0, 9.0, 3.0);
  Scan scan;
  sim.scanAt(&scan);
  std::int64_t allocations = 0;
  double v = 0.0, w = 0.0;
  {
    testing_support::AllocationScope scope;
    EXPECT_TRUE(follower.setPath(path, 0).isOk());
    for (int k = 0; k < 50; ++k) {
      follower.update(sim.pose, scan, sim.T_robot_laser, secondsToUs(0.1 * k), &v, &w);
    }
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_GT(v, 0.0);
}

// ---------------------------------------------------------------------------------------------
// Coverage motion: two robots, the auction between them, driving to the stale areas

// Delivers one robot's auction outbox to the others (no loss).
void route(std::vector<std::unique_ptr<CoverageMotion>>* robots, TimestampUs now) {
  for (std::size_t from = 0; from < robots->size(); ++from) {
    AuctionAgent& a = (*robots)[from]->auction();
    std::vector<AuctionMessage> out;
    for (int i = 0; i < a.outboxSize(); ++i) out.push_back(a.outboxMessage(i));
    a.clearOutbox();
    for (const AuctionMessage& m : out) {
      for (std::size_t to = 0; to < robots->size(); ++to) {
        if (to == from || (m.to >= 0 && m.to != static_cast<int>(to))) continue;
        AuctionAgent& b = (*robots)[to]->auction();
        switch (m.type) {
          case AuctionMessageType::kCall:
            b.onCall(m.call, now);
            break;
          case AuctionMessageType::kBid:
            b.onBid(m.bid, now);
            break;
          case AuctionMessageType::kAward:
            b.onAward(m.award, now);
            break;
          case AuctionMessageType::kAck:
            b.onAck(m.ack, now);
            break;
          case AuctionMessageType::kGoalStatus:
            b.onGoalStatus(m.status, now);
            break;
        }
      }
    }
  }
}

TEST(CoverageMotionTest, TwoRobotsCoverDifferentStaleAreasSafely) {
  // 20 x 20 m room with a 6 x 6 m block; everything stale but the middle band.
  const int n = 2;
  TriStateGrid truth = makeRoom(400, 400);
  fillRect(&truth, 7.0, 7.0, 13.0, 13.0, kOcc);
  OccupancyGrid map(truth.geometry, OccupancyGridOptions{});
  ASSERT_TRUE(map.fromTriState(truth).isOk());
  std::vector<std::unique_ptr<TimeMap>> time_maps;
  std::vector<std::unique_ptr<CoverageMotion>> robots;
  ScanInsertionOptions rays;
  rays.update_occupancy = false;
  ScanInserter inserter(truth.geometry, rays);
  for (int i = 0; i < n; ++i) {
    time_maps.push_back(std::make_unique<TimeMap>(truth.geometry, TimeMapOptions{}));
    for (std::int64_t c = 0; c < truth.geometry.cellCount(); ++c) {
      double x, y;
      truth.geometry.cellCenter(truth.geometry.fromLinear(c), &x, &y);
      time_maps.back()->setValue(c, (x > 6.0 && x < 14.0) ? 1.0 : 0.05);
    }
    CoverageMotionOptions o;
    o.auction.self_id = i;
    o.auction.team_ids = {0, 1};
    o.auction.first_epoch_delay_s = 1.0;
    o.auction.epoch_interval_s = 30.0;
    o.map_refresh_s = 1000.0;  // the map does not change here
    o.goals.min_goal_separation_m = 4.0;
    auto motion = CoverageMotion::create(o, truth.geometry);
    ASSERT_TRUE(motion.isOk()) << motion.status().toString();
    robots.push_back(std::move(*motion));
    robots.back()->start(0);
  }
  // Robot 0 bottom left, robot 1 top right.
  std::vector<FollowerSim> sims(n);
  sims[0].pose = {2.0, 2.0, 0.0};
  sims[1].pose = {18.0, 18.0, kPi};
  for (FollowerSim& s : sims) s.world = truth;
  std::int64_t allocations_following = 0;
  int scans_following = 0;
  double min_robot_distance = 1e9;
  std::vector<double> goal_x(n, -1.0);
  Scan scan;
  for (int k = 0; k < 1500; ++k) {  // 150 s at 10 Hz
    const TimestampUs now = secondsToUs(0.1 * k);
    for (int i = 0; i < n; ++i) {
      FollowerSim& s = sims[static_cast<std::size_t>(i)];
      s.scanAt(&scan);
      scan.stamp_us = now;
      if (k > 0) time_maps[static_cast<std::size_t>(i)]->step(0.1);
      inserter.insert(s.pose.compose(s.T_robot_laser), scan, nullptr,
                      time_maps[static_cast<std::size_t>(i)].get());
      CoverageMotion& m = *robots[static_cast<std::size_t>(i)];
      const bool was_following = m.followerState() == FollowerState::kFollowing;
      const std::uint64_t plans = m.stats().paths_planned;
      double v = 0.0, w = 0.0;
      std::int64_t allocated = 0;
      {
        testing_support::AllocationScope scope;
        m.onScan(map, *time_maps[static_cast<std::size_t>(i)], s.pose, true, scan, s.T_robot_laser,
                 now, 0.0, 0.0, &v, &w);
        allocated = scope.count();
      }
      if (m.auction().activeGoal() != nullptr)
        goal_x[static_cast<std::size_t>(i)] = m.auction().activeGoal()->x_m;
      // A scan that only follows (no new plan, no epoch of its own) allocates nothing.
      if (was_following && m.followerState() == FollowerState::kFollowing &&
          m.stats().paths_planned == plans && !m.auction().auctioneering()) {
        allocations_following += allocated;
        ++scans_following;
      }
      for (int j = 0; j < 10; ++j) {
        s.pose.x_m += 0.01 * v * std::cos(s.pose.theta_rad);
        s.pose.y_m += 0.01 * v * std::sin(s.pose.theta_rad);
        s.pose.theta_rad = normalizeAngle(s.pose.theta_rad + 0.01 * w);
      }
      s.min_clearance_m = std::min(s.min_clearance_m, s.clearance());
    }
    route(&robots, now);
    min_robot_distance = std::min(
        min_robot_distance,
        std::hypot(sims[0].pose.x_m - sims[1].pose.x_m, sims[0].pose.y_m - sims[1].pose.y_m));
  }
  for (int i = 0; i < n; ++i) {
    const CoverageMotionStats& st = robots[static_cast<std::size_t>(i)]->stats();
    EXPECT_GE(st.goals_started, 1u) << "robot " << i;
    EXPECT_GE(st.goals_reached + st.goals_covered, 1u) << "robot " << i;
    EXPECT_EQ(st.goals_abandoned, 0u) << "robot " << i;
    EXPECT_GT(sims[static_cast<std::size_t>(i)].min_clearance_m, 0.25) << "robot " << i;
  }
  // The robots went to opposite sides (the stale areas are left and right of the band).
  EXPECT_GT(std::abs(goal_x[0] - goal_x[1]), 4.0);
  EXPECT_GT(min_robot_distance, 0.5);
  EXPECT_GT(scans_following, 100);
  EXPECT_EQ(allocations_following, 0);
}

}  // namespace
}  // namespace deltamap::core
