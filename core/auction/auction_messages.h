#pragma once

#include <cstdint>

namespace deltamap::core {

// The auction's messages as plain values (core has no LCM). Each mirrors one LCM type of
// lcmtypes/deltamap/ field for field (the header's sender is the *_id field named below); the
// transport converts, adds header_t (seq, stamp, schema) and validates on receipt.

// auction_call_t: the auctioneer announces one goal. (auctioneer_id, goal_id) names the goal
// team-wide; auction_id is the same number (one auction per goal, re-announced by round).
struct AuctionCall {
  std::int32_t auctioneer_id = 0;  // header.sender_id
  std::int32_t epoch = 0;          // team-wide epoch; its auctioneer is rotation[epoch % n]
  std::int64_t auction_id = 0;
  std::int32_t goal_id = 0;
  std::int16_t round = 0;  // 0 first call, +1 per re-announcement
  double x_m = 0.0;        // goal, map frame
  double y_m = 0.0;
  std::int32_t bid_timeout_ms = 0;
};

// bid_t: a robot's price for a goal: path cost from the end of its queue plus the queue's cost.
struct AuctionBid {
  std::int32_t bidder_id = 0;  // header.sender_id
  std::int32_t auctioneer_id = 0;
  std::int64_t auction_id = 0;
  std::int32_t goal_id = 0;
  std::int16_t round = 0;
  double cost_m = 0.0;
  std::int16_t queue_length = 0;  // goals the bidder holds when bidding
};

// award_t: the auctioneer gives a goal to the best bidder.
struct AuctionAward {
  std::int32_t auctioneer_id = 0;  // header.sender_id
  std::int32_t epoch = 0;
  std::int64_t auction_id = 0;
  std::int32_t goal_id = 0;
  std::int16_t round = 0;
  double x_m = 0.0;
  double y_m = 0.0;
  std::int32_t winner_id = 0;
  double cost_m = 0.0;  // the winning bid
  std::int32_t ack_timeout_ms = 0;
};

// award_ack_t: the winner takes (or declines) the award.
struct AuctionAck {
  std::int32_t sender_id = 0;  // header.sender_id (the winner)
  std::int32_t auctioneer_id = 0;
  std::int64_t auction_id = 0;
  std::int32_t goal_id = 0;
  std::int16_t round = 0;
  bool accepted = true;
};

// goal_t (source auction): a robot's goal and its state, re-published while held (a lease).
enum class GoalState : std::int8_t { kAssigned = 0, kActive = 1, kReached = 2, kAbandoned = 3 };
struct GoalStatus {
  std::int32_t robot_id = 0;  // header.sender_id and goal_t.robot_id
  std::int32_t owner_id = 0;  // the auctioneer that numbered the goal
  std::int32_t goal_id = 0;
  std::int16_t round = 0;  // the award round the robot holds it by
  std::int32_t epoch = 0;  // the epoch it was auctioned in
  double x_m = 0.0;
  double y_m = 0.0;
  GoalState state = GoalState::kAssigned;
};

enum class AuctionMessageType : std::uint8_t { kCall, kBid, kAward, kAck, kGoalStatus };

// One outgoing message: to = a robot id for bids and acks (the auctioneer), -1 for the team.
struct AuctionMessage {
  AuctionMessageType type = AuctionMessageType::kCall;
  std::int32_t to = -1;
  AuctionCall call;
  AuctionBid bid;
  AuctionAward award;
  AuctionAck ack;
  GoalStatus status;
};

}  // namespace deltamap::core
