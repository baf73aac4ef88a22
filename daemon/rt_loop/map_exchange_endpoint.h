#pragma once

#include <memory>
#include <string>
#include <vector>

#include "daemon/exchange/map_exchange.h"
#include "daemon/rt_loop/exchange_endpoint.h"

namespace deltamap::daemon {

// The real-time loop's view of MapExchange (daemon/exchange): messages in, dispatch hook, poll,
// outbox drained into the LCM transport, and a subset of its counters for robot_status_t
// (every refusal reason, then the traffic and dispatch figures; the message holds 64 counters).
class MapExchangeEndpoint final : public ExchangeEndpoint {
 public:
  explicit MapExchangeEndpoint(std::unique_ptr<MapExchange> exchange);

  std::vector<std::string> channels() const override;
  void onMessage(const char* channel, const std::uint8_t* data, std::size_t size,
                 core::TimestampUs now_us, core::DeltaMapper* mapper) override;
  void afterMapChange(core::DeltaMapper* mapper, core::TimestampUs now_us) override;
  void poll(core::DeltaMapper* mapper, core::TimestampUs now_us) override;
  int drainTo(LcmTransport* transport) override;
  void forEachCounter(CounterVisitor visit, void* context) const override;

  const MapExchange& exchange() const { return *exchange_; }
  MapExchange& mutableExchange() { return *exchange_; }
  // Outgoing messages the transport's queue could not take (lost; anti-entropy repairs).
  std::uint64_t publishRefused() const { return publish_refused_; }

 private:
  std::unique_ptr<MapExchange> exchange_;
  std::uint64_t publish_refused_ = 0;
};

// Whether an exchange counter (forEachExchangeCounter name) goes into the status message.
bool exchangeCounterInStatus(const char* name);

}  // namespace deltamap::daemon
