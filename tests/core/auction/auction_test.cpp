// core/auction: the Hungarian baseline and the distributed auction's state machines (rotation,
// timeouts, loss, a killed robot, duplicate holders). The cost against the Hungarian optimum on
// the paper's world is in auction_evaluation_test.cpp.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include "core/auction/auction_agent.h"
#include "core/auction/hungarian.h"
#include "tests/support/allocation_counter.h"
#include "tools/deltamap_coverage/auction_eval.h"

namespace deltamap::core {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
using tools::AuctionInstance;
using tools::AuctionRunOptions;
using tools::AuctionRunResult;
using tools::InstanceCosts;

// ---------------------------------------------------------------------------------------------
// Hungarian

double bruteForce(const std::vector<double>& cost, int rows, int cols, int* pairs) {
  // Best over every injective map of the smaller side into the larger one, maximising the
  // number of finite pairs first.
  const bool t = rows > cols;
  const int n = t ? cols : rows, m = t ? rows : cols;
  std::vector<int> perm(static_cast<std::size_t>(m));
  std::iota(perm.begin(), perm.end(), 0);
  double best = kInf;
  int best_pairs = -1;
  do {
    double sum = 0.0;
    int p = 0;
    for (int i = 0; i < n; ++i) {
      const int j = perm[static_cast<std::size_t>(i)];
      const double c = t ? cost[static_cast<std::size_t>(j * cols + i)]
                         : cost[static_cast<std::size_t>(i * cols + j)];
      if (std::isfinite(c)) {
        sum += c;
        ++p;
      }
    }
    if (p > best_pairs || (p == best_pairs && sum < best)) {
      best = sum;
      best_pairs = p;
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  *pairs = best_pairs;
  return best;
}

TEST(HungarianSolverTest, MatchesBruteForceOnRandomProblems) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(0.0, 50.0);
  HungarianSolver solver;
  for (int trial = 0; trial < 300; ++trial) {
    const int rows = 1 + trial % 6, cols = 1 + (trial / 6) % 6;
    std::vector<double> cost(static_cast<std::size_t>(rows * cols));
    for (double& c : cost) c = (trial % 3 == 0 && u(rng) < 10.0) ? kInf : u(rng);
    std::vector<int> assignment;
    const double total = solver.solve(cost.data(), rows, cols, &assignment);
    int pairs = 0;
    const double expected = bruteForce(cost, rows, cols, &pairs);
    EXPECT_NEAR(total, expected, 1e-9) << rows << "x" << cols << " trial " << trial;
    // The assignment is consistent with the total: one column per row, none twice.
    double sum = 0.0;
    int made = 0;
    std::vector<int> seen(static_cast<std::size_t>(cols), 0);
    for (int i = 0; i < rows; ++i) {
      const int j = assignment[static_cast<std::size_t>(i)];
      if (j < 0) continue;
      ASSERT_LT(j, cols);
      EXPECT_EQ(seen[static_cast<std::size_t>(j)]++, 0);
      sum += cost[static_cast<std::size_t>(i * cols + j)];
      ++made;
    }
    EXPECT_NEAR(sum, total, 1e-9);
    EXPECT_EQ(made, pairs);
  }
}

TEST(HungarianSolverTest, KnownThreeByThreeAndReuseWithoutAllocation) {
  // Smallest first would take 1 + 6 + 3 = 10; the optimum is 2 + 2 + 3 = 7.
  const double cost[9] = {1, 2, 9,  //
                          2, 6, 8,  //
                          9, 9, 3};
  HungarianSolver solver;
  std::vector<int> a;
  EXPECT_DOUBLE_EQ(solver.solve(cost, 3, 3, &a), 7.0);
  EXPECT_EQ(a, (std::vector<int>{1, 0, 2}));
  testing_support::AllocationScope scope;
  EXPECT_DOUBLE_EQ(solver.solve(cost, 3, 3, &a), 7.0);
  EXPECT_EQ(scope.count(), 0);
}

// ---------------------------------------------------------------------------------------------
// The auction on hand-made instances (straight-line costs)

InstanceCosts euclideanCosts(const AuctionInstance& inst) {
  InstanceCosts c;
  c.robots = static_cast<int>(inst.robots.size());
  c.goals = static_cast<int>(inst.goals.size());
  for (const PathPoint& r : inst.robots) {
    for (const PathPoint& g : inst.goals)
      c.robot_goal.push_back(std::hypot(r.x_m - g.x_m, r.y_m - g.y_m));
  }
  for (const PathPoint& a : inst.goals) {
    for (const PathPoint& b : inst.goals)
      c.goal_goal.push_back(std::hypot(a.x_m - b.x_m, a.y_m - b.y_m));
  }
  return c;
}

AuctionInstance randomEuclidean(int robots, int goals, std::mt19937* rng) {
  std::uniform_real_distribution<double> u(0.5, 34.5);
  AuctionInstance inst;
  for (int i = 0; i < robots; ++i) inst.robots.push_back({u(*rng), u(*rng)});
  for (int i = 0; i < goals; ++i) inst.goals.push_back({u(*rng), u(*rng)});
  return inst;
}

AuctionRunOptions fastOptions() {
  AuctionRunOptions o;
  o.auction.first_epoch_delay_s = 1.0;
  o.auction.max_queue = 1;
  // Random goals may lie closer than the default 1 m and are still distinct places here.
  o.auction.duplicate_radius_m = 0.01;
  o.max_s = 60.0;
  return o;
}

TEST(AuctionAgentTest, EachGoalGoesToItsNearestRobotWithoutLoss) {
  AuctionInstance inst;
  inst.robots = {{1.0, 1.0}, {20.0, 1.0}, {1.0, 30.0}};
  inst.goals = {{2.0, 29.0}, {3.0, 2.0}, {19.0, 3.0}};
  const InstanceCosts costs = euclideanCosts(inst);
  const AuctionRunResult r = tools::runAuction(inst, costs, fastOptions());
  ASSERT_TRUE(r.all_assigned);
  EXPECT_EQ(r.holder, (std::vector<int>{2, 0, 1}));
  std::vector<int> optimal;
  EXPECT_NEAR(r.total_cost_m, tools::hungarianCost(costs, &optimal), 1e-9);
  // One epoch: calls at 1 s, bids for 0.3 s, awards and acks a few ms later.
  EXPECT_GT(r.assigned_at_s, 1.3);
  EXPECT_LT(r.assigned_at_s, 1.4);
}

TEST(AuctionAgentTest, RegretOrderBeatsGreedyWhereGreedyIsWrong) {
  // Robot 0 is nearest to both goals; greedy would give it goal A (cost 1) and leave goal B to
  // robot 1 (cost 10): 11. Regret first gives B to robot 0 (2) and A to robot 1 (3): 5.
  AuctionInstance inst;
  inst.robots = {{0.0, 0.0}, {30.0, 0.0}};
  inst.goals = {{1.0, 0.0}, {0.0, 2.0}};
  InstanceCosts c;
  c.robots = 2;
  c.goals = 2;
  c.robot_goal = {1.0, 2.0, 3.0, 10.0};
  c.goal_goal = {0.0, 2.2, 2.2, 0.0};
  const AuctionRunResult r = tools::runAuction(inst, c, fastOptions());
  ASSERT_TRUE(r.all_assigned);
  EXPECT_EQ(r.holder, (std::vector<int>{1, 0}));
  EXPECT_DOUBLE_EQ(r.total_cost_m, 5.0);
}

// A planner for agents driven by hand: one goal nobody can reach (calls go out, no bids).
struct UnreachablePlanner final : AuctionPlanner {
  double bidCost(const HeldGoal*, int, double, double) override { return kInf; }
  int proposeGoals(const double*, int, int, double* xy) override {
    xy[0] = 5.0;
    xy[1] = 5.0;
    return 1;
  }
};

// Drives agents by hand in 10 ms steps over a bus; records which epoch each robot ran when.
struct ManualTeam {
  std::vector<UnreachablePlanner> planners;
  std::vector<std::unique_ptr<AuctionAgent>> agents;
  std::vector<AuctionAgent*> raw;
  tools::AuctionBus bus;
  std::vector<std::pair<double, int>> epoch_starts;  // (time, robot)
  explicit ManualTeam(int n, double loss = 0.0)
      : planners(static_cast<std::size_t>(n)), bus({0.005, 0.002, loss, 9}, n) {
    std::vector<int> ids(static_cast<std::size_t>(n));
    std::iota(ids.begin(), ids.end(), 0);
    for (int i = 0; i < n; ++i) {
      AuctionOptions o;
      o.self_id = i;
      o.team_ids = ids;
      agents.push_back(std::make_unique<AuctionAgent>(o, &planners[static_cast<std::size_t>(i)]));
      raw.push_back(agents.back().get());
      agents.back()->start(0);
    }
  }
  void run(double from_s, double to_s, int kill = -1, double kill_at = 0.0) {
    for (TimestampUs now = secondsToUs(from_s); now < secondsToUs(to_s); now += 10000) {
      if (kill >= 0 && usToSeconds(now) >= kill_at) bus.kill(kill);
      for (std::size_t i = 0; i < raw.size(); ++i) {
        if (!bus.alive(static_cast<int>(i))) continue;
        const std::uint64_t before = raw[i]->counters().epochs_run;
        raw[i]->tick(now);
        if (raw[i]->counters().epochs_run > before) {
          epoch_starts.emplace_back(usToSeconds(now), static_cast<int>(i));
        }
        bus.collect(static_cast<int>(i), raw[i], now);
      }
      bus.deliver(now, raw);
    }
  }
};

TEST(AuctionAgentTest, TheAuctioneerRoleRotates) {
  ManualTeam team(3);
  team.run(0.0, 65.0);
  // Epochs every 10 s from 1 s, by robots 0, 1, 2, 0, 1, 2, 0.
  ASSERT_EQ(team.epoch_starts.size(), 7u);
  for (std::size_t k = 0; k < team.epoch_starts.size(); ++k) {
    EXPECT_EQ(team.epoch_starts[k].second, static_cast<int>(k % 3));
    // Each turn starts one interval after the previous call was heard (+ latency).
    EXPECT_NEAR(team.epoch_starts[k].first, 1.0 + 10.0 * k, 0.01 * (k + 1));
  }
  for (const AuctionAgent* a : team.raw) {
    EXPECT_EQ(a->heardEpoch(), 6);
    EXPECT_FALSE(a->auctioneering());
  }
  EXPECT_EQ(team.raw[0]->counters().goals_unassigned, 3u);  // nobody could reach its goals
}

TEST(AuctionAgentTest, ADeadRobotsTurnPassesToTheNext) {
  ManualTeam team(3);
  team.run(0.0, 65.0, /*kill=*/1, /*kill_at=*/5.0);
  // Robot 1's turns (11 s, 41 s) pass; robot 2 runs its own at 21 s and 51 s, robot 0 at 31 s.
  std::vector<int> who;
  for (const auto& e : team.epoch_starts) who.push_back(e.second);
  EXPECT_EQ(who, (std::vector<int>{0, 2, 0, 2, 0}));
  double worst_gap = 0.0;
  for (std::size_t k = 1; k < team.epoch_starts.size(); ++k) {
    worst_gap = std::max(worst_gap, team.epoch_starts[k].first - team.epoch_starts[k - 1].first);
  }
  EXPECT_LT(worst_gap, 20.0 + 0.1);  // at most one dead turn between two epochs
}

TEST(AuctionAgentTest, LossAndAKilledRobotStillAssignEveryGoalToALiveRobot) {
  // 30 % of all message copies lost; one robot killed in the middle of the first epoch (its
  // auctioneer, while bids come in) or right after it won a goal. 5 robots, 5 goals.
  double worst_s = 0.0, worst_duplicate_s = 0.0, sum_s = 0.0;
  int runs = 0;
  for (int seed = 1; seed <= 40; ++seed) {
    std::mt19937 rng(static_cast<unsigned>(seed));
    const AuctionInstance inst = randomEuclidean(5, 5, &rng);
    const InstanceCosts costs = euclideanCosts(inst);
    AuctionRunOptions o = fastOptions();
    o.auction.max_queue = 2;  // 4 live robots for 5 goals
    o.bus.loss_probability = 0.3;
    o.bus.seed = static_cast<std::uint64_t>(seed);
    o.kill_robot = seed % 2 == 0 ? 0 : static_cast<int>(rng() % 5);
    o.kill_at_s = seed % 2 == 0 ? 1.15 : 1.36;
    o.max_s = 120.0;
    o.settle_s = 10.0;
    const AuctionRunResult r = tools::runAuction(inst, costs, o);
    ASSERT_TRUE(r.all_assigned) << "seed " << seed;
    for (int holder : r.holder) {
      EXPECT_GE(holder, 0);
      EXPECT_NE(holder, o.kill_robot);
    }
    worst_s = std::max(worst_s, r.assigned_at_s);
    worst_duplicate_s = std::max(worst_duplicate_s, r.max_duplicate_s);
    sum_s += r.assigned_at_s;
    ++runs;
    EXPECT_GT(r.messages_lost, r.messages_sent / 5);
  }
  // A goal whose holder died is free once its lease (7 s) runs out and is auctioned at the next
  // live robot's turn (10 s apart, 20 s across a dead robot's turn); an epoch's 4 rounds all
  // failing under 30 % loss pushes it one more turn. Here: at most 32 s over 40 runs.
  EXPECT_LT(worst_s, 45.0);
  EXPECT_LT(worst_duplicate_s, 7.0);
  std::printf(
      "30%% loss + killed robot, %d runs: every goal held by one live robot after "
      "%.2f s on average, %.2f s at worst; longest duplicate %.2f s\n",
      runs, sum_s / runs, worst_s, worst_duplicate_s);
  RecordProperty("worst_assignment_s", std::to_string(worst_s));
}

// Routes messages between hand-driven agents, dropping those a filter refuses.
struct Router {
  std::vector<AuctionAgent*> agents;
  std::function<bool(int from, int to, const AuctionMessage&)> drop = nullptr;
  void step(TimestampUs now) {
    for (auto* a : agents) a->tick(now);
    for (int round = 0; round < 4; ++round) {
      for (std::size_t from = 0; from < agents.size(); ++from) {
        AuctionAgent* a = agents[from];
        std::vector<AuctionMessage> out;
        for (int i = 0; i < a->outboxSize(); ++i) out.push_back(a->outboxMessage(i));
        a->clearOutbox();
        for (const AuctionMessage& m : out) {
          for (std::size_t to = 0; to < agents.size(); ++to) {
            if (to == from || (m.to >= 0 && m.to != static_cast<int>(to))) continue;
            if (drop && drop(static_cast<int>(from), static_cast<int>(to), m)) continue;
            AuctionAgent* b = agents[to];
            switch (m.type) {
              case AuctionMessageType::kCall:
                b->onCall(m.call, now);
                break;
              case AuctionMessageType::kBid:
                b->onBid(m.bid, now);
                break;
              case AuctionMessageType::kAward:
                b->onAward(m.award, now);
                break;
              case AuctionMessageType::kAck:
                b->onAck(m.ack, now);
                break;
              case AuctionMessageType::kGoalStatus:
                b->onGoalStatus(m.status, now);
                break;
            }
          }
        }
      }
    }
  }
};

// Every robot can reach the single goal; robot 1 is cheapest, then robot 2.
struct OneGoalPlanner final : AuctionPlanner {
  double cost;
  explicit OneGoalPlanner(double c) : cost(c) {}
  double bidCost(const HeldGoal*, int n, double, double) override { return n > 0 ? kInf : cost; }
  int proposeGoals(const double* held, int held_count, int, double* xy) override {
    if (held_count > 0 && held[0] == 7.0) return 0;
    xy[0] = 7.0;
    xy[1] = 8.0;
    return 1;
  }
};

TEST(AuctionAgentTest, TwoHoldersOfOneGoalResolveToTheLaterAward) {
  OneGoalPlanner p0(9.0), p1(1.0), p2(2.0);
  AuctionOptions o;
  o.team_ids = {0, 1, 2};
  o.first_epoch_delay_s = 0.0;
  o.self_id = 0;
  AuctionAgent a0(o, &p0);
  o.self_id = 1;
  AuctionAgent a1(o, &p1);
  o.self_id = 2;
  AuctionAgent a2(o, &p2);
  for (auto* a : {&a0, &a1, &a2}) a->start(0);
  Router router;
  router.agents = {&a0, &a1, &a2};
  // Robot 1 wins round 0, but nothing it sends arrives (acks, goal statuses) and it misses the
  // round-1 call: robot 0 gives the goal to robot 2 in round 1.
  router.drop = [](int from, int to, const AuctionMessage& m) {
    if (from == 1) return m.type != AuctionMessageType::kBid;
    if (to == 1 && m.type == AuctionMessageType::kCall && m.call.round >= 1) return true;
    if (to == 1 && m.type == AuctionMessageType::kAward && m.award.round >= 1) return true;
    if (to == 1 && m.type == AuctionMessageType::kGoalStatus) return true;
    return false;
  };
  TimestampUs now = 0;
  for (; now < secondsToUs(1.3); now += 10000) router.step(now);
  ASSERT_EQ(a1.queueLength(), 1);  // robot 1 took it in round 0
  ASSERT_EQ(a2.queueLength(), 0);
  for (; now < secondsToUs(2.5); now += 10000) router.step(now);
  ASSERT_EQ(a2.queueLength(), 1);  // round 1 went to robot 2
  EXPECT_EQ(a2.queued(0).round, 1);
  EXPECT_EQ(a1.queueLength(), 1);  // two holders for now
  // Robot 2's lease renewals (every 2 s) reach robot 1, which yields to the later round.
  router.drop = [](int from, int, const AuctionMessage& m) {
    return from == 1 && m.type != AuctionMessageType::kBid;
  };
  for (; now < secondsToUs(5.0); now += 10000) router.step(now);
  EXPECT_EQ(a1.queueLength(), 0);
  EXPECT_EQ(a1.counters().goals_superseded, 1u);
  EXPECT_EQ(a2.queueLength(), 1);
}

TEST(AuctionAgentTest, QueuedBidsPriceTheQueueAndCapacityIsKept) {
  // Two robots, three goals in a row near robot 0: with a queue of 2, robot 0 takes two.
  AuctionInstance inst;
  inst.robots = {{0.0, 0.0}, {30.0, 0.0}};
  inst.goals = {{1.0, 0.0}, {2.0, 0.0}, {29.0, 0.0}};
  const InstanceCosts costs = euclideanCosts(inst);
  AuctionRunOptions o = fastOptions();
  o.auction.max_queue = 2;
  const AuctionRunResult r = tools::runAuction(inst, costs, o);
  ASSERT_TRUE(r.all_assigned);
  EXPECT_EQ(r.holder, (std::vector<int>{0, 0, 1}));
  EXPECT_NEAR(r.total_cost_m, 1.0 + 1.0 + 1.0, 1e-9);
  // With a queue of one, a third goal has no taker.
  o.auction.max_queue = 1;
  o.max_s = 15.0;
  const AuctionRunResult one = tools::runAuction(inst, costs, o);
  EXPECT_FALSE(one.all_assigned);
  EXPECT_EQ(one.goals_held, 2);
}

TEST(AuctionAgentTest, MessagesAndTimeoutsAllocateNothing) {
  OneGoalPlanner p0(9.0), p1(1.0);
  AuctionOptions o;
  o.team_ids = {0, 1};
  o.first_epoch_delay_s = 0.0;
  o.self_id = 0;
  AuctionAgent a0(o, &p0);
  o.self_id = 1;
  AuctionAgent a1(o, &p1);
  a0.start(0);
  a1.start(0);
  AuctionCall call;
  call.auctioneer_id = 0;
  call.epoch = 3;
  call.goal_id = 4;
  call.x_m = 7.0;
  call.y_m = 8.0;
  AuctionAward award;
  award.auctioneer_id = 0;
  award.epoch = 3;
  award.goal_id = 4;
  award.winner_id = 1;
  award.x_m = 7.0;
  award.y_m = 8.0;
  GoalStatus status;
  status.robot_id = 1;
  status.owner_id = 0;
  status.goal_id = 9;
  status.state = GoalState::kActive;
  testing_support::AllocationScope scope;
  for (TimestampUs now = 0; now < secondsToUs(30.0); now += 10000) {
    a0.tick(now);
    a1.tick(now);
    if (now == secondsToUs(12.0)) {
      a1.onCall(call, now);
      a1.onAward(award, now);
      a0.onGoalStatus(status, now);
    }
    a0.clearOutbox();
    a1.clearOutbox();
  }
  EXPECT_EQ(scope.count(), 0);
  EXPECT_EQ(a1.counters().goals_won, 2u);  // its own epoch's goal at 10 s and the award
  EXPECT_GT(a0.counters().epochs_run, 0u);
}

}  // namespace
}  // namespace deltamap::core
