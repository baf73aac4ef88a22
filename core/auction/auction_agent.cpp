#include "core/auction/auction_agent.h"

#include <algorithm>
#include <cmath>

#include "core/common/check.h"

namespace deltamap::core {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kOutboxCapacity = 6 * kMaxEpochGoals + 4 * kMaxQueue + 16;

bool positiveFinite(double v) { return std::isfinite(v) && v > 0.0; }
std::uint32_t bit(int rank) { return std::uint32_t{1} << rank; }

}  // namespace

Status AuctionOptions::validate() const {
  if (team_ids.empty() || static_cast<int>(team_ids.size()) > kMaxTeam) {
    return invalidArgument("auction: team_ids must hold 1..32 robot ids");
  }
  bool self_found = false;
  for (std::size_t i = 0; i < team_ids.size(); ++i) {
    if (team_ids[i] < 0 || team_ids[i] > 255) {
      return invalidArgument("auction: robot ids are 0..255");
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (team_ids[j] == team_ids[i]) return invalidArgument("auction: repeated robot id");
    }
    self_found = self_found || team_ids[i] == self_id;
  }
  if (!self_found) return invalidArgument("auction: self_id is not in team_ids");
  if (!positiveFinite(epoch_interval_s) || !positiveFinite(renew_period_s) ||
      !positiveFinite(lease_s) ||
      !(std::isfinite(first_epoch_delay_s) && first_epoch_delay_s >= 0.0)) {
    return invalidArgument("auction: intervals must be positive");
  }
  if (lease_s <= renew_period_s) {
    return invalidArgument("auction: lease_s must exceed renew_period_s");
  }
  if (bid_timeout_ms < 1 || bid_timeout_ms > 60000 || ack_timeout_ms < 1 ||
      ack_timeout_ms > 60000) {
    return invalidArgument("auction: timeouts must be in 1..60000 ms");
  }
  if (call_repeats < 1 || call_repeats > 10) {
    return invalidArgument("auction: call_repeats must be in 1..10");
  }
  if (max_award_attempts < 1 || max_rounds < 1 || max_rounds > 1000) {
    return invalidArgument("auction: max_award_attempts >= 1, max_rounds in 1..1000");
  }
  if (max_queue < 1 || max_queue > kMaxQueue) {
    return invalidArgument("auction: max_queue must be in 1..8");
  }
  if (max_goals_per_epoch < 1 || max_goals_per_epoch > kMaxEpochGoals) {
    return invalidArgument("auction: max_goals_per_epoch must be in 1..32");
  }
  // An epoch must be able to finish before the next robot's turn comes.
  const double epoch_s = max_rounds * (bid_timeout_ms + max_award_attempts * ack_timeout_ms) / 1e3;
  if (epoch_s >= epoch_interval_s) {
    return invalidArgument(
        "auction: max_rounds * (bid + attempts * ack timeouts) must be "
        "shorter than epoch_interval_s");
  }
  if (!(std::isfinite(no_taker_cooldown_s) && no_taker_cooldown_s >= 0.0)) {
    return invalidArgument("auction: no_taker_cooldown_s must be >= 0");
  }
  if (!(std::isfinite(recently_reached_s) && recently_reached_s >= 0.0)) {
    return invalidArgument("auction: recently_reached_s must be >= 0");
  }
  if (!(std::isfinite(duplicate_radius_m) && duplicate_radius_m >= 0.0)) {
    return invalidArgument("auction: duplicate_radius_m must be >= 0");
  }
  if (!(std::isfinite(abandon_radius_m) && abandon_radius_m >= 0.0 &&
        std::isfinite(abandon_cooldown_s) && abandon_cooldown_s >= 0.0)) {
    return invalidArgument("auction: abandon radius and cooldown must be >= 0");
  }
  return Status::ok();
}

AuctionAgent::AuctionAgent(const AuctionOptions& options, AuctionPlanner* planner)
    : options_(options), planner_(planner) {
  DELTAMAP_CHECK(options.validate().isOk());
  DELTAMAP_CHECK(planner != nullptr);
  team_size_ = static_cast<int>(options.team_ids.size());
  for (int i = 0; i < team_size_; ++i) team_[static_cast<std::size_t>(i)] = options.team_ids[i];
  self_rank_ = rankOf(options.self_id);
  outbox_.resize(kOutboxCapacity);
}

int AuctionAgent::rankOf(int id) const {
  for (int i = 0; i < team_size_; ++i) {
    if (team_[static_cast<std::size_t>(i)] == id) return i;
  }
  return -1;
}

void AuctionAgent::push(const AuctionMessage& m) {
  if (outbox_size_ >= static_cast<int>(outbox_.size())) {
    ++outbox_overflows_;
    return;
  }
  outbox_[static_cast<std::size_t>(outbox_size_++)] = m;
}

void AuctionAgent::start(TimestampUs now_us) {
  started_ = true;
  // As if the rotation's last robot had run epoch -1 one interval before the first is due.
  heard_epoch_ = -1;
  heard_epoch_us_ = now_us + secondsToUs(options_.first_epoch_delay_s - options_.epoch_interval_s);
  last_renew_us_ = now_us;
}

void AuctionAgent::heardEpoch(std::int32_t epoch, TimestampUs now_us) {
  if (epoch <= heard_epoch_) return;
  heard_epoch_ = epoch;
  heard_epoch_us_ = now_us;
  if (session_.active && session_.epoch < epoch) {
    // A later epoch runs: ours is over. Awards already taken stay with their winners.
    ++counters_.epochs_aborted;
    endEpoch();
  }
}

void AuctionAgent::tick(TimestampUs now_us) {
  if (!started_) return;
  now_us_ = std::max(now_us_, now_us);
  if (!session_.active) {
    const int n = team_size_;
    const int last_rank = ((heard_epoch_ % n) + n) % n;
    int k = ((self_rank_ - last_rank) % n + n) % n;
    if (k == 0) k = n;
    const TimestampUs due = heard_epoch_us_ + secondsToUs(k * options_.epoch_interval_s);
    if (now_us >= due) startEpoch(heard_epoch_ + k, now_us);
  } else if (session_.bidding && session_.repeats_left > 0 && now_us >= session_.repeat_us &&
             now_us < session_.deadline_us) {
    sendCalls();
    --session_.repeats_left;
    session_.repeat_us +=
        static_cast<TimestampUs>(options_.bid_timeout_ms) * 1000 / options_.call_repeats;
  } else if (now_us >= session_.deadline_us) {
    if (session_.bidding) {
      award(now_us);
    } else {
      acknowledgeTimeouts(now_us);
    }
  }
  // Leases: renew ours, forget those not renewed.
  if (now_us - last_renew_us_ >= secondsToUs(options_.renew_period_s)) {
    renewLeases(now_us);
    last_renew_us_ = now_us;
  }
  for (GoalLease& l : leases_) {
    if (l.holder_id >= 0 && l.expires_us <= now_us) l.holder_id = -1;
  }
}

void AuctionAgent::startEpoch(std::int32_t epoch, TimestampUs now_us) {
  heard_epoch_ = epoch;
  heard_epoch_us_ = now_us;
  ++counters_.epochs_run;
  session_.active = true;
  session_.epoch = epoch;
  session_.round = 0;
  session_.silent = 0;
  const int held = heldGoals(now_us, held_xy_.data(), static_cast<int>(held_xy_.size() / 2));
  const int count =
      std::clamp(planner_->proposeGoals(held_xy_.data(), held, options_.max_goals_per_epoch,
                                        proposal_xy_.data()),
                 0, options_.max_goals_per_epoch);
  session_.goal_count = 0;
  for (int i = 0; i < count; ++i) {
    const double x = proposal_xy_[static_cast<std::size_t>(2 * i)];
    const double y = proposal_xy_[static_cast<std::size_t>(2 * i + 1)];
    if (!std::isfinite(x) || !std::isfinite(y)) continue;
    EpochGoal& g = session_.goals[static_cast<std::size_t>(session_.goal_count++)];
    g = EpochGoal{};
    g.goal_id = next_goal_id_++;
    g.x_m = x;
    g.y_m = y;
  }
  counters_.goals_announced += static_cast<std::uint64_t>(session_.goal_count);
  if (session_.goal_count == 0) {
    endEpoch();
    return;
  }
  announce(now_us);
}

void AuctionAgent::announce(TimestampUs now_us) {
  session_.bidding = true;
  session_.deadline_us = now_us + static_cast<TimestampUs>(options_.bid_timeout_ms) * 1000;
  session_.repeats_left = options_.call_repeats - 1;
  session_.repeat_us =
      now_us + static_cast<TimestampUs>(options_.bid_timeout_ms) * 1000 / options_.call_repeats;
  const bool self_can_bid =
      queue_length_ < options_.max_queue && (session_.silent & bit(self_rank_)) == 0;
  for (int i = 0; i < session_.goal_count; ++i) {
    EpochGoal& g = session_.goals[static_cast<std::size_t>(i)];
    if (g.phase != GoalPhase::kOpen) continue;
    g.bids.fill(kInf);
    // The auctioneer bids on its own goals directly.
    if (self_can_bid && (g.excluded & bit(self_rank_)) == 0 && !inCooldown(g.x_m, g.y_m, now_us)) {
      const double c = planner_->bidCost(queue_.data(), queue_length_, g.x_m, g.y_m);
      if (std::isfinite(c) && c >= 0.0) {
        g.bids[static_cast<std::size_t>(self_rank_)] = c;
        g.any_bid = true;
      }
    }
  }
  sendCalls();
}

void AuctionAgent::sendCalls() {
  for (int i = 0; i < session_.goal_count; ++i) {
    const EpochGoal& g = session_.goals[static_cast<std::size_t>(i)];
    if (g.phase != GoalPhase::kOpen) continue;
    AuctionMessage m;
    m.type = AuctionMessageType::kCall;
    m.call.auctioneer_id = options_.self_id;
    m.call.epoch = session_.epoch;
    m.call.auction_id = g.goal_id;
    m.call.goal_id = g.goal_id;
    m.call.round = session_.round;
    m.call.x_m = g.x_m;
    m.call.y_m = g.y_m;
    m.call.bid_timeout_ms = options_.bid_timeout_ms;
    push(m);
  }
}

void AuctionAgent::award(TimestampUs now_us) {
  session_.bidding = false;
  session_.deadline_us = now_us + static_cast<TimestampUs>(options_.ack_timeout_ms) * 1000;
  std::uint32_t used = 0;
  int awarded = 0;
  while (true) {
    // The open goal whose best bid would lose most if it went elsewhere (regret) goes first.
    int best_goal = -1, best_rank = -1;
    double best_regret = -1.0, best_cost = kInf;
    for (int i = 0; i < session_.goal_count; ++i) {
      const EpochGoal& g = session_.goals[static_cast<std::size_t>(i)];
      if (g.phase != GoalPhase::kOpen) continue;
      double b1 = kInf, b2 = kInf;
      int r1 = -1;
      for (int r = 0; r < team_size_; ++r) {
        if ((used | g.excluded | session_.silent) & bit(r)) continue;
        const double b = g.bids[static_cast<std::size_t>(r)];
        if (!(b < kInf)) continue;
        // Lowest bid wins; ties go to the lower robot id.
        const bool better =
            b < b1 || (b == b1 && r1 >= 0 &&
                       team_[static_cast<std::size_t>(r)] < team_[static_cast<std::size_t>(r1)]);
        if (better) {
          b2 = b1;
          b1 = b;
          r1 = r;
        } else if (b < b2) {
          b2 = b;
        }
      }
      if (r1 < 0) continue;
      const double regret = b2 < kInf ? b2 - b1 : kInf;
      if (regret > best_regret || (regret == best_regret && b1 < best_cost)) {
        best_regret = regret;
        best_cost = b1;
        best_goal = i;
        best_rank = r1;
      }
    }
    if (best_goal < 0) break;
    EpochGoal& g = session_.goals[static_cast<std::size_t>(best_goal)];
    g.phase = GoalPhase::kAwarded;
    g.winner_rank = best_rank;
    g.winning_cost = best_cost;
    g.award_attempts = 1;
    used |= bit(best_rank);
    ++awarded;
    sendAward(g, now_us);
    if (best_rank == self_rank_) {
      AuctionAward a;
      a.auctioneer_id = options_.self_id;
      a.epoch = session_.epoch;
      a.auction_id = g.goal_id;
      a.goal_id = g.goal_id;
      a.round = session_.round;
      a.x_m = g.x_m;
      a.y_m = g.y_m;
      a.winner_id = options_.self_id;
      a.cost_m = g.winning_cost;
      a.ack_timeout_ms = options_.ack_timeout_ms;
      if (acceptAward(a, now_us)) {
        g.phase = GoalPhase::kAssigned;
        ++counters_.goals_assigned;
      } else {
        g.phase = GoalPhase::kOpen;
        g.excluded |= bit(self_rank_);
      }
    }
  }
  bool waiting = false;
  for (int i = 0; i < session_.goal_count; ++i) {
    if (session_.goals[static_cast<std::size_t>(i)].phase == GoalPhase::kAwarded) waiting = true;
  }
  if (awarded == 0 || !waiting) finishRoundOrEpoch(now_us);
}

void AuctionAgent::sendAward(const EpochGoal& g, TimestampUs /*now_us*/) {
  AuctionMessage m;
  m.type = AuctionMessageType::kAward;
  m.award.auctioneer_id = options_.self_id;
  m.award.epoch = session_.epoch;
  m.award.auction_id = g.goal_id;
  m.award.goal_id = g.goal_id;
  m.award.round = session_.round;
  m.award.x_m = g.x_m;
  m.award.y_m = g.y_m;
  m.award.winner_id = team_[static_cast<std::size_t>(g.winner_rank)];
  m.award.cost_m = g.winning_cost;
  m.award.ack_timeout_ms = options_.ack_timeout_ms;
  push(m);
}

void AuctionAgent::acknowledgeTimeouts(TimestampUs now_us) {
  bool waiting = false;
  for (int i = 0; i < session_.goal_count; ++i) {
    EpochGoal& g = session_.goals[static_cast<std::size_t>(i)];
    if (g.phase != GoalPhase::kAwarded) continue;
    if (g.award_attempts < options_.max_award_attempts) {
      ++g.award_attempts;
      ++counters_.awards_resent;
      sendAward(g, now_us);
      waiting = true;
    } else {
      // The winner fell silent: open again, and it gets nothing more this epoch.
      g.phase = GoalPhase::kOpen;
      g.excluded |= bit(g.winner_rank);
      session_.silent |= bit(g.winner_rank);
    }
  }
  if (waiting) {
    session_.deadline_us = now_us + static_cast<TimestampUs>(options_.ack_timeout_ms) * 1000;
  } else {
    finishRoundOrEpoch(now_us);
  }
}

void AuctionAgent::finishRoundOrEpoch(TimestampUs now_us) {
  bool open = false;
  for (int i = 0; i < session_.goal_count; ++i) {
    if (session_.goals[static_cast<std::size_t>(i)].phase == GoalPhase::kOpen) open = true;
  }
  if (open && session_.round + 1 < options_.max_rounds) {
    ++session_.round;
    announce(now_us);
    return;
  }
  endEpoch();
}

void AuctionAgent::endEpoch() {
  for (int i = 0; i < session_.goal_count; ++i) {
    const EpochGoal& g = session_.goals[static_cast<std::size_t>(i)];
    if (g.phase == GoalPhase::kAssigned) continue;
    ++counters_.goals_unassigned;
    if (!g.any_bid && options_.no_taker_cooldown_s > 0.0) {
      Cooldown& c = no_taker_[static_cast<std::size_t>(next_no_taker_)];
      next_no_taker_ = (next_no_taker_ + 1) % static_cast<int>(no_taker_.size());
      c.x_m = g.x_m;
      c.y_m = g.y_m;
      c.until_us = now_us_ + secondsToUs(options_.no_taker_cooldown_s);
    }
  }
  session_.active = false;
  session_.bidding = false;
  session_.goal_count = 0;
}

void AuctionAgent::ackedBy(int rank, std::int32_t goal_id, std::int16_t round, bool accepted,
                           TimestampUs now_us) {
  if (!session_.active || rank < 0 || round != session_.round) return;
  for (int i = 0; i < session_.goal_count; ++i) {
    EpochGoal& g = session_.goals[static_cast<std::size_t>(i)];
    if (g.goal_id != goal_id || g.phase != GoalPhase::kAwarded || g.winner_rank != rank) continue;
    if (accepted) {
      g.phase = GoalPhase::kAssigned;
      ++counters_.goals_assigned;
    } else {
      g.phase = GoalPhase::kOpen;
      g.excluded |= bit(rank);
    }
  }
  if (session_.bidding) return;
  for (int i = 0; i < session_.goal_count; ++i) {
    if (session_.goals[static_cast<std::size_t>(i)].phase == GoalPhase::kAwarded) return;
  }
  finishRoundOrEpoch(now_us);  // every award answered: no need to wait for the deadline
}

void AuctionAgent::onCall(const AuctionCall& call, TimestampUs now_us) {
  now_us_ = std::max(now_us_, now_us);
  if (!started_ || call.auctioneer_id == options_.self_id || rankOf(call.auctioneer_id) < 0) {
    ++counters_.messages_ignored;
    return;
  }
  heardEpoch(call.epoch, now_us);
  bidFor(call, now_us);
}

void AuctionAgent::bidFor(const AuctionCall& call, TimestampUs now_us) {
  double cost;
  if (findQueued(call.auctioneer_id, call.goal_id) >= 0) {
    cost = 0.0;  // we hold it already (our ack was lost): win it back at once
  } else {
    if (queue_length_ >= options_.max_queue || inCooldown(call.x_m, call.y_m, now_us)) return;
    cost = planner_->bidCost(queue_.data(), queue_length_, call.x_m, call.y_m);
    if (!std::isfinite(cost) || cost < 0.0) return;  // cannot reach it: no bid
  }
  AuctionMessage m;
  m.type = AuctionMessageType::kBid;
  m.to = call.auctioneer_id;
  m.bid.bidder_id = options_.self_id;
  m.bid.auctioneer_id = call.auctioneer_id;
  m.bid.auction_id = call.auction_id;
  m.bid.goal_id = call.goal_id;
  m.bid.round = call.round;
  m.bid.cost_m = cost;
  m.bid.queue_length = static_cast<std::int16_t>(queue_length_);
  push(m);
  ++counters_.bids_sent;
}

void AuctionAgent::onBid(const AuctionBid& bid, TimestampUs /*now_us*/) {
  const int rank = rankOf(bid.bidder_id);
  if (!session_.active || !session_.bidding || bid.auctioneer_id != options_.self_id || rank < 0 ||
      bid.round != session_.round || !std::isfinite(bid.cost_m) || bid.cost_m < 0.0) {
    ++counters_.messages_ignored;
    return;
  }
  for (int i = 0; i < session_.goal_count; ++i) {
    EpochGoal& g = session_.goals[static_cast<std::size_t>(i)];
    if (g.goal_id != bid.goal_id || g.phase != GoalPhase::kOpen) continue;
    if ((g.excluded | session_.silent) & bit(rank)) return;
    g.bids[static_cast<std::size_t>(rank)] = bid.cost_m;
    g.any_bid = true;
    return;
  }
  ++counters_.messages_ignored;
}

void AuctionAgent::onAward(const AuctionAward& award, TimestampUs now_us) {
  now_us_ = std::max(now_us_, now_us);
  if (!started_ || award.auctioneer_id == options_.self_id || rankOf(award.auctioneer_id) < 0 ||
      rankOf(award.winner_id) < 0) {
    ++counters_.messages_ignored;
    return;
  }
  heardEpoch(award.epoch, now_us);
  updateLease(award.winner_id, award.auctioneer_id, award.goal_id, award.round, award.x_m,
              award.y_m, now_us);
  if (award.winner_id != options_.self_id) {
    resolveDuplicate(award.winner_id, award.auctioneer_id, award.goal_id, award.round, award.epoch,
                     award.x_m, award.y_m);
    return;
  }
  const bool accepted = acceptAward(award, now_us);
  AuctionMessage m;
  m.type = AuctionMessageType::kAck;
  m.to = award.auctioneer_id;
  m.ack.sender_id = options_.self_id;
  m.ack.auctioneer_id = award.auctioneer_id;
  m.ack.auction_id = award.auction_id;
  m.ack.goal_id = award.goal_id;
  m.ack.round = award.round;
  m.ack.accepted = accepted;
  push(m);
}

bool AuctionAgent::acceptAward(const AuctionAward& award, TimestampUs now_us) {
  const int idx = findQueued(award.auctioneer_id, award.goal_id);
  if (idx >= 0) {
    HeldGoal& g = queue_[static_cast<std::size_t>(idx)];
    g.round = std::max(g.round, award.round);
    return true;
  }
  if (queue_length_ >= options_.max_queue) {
    ++counters_.goals_declined;
    return false;
  }
  HeldGoal& g = queue_[static_cast<std::size_t>(queue_length_++)];
  g.owner_id = award.auctioneer_id;
  g.goal_id = award.goal_id;
  g.round = award.round;
  g.epoch = award.epoch;
  g.x_m = award.x_m;
  g.y_m = award.y_m;
  g.cost_m = award.cost_m;
  g.since_us = now_us;
  ++counters_.goals_won;
  sendStatus(g, queue_length_ == 1 ? GoalState::kActive : GoalState::kAssigned);
  return true;
}

void AuctionAgent::onAck(const AuctionAck& ack, TimestampUs now_us) {
  now_us_ = std::max(now_us_, now_us);
  if (ack.auctioneer_id != options_.self_id || rankOf(ack.sender_id) < 0) {
    ++counters_.messages_ignored;
    return;
  }
  ackedBy(rankOf(ack.sender_id), ack.goal_id, ack.round, ack.accepted, now_us);
}

void AuctionAgent::onGoalStatus(const GoalStatus& s, TimestampUs now_us) {
  now_us_ = std::max(now_us_, now_us);
  if (!started_ || s.robot_id == options_.self_id || rankOf(s.robot_id) < 0) {
    ++counters_.messages_ignored;
    return;
  }
  if (s.state == GoalState::kReached || s.state == GoalState::kAbandoned) {
    removeLease(s.owner_id, s.goal_id);
    if (s.state == GoalState::kReached) noteReached(s.x_m, s.y_m, now_us);
    return;
  }
  updateLease(s.robot_id, s.owner_id, s.goal_id, s.round, s.x_m, s.y_m, now_us);
  resolveDuplicate(s.robot_id, s.owner_id, s.goal_id, s.round, s.epoch, s.x_m, s.y_m);
  // The winner announcing the goal as its own is as good as its ack.
  if (s.owner_id == options_.self_id) ackedBy(rankOf(s.robot_id), s.goal_id, s.round, true, now_us);
}

int AuctionAgent::findQueued(std::int32_t owner_id, std::int32_t goal_id) const {
  for (int i = 0; i < queue_length_; ++i) {
    const HeldGoal& g = queue_[static_cast<std::size_t>(i)];
    if (g.owner_id == owner_id && g.goal_id == goal_id) return i;
  }
  return -1;
}

void AuctionAgent::removeQueued(int index) {
  for (int i = index; i + 1 < queue_length_; ++i) {
    queue_[static_cast<std::size_t>(i)] = queue_[static_cast<std::size_t>(i + 1)];
  }
  --queue_length_;
}

void AuctionAgent::resolveDuplicate(std::int32_t holder, std::int32_t owner, std::int32_t goal_id,
                                    std::int16_t round, std::int32_t epoch, double x, double y) {
  if (holder == options_.self_id) return;
  const double r2 = options_.duplicate_radius_m * options_.duplicate_radius_m;
  for (int idx = 0; idx < queue_length_; ++idx) {
    const HeldGoal& mine = queue_[static_cast<std::size_t>(idx)];
    bool drop = false;
    if (mine.owner_id == owner && mine.goal_id == goal_id) {
      // The later award round keeps the goal; equal rounds (never awarded so) to the lower id.
      drop = round > mine.round || (round == mine.round && holder < options_.self_id);
    } else if ((mine.x_m - x) * (mine.x_m - x) + (mine.y_m - y) * (mine.y_m - y) <= r2) {
      // One place auctioned twice: the earlier auction keeps it.
      auto key = [](std::int32_t e, std::int32_t o, std::int32_t g) {
        return (static_cast<std::int64_t>(e) << 40) | (static_cast<std::int64_t>(o) << 32) | g;
      };
      drop = key(epoch, owner, goal_id) < key(mine.epoch, mine.owner_id, mine.goal_id);
    }
    if (!drop) continue;
    ++counters_.goals_superseded;
    removeQueued(idx);
    if (idx == 0 && queue_length_ > 0) sendStatus(queue_[0], GoalState::kActive);
    return;
  }
}

void AuctionAgent::completeGoal(int index, TimestampUs now_us) {
  if (index < 0 || index >= queue_length_) return;
  const HeldGoal g = queue_[static_cast<std::size_t>(index)];
  sendStatus(g, GoalState::kReached);
  noteReached(g.x_m, g.y_m, now_us);
  ++counters_.goals_reached;
  removeQueued(index);
  if (index == 0 && queue_length_ > 0) sendStatus(queue_[0], GoalState::kActive);
}

void AuctionAgent::noteReached(double x, double y, TimestampUs now_us) {
  if (!(options_.recently_reached_s > 0.0)) return;
  Cooldown& c = reached_[static_cast<std::size_t>(next_reached_)];
  next_reached_ = (next_reached_ + 1) % static_cast<int>(reached_.size());
  c.x_m = x;
  c.y_m = y;
  c.until_us = now_us + secondsToUs(options_.recently_reached_s);
}

void AuctionAgent::abandonGoal(int index, TimestampUs now_us) {
  if (index < 0 || index >= queue_length_) return;
  const HeldGoal g = queue_[static_cast<std::size_t>(index)];
  sendStatus(g, GoalState::kAbandoned);
  ++counters_.goals_abandoned;
  Cooldown& c = cooldowns_[static_cast<std::size_t>(next_cooldown_)];
  next_cooldown_ = (next_cooldown_ + 1) % static_cast<int>(cooldowns_.size());
  c.x_m = g.x_m;
  c.y_m = g.y_m;
  c.until_us = now_us + secondsToUs(options_.abandon_cooldown_s);
  removeQueued(index);
  if (index == 0 && queue_length_ > 0) sendStatus(queue_[0], GoalState::kActive);
}

bool AuctionAgent::inCooldown(double x, double y, TimestampUs now_us) const {
  const double r2 = options_.abandon_radius_m * options_.abandon_radius_m;
  for (const Cooldown& c : cooldowns_) {
    if (c.until_us > now_us && (c.x_m - x) * (c.x_m - x) + (c.y_m - y) * (c.y_m - y) <= r2) {
      return true;
    }
  }
  return false;
}

void AuctionAgent::sendStatus(const HeldGoal& g, GoalState state) {
  AuctionMessage m;
  m.type = AuctionMessageType::kGoalStatus;
  m.status.robot_id = options_.self_id;
  m.status.owner_id = g.owner_id;
  m.status.goal_id = g.goal_id;
  m.status.round = g.round;
  m.status.epoch = g.epoch;
  m.status.x_m = g.x_m;
  m.status.y_m = g.y_m;
  m.status.state = state;
  push(m);
}

void AuctionAgent::renewLeases(TimestampUs /*now_us*/) {
  for (int i = 0; i < queue_length_; ++i) {
    sendStatus(queue_[static_cast<std::size_t>(i)],
               i == 0 ? GoalState::kActive : GoalState::kAssigned);
  }
}

void AuctionAgent::updateLease(std::int32_t holder, std::int32_t owner, std::int32_t goal_id,
                               std::int16_t round, double x, double y, TimestampUs now_us) {
  const TimestampUs expires = now_us + secondsToUs(options_.lease_s);
  GoalLease* slot = nullptr;
  for (GoalLease& l : leases_) {
    if (l.holder_id >= 0 && l.owner_id == owner && l.goal_id == goal_id) {
      if (round < l.round) return;  // an older holder: the later award round counts
      slot = &l;
      break;
    }
  }
  if (slot == nullptr) {
    // A free slot, or else the one that expires first.
    for (GoalLease& l : leases_) {
      if (l.holder_id < 0) {
        slot = &l;
        break;
      }
      if (slot == nullptr || l.expires_us < slot->expires_us) slot = &l;
    }
  }
  slot->holder_id = holder;
  slot->owner_id = owner;
  slot->goal_id = goal_id;
  slot->round = round;
  slot->x_m = x;
  slot->y_m = y;
  slot->expires_us = expires;
}

void AuctionAgent::removeLease(std::int32_t owner, std::int32_t goal_id) {
  for (GoalLease& l : leases_) {
    if (l.owner_id == owner && l.goal_id == goal_id) l.holder_id = -1;
  }
}

int AuctionAgent::heldGoals(TimestampUs now_us, double* xy, int max_points) const {
  int n = 0;
  for (int i = 0; i < queue_length_ && n < max_points; ++i, ++n) {
    xy[2 * n] = queue_[static_cast<std::size_t>(i)].x_m;
    xy[2 * n + 1] = queue_[static_cast<std::size_t>(i)].y_m;
  }
  for (const GoalLease& l : leases_) {
    if (n >= max_points) break;
    if (l.holder_id < 0 || l.holder_id == options_.self_id || l.expires_us <= now_us) continue;
    xy[2 * n] = l.x_m;
    xy[2 * n + 1] = l.y_m;
    ++n;
  }
  for (const auto* list : {&reached_, &no_taker_}) {
    for (const Cooldown& r : *list) {
      if (n >= max_points) break;
      if (r.until_us <= now_us) continue;
      xy[2 * n] = r.x_m;
      xy[2 * n + 1] = r.y_m;
      ++n;
    }
  }
  return n;
}

}  // namespace deltamap::core
