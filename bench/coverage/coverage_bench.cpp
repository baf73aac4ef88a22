// Coverage and allocation on the paper's 700 x 700 Fig. 4 world (config/layouts/fig4.yaml):
// goal extraction from the time-map, a robot's bids (one wavefront), the wavefront and a path,
// and the auction against the Hungarian optimum with and without message loss.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "core/auction/hungarian.h"
#include "core/coverage/coverage_goals.h"
#include "core/coverage/wavefront_planner.h"
#include "core/grid/time_map.h"
#include "simulator/world/layout.h"
#include "simulator/world/world.h"
#include "tools/deltamap_coverage/auction_eval.h"

#ifndef DELTAMAP_SOURCE_DIR
#error "DELTAMAP_SOURCE_DIR must be defined"
#endif

namespace deltamap::core {
namespace {

// The rasterised Fig. 4 world, its planner and a time-map whose upper half is stale.
struct Fig4 {
  TriStateGrid map;
  std::unique_ptr<WavefrontPlanner> planner;
  std::unique_ptr<TimeMap> time_map;
  std::vector<std::uint8_t> free_cells;
  Fig4() {
    auto layout = sim::loadLayoutFile(DELTAMAP_SOURCE_DIR "/config/layouts/fig4.yaml");
    auto world = sim::World::create(*layout, 1);
    map = world->truth();
    planner = std::make_unique<WavefrontPlanner>(map.geometry, WavefrontPlannerOptions{});
    (void)planner->setMap(map);
    time_map = std::make_unique<TimeMap>(map.geometry, TimeMapOptions{});
    free_cells.resize(map.cells.size());
    for (std::size_t i = 0; i < map.cells.size(); ++i) {
      free_cells[i] = map.cells[i] == static_cast<std::uint8_t>(CellState::kFree);
    }
  }
  // Stale (value 0.1) where y > split_m, fresh below.
  void staleAbove(double split_m) {
    for (std::int64_t i = 0; i < map.geometry.cellCount(); ++i) {
      double x, y;
      map.geometry.cellCenter(map.geometry.fromLinear(i), &x, &y);
      time_map->setValue(i, y > split_m ? 0.1 : 1.0);
    }
  }
};

Fig4& fig4() {
  static Fig4 world;
  return world;
}

void BM_CoverageGoals700(benchmark::State& state) {
  Fig4& w = fig4();
  w.staleAbove(state.range(0) == 0 ? -1.0 : 17.5);  // 0: all stale (worst case), 1: half
  CoverageGoals goals(w.map.geometry, CoverageGoalsOptions{});
  std::vector<CoverageGoal> out;
  out.reserve(16);
  for (auto _ : state) {
    auto n = goals.compute(*w.time_map, w.free_cells.data(), w.planner->traversableMask(), 3,
                           nullptr, 0, &out);
    benchmark::DoNotOptimize(n);
  }
  state.counters["goals"] = static_cast<double>(out.size());
  state.counters["skeleton_candidates"] = static_cast<double>(goals.candidateCount());
}
BENCHMARK(BM_CoverageGoals700)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_WavefrontField700(benchmark::State& state) {
  Fig4& w = fig4();
  for (auto _ : state) benchmark::DoNotOptimize(w.planner->computeField(2.5, 2.5));
  state.counters["settled_cells"] = static_cast<double>(w.planner->settledCells());
}
BENCHMARK(BM_WavefrontField700)->Unit(benchmark::kMillisecond);

void BM_WavefrontFieldAndPath700(benchmark::State& state) {
  Fig4& w = fig4();
  Path path;
  w.planner->reservePath(&path);
  for (auto _ : state) {
    w.planner->computeField(32.5, 32.5);
    benchmark::DoNotOptimize(w.planner->extractPath(2.5, 2.5, false, &path));
  }
  state.counters["waypoints"] = static_cast<double>(path.points.size());
  state.counters["cost_m"] = path.cost_m;
}
BENCHMARK(BM_WavefrontFieldAndPath700)->Unit(benchmark::kMillisecond);

void BM_PlannerSetMap700(benchmark::State& state) {
  Fig4& w = fig4();
  for (auto _ : state) benchmark::DoNotOptimize(w.planner->setMap(w.map));
}
BENCHMARK(BM_PlannerSetMap700)->Unit(benchmark::kMillisecond);

// One robot's share of an allocation round: extracting the goals (the auctioneer) and pricing
// them (every robot: one wavefront from itself, a lookup per goal), then the Hungarian on the
// team's 3 x 3 prices for comparison.
void BM_GoalsAndBids700(benchmark::State& state) {
  Fig4& w = fig4();
  w.staleAbove(17.5);
  CoverageGoals goals(w.map.geometry, CoverageGoalsOptions{});
  std::vector<CoverageGoal> out;
  out.reserve(16);
  HungarianSolver hungarian;
  std::vector<int> assignment;
  const double robots[3][2] = {{2.5, 2.5}, {17.5, 17.5}, {32.5, 2.5}};
  double prices[9];
  for (auto _ : state) {
    (void)goals.compute(*w.time_map, w.free_cells.data(), w.planner->traversableMask(), 3, nullptr,
                        0, &out);
    for (int r = 0; r < 3; ++r) {
      w.planner->computeField(robots[r][0], robots[r][1]);
      for (int g = 0; g < 3; ++g) {
        prices[r * 3 + g] = g < static_cast<int>(out.size())
                                ? w.planner->costTo(out[g].x_m, out[g].y_m)
                                : std::numeric_limits<double>::infinity();
      }
    }
    benchmark::DoNotOptimize(hungarian.solve(prices, 3, 3, &assignment));
  }
  state.SetLabel(
      "goals + 3 robots' bid fields + Hungarian 3x3 (one CPU; robots price in parallel)");
}
BENCHMARK(BM_GoalsAndBids700)->Unit(benchmark::kMillisecond);

// The auction (state machines over a simulated message layer) on random Fig. 4 instances,
// 3..10 robots and as many goals: total path cost over the Hungarian optimum, and the
// allocation latency in simulated time from the first call (1 s) until every goal is held.
// Arg: loss percent. Counters are means (and worst) over the instances.
void BM_AuctionVersusHungarian(benchmark::State& state) {
  Fig4& w = fig4();
  const double loss = static_cast<double>(state.range(0)) / 100.0;
  constexpr int kInstances = 40;
  double ratio_sum = 0.0, ratio_max = 0.0, latency_sum = 0.0, latency_max = 0.0;
  int done = 0, failed = 0;
  for (auto _ : state) {
    tools::InstanceCosts costs;
    for (int k = 0; k < kInstances; ++k) {
      const int n = 3 + k % 8;
      const tools::AuctionInstance inst = tools::randomInstance(*w.planner, n, n, 5000 + k);
      tools::computeCosts(w.planner.get(), inst, &costs);
      std::vector<int> optimal;
      const double best = tools::hungarianCost(costs, &optimal);
      tools::AuctionRunOptions o;
      o.auction.first_epoch_delay_s = 1.0;
      o.auction.max_queue = 1;
      o.auction.duplicate_radius_m = 0.01;
      o.bus.loss_probability = loss;
      o.bus.seed = static_cast<std::uint64_t>(k + 1);
      o.max_s = 120.0;
      const tools::AuctionRunResult r = tools::runAuction(inst, costs, o);
      if (!r.all_assigned) {
        ++failed;
        continue;
      }
      const double ratio = r.total_cost_m / best;
      ratio_sum += ratio;
      ratio_max = std::max(ratio_max, ratio);
      latency_sum += r.assigned_at_s - 1.0;
      latency_max = std::max(latency_max, r.assigned_at_s - 1.0);
      ++done;
    }
  }
  state.counters["instances"] = done;
  state.counters["unassigned_runs"] = failed;
  state.counters["cost_ratio_mean"] = done > 0 ? ratio_sum / done : 0.0;
  state.counters["cost_ratio_worst"] = ratio_max;
  state.counters["latency_s_mean"] = done > 0 ? latency_sum / done : 0.0;
  state.counters["latency_s_worst"] = latency_max;
}
BENCHMARK(BM_AuctionVersusHungarian)->Arg(0)->Arg(30)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace
}  // namespace deltamap::core

BENCHMARK_MAIN();
