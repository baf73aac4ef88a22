#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <utility>
#include <vector>

#include "core/auction/auction_agent.h"
#include "core/auction/hungarian.h"
#include "core/coverage/wavefront_planner.h"
#include "core/grid/occupancy_grid.h"
#include "core/types/status.h"
#include "core/types/time.h"

namespace deltamap::tools {

// A deterministic simulated message layer between AuctionAgents (robot i has id i): each copy
// is delayed by latency + uniform jitter and lost with a probability, drawn from a seed; killed
// robots neither send nor receive. Used to evaluate the auction against the Hungarian optimum
// and to test it under loss.
struct AuctionBusOptions {
  double latency_s = 0.005;
  double jitter_s = 0.002;
  double loss_probability = 0.0;  // per message copy
  std::uint64_t seed = 1;
};

class AuctionBus {
 public:
  AuctionBus(const AuctionBusOptions& options, int robot_count);
  // Takes agent `from`'s outbox (clearing it) and queues its messages: team messages to every
  // other robot, bids and acks to their addressee.
  void collect(int from, core::AuctionAgent* agent, core::TimestampUs now_us);
  // Delivers every message due by now_us to its (live) receiver, in (time, send order).
  void deliver(core::TimestampUs now_us, const std::vector<core::AuctionAgent*>& agents);
  void kill(int robot) { alive_[static_cast<std::size_t>(robot)] = 0; }
  bool alive(int robot) const { return alive_[static_cast<std::size_t>(robot)] != 0; }
  std::uint64_t sent() const { return sent_; }
  std::uint64_t lost() const { return lost_; }

 private:
  double uniform();
  AuctionBusOptions options_;
  std::uint64_t state_;
  std::vector<std::uint8_t> alive_;
  struct Pending {
    int to;
    core::AuctionMessage message;
  };
  std::map<std::pair<core::TimestampUs, std::uint64_t>, Pending> queue_;
  std::uint64_t order_ = 0;
  std::uint64_t sent_ = 0;
  std::uint64_t lost_ = 0;
};

// One assignment problem: robot start points and goal points (map frame).
struct AuctionInstance {
  std::vector<core::PathPoint> robots;
  std::vector<core::PathPoint> goals;
};

// Wavefront path costs of an instance: robot -> goal (robots x goals) and goal -> goal.
struct InstanceCosts {
  int robots = 0;
  int goals = 0;
  std::vector<double> robot_goal;
  std::vector<double> goal_goal;
};

// Fills the costs with one wavefront per robot and per goal. Unreachable pairs are infinite.
void computeCosts(core::WavefrontPlanner* planner, const AuctionInstance& instance,
                  InstanceCosts* costs);

// Random instances on a map: robots and goals on distinct traversable cells, every goal
// reachable from every robot (the planner's map must be set).
AuctionInstance randomInstance(const core::WavefrontPlanner& planner, int robots, int goals,
                               std::uint64_t seed);

struct AuctionRunOptions {
  core::AuctionOptions auction;  // self_id and team_ids are set per robot
  AuctionBusOptions bus;
  int kill_robot = -1;  // killed at kill_at_s (simulated), -1: nobody
  double kill_at_s = 0.0;
  double max_s = 120.0;  // the run stops when every goal is held by one live robot, or here
  double step_s = 0.01;
  // After every goal is held, keep running this long to see that it stays so.
  double settle_s = 0.0;
};

struct AuctionRunResult {
  bool all_assigned = false;     // every goal held by exactly one live robot at the end
  double assigned_at_s = -1.0;   // first time that held (and kept holding until the end)
  double total_cost_m = 0.0;     // sum of the live robots' route costs (queue order)
  int goals_held = 0;            // goals held by a live robot at the end
  double max_duplicate_s = 0.0;  // longest time one goal was held by two live robots
  std::uint64_t messages_sent = 0;
  std::uint64_t messages_lost = 0;
  std::vector<int> holder;  // per goal: the live robot holding it at the end, -1 none
};

// Runs the team's AuctionAgents over the bus on an instance until every goal is held (the goals
// proposed are the instance's goals that the auctioneer does not know to be held; bids are the
// wavefront costs of the queue and of the goal after it).
AuctionRunResult runAuction(const AuctionInstance& instance, const InstanceCosts& costs,
                            const AuctionRunOptions& options);

// The Hungarian optimum of the robot -> goal costs (one goal per robot).
double hungarianCost(const InstanceCosts& costs, std::vector<int>* robot_to_goal);

}  // namespace deltamap::tools
