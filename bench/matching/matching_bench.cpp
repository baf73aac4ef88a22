// Benchmarks of core/matching and core/alignment on the synthetic 35 × 35 m warehouse
// (700 × 700 cells of 5 cm, 361-beam scans).

#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "core/alignment/correlative_matcher.h"
#include "core/alignment/delta_map_renderer.h"
#include "core/alignment/scan_graph_aligner.h"
#include "core/matching/likelihood_field.h"
#include "core/matching/pose_tracker.h"
#include "tests/core/matching/synthetic_warehouse.h"

namespace deltamap::core {
namespace {

using testing::Box;

struct World {
  GridGeometry geometry = testing::warehouseGeometry();
  std::vector<Box> boxes = testing::warehouseBoxes();
  OccupancyGrid map = testing::rasterize(boxes, geometry);
  LikelihoodField field{geometry, LikelihoodFieldOptions()};
  // The loop around the south-west block: truth, noisy odometry and scans every 5 cm.
  std::vector<Pose2> truth, odometry;
  std::vector<Scan> scans;
  World() {
    field.rebuild(map);
    std::mt19937 rng(1);
    truth = testing::loopTrajectory(0.05);
    Pose2 odom = truth[0];
    for (std::size_t k = 0; k < truth.size(); ++k) {
      if (k > 0) {
        odom = odom.compose(
            testing::noisyDelta(truth[k - 1].between(truth[k]), testing::OdometryNoise(), &rng));
      }
      odometry.push_back(odom);
      Scan s;
      testing::simulateScan(boxes, truth[k], testing::LaserModel(), &rng, &s);
      scans.push_back(s);
    }
  }
};

const World& world() {
  static const World* w = new World();
  return *w;
}

// One PoseTracker::onScan (prediction + match + quality + state); arg 0 = beam stride,
// arg 1 = Levenberg–Marquardt iterations.
void BM_PoseTrackerOnScan(benchmark::State& state) {
  const World& w = world();
  PoseTrackerOptions o;
  o.beam_stride = static_cast<int>(state.range(0));
  o.matcher.max_iterations = static_cast<int>(state.range(1));
  PoseTracker tracker(o);
  tracker.initialize(w.truth[0], w.odometry[0]);
  std::size_t k = 1;
  double max_error = 0.0;
  for (auto _ : state) {
    const TrackingEstimate& e = tracker.onScan(&w.field, w.scans[k], w.odometry[k]);
    benchmark::DoNotOptimize(e.T_map_robot.x_m);
    max_error = std::max(max_error, std::hypot(e.T_map_robot.x_m - w.truth[k].x_m,
                                               e.T_map_robot.y_m - w.truth[k].y_m));
    if (++k == w.scans.size()) {
      k = 1;
      tracker.initialize(w.truth[0], w.odometry[0]);
    }
  }
  state.counters["max_error_m"] = max_error;
}
BENCHMARK(BM_PoseTrackerOnScan)
    ->Args({1, 8})
    ->Args({2, 5})
    ->Args({3, 5})
    ->Args({3, 3})
    ->Args({4, 4})
    ->Unit(benchmark::kMicrosecond);

void BM_LikelihoodFieldRebuild(benchmark::State& state) {
  const World& w = world();
  LikelihoodField field(w.geometry, LikelihoodFieldOptions());
  for (auto _ : state) {
    field.rebuild(w.map);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_LikelihoodFieldRebuild)->Unit(benchmark::kMillisecond);

// Incremental refresh after a merge changed a window of arg × arg cells.
void BM_LikelihoodFieldUpdate(benchmark::State& state) {
  const World& w = world();
  LikelihoodField field(w.geometry, LikelihoodFieldOptions());
  field.rebuild(w.map);
  const int n = static_cast<int>(state.range(0));
  const CellWindow changed{300, 40, 300 + n, 40 + n};
  for (auto _ : state) {
    field.update(w.map, changed);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_LikelihoodFieldUpdate)->Arg(40)->Arg(200)->Unit(benchmark::kMicrosecond);

// A stored episode of 100 scans (every third pose of the loop's first side and corner).
struct Episode {
  std::vector<Pose2> odometry;
  std::vector<Scan> scans;
  Pose2 first;
};

const Episode& episode() {
  static const Episode* e = [] {
    const World& w = world();
    auto* out = new Episode();
    out->first = w.truth[0];
    for (std::size_t k = 0; k < w.scans.size() && out->scans.size() < 100; k += 3) {
      out->odometry.push_back(w.odometry[k]);
      out->scans.push_back(w.scans[k]);
    }
    return out;
  }();
  return *e;
}

void fillAligner(const Episode& e, ScanGraphAligner* aligner) {
  aligner->clear();
  for (std::size_t i = 0; i < e.scans.size(); ++i) {
    const Pose2 T_map_robot = e.first.compose(e.odometry[0].between(e.odometry[i]));
    aligner->addScan(T_map_robot, e.odometry[i], e.scans[i]);
  }
}

// One local Δ-mapping: store 100 scans in the aligner, align (ICP + pose graph), render.
void BM_LocalDeltaMapping100Scans(benchmark::State& state) {
  const World& w = world();
  const Episode& e = episode();
  ScanGraphAligner aligner{ScanGraphAlignerOptions()};
  DeltaMapRenderer renderer(w.geometry, DeltaMapRendererOptions());
  for (auto _ : state) {
    fillAligner(e, &aligner);
    aligner.align();
    renderer.render(aligner);
    benchmark::DoNotOptimize(renderer.window().x0);
  }
  state.counters["icp_attempts"] = aligner.stats().icp_attempts;
  state.counters["icp_accepted"] = aligner.stats().icp_accepted;
}
BENCHMARK(BM_LocalDeltaMapping100Scans)->Unit(benchmark::kMillisecond);

// One pairwise point-to-line ICP between consecutive stored scans (odometry guess).
void BM_PointToLineIcp(benchmark::State& state) {
  const Episode& e = episode();
  IcpOptions o;
  PointToLineIcp icp(o);
  std::vector<OrientedPoints> points(e.scans.size());
  for (std::size_t i = 0; i < e.scans.size(); ++i) {
    points[i].fromScan(e.scans[i], Pose2{}, o.point_stride, o.normal_neighbour_distance_m);
  }
  std::size_t i = 0;
  int iterations = 0, runs = 0;
  for (auto _ : state) {
    icp.setReference(points[i]);
    const IcpResult r = icp.match(points[i + 1], e.odometry[i].between(e.odometry[i + 1]));
    benchmark::DoNotOptimize(r.T_reference_query.x_m);
    iterations += r.iterations;
    ++runs;
    if (++i + 1 == points.size()) i = 0;
  }
  state.counters["iterations"] = static_cast<double>(iterations) / std::max(1, runs);
}
BENCHMARK(BM_PointToLineIcp)->Unit(benchmark::kMicrosecond);

// One loop-closure search as build-map runs it: a 7-scan submap rasterised, then a correlative
// search over ±1.3 m × ±0.25 rad (0.1 m, 0.02 rad steps) with every other query point.
void BM_CorrelativeLoopSearch(benchmark::State& state) {
  const Episode& e = episode();
  IcpOptions icp;
  std::vector<OrientedPoints> points(e.scans.size());
  for (std::size_t i = 0; i < e.scans.size(); ++i) {
    points[i].fromScan(e.scans[i], Pose2{}, icp.point_stride, icp.normal_neighbour_distance_m);
  }
  CorrelativeMatcherOptions o;
  o.window_m = 1.3;
  o.window_rad = 0.25;
  o.angle_step_rad = 0.02;
  CorrelativeMatcher matcher(o);
  const OrientedPoints* sets[7];
  Pose2 frames[7];
  for (int k = 0; k < 7; ++k) {
    sets[k] = &points[static_cast<std::size_t>(k)];
    frames[k] = e.odometry[3].between(e.odometry[static_cast<std::size_t>(k)]);
  }
  double score = 0.0;
  for (auto _ : state) {
    matcher.setReference(sets, frames, 7);
    const CorrelativeResult r = matcher.match(points[10], e.odometry[3].between(e.odometry[10]), 2);
    score = r.score;
    benchmark::DoNotOptimize(r.T_reference_query.x_m);
  }
  state.counters["score"] = score;
}
BENCHMARK(BM_CorrelativeLoopSearch)->Unit(benchmark::kMillisecond);

void BM_ScanGraphAlign100Scans(benchmark::State& state) {
  const Episode& e = episode();
  ScanGraphAligner aligner{ScanGraphAlignerOptions()};
  fillAligner(e, &aligner);
  for (auto _ : state) {
    aligner.align();
    benchmark::DoNotOptimize(aligner.alignedPose(99).x_m);
  }
}
BENCHMARK(BM_ScanGraphAlign100Scans)->Unit(benchmark::kMillisecond);

void BM_DeltaMapRender100Scans(benchmark::State& state) {
  const World& w = world();
  const Episode& e = episode();
  ScanGraphAligner aligner{ScanGraphAlignerOptions()};
  fillAligner(e, &aligner);
  aligner.align();
  DeltaMapRenderer renderer(w.geometry, DeltaMapRendererOptions());
  for (auto _ : state) {
    renderer.render(aligner);
    benchmark::DoNotOptimize(renderer.window().x0);
  }
}
BENCHMARK(BM_DeltaMapRender100Scans)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace deltamap::core

BENCHMARK_MAIN();
