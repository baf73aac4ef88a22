#include "daemon/exchange/map_exchange.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "daemon/exchange/exchange_internal.h"
#include "deltamap/header_t.hpp"
#include "deltamap/map_tiles_t.hpp"
#include "deltamap/tile_digest_t.hpp"
#include "deltamap/tile_request_t.hpp"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/tile_batch.h"
#include "hal/lcm/tile_codec.h"

namespace deltamap::daemon {

core::Status MapExchangeOptions::validate() const {
  if (robot_id < 0 || robot_id > deltamap::header_t::MAX_ROBOT_ID) {
    return core::invalidArgument("exchange.robot_id must be in 0..255");
  }
  if (max_peers < 1 || max_peers > 255) {
    return core::invalidArgument("exchange.max_peers must be in 1..255");
  }
  if (outbox_slots < 4 || outbox_slots > 4096) {
    return core::invalidArgument("exchange.outbox_slots must be in 4..4096");
  }
  if (!(min_dispatch_quality >= 0.0 && min_dispatch_quality <= 1.0) ||
      !(min_sender_quality >= 0.0 && min_sender_quality <= 1.0)) {
    return core::invalidArgument("exchange: min_dispatch_quality, min_sender_quality in [0, 1]");
  }
  if (compression_level < 1 || compression_level > 9) {
    return core::invalidArgument("exchange.compression_level must be in 1..9");
  }
  if (!(std::isfinite(digest_min_interval_s) && digest_min_interval_s > 0.0 &&
        std::isfinite(digest_max_interval_s) && digest_max_interval_s >= digest_min_interval_s)) {
    return core::invalidArgument(
        "exchange: need 0 < digest_min_interval_s <= digest_max_interval_s");
  }
  if (!(std::isfinite(request_interval_s) && request_interval_s > 0.0 &&
        std::isfinite(request_retry_s) && request_retry_s > 0.0)) {
    return core::invalidArgument("exchange: request_interval_s, request_retry_s must be > 0");
  }
  if (max_request_tiles < 1 || max_request_tiles > deltamap::tile_request_t::MAX_TILES) {
    return core::invalidArgument("exchange.max_request_tiles must be in 1..320");
  }
  if (!(std::isfinite(resend_tiles_per_s) && resend_tiles_per_s > 0.0) || resend_burst_tiles < 1) {
    return core::invalidArgument("exchange: resend_tiles_per_s > 0, resend_burst_tiles >= 1");
  }
  if (!(std::isfinite(min_request_gap_s) && min_request_gap_s >= 0.0)) {
    return core::invalidArgument("exchange.min_request_gap_s must be >= 0");
  }
  if (restart_seq_gap < 1) return core::invalidArgument("exchange.restart_seq_gap must be >= 1");
  DisagreementReply reply;
  if (!disagreementReplyFromName(disagreement_reply, &reply)) {
    return core::invalidArgument("exchange.disagreement_reply must be none, ties or all, not '" +
                                 disagreement_reply + "'");
  }
  return core::Status::ok();
}

const char* disagreementReplyName(MapExchangeOptions::DisagreementReply reply) {
  switch (reply) {
    case MapExchangeOptions::DisagreementReply::kNone:
      return "none";
    case MapExchangeOptions::DisagreementReply::kTies:
      return "ties";
    case MapExchangeOptions::DisagreementReply::kAll:
      return "all";
  }
  return "none";
}

bool disagreementReplyFromName(const std::string& name,
                               MapExchangeOptions::DisagreementReply* out) {
  for (auto r :
       {MapExchangeOptions::DisagreementReply::kNone, MapExchangeOptions::DisagreementReply::kTies,
        MapExchangeOptions::DisagreementReply::kAll}) {
    if (name == disagreementReplyName(r)) {
      *out = r;
      return true;
    }
  }
  return false;
}

std::int8_t wireTrackingState(core::TrackingState state) {
  using T = deltamap::map_tiles_t;
  switch (state) {
    case core::TrackingState::kUninitialized:
      return T::TRACKING_UNINITIALIZED;
    case core::TrackingState::kTracking:
      return T::TRACKING_OK;
    case core::TrackingState::kLost:
      return T::TRACKING_LOST;
  }
  return T::TRACKING_LOST;
}

namespace {

using internal::kNever;
using internal::SeqVerdict;
using TilesMsg = deltamap::map_tiles_t;
using Reply = MapExchangeOptions::DisagreementReply;
using DigestMsg = deltamap::tile_digest_t;
using RequestMsg = deltamap::tile_request_t;

// What we know of one peer robot (per tile: ~20 bytes).
struct Peer {
  int id = -1;
  std::array<std::int64_t, kExchangeChannelCount> last_seq{{-1, -1, -1}};
  core::TimestampUs last_request_from_us = kNever;  // its last request to us
  core::TimestampUs next_request_to_us = kNever;    // when we may ask it again
  int missing = 0;                                  // tiles with advertised > merged
  int request_cursor = 0;                           // where the next request scan starts
  int unanswered = 0;                               // requests since its last batch
  std::vector<std::int32_t> advertised;             // its version of each tile, from its digests
  std::vector<std::int32_t> merged;                 // newest version of each of its tiles we merged
  std::vector<std::int32_t> replied;        // its version we last answered a disagreement for
  std::vector<core::TimestampUs> asked_us;  // when we last asked it for the tile

  void reserve(int tiles) {
    advertised.assign(static_cast<std::size_t>(tiles), 0);
    merged.assign(static_cast<std::size_t>(tiles), 0);
    replied.assign(static_cast<std::size_t>(tiles), -1);
    asked_us.assign(static_cast<std::size_t>(tiles), kNever);
  }
  // Forgets everything of a previous run of this robot (no allocation).
  void reset() {
    last_seq.fill(-1);
    last_request_from_us = kNever;
    next_request_to_us = kNever;
    missing = 0;
    request_cursor = 0;
    unanswered = 0;
    std::fill(advertised.begin(), advertised.end(), 0);
    std::fill(merged.begin(), merged.end(), 0);
    std::fill(replied.begin(), replied.end(), -1);
    std::fill(asked_us.begin(), asked_us.end(), kNever);
  }
  bool isMissing(int t) const {
    return advertised[static_cast<std::size_t>(t)] > merged[static_cast<std::size_t>(t)];
  }
};

}  // namespace

class MapExchange::Impl {
 public:
  Impl(const MapExchangeOptions& options, const core::DeltaMapper& mapper)
      : options_(options),
        geometry_(mapper.map().geometry()),
        wire_geometry_(hal::toWireGeometry(geometry_)),
        grid_options_(mapper.map().options()),
        tiles_x_(hal::tilesAlong(geometry_.width())),
        tiles_y_(hal::tilesAlong(geometry_.height())),
        tile_count_(tiles_x_ * tiles_y_),
        codec_(options.compression_level),
        outbox_(options.outbox_slots),
        bucket_(options.resend_tiles_per_s, options.resend_burst_tiles),
        dispatch_(tile_count_),
        resend_(tile_count_),
        peers_(static_cast<std::size_t>(options.max_peers)),
        dirty_list_(static_cast<std::size_t>(tile_count_)),
        batch_raw_(static_cast<std::size_t>(TilesMsg::MAX_TILES) * hal::kMaxRawTileBytes),
        rx_log_odds_(static_cast<std::size_t>(hal::kTileSideCells * hal::kTileSideCells)),
        rx_times_(static_cast<std::size_t>(hal::kTileSideCells * hal::kTileSideCells)) {
    peer_slot_.fill(-1);
    for (Peer& p : peers_) p.reserve(tile_count_);
    hal::reserveMessage(&rx_tiles_);
    hal::reserveMessage(&rx_digest_);
    hal::reserveMessage(&rx_request_);
    hal::reserveMessage(&tx_digest_);
    hal::reserveMessage(&tx_request_);
    digest_interval_s_ = options.digest_min_interval_s;
    disagreementReplyFromName(options.disagreement_reply, &reply_);
  }

  void onMessage(ExchangeChannel channel, const std::uint8_t* data, std::size_t size,
                 core::TimestampUs now_us, core::DeltaMapper* mapper) {
    ChannelCounters& ch = counters_.channel[static_cast<std::size_t>(channel)];
    ++ch.messages_received;
    ch.bytes_received += size;
    switch (channel) {
      case ExchangeChannel::kTiles:
        return onTiles(data, size, mapper);
      case ExchangeChannel::kDigest:
        return onDigest(data, size, now_us);
      case ExchangeChannel::kTileRequest:
        return onRequest(data, size, now_us);
    }
  }

  void afterMapChange(core::DeltaMapper* mapper, core::TimestampUs now_us) {
    // If we are not tracking well the tiles stay dirty; the interval restarts when they go.
    dirty_from_own_change_ = true;
    dispatchDirty(mapper, now_us);
  }

  void poll(core::DeltaMapper* mapper, core::TimestampUs now_us) {
    // The first digest goes out at once: it introduces us (a peer that did not know us, or
    // knew an earlier run of us, answers with its own digests soon) and shows what we hold.
    if (next_digest_us_ == kNever) next_digest_us_ = now_us;
    dispatchDirty(mapper, now_us);
    const bool tracking = trackingWell(*mapper);
    bucket_.refill(now_us);
    if (tracking) {
      sendResends(*mapper, now_us);
      if (now_us >= next_digest_us_) sendDigests(*mapper, now_us);
    }
    if (mapper->options().accept_peer_maps) sendRequests(now_us);
  }

  bool pop(OutgoingMessage* m) { return outbox_.pop(m); }
  int pending() const { return outbox_.size(); }
  int peerCount() const {
    int n = 0;
    for (const Peer& p : peers_) n += p.id >= 0 ? 1 : 0;
    return n;
  }
  int missingTiles() const {
    int n = 0;
    for (const Peer& p : peers_) n += p.id >= 0 ? p.missing : 0;
    return n;
  }

  MapExchangeOptions options_;
  ExchangeCounters counters_;

 private:
  void refuse(RefuseReason reason) { ++counters_.refused[static_cast<std::size_t>(reason)]; }

  bool trackingWell(const core::DeltaMapper& mapper) const {
    const core::TrackingEstimate& e = mapper.estimate();
    return e.state == core::TrackingState::kTracking && e.quality >= options_.min_dispatch_quality;
  }

  void restartDigestInterval(core::TimestampUs now_us) {
    digest_interval_s_ = options_.digest_min_interval_s;
    const core::TimestampUs soon = now_us + core::secondsToUs(digest_interval_s_);
    if (next_digest_us_ == kNever || soon < next_digest_us_) next_digest_us_ = soon;
  }

  deltamap::header_t header(ExchangeChannel channel, core::TimestampUs now_us) const {
    deltamap::header_t h{};
    h.schema_version = deltamap::header_t::SCHEMA_VERSION;
    h.sender_id = options_.robot_id;
    h.seq = seq_[static_cast<std::size_t>(channel)];
    h.stamp_us = now_us < 0 ? 0 : now_us;
    return h;
  }

  // The peer record of a robot id, created on first sight; null when the table is full.
  Peer* peerFor(int id, core::TimestampUs now_us) {
    const int slot = peer_slot_[static_cast<std::size_t>(id)];
    if (slot >= 0) return &peers_[static_cast<std::size_t>(slot)];
    for (std::size_t i = 0; i < peers_.size(); ++i) {
      if (peers_[i].id < 0) {
        peers_[i].reset();
        peers_[i].id = id;
        peer_slot_[static_cast<std::size_t>(id)] = static_cast<int>(i);
        // A robot we did not know: it may lack our changes. Tell it soon.
        restartDigestInterval(now_us);
        return &peers_[i];
      }
    }
    return nullptr;
  }

  void restartPeer(Peer* peer, core::TimestampUs now_us) {
    const int id = peer->id;
    peer->reset();
    peer->id = id;
    ++counters_.peer_restarts;
    restartDigestInterval(now_us);
  }

  // Applies the sequence rule; false (counted) when the message must be refused.
  bool acceptSeq(Peer* peer, ExchangeChannel channel, std::int64_t seq, core::TimestampUs now_us) {
    std::int64_t& last = peer->last_seq[static_cast<std::size_t>(channel)];
    switch (internal::judgeSeq(last, seq, options_.restart_seq_gap)) {
      case SeqVerdict::kAccept:
        last = seq;
        return true;
      case SeqVerdict::kRestart:
        restartPeer(peer, now_us);
        peer->last_seq[static_cast<std::size_t>(channel)] = seq;
        return true;
      case SeqVerdict::kDuplicate:
        refuse(RefuseReason::kDuplicateSeq);
        return false;
      case SeqVerdict::kOutOfOrder:
        refuse(RefuseReason::kOutOfOrderSeq);
        return false;
    }
    return false;
  }

  void updateMissing(Peer* peer, int t, bool was_missing) {
    const bool now_missing = peer->isMissing(t);
    if (now_missing && !was_missing) ++peer->missing;
    if (!now_missing && was_missing) --peer->missing;
  }

  // ---- Receiving -----------------------------------------------------------------------

  void onTiles(const std::uint8_t* data, std::size_t size, core::DeltaMapper* mapper) {
    if (!hal::checkedDecode(data, size, &rx_tiles_).isOk()) return refuse(RefuseReason::kMalformed);
    const TilesMsg& m = rx_tiles_;
    if (m.header.sender_id == options_.robot_id) return refuse(RefuseReason::kOwnMessage);
    if (!hal::sameGeometry(m.geometry, geometry_)) return refuse(RefuseReason::kForeignGeometry);
    const core::TimestampUs now_us = last_now_us_;
    Peer* peer = peerFor(m.header.sender_id, now_us);
    if (peer == nullptr) return refuse(RefuseReason::kTooManyPeers);
    if (!acceptSeq(peer, ExchangeChannel::kTiles, m.header.seq, now_us)) return;
    if (m.tracking_state != TilesMsg::TRACKING_OK ||
        !(m.match_quality >= options_.min_sender_quality)) {
      return refuse(RefuseReason::kSenderNotTracking);
    }
    if (!mapper->options().accept_peer_maps) return refuse(RefuseReason::kRoleIgnoresMaps);
    // Every tile must decode before anything is merged.
    int index = 0;
    bool crc_failed = false, bad = false;
    hal::forEachTile(m, [&](const hal::TileEntry& tile) {
      if (bad || crc_failed) return;
      std::uint8_t* raw =
          batch_raw_.data() + static_cast<std::size_t>(index) * hal::kMaxRawTileBytes;
      const hal::TileDecodeResult r = codec_.decodeTile(tile, raw);
      if (r == hal::TileDecodeResult::kBadCrc) crc_failed = true;
      if (r != hal::TileDecodeResult::kOk && r != hal::TileDecodeResult::kBadCrc) bad = true;
      ++index;
    });
    if (bad) return refuse(RefuseReason::kMalformed);
    if (crc_failed) return refuse(RefuseReason::kCrc);
    // Within one run of a sender, later messages of a channel never carry an older version of a
    // tile: an older one means it restarted (and its seq 0 was lost).
    bool restarted = false;
    for (int i = 0; i < m.tile_count && !restarted; ++i) {
      const int t = m.tile_y[i] * tiles_x_ + m.tile_x[i];
      restarted = m.version[i] < peer->merged[static_cast<std::size_t>(t)];
    }
    if (restarted) {
      const std::int64_t seq = m.header.seq;
      restartPeer(peer, now_us);
      peer->last_seq[static_cast<std::size_t>(ExchangeChannel::kTiles)] = seq;
    }
    index = 0;
    hal::forEachTile(m, [&](const hal::TileEntry& tile) {
      const std::uint8_t* raw =
          batch_raw_.data() + static_cast<std::size_t>(index) * hal::kMaxRawTileBytes;
      ++index;
      mergeTile(tile, raw, peer, mapper);
    });
    peer->unanswered = 0;  // it answers (or dispatches): ask at the normal pace again
    ++counters_.batches_accepted;
  }

  void mergeTile(const hal::TileEntry& tile, const std::uint8_t* raw, Peer* peer,
                 core::DeltaMapper* mapper) {
    const int cells = tile.width_cells * tile.height_cells;
    hal::rawToPeerCells(raw, cells, grid_options_, rx_log_odds_.data(), rx_times_.data());
    core::PeerTile pt;
    pt.window = hal::tileWindow(geometry_, tile.tile_x, tile.tile_y);
    pt.log_odds = rx_log_odds_.data();
    pt.time_quantized = rx_times_.data();
    core::PeerTileOutcome outcome;
    if (!mapper->onPeerTile(pt, &outcome, options_.forward_peer_changes).isOk()) {
      return refuse(RefuseReason::kMergeFailed);
    }
    ++counters_.tiles_received;
    if (outcome.state_changes > 0) {
      ++counters_.tiles_changed_map;
      counters_.cells_changed += static_cast<std::uint64_t>(outcome.state_changes);
    }
    const int t = tile.tile_y * tiles_x_ + tile.tile_x;
    const auto ti = static_cast<std::size_t>(t);
    const bool was_missing = peer->isMissing(t);
    peer->merged[ti] = std::max(peer->merged[ti], tile.version);
    updateMissing(peer, t, was_missing);
    const std::int64_t owed = reply_ == Reply::kAll    ? outcome.kept_disagreeing
                              : reply_ == Reply::kTies ? outcome.kept_disagreeing_tied
                                                       : 0;
    if (owed > 0 && peer->replied[ti] != tile.version) {
      peer->replied[ti] = tile.version;
      if (resend_.add(t)) ++counters_.disagreement_replies;
    }
  }

  void onDigest(const std::uint8_t* data, std::size_t size, core::TimestampUs now_us) {
    if (!hal::checkedDecode(data, size, &rx_digest_).isOk())
      return refuse(RefuseReason::kMalformed);
    const DigestMsg& m = rx_digest_;
    if (m.header.sender_id == options_.robot_id) return refuse(RefuseReason::kOwnMessage);
    if (!hal::sameGeometry(m.geometry, geometry_) || m.total_tiles != tile_count_) {
      return refuse(RefuseReason::kForeignGeometry);
    }
    Peer* peer = peerFor(m.header.sender_id, now_us);
    if (peer == nullptr) return refuse(RefuseReason::kTooManyPeers);
    if (!acceptSeq(peer, ExchangeChannel::kDigest, m.header.seq, now_us)) return;
    // Versions only grow within one run of a robot: one that fell means it restarted.
    for (int i = 0; i < m.entry_count; ++i) {
      if (m.versions[i] < peer->advertised[static_cast<std::size_t>(m.first_tile + i)]) {
        const std::int64_t seq = m.header.seq;
        restartPeer(peer, now_us);
        peer->last_seq[static_cast<std::size_t>(ExchangeChannel::kDigest)] = seq;
        break;
      }
    }
    for (int i = 0; i < m.entry_count; ++i) {
      const int t = m.first_tile + i;
      const bool was_missing = peer->isMissing(t);
      peer->advertised[static_cast<std::size_t>(t)] = m.versions[i];
      updateMissing(peer, t, was_missing);
    }
    ++counters_.digests_accepted;
  }

  void onRequest(const std::uint8_t* data, std::size_t size, core::TimestampUs now_us) {
    if (!hal::checkedDecode(data, size, &rx_request_).isOk()) {
      return refuse(RefuseReason::kMalformed);
    }
    const RequestMsg& m = rx_request_;
    if (m.header.sender_id == options_.robot_id) return refuse(RefuseReason::kOwnMessage);
    if (m.target_id != options_.robot_id) return refuse(RefuseReason::kNotForUs);
    core::TimestampUs* last_from = &operator_last_request_us_;
    if (m.header.sender_id != deltamap::header_t::OPERATOR_ID) {
      // Tools all send as OPERATOR_ID with their own seq: only robots' seq are checked.
      Peer* peer = peerFor(m.header.sender_id, now_us);
      if (peer == nullptr) return refuse(RefuseReason::kTooManyPeers);
      if (!acceptSeq(peer, ExchangeChannel::kTileRequest, m.header.seq, now_us)) return;
      last_from = &peer->last_request_from_us;
    }
    if (*last_from != kNever &&
        now_us - *last_from < core::secondsToUs(options_.min_request_gap_s)) {
      return refuse(RefuseReason::kRateLimited);
    }
    for (int i = 0; i < m.tile_count; ++i) {
      if (m.tile_index[i] >= tile_count_) return refuse(RefuseReason::kForeignGeometry);
    }
    *last_from = now_us;
    ++counters_.requests_answered;
    for (int i = 0; i < m.tile_count; ++i) {
      // A tile about to be dispatched goes out anyway.
      const int t = m.tile_index[i];
      if (!dispatch_.contains(t) && resend_.add(t)) ++counters_.request_tiles_answered;
    }
  }

  // ---- Sending -------------------------------------------------------------------------

  // Moves the mapper's dirty tiles into our dispatch queue (when tracking well) and sends as
  // many as the outbox takes.
  void dispatchDirty(core::DeltaMapper* mapper, core::TimestampUs now_us) {
    core::DirtyTiles& dirty = mapper->mutableDirtyTiles();
    const bool tracking = trackingWell(*mapper);
    if (dirty.dirtyCount() > 0) {
      if (!tracking) {
        ++counters_.dispatches_held;
      } else {
        const int n = dirty.collectDirty(dirty_list_.data(), static_cast<int>(dirty_list_.size()));
        for (int i = 0; i < n; ++i) dispatch_.add(dirty_list_[static_cast<std::size_t>(i)]);
        dirty.clearDirty();
        // Only our own Δ-maps (afterMapChange) restart the digest interval: a forward of a
        // peer's change repeats what the peer's own digests already advertise.
        if (dirty_from_own_change_) restartDigestInterval(now_us);
        dirty_from_own_change_ = false;
      }
    }
    if (!tracking || dispatch_.empty()) return;
    const std::uint64_t bytes_before =
        counters_.channel[static_cast<std::size_t>(ExchangeChannel::kTiles)].bytes_sent;
    const int sent = sendQueue(&dispatch_, *mapper, now_us, nullptr);
    if (sent > 0) {
      ++counters_.dispatches;
      counters_.tiles_dispatched += static_cast<std::uint64_t>(sent);
      counters_.dispatch_bytes +=
          counters_.channel[static_cast<std::size_t>(ExchangeChannel::kTiles)].bytes_sent -
          bytes_before;
    }
  }

  void sendResends(const core::DeltaMapper& mapper, core::TimestampUs now_us) {
    if (resend_.empty()) return;
    const int sent = sendQueue(&resend_, mapper, now_us, &bucket_);
    counters_.tiles_resent += static_cast<std::uint64_t>(sent);
  }

  // Packs tiles from the front of *queue into batches and queues them in the outbox until the
  // queue is empty, the outbox is full or the bucket (if any) runs dry. Tiles leave the queue
  // only once their batch is in the outbox. Returns the tiles sent.
  int sendQueue(internal::TileQueue* queue, const core::DeltaMapper& mapper,
                core::TimestampUs now_us, internal::TokenBucket* bucket) {
    const core::TrackingEstimate& e = mapper.estimate();
    const std::int8_t state = wireTrackingState(e.state);
    const float quality = static_cast<float>(std::clamp(e.quality, 0.0, 1.0));
    int sent = 0;
    while (!queue->empty() && !outbox_.full()) {
      builder_.reset(header(ExchangeChannel::kTiles, now_us), wire_geometry_, state, quality);
      int taken = 0;
      while (!queue->empty()) {
        if (bucket != nullptr && !bucket->take()) break;
        const int t = queue->front();
        hal::TileEntry entry;
        codec_.encodeTile(mapper.map(), mapper.timeMap(), t % tiles_x_, t / tiles_x_,
                          static_cast<std::int32_t>(mapper.dirtyTiles().version(t)), &entry);
        if (!builder_.add(entry)) {
          if (bucket != nullptr) bucket->refund();
          break;
        }
        queue->popFront();
        batch_tiles_[static_cast<std::size_t>(taken++)] = t;
      }
      if (taken == 0) break;
      if (!outbox_.push(ExchangeChannel::kTiles, builder_.message(), &counters_)) {
        for (int i = taken - 1; i >= 0; --i)
          queue->pushFront(batch_tiles_[static_cast<std::size_t>(i)]);
        if (bucket != nullptr) bucket->refund(taken);
        break;
      }
      ++seq_[static_cast<std::size_t>(ExchangeChannel::kTiles)];
      sent += taken;
    }
    return sent;
  }

  void sendDigests(const core::DeltaMapper& mapper, core::TimestampUs now_us) {
    const int per = DigestMsg::MAX_ENTRIES;
    const int messages = (tile_count_ + per - 1) / per;
    if (outbox_.freeSlots() < messages) {
      ++counters_.outbox_full;
      return;  // try again next poll
    }
    const core::DirtyTiles& dirty = mapper.dirtyTiles();
    for (int first = 0; first < tile_count_; first += per) {
      const int n = std::min(per, tile_count_ - first);
      tx_digest_.header = header(ExchangeChannel::kDigest, now_us);
      tx_digest_.geometry = wire_geometry_;
      tx_digest_.first_tile = first;
      tx_digest_.total_tiles = tile_count_;
      tx_digest_.entry_count = static_cast<std::int16_t>(n);
      tx_digest_.versions.resize(static_cast<std::size_t>(n));
      for (int i = 0; i < n; ++i) {
        tx_digest_.versions[static_cast<std::size_t>(i)] =
            static_cast<std::int32_t>(dirty.version(first + i));
      }
      if (outbox_.push(ExchangeChannel::kDigest, tx_digest_, &counters_)) {
        ++seq_[static_cast<std::size_t>(ExchangeChannel::kDigest)];
        ++counters_.digests_sent;
      }
    }
    next_digest_us_ = now_us + core::secondsToUs(digest_interval_s_);
    digest_interval_s_ = std::min(options_.digest_max_interval_s, 2.0 * digest_interval_s_);
  }

  void sendRequests(core::TimestampUs now_us) {
    for (Peer& peer : peers_) {
      if (peer.id < 0 || peer.missing == 0) continue;
      if (peer.next_request_to_us != kNever && now_us < peer.next_request_to_us) continue;
      if (outbox_.full()) {
        ++counters_.outbox_full;
        return;
      }
      const core::TimestampUs retry_us = core::secondsToUs(options_.request_retry_s);
      int n = 0;
      tx_request_.tile_index.resize(static_cast<std::size_t>(options_.max_request_tiles));
      for (int k = 0; k < tile_count_ && n < options_.max_request_tiles; ++k) {
        const int t = (peer.request_cursor + k) % tile_count_;
        const auto ti = static_cast<std::size_t>(t);
        if (!peer.isMissing(t)) continue;
        if (peer.asked_us[ti] != kNever && now_us - peer.asked_us[ti] < retry_us) continue;
        tx_request_.tile_index[static_cast<std::size_t>(n++)] = t;
      }
      if (n == 0) continue;
      tx_request_.tile_index.resize(static_cast<std::size_t>(n));
      tx_request_.header = header(ExchangeChannel::kTileRequest, now_us);
      tx_request_.target_id = peer.id;
      tx_request_.tile_count = static_cast<std::int16_t>(n);
      if (!outbox_.push(ExchangeChannel::kTileRequest, tx_request_, &counters_)) return;
      ++seq_[static_cast<std::size_t>(ExchangeChannel::kTileRequest)];
      ++counters_.requests_sent;
      counters_.request_tiles_asked += static_cast<std::uint64_t>(n);
      for (int i = 0; i < n; ++i) {
        peer.asked_us[static_cast<std::size_t>(
            tx_request_.tile_index[static_cast<std::size_t>(i)])] = now_us;
      }
      peer.request_cursor =
          (tx_request_.tile_index[static_cast<std::size_t>(n - 1)] + 1) % tile_count_;
      // A peer that does not answer four requests in a row (it lost tracking, or it left) is
      // asked less and less often, down to once per 32 intervals; any batch from it restores
      // the pace. (Under 50 % loss a request and its answer both arrive 1 time in 4, so four in a
      // row fail 1 time in 3: the back-off costs little there.)
      ++peer.unanswered;
      const int backoff = peer.unanswered <= 4 ? 1 : 1 << std::min(5, peer.unanswered - 4);
      peer.next_request_to_us = now_us + core::secondsToUs(options_.request_interval_s * backoff);
    }
  }

 public:
  core::TimestampUs last_now_us_ = 0;

 private:
  const core::GridGeometry geometry_;
  const deltamap::map_geometry_t wire_geometry_;
  const core::OccupancyGridOptions grid_options_;
  const int tiles_x_, tiles_y_, tile_count_;
  hal::TileCodec codec_;
  hal::TileBatchBuilder builder_;
  internal::Outbox outbox_;
  internal::TokenBucket bucket_;
  internal::TileQueue dispatch_;  // our changed tiles waiting to go out
  internal::TileQueue resend_;    // tiles owed to a request or a disagreement
  std::vector<Peer> peers_;
  std::array<int, 256> peer_slot_{};
  core::TimestampUs operator_last_request_us_ = kNever;
  std::array<std::int64_t, kExchangeChannelCount> seq_{};
  Reply reply_ = Reply::kNone;
  double digest_interval_s_ = 1.0;
  bool dirty_from_own_change_ = false;  // afterMapChange() marked tiles not dispatched yet
  core::TimestampUs next_digest_us_ = kNever;
  std::vector<int> dirty_list_;
  std::array<int, TilesMsg::MAX_TILES> batch_tiles_{};
  std::vector<std::uint8_t> batch_raw_;
  std::vector<std::int16_t> rx_log_odds_;
  std::vector<std::uint8_t> rx_times_;
  TilesMsg rx_tiles_{};
  DigestMsg rx_digest_{};
  RequestMsg rx_request_{};
  DigestMsg tx_digest_{};
  RequestMsg tx_request_{};
};

core::Result<std::unique_ptr<MapExchange>> MapExchange::create(const MapExchangeOptions& options,
                                                               const core::DeltaMapper& mapper) {
  if (auto s = options.validate(); !s.isOk()) return s;
  if (mapper.options().tile_size_cells != deltamap::map_tiles_t::TILE_SIDE_CELLS) {
    return core::invalidArgument("exchange: the mapper's tile_size_cells must be 32 (the wire's)");
  }
  const core::GridGeometry& g = mapper.map().geometry();
  if (g.width() > deltamap::map_geometry_t::MAX_SIDE_CELLS ||
      g.height() > deltamap::map_geometry_t::MAX_SIDE_CELLS) {
    return core::invalidArgument("exchange: the map is larger than map_geometry_t allows");
  }
  return std::unique_ptr<MapExchange>(new MapExchange(std::make_unique<Impl>(options, mapper)));
}

MapExchange::MapExchange(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MapExchange::~MapExchange() = default;

void MapExchange::onMessage(const char* channel, const std::uint8_t* data, std::size_t size,
                            core::TimestampUs now_us, core::DeltaMapper* mapper) {
  ExchangeChannel c;
  if (!exchangeChannelFromName(channel, &c)) {
    ++impl_->counters_.refused[static_cast<std::size_t>(RefuseReason::kUnknownChannel)];
    return;
  }
  onMessage(c, data, size, now_us, mapper);
}

void MapExchange::onMessage(ExchangeChannel channel, const std::uint8_t* data, std::size_t size,
                            core::TimestampUs now_us, core::DeltaMapper* mapper) {
  impl_->last_now_us_ = now_us;
  impl_->onMessage(channel, data, size, now_us, mapper);
}

void MapExchange::afterMapChange(core::DeltaMapper* mapper, core::TimestampUs now_us) {
  impl_->last_now_us_ = now_us;
  impl_->afterMapChange(mapper, now_us);
}
void MapExchange::poll(core::DeltaMapper* mapper, core::TimestampUs now_us) {
  impl_->last_now_us_ = now_us;
  impl_->poll(mapper, now_us);
}
bool MapExchange::pop(OutgoingMessage* message) { return impl_->pop(message); }
int MapExchange::pending() const { return impl_->pending(); }
const ExchangeCounters& MapExchange::counters() const { return impl_->counters_; }
const MapExchangeOptions& MapExchange::options() const { return impl_->options_; }
int MapExchange::peerCount() const { return impl_->peerCount(); }
int MapExchange::missingTiles() const { return impl_->missingTiles(); }

}  // namespace deltamap::daemon
