#include "tools/deltamap_coverage/auction_eval.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/common/check.h"

namespace deltamap::tools {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::uint64_t splitmix(std::uint64_t* state) {
  std::uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

int goalIndex(const AuctionInstance& instance, double x, double y) {
  for (std::size_t g = 0; g < instance.goals.size(); ++g) {
    if (instance.goals[g].x_m == x && instance.goals[g].y_m == y) return static_cast<int>(g);
  }
  return -1;
}

// Robot r's view of the instance: wavefront costs from its start through its queue.
class FixedCostPlanner final : public core::AuctionPlanner {
 public:
  FixedCostPlanner(const AuctionInstance* instance, const InstanceCosts* costs, int robot)
      : instance_(instance), costs_(costs), robot_(robot) {}

  double routeCost(const core::HeldGoal* queue, int n) const {
    double sum = 0.0;
    int prev = -1;
    for (int k = 0; k < n; ++k) {
      const int g = goalIndex(*instance_, queue[k].x_m, queue[k].y_m);
      if (g < 0) return kInf;
      sum += step(prev, g);
      prev = g;
    }
    return sum;
  }
  double bidCost(const core::HeldGoal* queue, int n, double x, double y) override {
    const int g = goalIndex(*instance_, x, y);
    if (g < 0) return kInf;
    int last = -1;
    if (n > 0) last = goalIndex(*instance_, queue[n - 1].x_m, queue[n - 1].y_m);
    return routeCost(queue, n) + step(last, g);
  }
  int proposeGoals(const double* held, int held_count, int max_goals, double* xy) override {
    int n = 0;
    for (const core::PathPoint& p : instance_->goals) {
      if (n >= max_goals) break;
      bool taken = false;
      for (int k = 0; k < held_count; ++k) {
        if (held[2 * k] == p.x_m && held[2 * k + 1] == p.y_m) taken = true;
      }
      if (taken) continue;
      xy[2 * n] = p.x_m;
      xy[2 * n + 1] = p.y_m;
      ++n;
    }
    return n;
  }

 private:
  double step(int from_goal, int to_goal) const {
    if (from_goal < 0) {
      return costs_->robot_goal[static_cast<std::size_t>(robot_ * costs_->goals + to_goal)];
    }
    return costs_->goal_goal[static_cast<std::size_t>(from_goal * costs_->goals + to_goal)];
  }
  const AuctionInstance* instance_;
  const InstanceCosts* costs_;
  int robot_;
};

}  // namespace

AuctionBus::AuctionBus(const AuctionBusOptions& options, int robot_count)
    : options_(options), state_(options.seed * 0x2545f4914f6cdd1dULL + 17) {
  alive_.assign(static_cast<std::size_t>(robot_count), 1);
}

double AuctionBus::uniform() {
  return static_cast<double>(splitmix(&state_) >> 11) * (1.0 / 9007199254740992.0);
}

void AuctionBus::collect(int from, core::AuctionAgent* agent, core::TimestampUs now_us) {
  const int n = static_cast<int>(alive_.size());
  for (int i = 0; i < agent->outboxSize(); ++i) {
    const core::AuctionMessage& m = agent->outboxMessage(i);
    if (!alive(from)) continue;
    for (int to = 0; to < n; ++to) {
      if (to == from || (m.to >= 0 && m.to != to)) continue;
      ++sent_;
      if (uniform() < options_.loss_probability) {
        ++lost_;
        continue;
      }
      const double delay = options_.latency_s + options_.jitter_s * uniform();
      queue_.emplace(std::make_pair(now_us + core::secondsToUs(delay), order_++), Pending{to, m});
    }
  }
  agent->clearOutbox();
}

void AuctionBus::deliver(core::TimestampUs now_us, const std::vector<core::AuctionAgent*>& agents) {
  while (!queue_.empty() && queue_.begin()->first.first <= now_us) {
    const Pending p = queue_.begin()->second;
    queue_.erase(queue_.begin());
    if (!alive(p.to)) continue;
    core::AuctionAgent* a = agents[static_cast<std::size_t>(p.to)];
    switch (p.message.type) {
      case core::AuctionMessageType::kCall:
        a->onCall(p.message.call, now_us);
        break;
      case core::AuctionMessageType::kBid:
        a->onBid(p.message.bid, now_us);
        break;
      case core::AuctionMessageType::kAward:
        a->onAward(p.message.award, now_us);
        break;
      case core::AuctionMessageType::kAck:
        a->onAck(p.message.ack, now_us);
        break;
      case core::AuctionMessageType::kGoalStatus:
        a->onGoalStatus(p.message.status, now_us);
        break;
    }
  }
}

void computeCosts(core::WavefrontPlanner* planner, const AuctionInstance& instance,
                  InstanceCosts* costs) {
  const int n = static_cast<int>(instance.robots.size());
  const int m = static_cast<int>(instance.goals.size());
  costs->robots = n;
  costs->goals = m;
  costs->robot_goal.assign(static_cast<std::size_t>(n * m), kInf);
  costs->goal_goal.assign(static_cast<std::size_t>(m * m), kInf);
  for (int r = 0; r < n; ++r) {
    if (!planner->computeField(instance.robots[static_cast<std::size_t>(r)].x_m,
                               instance.robots[static_cast<std::size_t>(r)].y_m)) {
      continue;
    }
    for (int g = 0; g < m; ++g) {
      costs->robot_goal[static_cast<std::size_t>(r * m + g)] =
          planner->costTo(instance.goals[static_cast<std::size_t>(g)].x_m,
                          instance.goals[static_cast<std::size_t>(g)].y_m);
    }
  }
  for (int a = 0; a < m; ++a) {
    if (!planner->computeField(instance.goals[static_cast<std::size_t>(a)].x_m,
                               instance.goals[static_cast<std::size_t>(a)].y_m)) {
      continue;
    }
    for (int b = 0; b < m; ++b) {
      costs->goal_goal[static_cast<std::size_t>(a * m + b)] =
          a == b ? 0.0
                 : planner->costTo(instance.goals[static_cast<std::size_t>(b)].x_m,
                                   instance.goals[static_cast<std::size_t>(b)].y_m);
    }
  }
}

AuctionInstance randomInstance(const core::WavefrontPlanner& planner, int robots, int goals,
                               std::uint64_t seed) {
  const core::GridGeometry& g = planner.geometry();
  std::uint64_t state = seed * 0x9e3779b97f4a7c15ULL + 3;
  AuctionInstance out;
  std::vector<std::int64_t> used;
  auto draw = [&](std::vector<core::PathPoint>* into) {
    while (true) {
      const auto i =
          static_cast<std::int64_t>(splitmix(&state) % static_cast<std::uint64_t>(g.cellCount()));
      const core::CellIndex c = g.fromLinear(i);
      if (!planner.traversable(c) || std::find(used.begin(), used.end(), i) != used.end()) {
        continue;
      }
      used.push_back(i);
      core::PathPoint p;
      g.cellCenter(c, &p.x_m, &p.y_m);
      into->push_back(p);
      return;
    }
  };
  for (int r = 0; r < robots; ++r) draw(&out.robots);
  for (int k = 0; k < goals; ++k) draw(&out.goals);
  return out;
}

double hungarianCost(const InstanceCosts& costs, std::vector<int>* robot_to_goal) {
  core::HungarianSolver solver;
  return solver.solve(costs.robot_goal.data(), costs.robots, costs.goals, robot_to_goal);
}

AuctionRunResult runAuction(const AuctionInstance& instance, const InstanceCosts& costs,
                            const AuctionRunOptions& options) {
  const int n = static_cast<int>(instance.robots.size());
  const int m = static_cast<int>(instance.goals.size());
  std::vector<int> ids(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) ids[static_cast<std::size_t>(i)] = i;
  std::vector<std::unique_ptr<FixedCostPlanner>> planners;
  std::vector<std::unique_ptr<core::AuctionAgent>> owned;
  std::vector<core::AuctionAgent*> agents;
  for (int i = 0; i < n; ++i) {
    planners.push_back(std::make_unique<FixedCostPlanner>(&instance, &costs, i));
    core::AuctionOptions o = options.auction;
    o.self_id = i;
    o.team_ids = ids;
    owned.push_back(std::make_unique<core::AuctionAgent>(o, planners.back().get()));
    agents.push_back(owned.back().get());
  }
  AuctionBus bus(options.bus, n);
  AuctionRunResult result;
  std::vector<double> duplicate_since(static_cast<std::size_t>(m), -1.0);
  std::vector<int> holders(static_cast<std::size_t>(m));
  const core::TimestampUs step = core::secondsToUs(options.step_s);
  for (auto* a : agents) a->start(0);
  bool killed = false;
  for (core::TimestampUs now = 0; now <= core::secondsToUs(options.max_s); now += step) {
    const double t = core::usToSeconds(now);
    if (!killed && options.kill_robot >= 0 && t >= options.kill_at_s) {
      bus.kill(options.kill_robot);
      killed = true;
    }
    for (int i = 0; i < n; ++i) {
      if (!bus.alive(i)) continue;
      agents[static_cast<std::size_t>(i)]->tick(now);
      bus.collect(i, agents[static_cast<std::size_t>(i)], now);
    }
    bus.deliver(now, agents);
    for (int i = 0; i < n; ++i) {
      if (bus.alive(i)) bus.collect(i, agents[static_cast<std::size_t>(i)], now);
    }
    // Who holds what (by position: a re-auctioned goal has a new id but the same place).
    bool all = true;
    for (int g = 0; g < m; ++g) {
      int count = 0, holder = -1;
      for (int i = 0; i < n; ++i) {
        if (!bus.alive(i)) continue;
        const core::AuctionAgent& a = *agents[static_cast<std::size_t>(i)];
        for (int q = 0; q < a.queueLength(); ++q) {
          if (goalIndex(instance, a.queued(q).x_m, a.queued(q).y_m) == g) {
            ++count;
            holder = i;
          }
        }
      }
      holders[static_cast<std::size_t>(g)] = count == 1 ? holder : -1;
      if (count != 1) all = false;
      double& since = duplicate_since[static_cast<std::size_t>(g)];
      if (count >= 2) {
        if (since < 0.0) since = t;
        result.max_duplicate_s = std::max(result.max_duplicate_s, t - since);
      } else {
        since = -1.0;
      }
    }
    if (all && result.assigned_at_s < 0.0) result.assigned_at_s = t;
    if (!all) result.assigned_at_s = -1.0;
    if (all && t >= result.assigned_at_s + options.settle_s && (options.kill_robot < 0 || killed)) {
      break;
    }
  }
  result.holder = holders;
  result.all_assigned = result.assigned_at_s >= 0.0;
  for (int i = 0; i < n; ++i) {
    if (!bus.alive(i)) continue;
    const core::AuctionAgent& a = *agents[static_cast<std::size_t>(i)];
    std::vector<core::HeldGoal> queue;
    for (int q = 0; q < a.queueLength(); ++q) queue.push_back(a.queued(q));
    result.total_cost_m += planners[static_cast<std::size_t>(i)]->routeCost(
        queue.data(), static_cast<int>(queue.size()));
    result.goals_held += a.queueLength();
  }
  result.messages_sent = bus.sent();
  result.messages_lost = bus.lost();
  return result;
}

}  // namespace deltamap::tools
