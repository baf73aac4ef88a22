#include "daemon/exchange/map_mirror.h"

#include <cmath>

#include "deltamap/tile_request_t.hpp"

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

// The mirror's state. (Implementation in progress: this commit fixes the API only.)
class MapMirror::Impl {
 public:
  explicit Impl(const MapMirrorOptions& options) : options_(options) {}
  MapMirrorOptions options_;
  std::vector<MirroredMap> senders_;
  std::uint64_t changes_ = 0;
  ExchangeCounters counters_;
};

core::Result<std::unique_ptr<MapMirror>> MapMirror::create(const MapMirrorOptions& options) {
  if (auto s = options.validate(); !s.isOk()) return s;
  return std::unique_ptr<MapMirror>(new MapMirror(std::make_unique<Impl>(options)));
}

MapMirror::MapMirror(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MapMirror::~MapMirror() = default;

void MapMirror::onMessage(const char*, const std::uint8_t*, std::size_t, core::TimestampUs) {}
void MapMirror::poll(core::TimestampUs) {}
bool MapMirror::pop(OutgoingMessage*) { return false; }
int MapMirror::senderCount() const { return static_cast<int>(impl_->senders_.size()); }
const MirroredMap& MapMirror::sender(int index) const {
  return impl_->senders_[static_cast<std::size_t>(index)];
}
const MirroredMap* MapMirror::findSender(int sender_id) const {
  for (const MirroredMap& m : impl_->senders_) {
    if (m.sender_id == sender_id) return &m;
  }
  return nullptr;
}
std::uint64_t MapMirror::changeCount() const { return impl_->changes_; }
const ExchangeCounters& MapMirror::counters() const { return impl_->counters_; }

}  // namespace deltamap::daemon
