// Benchmarks of core/grid on the paper's warehouse: 35 x 35 m, four 10 x 10 m blocks and 5 m
// corridors, rasterised into a 700 x 700 grid at 5 cm; a LMS200 scan of 361 beams over 180°
// (0.5°), 8 m range.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/grid/ray_tracer.h"
#include "core/grid/scan_insertion.h"
#include "core/grid/time_map.h"

namespace deltamap::core {
namespace {

constexpr double kResolution = 0.05;
constexpr int kCells = 700;
constexpr double kMaxRange = 8.0;

GridGeometry warehouseGeometry() {
  return *GridGeometry::create({0, 0, 0}, kResolution, kCells, kCells);
}

// Tri-state warehouse: free corridors, occupied blocks [5, 15] and [20, 30] in x and y, and a
// one-cell outer wall.
TriStateGrid warehouse() {
  TriStateGrid t;
  t.geometry = warehouseGeometry();
  t.cells.assign(static_cast<std::size_t>(t.geometry.cellCount()), 0);
  auto inBlock = [](double v) { return (v >= 5.0 && v < 15.0) || (v >= 20.0 && v < 30.0); };
  for (int cy = 0; cy < kCells; ++cy) {
    for (int cx = 0; cx < kCells; ++cx) {
      const double x = (cx + 0.5) * kResolution, y = (cy + 0.5) * kResolution;
      const bool wall = cx == 0 || cy == 0 || cx == kCells - 1 || cy == kCells - 1;
      t.cells[t.geometry.linear({cx, cy})] = (wall || (inBlock(x) && inBlock(y))) ? 1 : 0;
    }
  }
  return t;
}

Scan lms200Scan() {
  Scan s;
  s.beam_count = 361;
  s.angle_min_rad = -M_PI / 2;
  s.angle_increment_rad = M_PI / 360;
  s.range_min_m = 0.0;
  s.range_max_m = kMaxRange;
  return s;
}

// The scan the robot at `pose` would see: expected ranges from castRay; beyond 8 m no return.
Scan expectedScan(const TriStateGrid& map, const Pose2& pose) {
  Scan s = lms200Scan();
  for (int i = 0; i < s.beam_count; ++i) {
    const RayCastResult r =
        castRay(map, pose.x_m, pose.y_m, pose.theta_rad + s.angle(i), kMaxRange);
    if (r.hit) {
      s.ranges_m[i] = static_cast<float>(r.range_m);
    } else {
      s.ranges_m[i] = static_cast<float>(kMaxRange);
      s.flags[i] = kBeamOverflow;
    }
  }
  return s;
}

// Robot in the middle of the central vertical corridor, looking along it (+y). Poses are a few
// mm / mrad off round numbers, as real poses are (a laser exactly on a cell corner makes many
// boundaries exact ties, which take the slower exact path; ~7% slower, see the report).
const Pose2 kCorridorPose{17.5123, 9.0311, M_PI / 2 + 0.0123};
// Robot at the central crossing, looking along +x.
const Pose2 kCrossingPose{17.4871, 17.5234, 0.0077};

void insertBench(benchmark::State& state, const Pose2& pose, bool worst_case) {
  const TriStateGrid map = warehouse();
  Scan scan = expectedScan(map, pose);
  if (worst_case) {
    for (int i = 0; i < scan.beam_count; ++i) scan.flags[i] = kBeamOverflow;
  }
  const GridGeometry g = warehouseGeometry();
  OccupancyGrid grid(g, OccupancyGridOptions{});
  TimeMap tm(g, TimeMapOptions{});
  ScanInserter inserter(g, ScanInsertionOptions{});
  double mean_range = 0.0;
  for (int i = 0; i < scan.beam_count; ++i)
    mean_range += scan.flags[i] ? kMaxRange : scan.ranges_m[i];
  mean_range /= scan.beam_count;
  // The machine running this is shared: also report the fastest single scan (best_us), a
  // lower bound on what one uncontended core does.
  double best_us = 1e30;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    inserter.insert(pose, scan, &grid, &tm);
    tm.step(0.075);
    benchmark::ClobberMemory();
    const auto t1 = std::chrono::steady_clock::now();
    best_us = std::min(best_us, std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  state.counters["best_us"] = best_us;
  std::int64_t touched = 0;
  const CellWindow& w = inserter.dirtyWindow();
  for (int y = w.y0; y < w.y1; ++y) {
    for (int x = w.x0; x < w.x1; ++x) touched += tm.value(g.linear({x, y})) > 0.999;
  }
  state.counters["mean_range_m"] = mean_range;
  state.counters["cells_touched"] = static_cast<double>(touched);
  state.SetItemsProcessed(state.iterations() * scan.beam_count);
}

void BM_InsertScanCorridor(benchmark::State& state) { insertBench(state, kCorridorPose, false); }
void BM_InsertScanCrossing(benchmark::State& state) { insertBench(state, kCrossingPose, false); }
void BM_InsertScanWorstCaseAll8m(benchmark::State& state) {
  insertBench(state, kCrossingPose, true);
}
// The machine is shared: besides mean / median over repetitions, report the minimum.
double minOf(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }
BENCHMARK(BM_InsertScanCorridor)->Repetitions(5)->ComputeStatistics("min", minOf);
BENCHMARK(BM_InsertScanCrossing)->Repetitions(5)->ComputeStatistics("min", minOf);
BENCHMARK(BM_InsertScanWorstCaseAll8m)->Repetitions(5)->ComputeStatistics("min", minOf);

void BM_TimeMapStepLazy(benchmark::State& state) {
  TimeMap tm(warehouseGeometry(), TimeMapOptions{});
  for (auto _ : state) {
    tm.step(0.075);
    benchmark::DoNotOptimize(tm.accumulator());
  }
}
BENCHMARK(BM_TimeMapStepLazy)->Repetitions(3)->ComputeStatistics("min", minOf);

void BM_TimeMapStepNaive(benchmark::State& state) {
  std::vector<double> values(static_cast<std::size_t>(kCells) * kCells, 1.0);
  const double factor = 1.0 - 0.075 / 600.0;
  for (auto _ : state) {
    for (double& v : values) v *= factor;
    benchmark::ClobberMemory();
  }
  benchmark::DoNotOptimize(values.data());
}
BENCHMARK(BM_TimeMapStepNaive)->Repetitions(3)->ComputeStatistics("min", minOf);

void BM_CastRayScan(benchmark::State& state) {
  const TriStateGrid map = warehouse();
  const Scan scan = lms200Scan();
  const Pose2 pose = kCorridorPose;
  for (auto _ : state) {
    double sum = 0.0;
    for (int i = 0; i < scan.beam_count; ++i) {
      sum += castRay(map, pose.x_m, pose.y_m, pose.theta_rad + scan.angle(i), kMaxRange).range_m;
    }
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * scan.beam_count);
}
BENCHMARK(BM_CastRayScan)->Repetitions(3)->ComputeStatistics("min", minOf);

void BM_CastRayScanOccupancyGrid(benchmark::State& state) {
  const TriStateGrid map = warehouse();
  OccupancyGrid grid(map.geometry, OccupancyGridOptions{});
  grid.fromTriState(map);
  const Scan scan = lms200Scan();
  const Pose2 pose = kCorridorPose;
  for (auto _ : state) {
    double sum = 0.0;
    for (int i = 0; i < scan.beam_count; ++i) {
      sum += castRay(grid, pose.x_m, pose.y_m, pose.theta_rad + scan.angle(i), kMaxRange).range_m;
    }
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * scan.beam_count);
}
BENCHMARK(BM_CastRayScanOccupancyGrid)->Repetitions(3)->ComputeStatistics("min", minOf);

}  // namespace
}  // namespace deltamap::core

BENCHMARK_MAIN();
