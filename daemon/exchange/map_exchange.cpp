#include "daemon/exchange/map_exchange.h"

#include <cmath>

#include "deltamap/header_t.hpp"
#include "deltamap/map_tiles_t.hpp"
#include "deltamap/tile_request_t.hpp"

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
  return core::Status::ok();
}

// The engine's state. (Implementation in progress: this commit fixes the API only.)
class MapExchange::Impl {
 public:
  explicit Impl(const MapExchangeOptions& options) : options_(options) {}
  MapExchangeOptions options_;
  ExchangeCounters counters_;
};

core::Result<std::unique_ptr<MapExchange>> MapExchange::create(const MapExchangeOptions& options,
                                                               const core::DeltaMapper& mapper) {
  if (auto s = options.validate(); !s.isOk()) return s;
  if (mapper.options().tile_size_cells != deltamap::map_tiles_t::TILE_SIDE_CELLS) {
    return core::invalidArgument("exchange: the mapper's tile_size_cells must be 32 (the wire's)");
  }
  return std::unique_ptr<MapExchange>(new MapExchange(std::make_unique<Impl>(options)));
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

void MapExchange::onMessage(ExchangeChannel channel, const std::uint8_t*, std::size_t size,
                            core::TimestampUs, core::DeltaMapper*) {
  ChannelCounters& ch = impl_->counters_.channel[static_cast<std::size_t>(channel)];
  ++ch.messages_received;
  ch.bytes_received += size;
}

void MapExchange::afterMapChange(core::DeltaMapper*, core::TimestampUs) {}
void MapExchange::poll(core::DeltaMapper*, core::TimestampUs) {}
bool MapExchange::pop(OutgoingMessage*) { return false; }
int MapExchange::pending() const { return 0; }
const ExchangeCounters& MapExchange::counters() const { return impl_->counters_; }
const MapExchangeOptions& MapExchange::options() const { return impl_->options_; }
int MapExchange::peerCount() const { return 0; }
int MapExchange::missingTiles() const { return 0; }

}  // namespace deltamap::daemon
