#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "core/delta_mapper/delta_mapper.h"
#include "core/types/time.h"

namespace deltamap::daemon {

class LcmTransport;

// What the real-time loop needs from a map exchange engine (MapExchange behind an adapter;
// fakes in tests). Every call happens on the loop thread, which owns the DeltaMapper.
class ExchangeEndpoint {
 public:
  virtual ~ExchangeEndpoint() = default;
  // Channels the transport subscribes for it.
  virtual std::vector<std::string> channels() const = 0;
  // One received message (channel name, whole encoded LCM message).
  virtual void onMessage(const char* channel, const std::uint8_t* data, std::size_t size,
                         core::TimestampUs now_us, core::DeltaMapper* mapper) = 0;
  // After applyJob() accepted and merged a local Δ-map (Algorithm 1, line 14).
  virtual void afterMapChange(core::DeltaMapper* mapper, core::TimestampUs now_us) = 0;
  // Once per loop cycle.
  virtual void poll(core::DeltaMapper* mapper, core::TimestampUs now_us) = 0;
  // Moves every queued outgoing message into the transport; returns how many.
  virtual int drainTo(LcmTransport* transport) = 0;
  // Status counters: calls visit(context, name, value) for each, always in the same order
  // with the same names (names [a-z0-9_.], robot_status_t).
  using CounterVisitor = void (*)(void* context, const char* name, std::uint64_t value);
  virtual void forEachCounter(CounterVisitor visit, void* context) const = 0;
};

}  // namespace deltamap::daemon
