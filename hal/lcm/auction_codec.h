#pragma once

#include <cstddef>
#include <cstdint>

#include "core/auction/auction_agent.h"
#include "core/auction/auction_messages.h"
#include "core/types/time.h"

namespace deltamap::hal {

// The auction's messages (core/auction, plain values) as the LCM types of lcmtypes/deltamap
// (auction_call_t, bid_t, award_t, award_ack_t, goal_t with source auction), one codec for
// deltamap-sim's in-process network and deltamapd's LCM transport. Encoding fills header_t
// (schema, sender, a per-type sequence number, the sender's stamp); decoding goes through
// checkedDecode (every length and field checked before use) and recognises the type by the
// 8-byte LCM fingerprint, so it needs no channel name. Nothing allocates.

// Per-type sequence numbers of one sender (header_t.seq).
struct AuctionWireSeq {
  std::int64_t call = 0, bid = 0, award = 0, ack = 0, goal = 0;
};

// Largest encoded auction message (each type is < 100 bytes; this leaves room for fields
// added later).
inline constexpr int kMaxAuctionMessageBytes = 256;

// The LCM channel a message travels on (lcmtypes/README.md): DELTAMAP_AUCTION, DELTAMAP_BID,
// DELTAMAP_AWARD, DELTAMAP_AWARD_ACK, or DELTAMAP_R<robot>_GOAL for goal_t. Writes a
// NUL-terminated name into out (capacity >= 32) and returns it.
const char* auctionChannel(const core::AuctionMessage& m, char* out, std::size_t capacity);

// Encodes m as sent by sender_id at stamp_us; returns the byte count, or -1 when the buffer is
// too small or a field cannot be encoded.
int encodeAuctionMessage(const core::AuctionMessage& m, int sender_id, core::TimestampUs stamp_us,
                         AuctionWireSeq* seq, std::uint8_t* out, int capacity);

enum class AuctionDecodeResult : std::uint8_t {
  kNotAuction,  // some other type (a map tile, ...): not consumed
  kMalformed,   // an auction type that failed checkedDecode or whose sender is inconsistent
  kIgnored,     // a valid auction type that is not for the auction (own echo, operator goal)
  kOk,          // *out holds the message
};

// Decodes bytes received from the network. from >= 0: the robot the network says sent them
// (the header's sender must match); -1: unknown (LCM multicast), the header's sender is taken.
// Messages whose sender is self_id (multicast loops back) are kIgnored.
AuctionDecodeResult decodeAuctionMessage(const std::uint8_t* data, std::size_t size, int from,
                                         int self_id, core::AuctionMessage* out);

// Hands a decoded message to the agent's matching handler.
void deliverAuctionMessage(const core::AuctionMessage& m, core::TimestampUs now_us,
                           core::AuctionAgent* agent);

}  // namespace deltamap::hal
