#pragma once

#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "core/common/spsc_ring.h"
#include "core/types/status.h"

namespace deltamap::daemon {

// Largest message taken off the wire for the loop (one Ethernet frame: every team message is
// built to fit one, lcmtypes/README.md); larger ones are dropped and counted.
constexpr std::size_t kMaxInboundBytes = 1500;
// Largest message the loop publishes (robot_status_t with its counters: ~2.3 kB).
constexpr std::size_t kMaxOutboundBytes = 4096;
// Channel names up to 63 characters (the frame budget of lcmtypes/README.md).
constexpr std::size_t kChannelNameBytes = 64;

// A received message copied off the LCM thread.
struct InboundMessage {
  char channel[kChannelNameBytes] = {};
  std::uint16_t size = 0;
  std::uint8_t data[kMaxInboundBytes];
};

// An encoded message for the LCM thread to publish.
struct OutboundMessage {
  char channel[kChannelNameBytes] = {};
  std::uint16_t size = 0;
  std::uint8_t data[kMaxOutboundBytes];
};

// Queue lengths (fixed at compile time: SpscRing's capacity is a template argument).
constexpr std::size_t kInboundSlots = 256;   // ~390 kB
constexpr std::size_t kOutboundSlots = 128;  // ~520 kB
using InboundRing = core::SpscRing<InboundMessage, kInboundSlots>;
using OutboundRing = core::SpscRing<OutboundMessage, kOutboundSlots>;

// Counters of the transport (health; any thread may read them).
struct TransportStats {
  std::uint64_t received = 0;           // messages on the subscribed channels
  std::uint64_t inbound_dropped = 0;    // the loop's queue was full
  std::uint64_t inbound_oversized = 0;  // larger than kMaxInboundBytes, or an overlong channel
  std::uint64_t published = 0;
  std::uint64_t publish_errors = 0;
  std::uint64_t outbound_dropped = 0;  // the publisher queue was full (loop side)
  std::uint64_t outbound_oversized = 0;
  std::uint64_t handle_errors = 0;  // lcm_handle failures
};

// The daemon's LCM thread: it runs every LCM handler of the process (the team channels
// subscribed here, and the LCM HAL's SIM_* subscriptions made on the same instance), copies
// team messages into a bounded lock-free ring for the real-time loop, and publishes what the
// loop queued in a second ring. Neither side ever blocks the other: a full ring drops the
// message and counts it. The loop wakes the thread through an eventfd after queueing.
// Publishing uses lcm_publish on raw bytes (no allocation); handlers copy into the ring.
class LcmTransport {
 public:
  // Subscribes the exact channel names on lcm (which must outlive the transport) and starts
  // the thread. One-line error when LCM is not usable.
  static core::Result<std::unique_ptr<LcmTransport>> create(
      ::lcm::LCM* lcm, const std::vector<std::string>& channels);
  // Stops the thread, then unsubscribes.
  ~LcmTransport();
  LcmTransport(const LcmTransport&) = delete;
  LcmTransport& operator=(const LcmTransport&) = delete;

  // Stops and joins the thread (idempotent); after it no handler runs, so objects whose
  // subscriptions live on the same LCM instance may be destroyed.
  void stop();

  // Loop thread (the single producer): queues a message for publishing and wakes the LCM
  // thread; false (counted) when it does not fit or the queue is full.
  bool publish(const char* channel, const std::uint8_t* data, std::size_t size);
  // Loop thread (the single consumer): the oldest received message; false when none.
  bool pop(InboundMessage* message) { return inbound_->pop(message); }
  // Received messages waiting for the loop.
  std::size_t pending() const { return inbound_->size(); }

  TransportStats stats() const;

 private:
  explicit LcmTransport(::lcm::LCM* lcm);
  static void onMessage(const lcm_recv_buf_t* rbuf, const char* channel, void* user);
  void handle(const lcm_recv_buf_t* rbuf, const char* channel);
  void run();
  void drainOutbound();

  ::lcm::LCM* lcm_;
  int wake_fd_ = -1;
  std::vector<lcm_subscription_t*> subscriptions_;
  std::unique_ptr<InboundRing> inbound_;
  std::unique_ptr<OutboundRing> outbound_;
  InboundMessage scratch_in_;    // LCM thread
  OutboundMessage scratch_out_;  // loop thread (publish)
  OutboundMessage draining_;     // LCM thread
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> received_{0}, oversized_in_{0}, published_{0}, publish_errors_{0},
      oversized_out_{0}, handle_errors_{0};
  std::thread thread_;
};

}  // namespace deltamap::daemon
