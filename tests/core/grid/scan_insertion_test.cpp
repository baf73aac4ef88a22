#include "core/grid/scan_insertion.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <random>
#include <set>
#include <vector>

#include "core/grid/ray_tracer.h"
#include "core/grid/segment_marker.h"

// Allocation counter for the whole test binary: every global operator new bumps it.
// GCC pairs the inlined malloc / free of these replacements with new / delete expressions
// and warns; the pairing is exactly what the replacements implement.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(n == 0 ? 1 : n);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(n == 0 ? 1 : n);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace deltamap::core {
namespace {

GridGeometry geometry(double yaw = 0.0, int w = 120, int h = 100) {
  auto g = GridGeometry::create({-1.0, -2.0, yaw}, 0.05, w, h);
  EXPECT_TRUE(g.isOk());
  return *g;
}

Scan makeScan(int beams, double angle_min, double inc, double range_max) {
  Scan s;
  s.beam_count = beams;
  s.angle_min_rad = angle_min;
  s.angle_increment_rad = inc;
  s.range_min_m = 0.02;
  s.range_max_m = range_max;
  return s;
}

// The obvious implementation: trace every usable beam with traverseRay, collect the set of
// crossed cells and the set of hit cells, then apply one update per cell. *touched receives
// the bounding box of the cells updated.
// hit_offset_cells: ScanInsertionOptions::hit_offset_cells (a return is traced that much
// further and its hit is the cell of the extended endpoint).
void naiveInsert(const Pose2& pose, const Scan& scan, double max_free_range_m, OccupancyGrid* grid,
                 TimeMap* tm, CellWindow* touched, double hit_offset_cells = 0.0) {
  const GridGeometry& g = grid != nullptr ? grid->geometry() : tm->geometry();
  std::vector<std::uint8_t> state(static_cast<std::size_t>(g.cellCount()), 0);
  std::vector<std::int64_t> cells;
  for (int i = 0; i < scan.beam_count; ++i) {
    if (scan.flags[i] & (kBeamInvalid | kBeamDazzle)) continue;
    double r;
    bool hit = false;
    if (scan.hasReturn(i)) {
      r = scan.ranges_m[i] + hit_offset_cells * g.resolution();
      hit = true;
    } else if ((scan.flags[i] & kBeamOverflow) || scan.ranges_m[i] >= scan.range_max_m) {
      if (max_free_range_m <= 0.0) continue;
      r = max_free_range_m;
    } else {
      continue;
    }
    double ex, ey;
    const double a = scan.angle(i);
    pose.transformPoint(r * std::cos(a), r * std::sin(a), &ex, &ey);
    traverseRay(g, pose.x_m, pose.y_m, ex, ey, [&](int cx, int cy) {
      const std::int64_t k = g.linear({cx, cy});
      if (state[k] == 0) cells.push_back(k);
      state[k] = std::max<std::uint8_t>(state[k], 1);
    });
    const CellIndex c = g.worldToCell(ex, ey);
    if (hit && g.contains(c)) {
      const std::int64_t k = g.linear(c);
      if (state[k] == 0) cells.push_back(k);
      state[k] = 2;
    }
  }
  *touched = CellWindow{g.width(), g.height(), 0, 0};
  for (std::int64_t k : cells) {
    if (grid) {
      if (state[k] == 2) {
        grid->applyHit(k);
      } else {
        grid->applyMiss(k);
      }
    }
    if (tm) tm->touch(k);
    const CellIndex c = g.fromLinear(k);
    touched->x0 = std::min(touched->x0, c.cx);
    touched->y0 = std::min(touched->y0, c.cy);
    touched->x1 = std::max(touched->x1, c.cx + 1);
    touched->y1 = std::max(touched->y1, c.cy + 1);
  }
}

void randomScan(std::mt19937& rng, Scan* s) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < s->beam_count; ++i) {
    const double v = u(rng);
    s->flags[i] = kBeamOk;
    s->ranges_m[i] = static_cast<float>(0.05 + 7.5 * u(rng));
    if (v < 0.05)
      s->flags[i] = kBeamInvalid;
    else if (v < 0.08)
      s->flags[i] = kBeamDazzle;
    else if (v < 0.12)
      s->flags[i] = kBeamOverflow;
    else if (v < 0.15)
      s->ranges_m[i] = static_cast<float>(s->range_max_m + 1.0);
    else if (v < 0.17)
      s->ranges_m[i] = 0.001f;  // below range_min
  }
}

// Scans as a laser in a room sees them: ranges 1.5..8 m varying smoothly, a few no-return
// and invalid beams (which split the runs of consecutive beams).
void realisticScan(std::mt19937& rng, Scan* s) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double r = 1.5 + 6.5 * u(rng);
  for (int i = 0; i < s->beam_count; ++i) {
    r = std::min(8.5, std::max(1.5, r + (u(rng) - 0.5) * 0.4));
    s->flags[i] = kBeamOk;
    s->ranges_m[i] = static_cast<float>(r);
    const double v = u(rng);
    if (v < 0.01)
      s->flags[i] = kBeamInvalid;
    else if (v < 0.03)
      s->flags[i] = kBeamOverflow;
  }
}

void compareWithNaive(double yaw, bool with_occupancy, double max_free_range_m,
                      bool realistic = false, double hit_offset_cells = 0.0) {
  const GridGeometry g = realistic ? geometry(yaw, 260, 240) : geometry(yaw);
  ScanInsertionOptions opt;
  opt.max_free_range_m = max_free_range_m;
  opt.hit_offset_cells = hit_offset_cells;
  ScanInserter inserter(g, opt);
  OccupancyGrid fast(g, OccupancyGridOptions{}), slow(g, OccupancyGridOptions{});
  TimeMapOptions to;
  to.forgetting_time_s = 20.0;
  to.initial_value = 0.0;
  TimeMap tfast(g, to), tslow(g, to);
  std::mt19937 rng(static_cast<unsigned>(yaw * 1000 + with_occupancy + max_free_range_m));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Scan scan = makeScan(181, -M_PI / 2, M_PI / 180, 8.0);
  if (realistic) scan = makeScan(361, -M_PI / 2, M_PI / 360, 8.0);
  std::int64_t filled = 0;
  const int scans = realistic ? 80 : 150;
  for (int k = 0; k < scans; ++k) {
    if (realistic) {
      realisticScan(rng, &scan);
      if (k % 2) {  // clockwise scans too
        scan.angle_min_rad = M_PI / 2;
        scan.angle_increment_rad = -M_PI / 360;
      } else {
        scan.angle_min_rad = -M_PI / 2;
        scan.angle_increment_rad = M_PI / 360;
      }
    } else {
      randomScan(rng, &scan);
    }
    double x, y;
    g.gridToWorld(u(rng) * (g.width() + 20) - 10, u(rng) * (g.height() + 20) - 10, &x,
                  &y);  // sometimes outside
    const Pose2 pose{x, y, u(rng) * 6.28};
    CellWindow box;
    inserter.clearDirty();
    inserter.insert(pose, scan, with_occupancy ? &fast : nullptr, &tfast);
    filled += inserter.lastFilledCells();
    naiveInsert(pose, scan, max_free_range_m, with_occupancy ? &slow : nullptr, &tslow, &box,
                hit_offset_cells);
    ASSERT_TRUE(fast.data() == slow.data()) << "occupancy differs after scan " << k;
    for (std::int64_t i = 0; i < g.cellCount(); ++i) {
      ASSERT_EQ(tfast.value(i), tslow.value(i)) << "scan " << k << " cell " << i;
    }
    // The dirty window is the bounding box of the touched cells.
    const CellWindow& d = inserter.dirtyWindow();
    if (box.empty()) {
      ASSERT_TRUE(d.empty());
    } else {
      ASSERT_EQ(d.x0, box.x0);
      ASSERT_EQ(d.y0, box.y0);
      ASSERT_EQ(d.x1, box.x1);
      ASSERT_EQ(d.y1, box.y1);
    }
    tfast.step(0.3);
    tslow.step(0.3);
  }
  if (realistic) {
    EXPECT_GT(filled, scans * 1000);  // the sector fill really ran
  }
}

TEST(ScanInserterTest, MatchesNaiveReference) { compareWithNaive(0.0, true, 8.0); }
TEST(ScanInserterTest, MatchesNaiveReferenceInRotatedGrid) { compareWithNaive(0.7, true, 5.0); }
TEST(ScanInserterTest, MatchesNaiveReferenceTimeMapOnly) { compareWithNaive(-2.0, false, 8.0); }
TEST(ScanInserterTest, MatchesNaiveReferenceOnRealisticScans) {
  compareWithNaive(0.0, true, 8.0, true);
}
TEST(ScanInserterTest, MatchesNaiveReferenceOnRealisticScansInRotatedGrid) {
  compareWithNaive(2.2, true, 6.0, true);
}
TEST(ScanInserterTest, MatchesNaiveReferenceWithoutFreeBeams) { compareWithNaive(1.3, true, 0.0); }
TEST(ScanInserterTest, MatchesNaiveReferenceWithHalfCellHitOffset) {
  compareWithNaive(0.4, true, 8.0, false, 0.5);
  compareWithNaive(1.9, true, 7.0, true, 0.5);
}

TEST(ScanInserterTest, HitOffsetOutsideZeroToOneIsRefused) {
  ScanInsertionOptions o;
  for (double v : {-0.1, 1.5, std::nan("")}) {
    o.hit_offset_cells = v;
    EXPECT_FALSE(o.validate().isOk()) << v;
  }
  o.hit_offset_cells = 1.0;
  EXPECT_TRUE(o.validate().isOk());
}

// A wall whose face lies on a cell boundary, seen head-on by noisy returns (1 cm, as the
// LMS200): with the endpoint's cell as the hit, noise puts hits on both sides of the boundary
// and, a hit outweighing a miss, the face is mapped two cells thick, one of them in free
// space. With the half-cell offset the hit is the cell whose centre lies behind the surface:
// the free side stays free and the face is the wall's own boundary cell.
TEST(ScanInserterTest, HalfCellHitOffsetKeepsABoundaryFaceOnItsSolidSide) {
  const GridGeometry g = geometry();  // origin (-1, -2), 5 cm: x = 1.0 is a cell boundary
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.01);
  auto render = [&](double offset, OccupancyGrid* grid) {
    ScanInsertionOptions o;
    o.hit_offset_cells = offset;
    ScanInserter inserter(g, o);
    Scan scan = makeScan(21, -0.1, 0.01, 8.0);
    const Pose2 pose{-0.5, 0.0, 0.0};  // the wall x >= 1.0 is 1.5 m ahead
    for (int k = 0; k < 30; ++k) {
      for (int i = 0; i < scan.beam_count; ++i) {
        scan.flags[i] = kBeamOk;
        scan.ranges_m[i] = static_cast<float>(1.5 / std::cos(scan.angle(i)) + noise(rng));
      }
      inserter.insert(pose, scan, grid, nullptr);
    }
  };
  OccupancyGrid plain(g, OccupancyGridOptions{}), centred(g, OccupancyGridOptions{});
  render(0.0, &plain);
  render(0.5, &centred);
  int plain_outside = 0, centred_outside = 0, centred_face = 0, rows = 0;
  for (int k = 0; k < 4; ++k) {
    const double y = -0.075 + 0.05 * k;  // cell centres, 2-3 beams each per scan
    const std::int64_t outside = g.linear(g.worldToCell(0.975, y));  // free side of the face
    const std::int64_t face = g.linear(g.worldToCell(1.025, y));     // the wall's first cell
    ++rows;
    plain_outside += plain.state(outside) == CellState::kOccupied;
    centred_outside += centred.state(outside) == CellState::kOccupied;
    centred_face += centred.state(face) == CellState::kOccupied;
    EXPECT_EQ(centred.state(outside), CellState::kFree) << "y " << y;
  }
  EXPECT_EQ(centred_outside, 0);
  EXPECT_EQ(centred_face, rows);
  EXPECT_GE(plain_outside, rows - 1);  // what the offset fixes
}

// The inserter's fast segment marker against traverseRay's walk: same cell sets and the same
// bounding box, on dyadic segments (exact corners and edges everywhere) and random ones.
TEST(ScanInserterTest, SegmentMarkerMatchesTraversal) {
  const int w = 37, h = 29;
  auto gr = GridGeometry::create({0.0, 0.0, 0.0}, 1.0, w, h);
  ASSERT_TRUE(gr.isOk());
  const GridGeometry& g = *gr;
  std::vector<std::uint8_t> marks(static_cast<std::size_t>(w * h) + 8, 0);
  const detail::SegmentMarker marker(w, h, marks.data());
  std::mt19937 rng(4242);
  std::uniform_int_distribution<int> q(-3 * 8, (w + 3) * 8);
  std::uniform_real_distribution<double> u(-3.0, w + 3.0);
  int corner_cases = 0;
  for (int iter = 0; iter < 40000; ++iter) {
    double x0, y0, x1, y1;
    if (iter % 2 == 0) {  // multiples of 1/8: corners, edges, diagonals
      x0 = q(rng) / 8.0;
      y0 = q(rng) / 8.0;
      const int kind = iter % 8;
      if (kind == 0) {
        x1 = x0 + (q(rng) % 17) / 2.0;
        y1 = y0 + (x1 - x0) * ((iter / 8) % 5 - 2);  // slopes -2..2 through lattice points
      } else if (kind == 2) {
        x1 = q(rng) / 8.0;
        y1 = y0;
      } else if (kind == 4) {
        x1 = x0;
        y1 = q(rng) / 8.0;
      } else {
        x1 = q(rng) / 8.0;
        y1 = q(rng) / 8.0;
      }
      // Kept inside the closed grid box: clipping would make the end points inexact, and
      // then both sides decide near-ties by rounding, each its own way.
      x0 = std::min(std::max(x0, 0.0), static_cast<double>(w));
      x1 = std::min(std::max(x1, 0.0), static_cast<double>(w));
      y0 = std::min(std::max(y0, 0.0), static_cast<double>(h));
      y1 = std::min(std::max(y1, 0.0), static_cast<double>(h));
    } else {
      x0 = u(rng);
      y0 = u(rng);
      x1 = u(rng);
      y1 = u(rng);
    }
    std::set<std::int64_t> ref;
    CellWindow ref_box{w, h, 0, 0};
    traverseRay(g, x0, y0, x1, y1, [&](int cx, int cy) {
      ref.insert(g.linear({cx, cy}));
      ref_box.x0 = std::min(ref_box.x0, cx);
      ref_box.y0 = std::min(ref_box.y0, cy);
      ref_box.x1 = std::max(ref_box.x1, cx + 1);
      ref_box.y1 = std::max(ref_box.y1, cy + 1);
    });
    detail::GridSegment seg;
    seg.x0 = x0;
    seg.y0 = y0;
    seg.x1 = x1;
    seg.y1 = y1;
    CellWindow box{w, h, 0, 0};
    if (detail::clipToGrid(g, &seg)) marker.mark(seg, &box);
    std::set<std::int64_t> got;
    for (std::size_t i = 0; i < marks.size(); ++i) {
      if (marks[i] != 0) {
        ASSERT_LT(i, static_cast<std::size_t>(w * h));
        got.insert(static_cast<std::int64_t>(i));
        marks[i] = 0;
      }
    }
    ASSERT_EQ(got, ref) << "segment (" << x0 << ", " << y0 << ") -> (" << x1 << ", " << y1 << ")";
    if (!ref.empty()) {
      ASSERT_EQ(box.x0, ref_box.x0);
      ASSERT_EQ(box.y0, ref_box.y0);
      ASSERT_EQ(box.x1, ref_box.x1);
      ASSERT_EQ(box.y1, ref_box.y1);
    }
    corner_cases += iter % 8 == 0 && ref.size() > 2;
  }
  EXPECT_GT(corner_cases, 2000);
}

TEST(ScanInserterTest, HitWinsOverMissesAndEachCellUpdatesOncePerScan) {
  const GridGeometry g = geometry();
  ScanInserter inserter(g, ScanInsertionOptions{});
  OccupancyGrid grid(g, OccupancyGridOptions{});
  TimeMap tm(g, TimeMapOptions{});
  // Three beams from (0.025, 0.025): two along +x (1.0 m and 2.0 m), one at 0 rad again
  // with 1.0 m: the cell at 1.0 m is hit by two beams and crossed by the 2.0 m one.
  Scan scan = makeScan(3, 0.0, 0.0, 8.0);
  scan.ranges_m[0] = 1.0f;
  scan.ranges_m[1] = 2.0f;
  scan.ranges_m[2] = 1.0f;
  const Pose2 pose{0.025, 0.025, 0.0};
  inserter.insert(pose, scan, &grid, &tm);
  const OccupancyGridOptions o;
  const std::int64_t hit1 = g.linear(g.worldToCell(1.025, 0.025));
  const std::int64_t hit2 = g.linear(g.worldToCell(2.025, 0.025));
  const std::int64_t between = g.linear(g.worldToCell(0.5, 0.025));
  const std::int64_t start = g.linear(g.worldToCell(0.025, 0.025));
  EXPECT_EQ(grid.logOdds(hit1), o.hit_delta);
  EXPECT_EQ(grid.logOdds(hit2), o.hit_delta);
  EXPECT_EQ(grid.logOdds(between), o.miss_delta);
  EXPECT_EQ(grid.logOdds(start), o.miss_delta);
  const std::int64_t beyond = g.linear(g.worldToCell(2.5, 0.025));
  EXPECT_EQ(grid.logOdds(beyond), 0);
  tm.step(60.0);
  tm.touch(0);
  inserter.insert(pose, scan, &grid, &tm);
  EXPECT_EQ(grid.logOdds(hit1), 2 * o.hit_delta);
  EXPECT_EQ(tm.value(hit2), 1.0);
  EXPECT_EQ(tm.value(between), 1.0);
  EXPECT_LT(tm.value(beyond), 1.0);
}

TEST(ScanInserterTest, BeamsWithoutReturnAreFreeUpToMaxFreeRange) {
  const GridGeometry g = geometry();
  ScanInsertionOptions opt;
  opt.max_free_range_m = 1.5;
  ScanInserter inserter(g, opt);
  OccupancyGrid grid(g, OccupancyGridOptions{});
  Scan scan = makeScan(4, M_PI / 2, 0.0, 4.0);
  scan.flags[0] = kBeamOverflow;
  scan.ranges_m[0] = 0.5f;  // overflow flag wins over the number
  scan.ranges_m[1] = 9.0f;  // beyond range_max: no return
  scan.flags[2] = kBeamInvalid;
  scan.ranges_m[2] = 1.0f;
  scan.flags[3] = kBeamDazzle;
  scan.ranges_m[3] = 1.0f;
  inserter.insert(Pose2{0.025, 0.025, 0.0}, scan, &grid, nullptr);
  const OccupancyGridOptions o;
  EXPECT_EQ(grid.logOdds(g.linear(g.worldToCell(0.025, 1.4))), o.miss_delta);
  EXPECT_EQ(grid.logOdds(g.linear(g.worldToCell(0.025, 1.525))), o.miss_delta);  // end cell
  EXPECT_EQ(grid.logOdds(g.linear(g.worldToCell(0.025, 1.6))), 0);
  EXPECT_EQ(inserter.skippedBeams(), 2u);
  int changed = 0;
  for (std::int64_t i = 0; i < g.cellCount(); ++i) changed += grid.logOdds(i) != 0;
  EXPECT_EQ(changed, 31);  // cells at y = 0 .. 1.525 m in one column
  // update_occupancy = false leaves the grid alone but still feeds the time-map.
  ScanInsertionOptions tm_only = opt;
  tm_only.update_occupancy = false;
  ScanInserter tm_inserter(g, tm_only);
  OccupancyGrid untouched(g, OccupancyGridOptions{});
  TimeMapOptions to;
  to.initial_value = 0.0;
  TimeMap tm(g, to);
  tm_inserter.insert(Pose2{0.025, 0.025, 0.0}, scan, &untouched, &tm);
  EXPECT_EQ(untouched.logOdds(g.linear(g.worldToCell(0.025, 1.4))), 0);
  EXPECT_EQ(tm.value(g.linear(g.worldToCell(0.025, 1.4))), 1.0);
}

TEST(ScanInserterTest, BeamsWithoutReturnStopAtTheScansOwnRangeMax) {
  // 16 × 2 m at 0.1 m, laser at (0.05, 0.05) looking along +x: cell k holds x in [k/10, k/10+0.1).
  auto gr = GridGeometry::create({-0.1, -0.1, 0.0}, 0.1, 160, 20);
  ASSERT_TRUE(gr.isOk());
  const GridGeometry& g = *gr;
  ScanInsertionOptions opt;
  opt.max_free_range_m = 12.0;  // longer than the sensor reaches
  ScanInserter inserter(g, opt);
  OccupancyGrid grid(g, OccupancyGridOptions{});
  TimeMapOptions to;
  to.initial_value = 0.0;
  TimeMap tm(g, to);
  // Two beams along +x without a return: an overflow and a range beyond range_max (8 m).
  Scan scan = makeScan(2, 0.0, 0.0, 8.0);
  scan.flags[0] = kBeamOverflow;
  scan.ranges_m[0] = 8.0f;
  scan.ranges_m[1] = 9.5f;
  ASSERT_FALSE(scan.hasReturn(0));
  ASSERT_FALSE(scan.hasReturn(1));
  const Pose2 pose{0.05, 0.05, 0.0};
  inserter.insert(pose, scan, &grid, &tm);
  const OccupancyGridOptions o;
  auto cellAt = [&](double x_m) { return g.linear(g.worldToCell(x_m, 0.05)); };
  for (double x = 1.0; x <= 7.01; x += 0.5) {
    EXPECT_EQ(grid.logOdds(cellAt(x)), o.miss_delta) << "x = " << x;
    EXPECT_EQ(tm.value(cellAt(x)), 1.0) << "x = " << x;
  }
  for (double x = 8.5; x <= 11.51; x += 0.5) {
    EXPECT_EQ(grid.logOdds(cellAt(x)), 0) << "x = " << x;
    EXPECT_EQ(grid.state(cellAt(x)), CellState::kUnknown) << "x = " << x;
    EXPECT_EQ(tm.value(cellAt(x)), 0.0) << "x = " << x;
  }
  // Nothing at all beyond range_max (plus the end cell) was touched, in either layer.
  const std::int64_t last = cellAt(0.05 + 8.0);
  for (std::int64_t i = 0; i < g.cellCount(); ++i) {
    const CellIndex c = g.fromLinear(i);
    if (c.cy == last / g.width() && c.cx <= last % g.width()) continue;
    ASSERT_EQ(grid.logOdds(i), 0) << "cell " << c.cx << ", " << c.cy;
    ASSERT_EQ(tm.value(i), 0.0) << "cell " << c.cx << ", " << c.cy;
  }
  EXPECT_LE(inserter.dirtyWindow().x1, static_cast<int>(last % g.width()) + 1);
  EXPECT_EQ(inserter.skippedBeams(), 0u);
  // A scan that reaches 12 m traces the same beams the full max_free_range_m.
  Scan far = scan;
  far.range_max_m = 30.0f;
  far.ranges_m[1] = 31.0f;
  OccupancyGrid grid_far(g, OccupancyGridOptions{});
  inserter.insert(pose, far, &grid_far, nullptr);
  EXPECT_EQ(grid_far.logOdds(cellAt(11.5)), o.miss_delta);
  EXPECT_EQ(grid_far.logOdds(cellAt(12.5)), 0);
}

TEST(ScanInserterTest, NonFinitePoseIsRefused) {
  const GridGeometry g = geometry();
  ScanInserter inserter(g, ScanInsertionOptions{});
  OccupancyGrid grid(g, OccupancyGridOptions{});
  Scan scan = makeScan(10, 0.0, 0.1, 8.0);
  for (int i = 0; i < 10; ++i) scan.ranges_m[i] = 1.0f;
  inserter.insert(Pose2{std::nan(""), 0.0, 0.0}, scan, &grid, nullptr);
  EXPECT_EQ(inserter.rejectedScans(), 1u);
  EXPECT_TRUE(inserter.dirtyWindow().empty());
  for (std::int64_t i = 0; i < g.cellCount(); ++i) ASSERT_EQ(grid.logOdds(i), 0);
  // A pose far outside the grid and absurd ranges are traced (clipped), never a crash.
  Scan wild = makeScan(181, -M_PI / 2, M_PI / 180, 1e38);
  for (int i = 0; i < 181; ++i) wild.ranges_m[i] = 1e37f;
  inserter.insert(Pose2{1e12, -1e12, 0.3}, wild, &grid, nullptr);
  inserter.insert(Pose2{0.5, 0.5, 0.3}, wild, &grid, nullptr);
  EXPECT_FALSE(inserter.dirtyWindow().empty());
  // Out-of-range beam counts are clamped, never read past the arrays.
  scan.beam_count = 100000;
  inserter.insert(Pose2{0.5, 0.5, 0.0}, scan, &grid, nullptr);
  scan.beam_count = -3;
  inserter.insert(Pose2{0.5, 0.5, 0.0}, scan, &grid, nullptr);
}

TEST(ScanInserterTest, InsertDoesNotAllocate) {
  const GridGeometry g = geometry(0.2, 300, 260);
  ScanInserter inserter(g, ScanInsertionOptions{});
  OccupancyGrid grid(g, OccupancyGridOptions{});
  TimeMap tm(g, TimeMapOptions{});
  std::mt19937 rng(11);
  std::vector<Scan> scans(20, makeScan(361, -M_PI / 2, M_PI / 360, 8.0));
  for (Scan& s : scans) randomScan(rng, &s);
  scans[3].angle_increment_rad = M_PI / 720;  // a layout change too
  const long before = g_allocations.load();
  for (int k = 0; k < 200; ++k) {
    const Scan& s = scans[k % scans.size()];
    inserter.insert(Pose2{4.0 + 0.01 * k, 3.0, 0.05 * k}, s, &grid, &tm);
    tm.step(0.1);
  }
  const long after = g_allocations.load();
  EXPECT_EQ(after - before, 0);
  // The counter itself works (a direct call of operator new cannot be elided).
  const long probe = g_allocations.load();
  void* p = ::operator new(64);
  ::operator delete(p);
  EXPECT_EQ(g_allocations.load() - probe, 1);
  EXPECT_FALSE(inserter.dirtyWindow().empty());
}

}  // namespace
}  // namespace deltamap::core
