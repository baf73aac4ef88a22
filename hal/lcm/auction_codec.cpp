#include "hal/lcm/auction_codec.h"

#include <cstdio>

#include "deltamap/auction_call_t.hpp"
#include "deltamap/award_ack_t.hpp"
#include "deltamap/award_t.hpp"
#include "deltamap/bid_t.hpp"
#include "deltamap/goal_t.hpp"
#include "deltamap/header_t.hpp"
#include "hal/lcm/channels.h"
#include "hal/lcm/checked_decode.h"

namespace deltamap::hal {
namespace {

// The 8-byte type fingerprint LCM writes first (big-endian).
std::int64_t fingerprint(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return static_cast<std::int64_t>(v);
}

std::int8_t goalStateToWire(core::GoalState s) {
  switch (s) {
    case core::GoalState::kAssigned:
      return deltamap::goal_t::STATE_ASSIGNED;
    case core::GoalState::kActive:
      return deltamap::goal_t::STATE_ACTIVE;
    case core::GoalState::kReached:
      return deltamap::goal_t::STATE_REACHED;
    case core::GoalState::kAbandoned:
      return deltamap::goal_t::STATE_ABANDONED;
  }
  return deltamap::goal_t::STATE_ABANDONED;
}

core::GoalState goalStateFromWire(std::int8_t s) {
  switch (s) {
    case deltamap::goal_t::STATE_ASSIGNED:
      return core::GoalState::kAssigned;
    case deltamap::goal_t::STATE_ACTIVE:
      return core::GoalState::kActive;
    case deltamap::goal_t::STATE_REACHED:
      return core::GoalState::kReached;
    default:
      return core::GoalState::kAbandoned;
  }
}

template <typename T>
int encodeWith(T* msg, int sender_id, core::TimestampUs stamp_us, std::int64_t* seq,
               std::uint8_t* out, int capacity) {
  msg->header.schema_version = deltamap::header_t::SCHEMA_VERSION;
  msg->header.sender_id = sender_id;
  msg->header.seq = (*seq)++;
  msg->header.stamp_us = stamp_us;
  if (out == nullptr || capacity <= 0 || msg->getEncodedSize() > capacity) return -1;
  const int n = msg->encode(out, 0, capacity);
  return n > 0 ? n : -1;
}

// Decodes one type; kMalformed when checkedDecode refuses it or the sender is inconsistent.
template <typename T>
AuctionDecodeResult decodeChecked(const std::uint8_t* data, std::size_t size, int from, int self_id,
                                  T* w) {
  if (!checkedDecode(data, size, w).isOk()) return AuctionDecodeResult::kMalformed;
  if (from >= 0 && w->header.sender_id != from) return AuctionDecodeResult::kMalformed;
  if (w->header.sender_id == self_id) return AuctionDecodeResult::kIgnored;
  return AuctionDecodeResult::kOk;
}

}  // namespace

const char* auctionChannel(const core::AuctionMessage& m, char* out, std::size_t capacity) {
  if (out == nullptr || capacity == 0) return "";
  const char* name = kChannelAuction;
  switch (m.type) {
    case core::AuctionMessageType::kCall:
      name = kChannelAuction;
      break;
    case core::AuctionMessageType::kBid:
      name = kChannelBid;
      break;
    case core::AuctionMessageType::kAward:
      name = kChannelAward;
      break;
    case core::AuctionMessageType::kAck:
      name = kChannelAwardAck;
      break;
    case core::AuctionMessageType::kGoalStatus:
      // DELTAMAP_R<id>_GOAL, as robotChannel() names it (without allocating).
      std::snprintf(out, capacity, "DELTAMAP_R%d_%s", m.status.robot_id, kRobotGoal);
      return out;
  }
  std::snprintf(out, capacity, "%s", name);
  return out;
}

int encodeAuctionMessage(const core::AuctionMessage& m, int sender_id, core::TimestampUs stamp_us,
                         AuctionWireSeq* seq, std::uint8_t* out, int capacity) {
  if (seq == nullptr) return -1;
  switch (m.type) {
    case core::AuctionMessageType::kCall: {
      deltamap::auction_call_t w{};
      w.auction_id = m.call.auction_id;
      w.goal_id = m.call.goal_id;
      w.goal_x_m = m.call.x_m;
      w.goal_y_m = m.call.y_m;
      w.bid_timeout_ms = m.call.bid_timeout_ms;
      w.round = m.call.round;
      w.epoch = m.call.epoch;
      return encodeWith(&w, sender_id, stamp_us, &seq->call, out, capacity);
    }
    case core::AuctionMessageType::kBid: {
      deltamap::bid_t w{};
      w.auctioneer_id = m.bid.auctioneer_id;
      w.auction_id = m.bid.auction_id;
      w.goal_id = m.bid.goal_id;
      w.cost_m = m.bid.cost_m;
      w.round = m.bid.round;
      w.queue_length = m.bid.queue_length;
      return encodeWith(&w, sender_id, stamp_us, &seq->bid, out, capacity);
    }
    case core::AuctionMessageType::kAward: {
      deltamap::award_t w{};
      w.auction_id = m.award.auction_id;
      w.goal_id = m.award.goal_id;
      w.goal_x_m = m.award.x_m;
      w.goal_y_m = m.award.y_m;
      w.winner_id = m.award.winner_id;
      w.winning_cost_m = m.award.cost_m;
      w.ack_timeout_ms = m.award.ack_timeout_ms;
      w.epoch = m.award.epoch;
      w.round = m.award.round;
      return encodeWith(&w, sender_id, stamp_us, &seq->award, out, capacity);
    }
    case core::AuctionMessageType::kAck: {
      deltamap::award_ack_t w{};
      w.auctioneer_id = m.ack.auctioneer_id;
      w.auction_id = m.ack.auction_id;
      w.goal_id = m.ack.goal_id;
      w.accepted = m.ack.accepted;
      w.round = m.ack.round;
      return encodeWith(&w, sender_id, stamp_us, &seq->ack, out, capacity);
    }
    case core::AuctionMessageType::kGoalStatus: {
      deltamap::goal_t w{};
      w.robot_id = m.status.robot_id;
      w.owner_id = m.status.owner_id;
      w.goal_id = m.status.goal_id;
      w.x_m = m.status.x_m;
      w.y_m = m.status.y_m;
      w.source = deltamap::goal_t::SOURCE_AUCTION;
      w.state = goalStateToWire(m.status.state);
      w.round = m.status.round;
      w.epoch = m.status.epoch;
      return encodeWith(&w, sender_id, stamp_us, &seq->goal, out, capacity);
    }
  }
  return -1;
}

AuctionDecodeResult decodeAuctionMessage(const std::uint8_t* data, std::size_t size, int from,
                                         int self_id, core::AuctionMessage* out) {
  if (data == nullptr || size < 8 || out == nullptr) return AuctionDecodeResult::kNotAuction;
  const std::int64_t hash = fingerprint(data);
  AuctionDecodeResult r = AuctionDecodeResult::kNotAuction;
  if (hash == deltamap::auction_call_t::getHash()) {
    deltamap::auction_call_t w;
    r = decodeChecked(data, size, from, self_id, &w);
    if (r != AuctionDecodeResult::kOk) return r;
    out->type = core::AuctionMessageType::kCall;
    out->to = -1;
    core::AuctionCall& c = out->call;
    c.auctioneer_id = w.header.sender_id;
    c.epoch = w.epoch;
    c.auction_id = w.auction_id;
    c.goal_id = w.goal_id;
    c.round = w.round;
    c.x_m = w.goal_x_m;
    c.y_m = w.goal_y_m;
    c.bid_timeout_ms = w.bid_timeout_ms;
  } else if (hash == deltamap::bid_t::getHash()) {
    deltamap::bid_t w;
    r = decodeChecked(data, size, from, self_id, &w);
    if (r != AuctionDecodeResult::kOk) return r;
    out->type = core::AuctionMessageType::kBid;
    out->to = w.auctioneer_id;
    core::AuctionBid& b = out->bid;
    b.bidder_id = w.header.sender_id;
    b.auctioneer_id = w.auctioneer_id;
    b.auction_id = w.auction_id;
    b.goal_id = w.goal_id;
    b.round = w.round;
    b.cost_m = w.cost_m;
    b.queue_length = w.queue_length;
  } else if (hash == deltamap::award_t::getHash()) {
    deltamap::award_t w;
    r = decodeChecked(data, size, from, self_id, &w);
    if (r != AuctionDecodeResult::kOk) return r;
    out->type = core::AuctionMessageType::kAward;
    out->to = -1;
    core::AuctionAward& a = out->award;
    a.auctioneer_id = w.header.sender_id;
    a.epoch = w.epoch;
    a.auction_id = w.auction_id;
    a.goal_id = w.goal_id;
    a.round = w.round;
    a.x_m = w.goal_x_m;
    a.y_m = w.goal_y_m;
    a.winner_id = w.winner_id;
    a.cost_m = w.winning_cost_m;
    a.ack_timeout_ms = w.ack_timeout_ms;
  } else if (hash == deltamap::award_ack_t::getHash()) {
    deltamap::award_ack_t w;
    r = decodeChecked(data, size, from, self_id, &w);
    if (r != AuctionDecodeResult::kOk) return r;
    out->type = core::AuctionMessageType::kAck;
    out->to = w.auctioneer_id;
    core::AuctionAck& k = out->ack;
    k.sender_id = w.header.sender_id;
    k.auctioneer_id = w.auctioneer_id;
    k.auction_id = w.auction_id;
    k.goal_id = w.goal_id;
    k.round = w.round;
    k.accepted = w.accepted;
  } else if (hash == deltamap::goal_t::getHash()) {
    deltamap::goal_t w;
    r = decodeChecked(data, size, from, self_id, &w);
    if (r != AuctionDecodeResult::kOk) return r;
    if (w.robot_id != w.header.sender_id) return AuctionDecodeResult::kMalformed;
    // Operator goals are not the auction's.
    if (w.source != deltamap::goal_t::SOURCE_AUCTION) return AuctionDecodeResult::kIgnored;
    out->type = core::AuctionMessageType::kGoalStatus;
    out->to = -1;
    core::GoalStatus& g = out->status;
    g.robot_id = w.robot_id;
    g.owner_id = w.owner_id;
    g.goal_id = w.goal_id;
    g.round = w.round;
    g.epoch = w.epoch;
    g.x_m = w.x_m;
    g.y_m = w.y_m;
    g.state = goalStateFromWire(w.state);
  }
  return r;
}

void deliverAuctionMessage(const core::AuctionMessage& m, core::TimestampUs now_us,
                           core::AuctionAgent* agent) {
  if (agent == nullptr) return;
  switch (m.type) {
    case core::AuctionMessageType::kCall:
      agent->onCall(m.call, now_us);
      break;
    case core::AuctionMessageType::kBid:
      agent->onBid(m.bid, now_us);
      break;
    case core::AuctionMessageType::kAward:
      agent->onAward(m.award, now_us);
      break;
    case core::AuctionMessageType::kAck:
      agent->onAck(m.ack, now_us);
      break;
    case core::AuctionMessageType::kGoalStatus:
      agent->onGoalStatus(m.status, now_us);
      break;
  }
}

}  // namespace deltamap::hal
