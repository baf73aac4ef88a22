#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

// Types shared by the map exchange engine (map_exchange.h) and the passive mirror
// (map_mirror.h): the three exchange channels, refusal reasons, counters, outgoing messages.
namespace deltamap::daemon {

// The LCM channels of the map exchange (lcmtypes/README.md "Channels").
enum class ExchangeChannel : std::uint8_t {
  kTiles = 0,        // DELTAMAP_TILES, map_tiles_t
  kDigest = 1,       // DELTAMAP_DIGEST, tile_digest_t
  kTileRequest = 2,  // DELTAMAP_TILE_REQUEST, tile_request_t
};
constexpr int kExchangeChannelCount = 3;

// The LCM channel name ("DELTAMAP_TILES", ...); a static string.
const char* exchangeChannelName(ExchangeChannel channel);
// Short name for counters ("tiles", "digest", "request").
const char* exchangeChannelShortName(ExchangeChannel channel);
// The channel of an LCM channel name; false (and *channel untouched) for any other name.
bool exchangeChannelFromName(const char* name, ExchangeChannel* channel);

// Why a received message (or, for kCrc, a tile batch) was refused. Nothing of a refused message
// is merged.
enum class RefuseReason : std::uint8_t {
  kUnknownChannel = 0,  // not one of the three exchange channels
  kMalformed,           // checked decoding / validation failed: truncated, wrong type, bad counts,
                        // limits, schema version, a tile that does not inflate to its layout
  kCrc,                 // a tile's raw layout does not match its raw_crc32
  kForeignGeometry,     // the sender's map geometry differs from ours
  kOwnMessage,          // sender_id is our own id (multicast loops our messages back)
  kDuplicateSeq,        // the same seq as the last accepted one from that sender and channel
  kOutOfOrderSeq,       // an older seq than the last accepted one (reordered, replayed)
  kSenderNotTracking,   // a tile batch whose sender is not tracking, or below min_sender_quality
  kNotForUs,            // a tile request addressed to another robot
  kRateLimited,         // a request that came sooner than min_request_gap_s after the last one
  kTooManyPeers,        // a new sender while max_peers senders are known
  kRoleIgnoresMaps,     // tiles while our role does not take peer maps (accept_peer_maps false)
  kMergeFailed,         // the mapper refused a tile (window outside the map)
};
constexpr int kRefuseReasonCount = 13;
// Counter name of a reason ("malformed", "crc", "foreign_geometry", ...).
const char* refuseReasonName(RefuseReason reason);

// Traffic of one channel. Bytes are whole encoded LCM messages (hash included), without the
// LCM/UDP/IP headers (add 8 + channel name + 1 + 28 per message for the wire).
struct ChannelCounters {
  std::uint64_t messages_sent = 0;
  std::uint64_t bytes_sent = 0;
  std::uint64_t messages_received = 0;  // every message handed to onMessage, refused or not
  std::uint64_t bytes_received = 0;
};

// Health counters of the exchange (never reset), for the daemon's 1 Hz status and the
// simulator's summary.
struct ExchangeCounters {
  std::array<ChannelCounters, kExchangeChannelCount> channel{};
  std::array<std::uint64_t, kRefuseReasonCount> refused{};  // messages, by reason
  // Sending.
  std::uint64_t dispatches = 0;        // dispatch events: our map changed, its dirty tiles went out
  std::uint64_t dispatch_bytes = 0;    // bytes of the tile batches of those dispatches
  std::uint64_t tiles_dispatched = 0;  // tiles sent because our map changed
  std::uint64_t dispatches_held = 0;   // polls that kept dirty tiles back (not tracking well)
  std::uint64_t tiles_resent = 0;      // tiles sent to answer requests and disagreements
  std::uint64_t digests_sent = 0;      // digest messages (also in channel[kDigest])
  std::uint64_t requests_sent = 0;     // tile requests we made
  std::uint64_t request_tiles_asked = 0;     // tiles named in them
  std::uint64_t requests_answered = 0;       // requests addressed to us that we accepted
  std::uint64_t request_tiles_answered = 0;  // tiles queued for resending by those
  std::uint64_t disagreement_replies = 0;    // tiles queued because a peer lacked our cells
  std::uint64_t outbox_full = 0;             // a message had to wait: the outbox was full
  // Receiving.
  std::uint64_t batches_accepted = 0;   // tile batches merged
  std::uint64_t tiles_received = 0;     // tiles in accepted batches
  std::uint64_t tiles_changed_map = 0;  // ... whose merge changed at least one cell's tri-state
  std::uint64_t cells_changed = 0;      // cells whose tri-state a peer merge changed
  std::uint64_t digests_accepted = 0;
  std::uint64_t peer_restarts = 0;  // senders seen restarting (seq 0 again, versions fell)
};

// Calls f(const char* name, std::uint64_t value) for every counter, with names made of
// [a-z0-9_.] of at most 48 characters (robot_status_t counter names), e.g. "tx.tiles.bytes",
// "refused.crc", "tiles_resent".
template <typename F>
void forEachExchangeCounter(const ExchangeCounters& c, F&& f);

// One encoded message waiting to be published.
struct OutgoingMessage {
  ExchangeChannel channel = ExchangeChannel::kTiles;
  const char* channel_name = nullptr;  // static string, exchangeChannelName(channel)
  const std::uint8_t* data = nullptr;  // a whole encoded LCM message (hash included)
  std::size_t size = 0;                // <= map_tiles_t::MAX_ENCODED_BYTES (1400)
};

// ---------------------------------------------------------------------------------------------

template <typename F>
void forEachExchangeCounter(const ExchangeCounters& c, F&& f) {
  static constexpr const char* kChannelNames[kExchangeChannelCount][4] = {
      {"tx.tiles.messages", "tx.tiles.bytes", "rx.tiles.messages", "rx.tiles.bytes"},
      {"tx.digest.messages", "tx.digest.bytes", "rx.digest.messages", "rx.digest.bytes"},
      {"tx.request.messages", "tx.request.bytes", "rx.request.messages", "rx.request.bytes"},
  };
  for (int i = 0; i < kExchangeChannelCount; ++i) {
    const ChannelCounters& ch = c.channel[static_cast<std::size_t>(i)];
    f(kChannelNames[i][0], ch.messages_sent);
    f(kChannelNames[i][1], ch.bytes_sent);
    f(kChannelNames[i][2], ch.messages_received);
    f(kChannelNames[i][3], ch.bytes_received);
  }
  static constexpr const char* kRefusedNames[kRefuseReasonCount] = {
      "refused.unknown_channel",  "refused.malformed",      "refused.crc",
      "refused.foreign_geometry", "refused.own_message",    "refused.duplicate_seq",
      "refused.out_of_order_seq", "refused.not_tracking",   "refused.not_for_us",
      "refused.rate_limited",     "refused.too_many_peers", "refused.role_ignores_maps",
      "refused.merge_failed"};
  for (int i = 0; i < kRefuseReasonCount; ++i) {
    f(kRefusedNames[i], c.refused[static_cast<std::size_t>(i)]);
  }
  f("dispatches", c.dispatches);
  f("dispatch_bytes", c.dispatch_bytes);
  f("tiles_dispatched", c.tiles_dispatched);
  f("dispatches_held", c.dispatches_held);
  f("tiles_resent", c.tiles_resent);
  f("digests_sent", c.digests_sent);
  f("requests_sent", c.requests_sent);
  f("request_tiles_asked", c.request_tiles_asked);
  f("requests_answered", c.requests_answered);
  f("request_tiles_answered", c.request_tiles_answered);
  f("disagreement_replies", c.disagreement_replies);
  f("outbox_full", c.outbox_full);
  f("batches_accepted", c.batches_accepted);
  f("tiles_received", c.tiles_received);
  f("tiles_changed_map", c.tiles_changed_map);
  f("cells_changed", c.cells_changed);
  f("digests_accepted", c.digests_accepted);
  f("peer_restarts", c.peer_restarts);
}

}  // namespace deltamap::daemon
