#include "hal/lcm/auction_codec.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "deltamap/bid_t.hpp"
#include "deltamap/goal_t.hpp"
#include "deltamap/header_t.hpp"
#include "tests/support/allocation_counter.h"

namespace deltamap::hal {
namespace {

using core::AuctionMessage;
using core::AuctionMessageType;

// One message of every type with distinct field values.
std::vector<AuctionMessage> samples() {
  std::vector<AuctionMessage> v(5);
  v[0].type = AuctionMessageType::kCall;
  v[0].call = {2, 7, 70003, 3, 1, 12.5, -3.25, 300};
  v[1].type = AuctionMessageType::kBid;
  v[1].to = 2;
  v[1].bid = {2, 2, 70003, 3, 1, 17.75, 1};
  v[2].type = AuctionMessageType::kAward;
  v[2].award = {2, 7, 70003, 3, 2, 12.5, -3.25, 1, 17.75, 500};
  v[3].type = AuctionMessageType::kAck;
  v[3].to = 2;
  v[3].ack = {1, 2, 70003, 3, 2, true};
  v[4].type = AuctionMessageType::kGoalStatus;
  v[4].status = {2, 2, 3, 2, 7, 12.5, -3.25, core::GoalState::kActive};
  return v;
}

// The sender a sample claims (header_t.sender_id).
int senderOf(const AuctionMessage& m) {
  switch (m.type) {
    case AuctionMessageType::kCall:
      return m.call.auctioneer_id;
    case AuctionMessageType::kBid:
      return m.bid.bidder_id;
    case AuctionMessageType::kAward:
      return m.award.auctioneer_id;
    case AuctionMessageType::kAck:
      return m.ack.sender_id;
    case AuctionMessageType::kGoalStatus:
      return m.status.robot_id;
  }
  return -1;
}

TEST(AuctionCodecTest, EveryTypeRoundTripsWithItsChannelAndHeader) {
  AuctionWireSeq seq;
  std::uint8_t buffer[kMaxAuctionMessageBytes];
  const char* channels[] = {"DELTAMAP_AUCTION", "DELTAMAP_BID", "DELTAMAP_AWARD",
                            "DELTAMAP_AWARD_ACK", "DELTAMAP_R2_GOAL"};
  const std::vector<AuctionMessage> in = samples();
  for (std::size_t k = 0; k < in.size(); ++k) {
    const AuctionMessage& m = in[k];
    const int sender = senderOf(m);
    char name[40];
    EXPECT_STREQ(auctionChannel(m, name, sizeof(name)), channels[k]);
    const int n = encodeAuctionMessage(m, sender, 123456, &seq, buffer, sizeof(buffer));
    ASSERT_GT(n, 8) << k;
    // An exact-size heap copy, so ASan flags any read beyond the message.
    std::vector<std::uint8_t> bytes(buffer, buffer + n);
    AuctionMessage out;
    ASSERT_EQ(decodeAuctionMessage(bytes.data(), bytes.size(), sender, 9, &out),
              AuctionDecodeResult::kOk)
        << k;
    ASSERT_EQ(out.type, m.type);
    switch (m.type) {
      case AuctionMessageType::kCall:
        EXPECT_EQ(out.call.epoch, 7);
        EXPECT_EQ(out.call.auction_id, 70003);
        EXPECT_EQ(out.call.goal_id, 3);
        EXPECT_EQ(out.call.round, 1);
        EXPECT_DOUBLE_EQ(out.call.x_m, 12.5);
        EXPECT_DOUBLE_EQ(out.call.y_m, -3.25);
        EXPECT_EQ(out.call.bid_timeout_ms, 300);
        EXPECT_EQ(out.call.auctioneer_id, 2);
        break;
      case AuctionMessageType::kBid:
        EXPECT_EQ(out.to, 2);
        EXPECT_EQ(out.bid.bidder_id, 2);
        EXPECT_DOUBLE_EQ(out.bid.cost_m, 17.75);
        EXPECT_EQ(out.bid.queue_length, 1);
        EXPECT_EQ(out.bid.round, 1);
        break;
      case AuctionMessageType::kAward:
        EXPECT_EQ(out.award.winner_id, 1);
        EXPECT_EQ(out.award.round, 2);
        EXPECT_EQ(out.award.ack_timeout_ms, 500);
        EXPECT_DOUBLE_EQ(out.award.cost_m, 17.75);
        break;
      case AuctionMessageType::kAck:
        EXPECT_EQ(out.to, 2);
        EXPECT_EQ(out.ack.sender_id, 1);
        EXPECT_TRUE(out.ack.accepted);
        break;
      case AuctionMessageType::kGoalStatus:
        EXPECT_EQ(out.status.owner_id, 2);
        EXPECT_EQ(out.status.epoch, 7);
        EXPECT_EQ(out.status.state, core::GoalState::kActive);
        EXPECT_DOUBLE_EQ(out.status.y_m, -3.25);
        break;
    }
  }
  // One sequence number per type, counted from 0.
  EXPECT_EQ(seq.call, 1);
  EXPECT_EQ(seq.bid, 1);
  EXPECT_EQ(seq.award, 1);
  EXPECT_EQ(seq.ack, 1);
  EXPECT_EQ(seq.goal, 1);
}

TEST(AuctionCodecTest, ForeignWrongSenderOwnEchoAndOperatorGoalsAreTold) {
  AuctionWireSeq seq;
  std::uint8_t buffer[kMaxAuctionMessageBytes];
  const AuctionMessage bid = samples()[1];
  const int n = encodeAuctionMessage(bid, 2, 1, &seq, buffer, sizeof(buffer));
  ASSERT_GT(n, 0);
  AuctionMessage out;
  // The network says robot 1 sent it, the header says 2.
  EXPECT_EQ(decodeAuctionMessage(buffer, static_cast<std::size_t>(n), 1, 9, &out),
            AuctionDecodeResult::kMalformed);
  // Over multicast (sender unknown) our own message comes back.
  EXPECT_EQ(decodeAuctionMessage(buffer, static_cast<std::size_t>(n), -1, 2, &out),
            AuctionDecodeResult::kIgnored);
  EXPECT_EQ(decodeAuctionMessage(buffer, static_cast<std::size_t>(n), -1, 0, &out),
            AuctionDecodeResult::kOk);
  // Not an auction type (a header_t alone), and too short to have a fingerprint.
  deltamap::header_t h{};
  std::vector<std::uint8_t> other(static_cast<std::size_t>(h.getEncodedSize()));
  ASSERT_GT(h.encode(other.data(), 0, static_cast<int>(other.size())), 0);
  EXPECT_EQ(decodeAuctionMessage(other.data(), other.size(), -1, 0, &out),
            AuctionDecodeResult::kNotAuction);
  EXPECT_EQ(decodeAuctionMessage(buffer, 7, -1, 0, &out), AuctionDecodeResult::kNotAuction);
  // An operator's goal is valid but not the auction's.
  deltamap::goal_t g{};
  g.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
  g.header.sender_id = 1;
  g.robot_id = 1;
  g.owner_id = deltamap::header_t::OPERATOR_ID;
  g.source = deltamap::goal_t::SOURCE_OPERATOR;
  g.state = deltamap::goal_t::STATE_ASSIGNED;
  std::vector<std::uint8_t> gb(static_cast<std::size_t>(g.getEncodedSize()));
  ASSERT_GT(g.encode(gb.data(), 0, static_cast<int>(gb.size())), 0);
  EXPECT_EQ(decodeAuctionMessage(gb.data(), gb.size(), 1, 0, &out), AuctionDecodeResult::kIgnored);
  // A buffer too small to encode into.
  EXPECT_EQ(encodeAuctionMessage(bid, 2, 1, &seq, buffer, 8), -1);
}

TEST(AuctionCodecTest, TruncatedAndCorruptedBytesAreMalformedNeverRead) {
  AuctionWireSeq seq;
  std::uint8_t buffer[kMaxAuctionMessageBytes];
  std::mt19937 rng(7);
  int malformed = 0, total = 0;
  for (const AuctionMessage& m : samples()) {
    const int n = encodeAuctionMessage(m, senderOf(m), 5, &seq, buffer, sizeof(buffer));
    ASSERT_GT(n, 8);
    for (int cut = 8; cut < n; ++cut) {
      std::vector<std::uint8_t> bytes(buffer, buffer + cut);  // exact size: ASan sees overreads
      AuctionMessage out;
      EXPECT_EQ(decodeAuctionMessage(bytes.data(), bytes.size(), -1, 9, &out),
                AuctionDecodeResult::kMalformed)
          << "cut " << cut;
    }
    for (int trial = 0; trial < 200; ++trial) {
      std::vector<std::uint8_t> bytes(buffer, buffer + n);
      // Corrupt the body (the fingerprint stays, so the type is recognised).
      const auto at = static_cast<std::size_t>(8 + rng() % static_cast<unsigned>(n - 8));
      bytes[at] = static_cast<std::uint8_t>(rng());
      AuctionMessage out;
      const AuctionDecodeResult r = decodeAuctionMessage(bytes.data(), bytes.size(), -1, 9, &out);
      EXPECT_NE(r, AuctionDecodeResult::kNotAuction);
      malformed += r == AuctionDecodeResult::kMalformed ? 1 : 0;
      ++total;
    }
  }
  // Some corruptions hit only values that stay valid, many break the header or a field.
  EXPECT_GT(malformed, 0);
  EXPECT_LT(malformed, total);
}

TEST(AuctionCodecTest, EncodingAndDecodingAllocateNothing) {
  AuctionWireSeq seq;
  std::uint8_t buffer[kMaxAuctionMessageBytes];
  const std::vector<AuctionMessage> in = samples();
  char name[40];
  AuctionMessage out;
  deltamap::testing_support::AllocationScope scope;
  for (int rep = 0; rep < 10; ++rep) {
    for (const AuctionMessage& m : in) {
      const int n = encodeAuctionMessage(m, senderOf(m), rep, &seq, buffer, sizeof(buffer));
      (void)auctionChannel(m, name, sizeof(name));
      (void)decodeAuctionMessage(buffer, static_cast<std::size_t>(n), -1, 9, &out);
    }
  }
  EXPECT_EQ(scope.count(), 0);
}

}  // namespace
}  // namespace deltamap::hal
