#include "daemon/rt_loop/map_exchange_endpoint.h"

#include <cstring>

#include "daemon/transport/lcm_transport.h"

namespace deltamap::daemon {

bool exchangeCounterInStatus(const char* name) {
  if (std::strncmp(name, "refused.", 8) == 0) return true;
  // 13 refusal reasons + these 10 fill robot_status_t's 64 counters with the loop's 41.
  static const char* const kChosen[] = {
      "tx.tiles.bytes",   "rx.tiles.bytes", "tx.digest.bytes", "dispatches",       "dispatch_bytes",
      "tiles_dispatched", "tiles_resent",   "requests_sent",   "batches_accepted", "tiles_received",
  };
  for (const char* chosen : kChosen) {
    if (std::strcmp(name, chosen) == 0) return true;
  }
  return false;
}

MapExchangeEndpoint::MapExchangeEndpoint(std::unique_ptr<MapExchange> exchange)
    : exchange_(std::move(exchange)) {}

std::vector<std::string> MapExchangeEndpoint::channels() const {
  std::vector<std::string> names;
  for (int i = 0; i < kExchangeChannelCount; ++i) {
    names.emplace_back(exchangeChannelName(static_cast<ExchangeChannel>(i)));
  }
  return names;
}

void MapExchangeEndpoint::onMessage(const char* channel, const std::uint8_t* data, std::size_t size,
                                    core::TimestampUs now_us, core::DeltaMapper* mapper) {
  exchange_->onMessage(channel, data, size, now_us, mapper);
}

void MapExchangeEndpoint::afterMapChange(core::DeltaMapper* mapper, core::TimestampUs now_us) {
  exchange_->afterMapChange(mapper, now_us);
}

void MapExchangeEndpoint::poll(core::DeltaMapper* mapper, core::TimestampUs now_us) {
  exchange_->poll(mapper, now_us);
}

int MapExchangeEndpoint::drainTo(LcmTransport* transport) {
  OutgoingMessage message;
  int n = 0;
  while (exchange_->pop(&message)) {
    if (!transport->publish(message.channel_name, message.data, message.size)) {
      ++publish_refused_;
    }
    ++n;
  }
  return n;
}

void MapExchangeEndpoint::forEachCounter(CounterVisitor visit, void* context) const {
  forEachExchangeCounter(exchange_->counters(), [&](const char* name, std::uint64_t value) {
    if (exchangeCounterInStatus(name)) visit(context, name, value);
  });
}

}  // namespace deltamap::daemon
