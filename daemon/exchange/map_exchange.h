#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "core/delta_mapper/delta_mapper.h"
#include "core/types/status.h"
#include "core/types/time.h"
#include "daemon/exchange/exchange_types.h"

namespace deltamap::daemon {

// Options of the map exchange (config section "exchange:", daemon/exchange/exchange_config.h).
struct MapExchangeOptions {
  int robot_id = 0;       // header.sender_id of everything we send, 0..header_t::MAX_ROBOT_ID
  int max_peers = 8;      // distinct robots remembered; memory ~20 bytes per peer and map tile
  int outbox_slots = 64;  // encoded messages (<= 1400 bytes each) waiting for the publisher

  // Sending gate (DESIGN.md "Robustness"): while our tracker is not tracking, or its match
  // quality is below this, nothing goes out (dirty tiles wait, digests and answers pause).
  double min_dispatch_quality = 0.35;
  // Receiving gate: tile batches whose sender reports another state than tracking, or a
  // quality below this, are refused (kSenderNotTracking).
  double min_sender_quality = 0.35;
  int compression_level = 6;  // zlib, 1..9

  // Anti-entropy digests (tile_digest_t, one message per 320 tiles), Trickle-like: the
  // interval starts at digest_min_interval_s after our own Δ-map went out (afterMapChange), a
  // new peer appeared or one restarted, and doubles after each round up to
  // digest_max_interval_s, so a quiet team sends little (forwards of a peer's change do not
  // restart it: the peer's own digests advertise that change). The
  // maximum bounds how long a lost dispatch can stay unnoticed (at 8 s and 352 tiles, a quiet
  // robot sends 2 x 1360 bytes every 8 s).
  double digest_min_interval_s = 1.0;
  double digest_max_interval_s = 8.0;

  // Asking for tiles a digest shows we lack: at most one request per peer per
  // request_interval_s (doubling, up to 32x, while the peer sends no batch), of at most
  // max_request_tiles tiles; a tile asked for is not asked again before request_retry_s.
  double request_interval_s = 0.5;
  double request_retry_s = 1.5;
  int max_request_tiles = 64;  // 1..tile_request_t::MAX_TILES

  // Answering (requests and disagreement replies) drains a token bucket of resend_tiles_per_s
  // tiles per second holding at most resend_burst_tiles.
  double resend_tiles_per_s = 200.0;
  int resend_burst_tiles = 128;
  // A request from a sender sooner than this after its previous one is refused (kRateLimited).
  double min_request_gap_s = 0.1;
  // After merging a peer's tile, cells we kept (ours won the join) that still differ in
  // tri-state from the peer's are missing from the peer's map: reply with our tile (once per
  // peer tile version)?
  //   none: never (default). Where ours won by a newer time value, the peer gets our cells the
  //     next time we send that tile (a change of ours there, a forward, an answer); where the
  //     values tied (equal 8-bit values, the larger log-odds decided) two maps can keep
  //     differing in those cells until then (exchange_test shows both cases).
  //   ties: reply where the time values tied. In a team ties are common (values copied from
  //     the same peer decay alike).
  //   all: reply also where our value was newer. Our newer value is often a cell our rays
  //     crossed while our map still shows what was there before (the time-map is refreshed by
  //     every ray, the map only by Δ-mapping): a reply carries such stale cells to the peer.
  // Tuning set (demo.yaml, seeds 1-5, 1800 s, 3 robots; changes mapped within 60 s summed
  // over robots): none 654 of 692 (94.5 %), ties 642 (92.8 %, fewer or equal on every seed);
  // all equalled ties on seeds 1-2. Config key disagreement_reply: "none", "ties" or "all".
  enum class DisagreementReply { kNone, kTies, kAll };
  std::string disagreement_reply = "none";
  // Forward what a peer merge changed (its tiles get a new version of ours and go out, as the
  // issue asks): a change reaches robots that missed the originator's message at once, through
  // any team mate. Off: only the originator sends and advertises a change (anti-entropy still
  // repairs losses, through its digests). Tuning set (demo.yaml seeds 1-5, 1800 s, 3 robots,
  // no loss): with forwards 654 of 692 changes mapped within 60 s (strict 610), without 658
  // (strict 615, the same as the earlier protocol, which had no forwards); bytes +3.9 %. A
  // forward carries the forwarder's whole tile, including cells its rays refreshed while its
  // map still shows the old state, which then win the join at the others.
  bool forward_peer_changes = true;
  // A seq more than this below the last one accepted from a sender on a channel is taken as a
  // restart whose first messages were lost (seq 0 is always a restart); closer ones are
  // reordered or replayed messages, refused. A restarted robot whose first messages were lost
  // and whose earlier run sent fewer than this on a channel is refused there until its seq
  // passes the old one (a digest whose versions fell resets it sooner).
  int restart_seq_gap = 16;

  core::Status validate() const;
};

// "none", "ties", "all"; and back (false for another name).
const char* disagreementReplyName(MapExchangeOptions::DisagreementReply reply);
bool disagreementReplyFromName(const std::string& name, MapExchangeOptions::DisagreementReply* out);

// The map exchange of one robot (issue 12, DESIGN.md "Map exchange"): a transport-agnostic
// protocol engine over map_tiles_t, tile_digest_t and tile_request_t. No threads, no clock, no
// LCM, no sockets: received messages come in as bytes with their channel, outgoing messages
// go out as encoded bytes with their channel through a fixed-capacity outbox, and time is the
// robot's local clock as now_us arguments.
//
// It runs on the robot's real-time loop thread, which owns the core::DeltaMapper:
//   - onMessage() for each received message (copied off the LCM thread through a ring),
//   - afterMapChange() after applyJob() accepted a Δ-map (Algorithm 1, line 14),
//   - poll() once per loop cycle: dispatches dirty tiles (ours and those a peer merge changed),
//     sends digests, asks for tiles, answers requests,
//   - pop() / drain() to move the outbox into the publisher.
// What it does:
//   - dispatch: the tiles the mapper marked dirty go out as zlib-compressed map_tiles_t batches
//     (each <= 1400 bytes, one Ethernet frame) carrying our tracking state and match quality;
//     a lost or poorly tracked robot keeps its dirty marks and sends nothing;
//   - receive: checked decode, then refusal (counted by reason, nothing merged) of our own
//     messages, foreign geometry, duplicate / out-of-order seq per sender and channel, bad
//     crc, senders not tracking well; accepted tiles go to DeltaMapper::onPeerTile, which marks
//     tiles whose tri-state changed dirty, so they are forwarded at the next poll();
//   - anti-entropy: digests of our tile versions; per peer we remember the newest version of
//     each of its tiles we merged, and ask (tile_request_t) for newer ones its digest shows;
//     requests addressed to us are answered with our current tiles, rate-limited;
//   - restarts: seq 0 again (or far below the last, or digest versions that fell) resets what
//     we know of that peer, so a restarted robot's new versions are fetched, and it fetches ours.
// Steady state allocates nothing: every buffer is sized at create() from the options and the
// map geometry. (A message refused by the checked decoder still builds its error text.)
// map_tiles_t::TRACKING_* of a tracker state: the one place that maps core states to the wire.
std::int8_t wireTrackingState(core::TrackingState state);

class MapExchange {
 public:
  // Sizes every buffer for the mapper's map. Refuses invalid options and a mapper whose
  // tile_size_cells differs from map_tiles_t::TILE_SIDE_CELLS (32).
  static core::Result<std::unique_ptr<MapExchange>> create(const MapExchangeOptions& options,
                                                           const core::DeltaMapper& mapper);
  ~MapExchange();
  MapExchange(const MapExchange&) = delete;
  MapExchange& operator=(const MapExchange&) = delete;

  // One received LCM message: its channel name and its bytes (hash included). Tiles are merged
  // into *mapper; digests and requests update what we will ask for and answer.
  void onMessage(const char* channel, const std::uint8_t* data, std::size_t size,
                 core::TimestampUs now_us, core::DeltaMapper* mapper);
  // The same with the channel already known (e.g. from a ring that stores the enum).
  void onMessage(ExchangeChannel channel, const std::uint8_t* data, std::size_t size,
                 core::TimestampUs now_us, core::DeltaMapper* mapper);

  // Call after DeltaMapper::applyJob() accepted a Δ-map: dispatches its dirty tiles now (when
  // tracking well) and restarts the digest interval. poll() would dispatch them too, but
  // without the quick digests that repair a lost dispatch.
  void afterMapChange(core::DeltaMapper* mapper, core::TimestampUs now_us);
  // Once per loop cycle: dispatches dirty tiles, sends due digests, requests and answers.
  void poll(core::DeltaMapper* mapper, core::TimestampUs now_us);

  // Takes the oldest outgoing message; false when the outbox is empty. The bytes stay valid
  // until the next onMessage(), afterMapChange() or poll().
  bool pop(OutgoingMessage* message);
  // Calls f(const OutgoingMessage&) for every queued message, oldest first, and empties the
  // outbox. Returns how many there were.
  template <typename F>
  int drain(F&& f) {
    OutgoingMessage message;
    int n = 0;
    while (pop(&message)) {
      f(static_cast<const OutgoingMessage&>(message));
      ++n;
    }
    return n;
  }
  // Messages waiting in the outbox.
  int pending() const;

  const ExchangeCounters& counters() const;
  const MapExchangeOptions& options() const;
  // Robots we currently know (have accepted a message from).
  int peerCount() const;
  // Tiles whose newest version a peer's digest advertised and we have not merged yet (summed
  // over peers): 0 once we are in step with every peer we hear.
  int missingTiles() const;

  class Impl;

 private:
  explicit MapExchange(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace deltamap::daemon
