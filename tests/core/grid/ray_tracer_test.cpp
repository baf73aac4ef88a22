#include "core/grid/ray_tracer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <set>
#include <utility>
#include <vector>

namespace deltamap::core {
namespace {

using Cell = std::pair<int, int>;

GridGeometry makeGeometry(double x, double y, double yaw, double res, int w, int h) {
  auto g = GridGeometry::create({x, y, yaw}, res, w, h);
  EXPECT_TRUE(g.isOk()) << g.status().toString();
  return *g;
}

std::vector<Cell> trace(const GridGeometry& g, double x0, double y0, double x1, double y1,
                        bool clip = true) {
  std::vector<Cell> cells;
  const int n = traverseRay(
      g, x0, y0, x1, y1, [&](int cx, int cy) { cells.emplace_back(cx, cy); }, clip);
  EXPECT_EQ(n, static_cast<int>(cells.size()));
  return cells;
}

std::int64_t floorDiv(std::int64_t a, std::int64_t b) {  // b > 0
  std::int64_t q = a / b;
  if ((a % b != 0) && (a < 0)) --q;
  return q;
}

// Exact reference for a segment whose end points are integers / kDen (grid coordinates):
// the cells of the start and end points, the cells holding the open pieces between
// consecutive grid-line crossings, and at every corner crossing the cell (next column,
// previous row) of the documented corner rule. Built from sorted rational crossing
// parameters, independently of the traversal's error-term walk.
constexpr std::int64_t kDen = 16;
struct Frac {
  std::int64_t num, den;  // den > 0
};
bool fracLess(const Frac& a, const Frac& b) { return a.num * b.den < b.num * a.den; }
bool fracEq(const Frac& a, const Frac& b) { return a.num * b.den == b.num * a.den; }

std::vector<Cell> exactReference(std::int64_t X0, std::int64_t Y0, std::int64_t X1,
                                 std::int64_t Y1) {
  const std::int64_t dX = X1 - X0, dY = Y1 - Y0;
  std::vector<Frac> events;
  auto addCrossings = [&](std::int64_t a0, std::int64_t d) {
    if (d == 0) return;
    const std::int64_t lo = std::min(a0, a0 + d), hi = std::max(a0, a0 + d);
    for (std::int64_t k = floorDiv(lo, kDen) * kDen; k <= hi; k += kDen) {
      if (k <= lo || k >= hi) continue;  // strictly inside (0, 1)
      Frac f{k - a0, d};
      if (f.den < 0) f = {-f.num, -f.den};
      events.push_back(f);
    }
  };
  addCrossings(X0, dX);
  addCrossings(Y0, dY);
  std::sort(events.begin(), events.end(), fracLess);
  events.erase(std::unique(events.begin(), events.end(), fracEq), events.end());
  std::vector<Frac> ts{{0, 1}};
  for (const Frac& e : events) ts.push_back(e);
  ts.push_back({1, 1});
  auto cellAt = [&](const Frac& t) {  // floor of the point at parameter t
    const std::int64_t x = X0 * t.den + t.num * dX, y = Y0 * t.den + t.num * dY;
    return Cell{static_cast<int>(floorDiv(x, kDen * t.den)),
                static_cast<int>(floorDiv(y, kDen * t.den))};
  };
  std::vector<Cell> seq{cellAt(ts.front())};
  for (std::size_t i = 0; i + 1 < ts.size(); ++i) {
    const Frac mid{ts[i].num * ts[i + 1].den + ts[i + 1].num * ts[i].den,
                   2 * ts[i].den * ts[i + 1].den};
    seq.push_back(cellAt(mid));
  }
  seq.push_back(cellAt(ts.back()));
  std::vector<Cell> out;
  for (const Cell& c : seq) {
    if (!out.empty() && out.back() == c) continue;
    if (!out.empty() && out.back().first != c.first && out.back().second != c.second) {
      out.emplace_back(c.first, out.back().second);  // the corner rule
    }
    out.push_back(c);
  }
  return out;
}

TEST(RayTracerTest, DiagonalThroughCornersStepsXFirst) {
  const GridGeometry g = makeGeometry(0, 0, 0, 1.0, 10, 10);
  const std::vector<Cell> forward = trace(g, 0.5, 0.5, 3.5, 3.5);
  EXPECT_EQ(forward, (std::vector<Cell>{{0, 0}, {1, 0}, {1, 1}, {2, 1}, {2, 2}, {3, 2}, {3, 3}}));
  const std::vector<Cell> backward = trace(g, 3.5, 3.5, 0.5, 0.5);
  EXPECT_EQ(backward, (std::vector<Cell>{{3, 3}, {2, 3}, {2, 2}, {1, 2}, {1, 1}, {0, 1}, {0, 0}}));
  // -x, +y through the corner (2, 2): (2,1) -> (1,1) -> (1,2); (2,2) is not visited.
  EXPECT_EQ(trace(g, 2.5, 1.5, 1.5, 2.5), (std::vector<Cell>{{2, 1}, {1, 1}, {1, 2}}));
  // +x, -y through the corner (2, 2): (1,2) -> (2,2) -> (2,1).
  EXPECT_EQ(trace(g, 1.5, 2.5, 2.5, 1.5), (std::vector<Cell>{{1, 2}, {2, 2}, {2, 1}}));
}

TEST(RayTracerTest, RaysAlongCellEdgesTakeThePositiveSide) {
  const GridGeometry g = makeGeometry(0, 0, 0, 1.0, 10, 10);
  EXPECT_EQ(trace(g, 0.5, 2.0, 3.5, 2.0), (std::vector<Cell>{{0, 2}, {1, 2}, {2, 2}, {3, 2}}));
  EXPECT_EQ(trace(g, 3.5, 2.0, 0.5, 2.0), (std::vector<Cell>{{3, 2}, {2, 2}, {1, 2}, {0, 2}}));
  EXPECT_EQ(trace(g, 4.0, 0.5, 4.0, 2.5), (std::vector<Cell>{{4, 0}, {4, 1}, {4, 2}}));
  EXPECT_EQ(trace(g, 4.0, 2.5, 4.0, 0.5), (std::vector<Cell>{{4, 2}, {4, 1}, {4, 0}}));
  // Along the bottom border of the grid: row 0. Along the top border: no grid cell.
  EXPECT_EQ(trace(g, 0.5, 0.0, 2.5, 0.0), (std::vector<Cell>{{0, 0}, {1, 0}, {2, 0}}));
  EXPECT_TRUE(trace(g, 0.5, 10.0, 2.5, 10.0).empty());
  EXPECT_TRUE(trace(g, 10.0, 0.5, 10.0, 5.5).empty());
}

TEST(RayTracerTest, ZeroLengthRayVisitsItsCell) {
  const GridGeometry g = makeGeometry(0, 0, 0, 0.05, 10, 10);
  EXPECT_EQ(trace(g, 0.123, 0.234, 0.123, 0.234), (std::vector<Cell>{{2, 4}}));
  EXPECT_TRUE(trace(g, -0.1, 0.2, -0.1, 0.2).empty());
  EXPECT_EQ(trace(g, -0.1, 0.2, -0.1, 0.2, /*clip=*/false), (std::vector<Cell>{{-2, 4}}));
}

TEST(RayTracerTest, EndPointOnBoundaryBelongsToTheCellAbove) {
  const GridGeometry g = makeGeometry(0, 0, 0, 1.0, 10, 10);
  EXPECT_EQ(trace(g, 0.5, 0.5, 3.0, 0.5), (std::vector<Cell>{{0, 0}, {1, 0}, {2, 0}, {3, 0}}));
  EXPECT_EQ(trace(g, 3.5, 0.5, 1.0, 0.5), (std::vector<Cell>{{3, 0}, {2, 0}, {1, 0}}));
  // Starting exactly on a corner and moving -x, -y leaves that cell at once, x first.
  EXPECT_EQ(trace(g, 3.0, 3.0, 2.5, 2.5), (std::vector<Cell>{{3, 3}, {2, 3}, {2, 2}}));
}

TEST(RayTracerTest, MatchesExactReferenceOnDyadicRays) {
  // Coordinates are multiples of 1/16 cell, so rays pass exactly through corners and along
  // edges very often; every value in the walk is exact, so the result must match exactly.
  const GridGeometry g = makeGeometry(0, 0, 0, 1.0, 48, 40);
  std::mt19937 rng(12345);
  std::uniform_int_distribution<int> coord(-4 * kDen, 52 * kDen);
  std::uniform_int_distribution<int> small(-3 * kDen, 3 * kDen);
  std::uniform_int_distribution<int> kind(0, 3);
  int corner_rays = 0;
  for (int iter = 0; iter < 20000; ++iter) {
    std::int64_t X0 = coord(rng), Y0 = coord(rng), X1, Y1;
    switch (kind(rng)) {
      case 0:  // anywhere
        X1 = coord(rng);
        Y1 = coord(rng);
        break;
      case 1:  // exact diagonals and simple slopes from lattice-friendly points
        X0 = X0 / kDen * kDen + kDen / 2;
        Y0 = Y0 / kDen * kDen + kDen / 2;
        X1 = X0 + small(rng) * kDen / 4;
        Y1 = Y0 + (X1 - X0) * (1 + iter % 3) * ((iter & 1) ? 1 : -1);
        break;
      case 2:  // along grid lines
        Y0 = Y0 / kDen * kDen;
        X1 = coord(rng);
        Y1 = Y0;
        if (iter & 1) std::swap(X0, Y0), std::swap(X1, Y1);
        break;
      default:  // short rays
        X1 = X0 + small(rng);
        Y1 = Y0 + small(rng);
        break;
    }
    const std::vector<Cell> ref = exactReference(X0, Y0, X1, Y1);
    const double d = static_cast<double>(kDen);
    const std::vector<Cell> got = trace(g, X0 / d, Y0 / d, X1 / d, Y1 / d, /*clip=*/false);
    ASSERT_EQ(got, ref) << "ray (" << X0 / d << ", " << Y0 / d << ") -> (" << X1 / d << ", "
                        << Y1 / d << ")";
    for (std::size_t i = 1; i < ref.size(); ++i) {
      const int step =
          std::abs(ref[i].first - ref[i - 1].first) + std::abs(ref[i].second - ref[i - 1].second);
      ASSERT_EQ(step, 1);
    }
    if (ref.size() >= 3) {
      for (std::size_t i = 0; i + 2 < ref.size(); ++i) {
        if (ref[i].first != ref[i + 2].first && ref[i].second != ref[i + 2].second) {
          ++corner_rays;
          break;
        }
      }
    }
  }
  EXPECT_GT(corner_rays, 1000);
}

// Exact-in-double test of whether a segment meets the open box (cx, cx+1) × (cy, cy+1).
bool meetsOpenBox(double x0, double y0, double x1, double y1, int cx, int cy, double margin) {
  double t0 = 0.0, t1 = 1.0;
  const double dx = x1 - x0, dy = y1 - y0;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {x0 - (cx + margin), (cx + 1 - margin) - x0, y0 - (cy + margin),
                       (cy + 1 - margin) - y0};
  for (int k = 0; k < 4; ++k) {
    if (p[k] == 0.0) {
      if (q[k] <= 0.0) return false;
      continue;
    }
    const double r = q[k] / p[k];
    if (p[k] < 0.0) {
      t0 = std::max(t0, r);
    } else {
      t1 = std::min(t1, r);
    }
  }
  return t0 < t1;
}

TEST(RayTracerTest, MatchesBruteForceOnRandomRaysInRotatedGrids) {
  std::mt19937 rng(777);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int total_cells = 0;
  for (int iter = 0; iter < 3000; ++iter) {
    const double yaw = (u(rng) - 0.5) * 6.0;
    const double res = 0.02 + 0.1 * u(rng);
    const GridGeometry g = makeGeometry(u(rng) * 4 - 2, u(rng) * 4 - 2, yaw, res, 30, 25);
    // Segment in world coordinates, often leaving the grid.
    double wx0, wy0, wx1, wy1;
    g.gridToWorld(u(rng) * 40 - 5, u(rng) * 35 - 5, &wx0, &wy0);
    g.gridToWorld(u(rng) * 40 - 5, u(rng) * 35 - 5, &wx1, &wy1);
    const std::vector<Cell> unclipped = trace(g, wx0, wy0, wx1, wy1, false);
    double gx0, gy0, gx1, gy1;
    g.worldToGrid(wx0, wy0, &gx0, &gy0);
    g.worldToGrid(wx1, wy1, &gx1, &gy1);
    // Reference: cells of both end points plus every cell whose interior the segment meets.
    std::set<Cell> ref{{static_cast<int>(std::floor(gx0)), static_cast<int>(std::floor(gy0))},
                       {static_cast<int>(std::floor(gx1)), static_cast<int>(std::floor(gy1))}};
    const int xlo = static_cast<int>(std::floor(std::min(gx0, gx1))) - 1;
    const int xhi = static_cast<int>(std::floor(std::max(gx0, gx1))) + 1;
    const int ylo = static_cast<int>(std::floor(std::min(gy0, gy1))) - 1;
    const int yhi = static_cast<int>(std::floor(std::max(gy0, gy1))) + 1;
    for (int cx = xlo; cx <= xhi; ++cx) {
      for (int cy = ylo; cy <= yhi; ++cy) {
        if (meetsOpenBox(gx0, gy0, gx1, gy1, cx, cy, 0.0)) ref.insert({cx, cy});
      }
    }
    const std::set<Cell> got(unclipped.begin(), unclipped.end());
    ASSERT_EQ(got.size(), unclipped.size()) << "a cell was visited twice";
    ASSERT_EQ(got, ref) << "iteration " << iter;
    // Dense sampling: every sampled point of the segment lies in a visited cell.
    for (int k = 0; k <= 2000; ++k) {
      const double t = k / 2000.0;
      const Cell c{static_cast<int>(std::floor(gx0 + t * (gx1 - gx0))),
                   static_cast<int>(std::floor(gy0 + t * (gy1 - gy0)))};
      ASSERT_TRUE(got.count(c)) << "sample " << k << " of iteration " << iter;
    }
    // Clipping keeps exactly the in-grid part, in order.
    std::vector<Cell> inside;
    for (const Cell& c : unclipped) {
      if (g.contains({c.first, c.second})) inside.push_back(c);
    }
    ASSERT_EQ(trace(g, wx0, wy0, wx1, wy1, true), inside) << "iteration " << iter;
    total_cells += static_cast<int>(inside.size());
  }
  EXPECT_GT(total_cells, 10000);
}

TEST(RayTracerTest, VisitorCanStopEarly) {
  const GridGeometry g = makeGeometry(0, 0, 0, 1.0, 10, 10);
  int calls = 0;
  const int n = traverseRay(g, 0.5, 0.5, 9.5, 0.5, [&](int, int) { return ++calls < 3; });
  EXPECT_EQ(n, 3);
  EXPECT_EQ(calls, 3);
}

TEST(RayTracerTest, NonFiniteInputVisitsNothing) {
  const GridGeometry g = makeGeometry(0, 0, 0, 1.0, 10, 10);
  EXPECT_TRUE(trace(g, std::nan(""), 0.5, 3.0, 3.0).empty());
  EXPECT_TRUE(trace(g, 0.5, 0.5, INFINITY, 3.0, false).empty());
  // Huge coordinates without clipping stay bounded (clipped 2^24 cells around the grid).
  int n = 0;
  traverseRay(
      g, 1e30, 0.5, 1e30 + 1, 0.5, [&](int, int) { ++n; }, false);
  EXPECT_EQ(n, 0);
}

TriStateGrid makeTriState(const GridGeometry& g, CellState fill) {
  TriStateGrid t;
  t.geometry = g;
  t.cells.assign(static_cast<std::size_t>(g.cellCount()), static_cast<std::uint8_t>(fill));
  return t;
}

TEST(RayTracerTest, CastRayFindsRangeToWallBoundary) {
  const GridGeometry g = makeGeometry(1.0, 2.0, 0.0, 0.05, 100, 60);
  TriStateGrid t = makeTriState(g, CellState::kFree);
  for (int cy = 0; cy < 60; ++cy) t.cells[g.linear({70, cy})] = 1;  // wall at x = 1 + 3.5 m
  const RayCastResult r = castRay(t, 1.0 + 0.525, 2.0 + 1.0, 0.0, 8.0);
  EXPECT_TRUE(r.hit);
  EXPECT_TRUE(r.all_known);
  EXPECT_FALSE(r.left_grid);
  EXPECT_NEAR(r.range_m, 3.5 - 0.525, 1e-9);
  // At 30 degrees the wall is met at range (3.5 - 0.525) / cos(30°).
  const RayCastResult r30 = castRay(t, 1.525, 3.0, M_PI / 6, 8.0);
  EXPECT_TRUE(r30.hit);
  EXPECT_NEAR(r30.range_m, (3.5 - 0.525) / std::cos(M_PI / 6), 1e-9);
  // Short of the wall: no hit, full range, known.
  const RayCastResult shortr = castRay(t, 1.525, 3.0, 0.0, 1.0);
  EXPECT_FALSE(shortr.hit);
  EXPECT_TRUE(shortr.all_known);
  EXPECT_DOUBLE_EQ(shortr.range_m, 1.0);
  // Away from the wall the ray leaves the grid.
  const RayCastResult away = castRay(t, 1.525, 3.0, M_PI, 8.0);
  EXPECT_FALSE(away.hit);
  EXPECT_TRUE(away.left_grid);
  EXPECT_FALSE(away.all_known);
  EXPECT_DOUBLE_EQ(away.range_m, 8.0);
  // An unknown cell on the way clears all_known but not the hit.
  t.cells[g.linear({40, 20})] = static_cast<std::uint8_t>(CellState::kUnknown);
  const RayCastResult through_unknown = castRay(t, 1.525, 3.0, 0.0, 8.0);
  EXPECT_TRUE(through_unknown.hit);
  EXPECT_FALSE(through_unknown.all_known);
  // Starting inside an occupied cell: range 0.
  const RayCastResult inside = castRay(t, 1.0 + 70.5 * 0.05, 3.0, 0.3, 8.0);
  EXPECT_TRUE(inside.hit);
  EXPECT_DOUBLE_EQ(inside.range_m, 0.0);
  // Starting outside the grid.
  const RayCastResult outside = castRay(t, 0.0, 3.0, 0.0, 8.0);
  EXPECT_TRUE(outside.left_grid);
  EXPECT_FALSE(outside.all_known);
  EXPECT_TRUE(outside.hit);
  EXPECT_NEAR(outside.range_m, 4.5, 1e-9);
  // Bad input.
  const RayCastResult bad = castRay(t, std::nan(""), 3.0, 0.0, 8.0);
  EXPECT_FALSE(bad.hit);
  EXPECT_TRUE(bad.left_grid);
  const RayCastResult far = castRay(t, 1e30, -1e30, 0.5, 1e31);
  EXPECT_TRUE(far.left_grid);
  EXPECT_FALSE(far.all_known);
  const RayCastResult negative = castRay(t, 1.525, 3.0, 0.0, -1.0);
  EXPECT_FALSE(negative.hit);
  EXPECT_TRUE(negative.left_grid);
}

TEST(RayTracerTest, CastRayMatchesDenseMarchingOnRandomMaps) {
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const GridGeometry g = makeGeometry(-1.0, 0.5, 0.4, 0.1, 60, 50);
  TriStateGrid t = makeTriState(g, CellState::kFree);
  for (auto& c : t.cells) {
    const double v = u(rng);
    c = v < 0.04 ? 1 : (v < 0.06 ? 2 : 0);
  }
  OccupancyGridOptions opt;
  OccupancyGrid occ(g, opt);
  ASSERT_TRUE(occ.fromTriState(t).isOk());
  int hits = 0;
  for (int iter = 0; iter < 2000; ++iter) {
    double x, y;
    g.gridToWorld(u(rng) * 60, u(rng) * 50, &x, &y);
    const double a = u(rng) * 2 * M_PI, max_r = 0.5 + 4 * u(rng);
    const RayCastResult r = castRay(t, x, y, a, max_r);
    const RayCastResult ro = castRay(occ, x, y, a, max_r);
    ASSERT_EQ(r.hit, ro.hit);
    ASSERT_EQ(r.range_m, ro.range_m);
    ASSERT_EQ(r.all_known, ro.all_known);
    ASSERT_EQ(r.left_grid, ro.left_grid);
    // March in steps of 1e-4 m.
    double ref_range = max_r;
    bool ref_hit = false, ref_known = true, ref_left = false;
    for (double s = 0.0; s <= max_r; s += 1e-4) {
      const CellIndex c = g.worldToCell(x + s * std::cos(a), y + s * std::sin(a));
      if (!g.contains(c)) {
        ref_left = true;
        ref_known = false;
        break;
      }
      const std::uint8_t v = t.cells[g.linear(c)];
      if (v == 1) {
        ref_hit = true;
        ref_range = s;
        break;
      }
      if (v == 2) ref_known = false;
    }
    hits += ref_hit;
    // Rays grazing a corner can be decided either way by 1e-4 m marching; skip those.
    if (ref_hit != r.hit && std::abs(ref_range - r.range_m) < 2e-4) continue;
    ASSERT_EQ(r.hit, ref_hit) << iter;
    if (ref_hit) {
      ASSERT_NEAR(r.range_m, ref_range, 1.5e-4) << iter;
    }
    ASSERT_EQ(r.left_grid, ref_left && !ref_hit) << iter;
    if (!r.hit) {
      ASSERT_EQ(r.all_known, ref_known) << iter;
    }
  }
  EXPECT_GT(hits, 500);
}

// castRay against traverseRay's walk on the same segment: the first occupied cell of the walk
// decides hit, and the range is where the segment enters that cell's box (Liang–Barsky).
TEST(RayTracerTest, CastRayAgreesWithTheWalk) {
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const GridGeometry g = makeGeometry(0.3, -0.7, -0.9, 0.05, 90, 70);
  TriStateGrid t = makeTriState(g, CellState::kFree);
  for (auto& c : t.cells) {
    const double v = u(rng);
    c = v < 0.02 ? 1 : (v < 0.03 ? 2 : 0);
  }
  int hits = 0;
  for (int iter = 0; iter < 5000; ++iter) {
    double x, y;
    g.gridToWorld(u(rng) * 100 - 5, u(rng) * 80 - 5, &x, &y);
    const double a = u(rng) * 2 * M_PI, max_r = 4.0 * u(rng);
    const RayCastResult r = castRay(t, x, y, a, max_r);
    const double ex = x + max_r * std::cos(a), ey = y + max_r * std::sin(a);
    bool ref_hit = false, ref_known = true;
    Cell hit_cell{0, 0};
    traverseRay(g, x, y, ex, ey, [&](int cx, int cy) {
      const std::uint8_t v = t.cells[g.linear({cx, cy})];
      if (v == 1) {
        ref_hit = true;
        hit_cell = {cx, cy};
        return false;
      }
      if (v == 2) ref_known = false;
      return true;
    });
    ASSERT_EQ(r.hit, ref_hit) << iter;
    double gx0, gy0, gx1, gy1;
    g.worldToGrid(x, y, &gx0, &gy0);
    g.worldToGrid(ex, ey, &gx1, &gy1);
    const bool start_in = g.contains(g.worldToCell(x, y));
    const bool end_in = g.contains(g.worldToCell(ex, ey));
    if (ref_hit) {
      ++hits;
      // Entry parameter of the segment into the closed box of the hit cell.
      double t0 = 0.0;
      const double dx = gx1 - gx0, dy = gy1 - gy0;
      const double p[4] = {-dx, dx, -dy, dy};
      const double q[4] = {gx0 - hit_cell.first, hit_cell.first + 1.0 - gx0, gy0 - hit_cell.second,
                           hit_cell.second + 1.0 - gy0};
      for (int k = 0; k < 4; ++k) {
        if (p[k] < 0.0) t0 = std::max(t0, q[k] / p[k]);
      }
      ASSERT_NEAR(r.range_m, t0 * max_r, 1e-9) << iter;
      ASSERT_EQ(r.left_grid, !start_in) << iter;
      ASSERT_EQ(r.all_known, ref_known && start_in) << iter;
    } else {
      ASSERT_EQ(r.range_m, max_r) << iter;
      ASSERT_EQ(r.left_grid, !start_in || !end_in) << iter;
      ASSERT_EQ(r.all_known, ref_known && start_in && end_in) << iter;
    }
  }
  EXPECT_GT(hits, 1000);
}

}  // namespace
}  // namespace deltamap::core
