// The distributed auction's total path cost against the Hungarian optimum on the paper's
// Fig. 4 world (config/layouts/fig4.yaml rasterised, wavefront path costs), no message loss.
// `deltamap-coverage eval-auction` runs the full 1000 instances; this runs 150 (slow label).

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "core/coverage/wavefront_planner.h"
#include "simulator/world/layout.h"
#include "simulator/world/world.h"
#include "tools/deltamap_coverage/auction_eval.h"

namespace deltamap::core {
namespace {

using tools::AuctionInstance;
using tools::AuctionRunOptions;
using tools::AuctionRunResult;
using tools::InstanceCosts;

AuctionRunOptions fastOptions() {
  AuctionRunOptions o;
  o.auction.first_epoch_delay_s = 1.0;
  o.auction.max_queue = 1;  // one goal per robot: the Hungarian's problem
  o.auction.duplicate_radius_m = 0.01;
  o.max_s = 60.0;
  return o;
}

TEST(AuctionEvaluationTest, TotalCostNearTheHungarianOptimumOnTheFig4World) {
  auto layout = sim::loadLayoutFile(DELTAMAP_SOURCE_DIR "/config/layouts/fig4.yaml");
  ASSERT_TRUE(layout.isOk()) << layout.status().toString();
  auto world = sim::World::create(*layout, 1);
  ASSERT_TRUE(world.isOk());
  WavefrontPlanner planner(world->geometry(), WavefrontPlannerOptions{});
  ASSERT_TRUE(planner.setMap(world->truth()).isOk());
  // 150 instances here (the full 1000 run by `deltamap-coverage eval-auction`).
  constexpr int kInstances = 150;
  double ratio_sum = 0.0, worst = 0.0;
  InstanceCosts costs;
  for (int k = 0; k < kInstances; ++k) {
    const int n = 3 + k % 8;
    const AuctionInstance inst = tools::randomInstance(planner, n, n, 1000 + k);
    tools::computeCosts(&planner, inst, &costs);
    std::vector<int> optimal;
    const double best = tools::hungarianCost(costs, &optimal);
    const AuctionRunResult r = tools::runAuction(inst, costs, fastOptions());
    ASSERT_TRUE(r.all_assigned) << "instance " << k;
    ASSERT_GT(best, 0.0);
    const double ratio = r.total_cost_m / best;
    EXPECT_GE(ratio, 1.0 - 1e-9);
    ratio_sum += ratio;
    worst = std::max(worst, ratio);
  }
  const double mean = ratio_sum / kInstances;
  std::printf("auction / Hungarian total path cost over %d instances: mean %.4f, worst %.4f\n",
              kInstances, mean, worst);
  RecordProperty("mean_ratio", std::to_string(mean));
  RecordProperty("worst_ratio", std::to_string(worst));
  EXPECT_LE(mean, 1.10);
}

}  // namespace
}  // namespace deltamap::core
