#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <vector>

#include "core/auction/auction_messages.h"
#include "core/types/status.h"
#include "core/types/time.h"

namespace deltamap::core {

// Limits of the fixed-capacity tables (no allocation after construction).
constexpr int kMaxTeam = 32;
constexpr int kMaxEpochGoals = 32;
constexpr int kMaxQueue = 8;
constexpr int kMaxLeases = 128;

struct AuctionOptions {
  int self_id = 0;
  // The rotation: robot ids in the order they take the auctioneer's role (epoch e is run by
  // team_ids[e % n]). Must contain self_id; ids 0..255, no repeats.
  std::vector<int> team_ids = {0};
  // A new epoch (one auctioneer's round of goals) every epoch_interval_s after the previous one
  // was heard; the next robot of the rotation runs it. A robot that heard nothing of an epoch
  // waits one more interval per robot between them (dead robots' turns pass by themselves).
  double epoch_interval_s = 10.0;
  // After start(), rotation[k] runs epoch k after first_epoch_delay_s + k * interval unless it
  // hears an epoch first.
  double first_epoch_delay_s = 1.0;
  int bid_timeout_ms = 300;  // bids are collected for this long after the calls
  // Each call is sent this many times, evenly spread over the bid window (bidders answer every
  // copy; the latest bid counts), so one lost call or bid does not cost the best bidder its goal.
  int call_repeats = 3;
  int ack_timeout_ms = 300;    // an award is re-sent after this long without an ack
  int max_award_attempts = 4;  // sends of one award before the winner counts as silent
  int max_rounds = 4;          // announcements of an epoch's unassigned goals
  int max_queue = 2;           // a robot bids only while it holds fewer goals than this
  int max_goals_per_epoch = 16;
  // A held goal is a lease: its holder re-publishes it every renew_period_s; one not heard of
  // for lease_s is free again (its holder is silent or dead), so it can be auctioned anew.
  double renew_period_s = 2.0;
  double lease_s = 7.0;
  // After abandoning a goal (no path, blocked), the robot does not bid for goals within
  // abandon_radius_m of it for abandon_cooldown_s.
  double abandon_radius_m = 2.0;
  double abandon_cooldown_s = 60.0;
  // Two goals this close are one place: when messages were lost, two auctioneers may have
  // auctioned it twice; the goal auctioned first (epoch, then auctioneer id, then goal id) is
  // kept and the other holder drops its own.
  double duplicate_radius_m = 1.0;
  // Goals reached (by anyone, as heard) count as held for this long, so the next auctioneers do
  // not send a robot back where one just looked (their own time-maps may not know it yet).
  double recently_reached_s = 120.0;
  // A goal that no robot bid for in any round of its epoch (nobody has a path to it) counts as
  // held for this long, so the next auctioneers do not keep proposing it.
  double no_taker_cooldown_s = 120.0;
  Status validate() const;
};

// A goal as the robot holds it.
struct HeldGoal {
  std::int32_t owner_id = 0;  // auctioneer that numbered it
  std::int32_t goal_id = 0;
  std::int16_t round = 0;
  std::int32_t epoch = 0;
  double x_m = 0.0;
  double y_m = 0.0;
  double cost_m = 0.0;  // the winning bid
  TimestampUs since_us = 0;
};

// A goal someone in the team holds, as this robot last heard (for goal proposals).
struct GoalLease {
  std::int32_t holder_id = -1;
  std::int32_t owner_id = 0;
  std::int32_t goal_id = 0;
  std::int16_t round = 0;
  double x_m = 0.0;
  double y_m = 0.0;
  TimestampUs expires_us = 0;
};

// What the auction asks of the robot: prices and goals. Both are called synchronously from the
// agent's methods.
class AuctionPlanner {
 public:
  virtual ~AuctionPlanner() = default;
  // This robot's bid for a goal at (x, y) after the goals it holds (queue[0] being the one it
  // drives to): its path cost plus the cost of its queue. +infinity: cannot reach it (no bid).
  virtual double bidCost(const HeldGoal* queue, int queue_length, double x_m, double y_m) = 0;
  // Goals to auction now (this robot is the auctioneer), at most max_goals, written to xy
  // (x0, y0, x1, y1, ...); held (x, y pairs) are goals the team already holds. Returns the count.
  virtual int proposeGoals(const double* held_xy, int held_count, int max_goals, double* xy) = 0;
};

// Counters of one agent (health and evaluation).
struct AuctionCounters {
  std::uint64_t epochs_run = 0;
  std::uint64_t epochs_aborted = 0;  // a later epoch was heard while running one
  std::uint64_t goals_announced = 0;
  std::uint64_t goals_assigned = 0;    // acknowledged awards (this robot the auctioneer)
  std::uint64_t goals_unassigned = 0;  // dropped at the end of an epoch without a winner
  std::uint64_t awards_resent = 0;
  std::uint64_t bids_sent = 0;
  std::uint64_t goals_won = 0;
  std::uint64_t goals_declined = 0;
  std::uint64_t goals_superseded = 0;  // dropped: a later award gave it to another robot
  std::uint64_t goals_reached = 0;
  std::uint64_t goals_abandoned = 0;
  std::uint64_t messages_ignored = 0;  // not for us, stale, or from outside the team
};

// The paper's distributed auction (§4.1, after its [14]) as a pure state machine: every robot
// runs one; time only enters as arguments. Epochs rotate the auctioneer's role through the team:
// the epoch's auctioneer asks its planner for goals (the coverage goals not held), announces
// each (AuctionCall), collects bids for bid_timeout_ms, awards every goal to its lowest bidder,
// one goal per robot per round, the goal with the largest regret (runner-up minus best bid)
// first, and re-sends each award until the winner acknowledges; goals without a winner are
// announced again in the next round. Bidders price goals from the end of their queue. Every
// step has a timeout: a lost call is re-announced, a lost award re-sent, a silent winner
// excluded, a dead auctioneer's turn passes to the next robot, and goals held by a robot that
// fell silent are freed when their lease runs out. When two robots believe they hold one goal,
// the later award round keeps it. Allocates nothing after construction.
class AuctionAgent {
 public:
  AuctionAgent(const AuctionOptions& options, AuctionPlanner* planner);

  const AuctionOptions& options() const { return options_; }
  int selfId() const { return options_.self_id; }

  // Joins the rotation at now_us (the robot starts covering).
  void start(TimestampUs now_us);
  bool started() const { return started_; }
  // Drives every timeout; call often (every scan). Messages go to the outbox.
  void tick(TimestampUs now_us);
  // Messages from team mates (the transport validated them; own messages are ignored).
  void onCall(const AuctionCall& call, TimestampUs now_us);
  void onBid(const AuctionBid& bid, TimestampUs now_us);
  void onAward(const AuctionAward& award, TimestampUs now_us);
  void onAck(const AuctionAck& ack, TimestampUs now_us);
  void onGoalStatus(const GoalStatus& status, TimestampUs now_us);

  // The robot's queue: goals it won, in the order it drives to them.
  int queueLength() const { return queue_length_; }
  const HeldGoal& queued(int i) const { return queue_[static_cast<std::size_t>(i)]; }
  const HeldGoal* activeGoal() const { return queue_length_ > 0 ? &queue_[0] : nullptr; }
  // The robot reached (covered) its active goal, or queued goal `index`: removed and announced
  // as reached (others will not propose goals near it for recently_reached_s).
  void goalReached(TimestampUs now_us) { completeGoal(0, now_us); }
  void completeGoal(int index, TimestampUs now_us);
  // The robot gives up queued goal `index` (no path, blocked): removed and announced as
  // abandoned; it does not bid near it for abandon_cooldown_s.
  void abandonGoal(int index, TimestampUs now_us);

  // Outgoing messages since the last clearOutbox(), in order.
  int outboxSize() const { return outbox_size_; }
  const AuctionMessage& outboxMessage(int i) const { return outbox_[static_cast<std::size_t>(i)]; }
  void clearOutbox() { outbox_size_ = 0; }
  std::uint64_t outboxOverflows() const { return outbox_overflows_; }

  // Goals held by others as last heard (live leases), by this robot, reached within
  // recently_reached_s, and without a taker within no_taker_cooldown_s: x, y pairs into xy
  // (capacity 2 * max_points). Returns the count.
  int heldGoals(TimestampUs now_us, double* xy, int max_points) const;
  // True while this robot runs an epoch as auctioneer.
  bool auctioneering() const { return session_.active; }
  int heardEpoch() const { return heard_epoch_; }
  const AuctionCounters& counters() const { return counters_; }

 private:
  enum class GoalPhase : std::uint8_t { kOpen, kAwarded, kAssigned };
  struct EpochGoal {
    std::int32_t goal_id = 0;
    double x_m = 0.0, y_m = 0.0;
    GoalPhase phase = GoalPhase::kOpen;
    int winner_rank = -1;
    double winning_cost = 0.0;
    int award_attempts = 0;
    bool any_bid = false;                 // some robot bid for it in some round
    std::uint32_t excluded = 0;           // ranks that declined it or fell silent on it
    std::array<double, kMaxTeam> bids{};  // by rank, this round; +inf: none
  };
  struct Session {
    bool active = false;
    bool bidding = false;  // collecting bids (else awaiting acks)
    std::int32_t epoch = 0;
    std::int16_t round = 0;
    TimestampUs deadline_us = 0;
    TimestampUs repeat_us = 0;  // next copy of the calls
    int repeats_left = 0;
    std::uint32_t silent = 0;  // ranks that never acknowledged in this epoch
    int goal_count = 0;
    std::array<EpochGoal, kMaxEpochGoals> goals{};
  };

  int rankOf(int id) const;
  void push(const AuctionMessage& m);
  void heardEpoch(std::int32_t epoch, TimestampUs now_us);
  void startEpoch(std::int32_t epoch, TimestampUs now_us);
  void announce(TimestampUs now_us);
  void sendCalls();
  void award(TimestampUs now_us);
  void sendAward(const EpochGoal& g, TimestampUs now_us);
  void acknowledgeTimeouts(TimestampUs now_us);
  void finishRoundOrEpoch(TimestampUs now_us);
  void endEpoch();
  void bidFor(const AuctionCall& call, TimestampUs now_us);
  int findQueued(std::int32_t owner_id, std::int32_t goal_id) const;
  void removeQueued(int index);
  bool acceptAward(const AuctionAward& award, TimestampUs now_us);
  void sendStatus(const HeldGoal& g, GoalState state);
  void renewLeases(TimestampUs now_us);
  void updateLease(std::int32_t holder, std::int32_t owner, std::int32_t goal_id,
                   std::int16_t round, double x, double y, TimestampUs now_us);
  void removeLease(std::int32_t owner, std::int32_t goal_id);
  // A robot holding (owner, goal_id) by `round` (auctioned in `epoch`, at x, y) was heard: drop
  // ours if it is the same goal by a later round, or the same place auctioned earlier.
  void resolveDuplicate(std::int32_t holder, std::int32_t owner, std::int32_t goal_id,
                        std::int16_t round, std::int32_t epoch, double x, double y);
  bool inCooldown(double x, double y, TimestampUs now_us) const;
  void ackedBy(int rank, std::int32_t goal_id, std::int16_t round, bool accepted,
               TimestampUs now_us);

  AuctionOptions options_;
  AuctionPlanner* planner_;
  int team_size_ = 1;
  int self_rank_ = 0;
  std::array<int, kMaxTeam> team_{};
  bool started_ = false;
  std::int32_t heard_epoch_ = -1;
  TimestampUs heard_epoch_us_ = 0;
  std::int32_t next_goal_id_ = 0;
  Session session_;
  std::array<HeldGoal, kMaxQueue> queue_{};
  int queue_length_ = 0;
  TimestampUs last_renew_us_ = 0;
  std::array<GoalLease, kMaxLeases> leases_{};
  struct Cooldown {
    double x_m = 0.0, y_m = 0.0;
    TimestampUs until_us = 0;
  };
  std::array<Cooldown, 8> cooldowns_{};
  int next_cooldown_ = 0;
  std::array<Cooldown, 32> reached_{};  // recently reached goals (until_us: when to forget)
  int next_reached_ = 0;
  void noteReached(double x, double y, TimestampUs now_us);
  std::array<Cooldown, 32> no_taker_{};  // goals nobody bid for
  int next_no_taker_ = 0;
  TimestampUs now_us_ = 0;  // time of the latest call in (for endEpoch)
  std::vector<AuctionMessage> outbox_;
  int outbox_size_ = 0;
  std::uint64_t outbox_overflows_ = 0;
  std::array<double, 2 * kMaxEpochGoals> proposal_xy_{};
  std::array<double, 2 * (kMaxLeases + kMaxQueue + 64)> held_xy_{};
  AuctionCounters counters_;
};

}  // namespace deltamap::core
