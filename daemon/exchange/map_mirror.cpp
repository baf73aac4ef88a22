#include "daemon/exchange/map_mirror.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "daemon/exchange/exchange_internal.h"
#include "deltamap/header_t.hpp"
#include "deltamap/map_tiles_t.hpp"
#include "deltamap/tile_digest_t.hpp"
#include "deltamap/tile_request_t.hpp"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/tile_batch.h"
#include "hal/lcm/tile_codec.h"

namespace deltamap::daemon {

core::Status MapMirrorOptions::validate() const {
  if (max_senders < 1 || max_senders > 258) {
    return core::invalidArgument("mirror.max_senders must be in 1..258");
  }
  if (max_cells < 1) return core::invalidArgument("mirror.max_cells must be >= 1");
  if (!(std::isfinite(request_interval_s) && request_interval_s > 0.0 &&
        std::isfinite(request_retry_s) && request_retry_s > 0.0)) {
    return core::invalidArgument("mirror: request_interval_s, request_retry_s must be > 0");
  }
  if (max_request_tiles < 1 || max_request_tiles > deltamap::tile_request_t::MAX_TILES) {
    return core::invalidArgument("mirror.max_request_tiles must be in 1..320");
  }
  if (restart_seq_gap < 1) return core::invalidArgument("mirror.restart_seq_gap must be >= 1");
  return core::Status::ok();
}

int MirroredMap::tilesReceived() const {
  int n = 0;
  for (std::int32_t v : tile_version) n += v >= 0 ? 1 : 0;
  return n;
}

namespace {

using internal::kNever;
using internal::SeqVerdict;

// Bookkeeping of one mirrored sender besides its MirroredMap.
struct SenderState {
  std::array<std::int64_t, kExchangeChannelCount> last_seq{{-1, -1, -1}};
  std::vector<std::int32_t> advertised;     // from its digests; -1: not advertised
  std::vector<core::TimestampUs> asked_us;  // when we last asked for the tile
  core::TimestampUs next_request_us = kNever;
  int request_cursor = 0;
  bool has_digest = false;
};

}  // namespace

class MapMirror::Impl {
 public:
  explicit Impl(const MapMirrorOptions& options) : options_(options) {
    hal::reserveMessage(&rx_tiles_);
    hal::reserveMessage(&rx_digest_);
    hal::reserveMessage(&tx_request_);
  }

  void onMessage(const char* channel, const std::uint8_t* data, std::size_t size,
                 core::TimestampUs now_us) {
    ExchangeChannel c;
    if (!exchangeChannelFromName(channel, &c)) return refuse(RefuseReason::kUnknownChannel);
    ChannelCounters& ch = counters_.channel[static_cast<std::size_t>(c)];
    ++ch.messages_received;
    ch.bytes_received += size;
    switch (c) {
      case ExchangeChannel::kTiles:
        return onTiles(data, size, now_us);
      case ExchangeChannel::kDigest:
        return onDigest(data, size, now_us);
      case ExchangeChannel::kTileRequest:
        return;  // other tools' and robots' requests: nothing for us
    }
  }

  void poll(core::TimestampUs now_us) {
    if (!options_.request_missing) return;
    const core::TimestampUs retry_us = core::secondsToUs(options_.request_retry_s);
    for (std::size_t s = 0; s < maps_.size(); ++s) {
      MirroredMap& map = maps_[s];
      SenderState& st = states_[s];
      if (!st.has_digest || map.sender_id < 0 || map.sender_id > deltamap::header_t::MAX_ROBOT_ID)
        continue;
      if (st.next_request_us != kNever && now_us < st.next_request_us) continue;
      if (outbox_.full()) {
        ++counters_.outbox_full;
        return;
      }
      const int tiles = map.tiles_x * map.tiles_y;
      int n = 0;
      tx_request_.tile_index.resize(static_cast<std::size_t>(options_.max_request_tiles));
      for (int k = 0; k < tiles && n < options_.max_request_tiles; ++k) {
        const int t = (st.request_cursor + k) % tiles;
        const auto ti = static_cast<std::size_t>(t);
        if (st.advertised[ti] < 0 || st.advertised[ti] <= map.tile_version[ti]) continue;
        if (st.asked_us[ti] != kNever && now_us - st.asked_us[ti] < retry_us) continue;
        tx_request_.tile_index[static_cast<std::size_t>(n++)] = t;
      }
      if (n == 0) continue;
      tx_request_.tile_index.resize(static_cast<std::size_t>(n));
      tx_request_.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
      tx_request_.header.sender_id = deltamap::header_t::OPERATOR_ID;
      tx_request_.header.seq = request_seq_;
      tx_request_.header.stamp_us = now_us < 0 ? 0 : now_us;
      tx_request_.target_id = map.sender_id;
      tx_request_.tile_count = static_cast<std::int16_t>(n);
      if (!outbox_.push(ExchangeChannel::kTileRequest, tx_request_, &counters_)) return;
      ++request_seq_;
      ++counters_.requests_sent;
      counters_.request_tiles_asked += static_cast<std::uint64_t>(n);
      for (int i = 0; i < n; ++i) {
        st.asked_us[static_cast<std::size_t>(tx_request_.tile_index[static_cast<std::size_t>(i)])] =
            now_us;
      }
      st.request_cursor = (tx_request_.tile_index[static_cast<std::size_t>(n - 1)] + 1) % tiles;
      st.next_request_us = now_us + core::secondsToUs(options_.request_interval_s);
    }
  }

  bool pop(OutgoingMessage* m) { return outbox_.pop(m); }

  MapMirrorOptions options_;
  std::vector<MirroredMap> maps_;
  std::vector<SenderState> states_;
  std::uint64_t changes_ = 0;
  ExchangeCounters counters_;

 private:
  void refuse(RefuseReason reason) { ++counters_.refused[static_cast<std::size_t>(reason)]; }

  // The mirror of a sender with this geometry; created on first sight. Null (counted) when the
  // table is full or the geometry is too large or differs from the one it had.
  int senderFor(int id, const deltamap::map_geometry_t& wire) {
    for (std::size_t s = 0; s < maps_.size(); ++s) {
      if (maps_[s].sender_id != id) continue;
      if (!hal::sameGeometry(wire, maps_[s].geometry)) {
        refuse(RefuseReason::kForeignGeometry);
        return -1;
      }
      return static_cast<int>(s);
    }
    if (static_cast<int>(maps_.size()) >= options_.max_senders) {
      refuse(RefuseReason::kTooManyPeers);
      return -1;
    }
    const std::int64_t cells = static_cast<std::int64_t>(wire.width_cells) * wire.height_cells;
    auto geometry =
        core::GridGeometry::create({wire.origin_x_m, wire.origin_y_m, wire.origin_yaw_rad},
                                   wire.resolution_m, wire.width_cells, wire.height_cells);
    if (!geometry.isOk() || cells > options_.max_cells) {
      refuse(RefuseReason::kForeignGeometry);
      return -1;
    }
    MirroredMap map;
    map.sender_id = id;
    map.geometry = *geometry;
    map.cells.assign(static_cast<std::size_t>(cells), deltamap::map_tiles_t::CELL_UNKNOWN);
    map.time_values.assign(static_cast<std::size_t>(cells), 0);
    map.tiles_x = hal::tilesAlong(wire.width_cells);
    map.tiles_y = hal::tilesAlong(wire.height_cells);
    const auto tiles = static_cast<std::size_t>(map.tiles_x * map.tiles_y);
    map.tile_version.assign(tiles, -1);
    map.tile_received_us.assign(tiles, -1);
    SenderState st;
    st.advertised.assign(tiles, -1);
    st.asked_us.assign(tiles, kNever);
    maps_.push_back(std::move(map));
    states_.push_back(std::move(st));
    return static_cast<int>(maps_.size()) - 1;
  }

  void restart(std::size_t s) {
    std::fill(maps_[s].tile_version.begin(), maps_[s].tile_version.end(), -1);
    SenderState& st = states_[s];
    st.last_seq.fill(-1);
    std::fill(st.advertised.begin(), st.advertised.end(), -1);
    std::fill(st.asked_us.begin(), st.asked_us.end(), kNever);
    st.next_request_us = kNever;
    st.has_digest = false;
    ++counters_.peer_restarts;
  }

  bool acceptSeq(std::size_t s, ExchangeChannel channel, std::int64_t seq) {
    std::int64_t& last = states_[s].last_seq[static_cast<std::size_t>(channel)];
    switch (internal::judgeSeq(last, seq, options_.restart_seq_gap)) {
      case SeqVerdict::kAccept:
        last = seq;
        return true;
      case SeqVerdict::kRestart:
        restart(s);
        states_[s].last_seq[static_cast<std::size_t>(channel)] = seq;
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

  void onTiles(const std::uint8_t* data, std::size_t size, core::TimestampUs now_us) {
    if (!hal::checkedDecode(data, size, &rx_tiles_).isOk()) return refuse(RefuseReason::kMalformed);
    const deltamap::map_tiles_t& m = rx_tiles_;
    const int found = senderFor(m.header.sender_id, m.geometry);
    if (found < 0) return;
    const auto s = static_cast<std::size_t>(found);
    if (!acceptSeq(s, ExchangeChannel::kTiles, m.header.seq)) return;
    // Decode every tile first: a batch is taken whole or not at all.
    bool bad = false, crc = false;
    int index = 0;
    hal::forEachTile(m, [&](const hal::TileEntry& tile) {
      if (bad || crc) return;
      const hal::TileDecodeResult r = codec_.decodeTile(
          tile, batch_raw_.data() + static_cast<std::size_t>(index++) * hal::kMaxRawTileBytes);
      crc = r == hal::TileDecodeResult::kBadCrc;
      bad = r != hal::TileDecodeResult::kOk && !crc;
    });
    if (bad) return refuse(RefuseReason::kMalformed);
    if (crc) return refuse(RefuseReason::kCrc);
    MirroredMap& map = maps_[s];
    for (int i = 0; i < m.tile_count; ++i) {
      const auto t = static_cast<std::size_t>(m.tile_y[i] * map.tiles_x + m.tile_x[i]);
      if (m.version[i] < map.tile_version[t]) {
        const std::int64_t seq = m.header.seq;
        restart(s);
        states_[s].last_seq[static_cast<std::size_t>(ExchangeChannel::kTiles)] = seq;
        break;
      }
    }
    index = 0;
    const int width = map.geometry.width();
    bool changed = false;
    hal::forEachTile(m, [&](const hal::TileEntry& tile) {
      const std::uint8_t* raw =
          batch_raw_.data() + static_cast<std::size_t>(index++) * hal::kMaxRawTileBytes;
      const core::CellWindow w = hal::tileWindow(map.geometry, tile.tile_x, tile.tile_y);
      const int code_bytes = (w.width() * w.height() + 3) / 4;
      int k = 0;
      for (int y = w.y0; y < w.y1; ++y) {
        for (int x = w.x0; x < w.x1; ++x, ++k) {
          const auto c = static_cast<std::size_t>(static_cast<std::int64_t>(y) * width + x);
          const std::uint8_t code = hal::rawCellCode(raw, k);
          changed = changed || map.cells[c] != code;
          map.cells[c] = code;
          map.time_values[c] = raw[code_bytes + k];
        }
      }
      const auto t = static_cast<std::size_t>(tile.tile_y * map.tiles_x + tile.tile_x);
      map.tile_version[t] = std::max(map.tile_version[t], tile.version);
      map.tile_received_us[t] = now_us;
      ++counters_.tiles_received;
    });
    map.tracking_state = m.tracking_state;
    map.match_quality = m.match_quality;
    map.last_batch_us = now_us;
    ++counters_.batches_accepted;
    if (changed) {
      ++changes_;
      ++counters_.tiles_changed_map;
    }
  }

  void onDigest(const std::uint8_t* data, std::size_t size, core::TimestampUs) {
    if (!hal::checkedDecode(data, size, &rx_digest_).isOk())
      return refuse(RefuseReason::kMalformed);
    const deltamap::tile_digest_t& m = rx_digest_;
    const int found = senderFor(m.header.sender_id, m.geometry);
    if (found < 0) return;
    const auto s = static_cast<std::size_t>(found);
    if (!acceptSeq(s, ExchangeChannel::kDigest, m.header.seq)) return;
    SenderState& st = states_[s];
    for (int i = 0; i < m.entry_count; ++i) {
      if (m.versions[i] < st.advertised[static_cast<std::size_t>(m.first_tile + i)]) {
        const std::int64_t seq = m.header.seq;
        restart(s);
        st.last_seq[static_cast<std::size_t>(ExchangeChannel::kDigest)] = seq;
        break;
      }
    }
    for (int i = 0; i < m.entry_count; ++i) {
      st.advertised[static_cast<std::size_t>(m.first_tile + i)] = m.versions[i];
    }
    st.has_digest = true;
    ++counters_.digests_accepted;
  }

  hal::TileCodec codec_;
  internal::Outbox outbox_{16};
  std::vector<std::uint8_t> batch_raw_ = std::vector<std::uint8_t>(
      static_cast<std::size_t>(deltamap::map_tiles_t::MAX_TILES) * hal::kMaxRawTileBytes);
  deltamap::map_tiles_t rx_tiles_{};
  deltamap::tile_digest_t rx_digest_{};
  deltamap::tile_request_t tx_request_{};
  std::int64_t request_seq_ = 0;
};

core::Result<std::unique_ptr<MapMirror>> MapMirror::create(const MapMirrorOptions& options) {
  if (auto s = options.validate(); !s.isOk()) return s;
  return std::unique_ptr<MapMirror>(new MapMirror(std::make_unique<Impl>(options)));
}

MapMirror::MapMirror(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MapMirror::~MapMirror() = default;

void MapMirror::onMessage(const char* channel, const std::uint8_t* data, std::size_t size,
                          core::TimestampUs now_us) {
  impl_->onMessage(channel, data, size, now_us);
}
void MapMirror::poll(core::TimestampUs now_us) { impl_->poll(now_us); }
bool MapMirror::pop(OutgoingMessage* message) { return impl_->pop(message); }
int MapMirror::senderCount() const { return static_cast<int>(impl_->maps_.size()); }
const MirroredMap& MapMirror::sender(int index) const {
  return impl_->maps_[static_cast<std::size_t>(index)];
}
const MirroredMap* MapMirror::findSender(int sender_id) const {
  for (const MirroredMap& m : impl_->maps_) {
    if (m.sender_id == sender_id) return &m;
  }
  return nullptr;
}
std::uint64_t MapMirror::changeCount() const { return impl_->changes_; }
const ExchangeCounters& MapMirror::counters() const { return impl_->counters_; }

}  // namespace deltamap::daemon
