// Map merge benchmarks: aligning a Δ-map window against a 700 x 700 map at 5 cm (local with a
// pose prior, and global), merging it, a whole-map team merge, and the alignment suite's
// trials on the real 1165 x 945 willow-full-0.05 office (issue #13): a whole-map pair and a
// Δ-map patch with a prior.

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "core/merge/delta_merge.h"
#include "core/merge/map_aligner.h"
#include "core/merge/team_merge.h"
#include "tests/core/merge/merge_test_maps.h"
#include "tools/deltamap_align_suite/generator.h"
#include "tools/deltamap_align_suite/suite.h"

namespace deltamap::core {
namespace {

constexpr double kRes = 0.05;
constexpr int kMapSide = 700;

struct Scenario {
  TriStateGrid map;
  TriStateGrid delta;
  Pose2 truth;  // T_map_delta
  AlignmentPrior prior;
};

// A Δ-map of side x side cells seen around map point (14 m, 20 m), rotated 3° and noisy, with
// a prior off by (0.3 m, -0.2 m, 1.5°).
Scenario makeScenario(int side) {
  Scenario s;
  s.map = testing::makeWarehouse(kMapSide, kMapSide, kRes, 77);
  const GridGeometry g = GridGeometry::create({}, kRes, side, side).value();
  const double c = 0.5 * side * kRes;
  s.truth = Pose2{14.0, 20.0, 0.052}.compose(Pose2{-c, -c, 0.0});
  s.delta = testing::resample(s.map, g, s.truth);
  std::mt19937 rng(5);
  testing::corrupt(&s.delta, &rng, 0.005);
  s.prior.T_first_second = s.truth.compose(Pose2{0.3, -0.2, 0.026});
  s.prior.search_radius_m = 0.75;
  s.prior.search_angle_rad = 0.09;
  return s;
}

// Error of a result at the Δ-map centre (cells) and in rotation (degrees).
void errors(const Scenario& s, const AlignmentResult& r, double* cells, double* degrees) {
  double cx, cy, ex, ey, tx, ty;
  s.delta.geometry.gridToWorld(0.5 * s.delta.geometry.width(), 0.5 * s.delta.geometry.height(), &cx,
                               &cy);
  r.transform().transformPoint(cx, cy, &ex, &ey);
  s.truth.transformPoint(cx, cy, &tx, &ty);
  *cells = std::hypot(ex - tx, ey - ty) / kRes;
  *degrees = std::abs(normalizeAngle(r.theta_rad - s.truth.theta_rad)) * 180.0 / 3.14159265358979;
}

void BM_LocalAlignAndMerge(benchmark::State& state) {
  const Scenario s = makeScenario(static_cast<int>(state.range(0)));
  MapAligner aligner(MapAlignerOptions{});
  OccupancyGrid map(s.map.geometry, OccupancyGridOptions{});
  TimeMap time_map(s.map.geometry, TimeMapOptions{});
  if (!map.fromTriState(s.map).isOk()) state.SkipWithError("fromTriState failed");
  bool accepted = true;
  double error_cells = 0.0, error_deg = 0.0;
  for (auto _ : state) {
    Result<AlignmentResult> r = aligner.alignLocal(s.map, s.delta, s.prior);
    if (!r.isOk()) {
      state.SkipWithError(r.status().message().c_str());
      break;
    }
    accepted = accepted && r->accepted;
    errors(s, *r, &error_cells, &error_deg);
    Result<CellWindow> w = mergeDeltaMap(s.delta, r->transform(), &map, &time_map);
    benchmark::DoNotOptimize(w);
  }
  state.counters["accepted"] = accepted ? 1 : 0;
  state.counters["err_cells"] = error_cells;
  state.counters["err_deg"] = error_deg;
}
BENCHMARK(BM_LocalAlignAndMerge)->Arg(100)->Arg(200)->Unit(benchmark::kMillisecond);

void BM_GlobalAlign(benchmark::State& state) {
  const Scenario s = makeScenario(static_cast<int>(state.range(0)));
  MapAligner aligner(MapAlignerOptions{});
  bool accepted = true;
  double error_cells = 0.0, error_deg = 0.0;
  for (auto _ : state) {
    Result<AlignmentResult> r = aligner.align(s.map, s.delta);
    if (!r.isOk()) {
      state.SkipWithError(r.status().message().c_str());
      break;
    }
    accepted = accepted && r->accepted;
    errors(s, *r, &error_cells, &error_deg);
  }
  state.counters["accepted"] = accepted ? 1 : 0;
  state.counters["err_cells"] = error_cells;
  state.counters["err_deg"] = error_deg;
}
BENCHMARK(BM_GlobalAlign)->Arg(200)->Unit(benchmark::kMillisecond);

void BM_MergeDeltaMap(benchmark::State& state) {
  const Scenario s = makeScenario(static_cast<int>(state.range(0)));
  OccupancyGrid map(s.map.geometry, OccupancyGridOptions{});
  TimeMap time_map(s.map.geometry, TimeMapOptions{});
  for (auto _ : state) {
    Result<CellWindow> w = mergeDeltaMap(s.delta, s.truth, &map, &time_map);
    benchmark::DoNotOptimize(w);
  }
}
BENCHMARK(BM_MergeDeltaMap)->Arg(200)->Unit(benchmark::kMicrosecond);

void BM_TeamMergeWholeMap(benchmark::State& state) {
  const GridGeometry g = GridGeometry::create({}, kRes, kMapSide, kMapSide).value();
  OccupancyGrid own(g, OccupancyGridOptions{}), peer(g, OccupancyGridOptions{});
  TimeMap own_time(g, TimeMapOptions{}), peer_time(g, TimeMapOptions{});
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (std::int64_t i = 0; i < g.cellCount(); ++i) {
    own_time.setValue(i, unit(rng));
    peer_time.setValue(i, unit(rng));
    peer.setLogOdds(i, static_cast<std::int16_t>(unit(rng) * 400 - 200));
  }
  for (auto _ : state) {
    Result<std::int64_t> n = teamMerge(peer, peer_time, g.fullWindow(), &own, &own_time);
    benchmark::DoNotOptimize(n);
  }
}
BENCHMARK(BM_TeamMergeWholeMap)->Unit(benchmark::kMillisecond);

// The willow office as the alignment suite loads it (once).
const std::vector<tools::align_suite::Building>* willow() {
  static const std::vector<tools::align_suite::Building>* buildings = [] {
    const char* env = std::getenv("DELTAMAP_SHARED_DIR");
    tools::align_suite::BuildingSources sources =
        tools::align_suite::BuildingSources::fromSharedDir(env != nullptr ? env
                                                                          : DELTAMAP_SHARED_DIR);
    auto b = tools::align_suite::loadBuildings(sources, {"willow"}, nullptr);
    return b.isOk() ? new std::vector<tools::align_suite::Building>(std::move(b).value()) : nullptr;
  }();
  return buildings;
}

// Aligns suite trials of one kind on willow (four seeds in turn): CPU time per alignment, and
// how many were right and accepted.
void alignSuiteTrials(benchmark::State& state, tools::align_suite::CaseKind kind) {
  if (willow() == nullptr) {
    state.SkipWithError("cannot load willow-full-0.05 (set DELTAMAP_SHARED_DIR)");
    return;
  }
  std::vector<tools::align_suite::Trial> trials;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    auto t = tools::align_suite::generateTrialOfKind(*willow(), 0, kind,
                                                     tools::align_suite::NegativeKind::kNoise, 0,
                                                     seed, tools::align_suite::GeneratorOptions{});
    if (!t.isOk()) {
      state.SkipWithError(t.status().message().c_str());
      return;
    }
    trials.push_back(std::move(t).value());
  }
  const MapAligner aligner(MapAlignerOptions{});
  int runs = 0, right = 0;
  std::size_t i = 0;
  for (auto _ : state) {
    const tools::align_suite::Outcome o =
        tools::align_suite::runTrial(trials[i++ % trials.size()], aligner);
    ++runs;
    right += o.accepted && o.right;
  }
  state.counters["right_accepted"] = runs > 0 ? static_cast<double>(right) / runs : 0.0;
  state.counters["map_cells"] = static_cast<double>(trials.front().map.cells.size());
}

void BM_WillowWholeMap(benchmark::State& state) {
  alignSuiteTrials(state, tools::align_suite::CaseKind::kWholeMap);
}
BENCHMARK(BM_WillowWholeMap)->Unit(benchmark::kMillisecond);

void BM_WillowPatchWithPrior(benchmark::State& state) {
  alignSuiteTrials(state, tools::align_suite::CaseKind::kPatchWithPrior);
}
BENCHMARK(BM_WillowPatchWithPrior)->Unit(benchmark::kMillisecond);

void BM_WillowPatchNoPrior(benchmark::State& state) {
  alignSuiteTrials(state, tools::align_suite::CaseKind::kPatchNoPrior);
}
BENCHMARK(BM_WillowPatchNoPrior)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace deltamap::core

BENCHMARK_MAIN();
