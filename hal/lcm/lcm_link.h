#pragma once

#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "core/types/status.h"
#include "hal/lcm/channels.h"

// Plumbing shared by the LCM HAL backend: options, link counters, raw (allocation-free)
// publishing and subscribing.
namespace deltamap::hal {

// Binds an LCM HAL object to one robot served by the simulator's world server.
struct LcmHalOptions {
  int robot_id = 0;                                // 0..header_t::MAX_ROBOT_ID
  std::string channel_prefix = kDefaultSimPrefix;  // channels <prefix>_R<id>_*, <prefix>_CLOCK
  int command_timeout_ms = 500;                    // velocity_command_t.timeout_ms (base watchdog)
  std::int64_t clock_stall_us = 2000000;           // LcmClock::sleepUntil gives up after this much
                                                   // real time without a clock message
};

// A wait of timeout_us clamped to [0, 1 h], so huge timeouts cannot overflow the clock.
inline std::chrono::microseconds waitDuration(std::int64_t timeout_us) {
  constexpr std::int64_t kMaxWaitUs = 3600LL * 1000000;
  return std::chrono::microseconds(std::clamp<std::int64_t>(timeout_us, 0, kMaxWaitUs));
}

// Validates options (robot id, prefix, timeouts); one-line error.
core::Status validateOptions(const LcmHalOptions& options);

// Counters of one subscription (health), updated by the thread that calls lcm handle.
struct LcmLinkStats {
  std::uint64_t received = 0;      // messages that arrived on the channel
  std::uint64_t accepted = 0;      // passed decoding, validation and sequence checks
  std::uint64_t data_loss = 0;     // truncated / corrupt / wrong type
  std::uint64_t invalid = 0;       // well-formed but outside the limits
  std::uint64_t wrong_sender = 0;  // header.sender_id is not the robot (or world server)
  std::uint64_t stale = 0;         // seq not newer than the last accepted (duplicate, reordered)
  std::uint64_t lost = 0;          // seq gaps: messages that never arrived
  std::uint64_t overwritten = 0;   // replaced by a newer one before the reader took it
};

// Per-sender sequence check: accepts strictly increasing seq (gaps counted as lost); seq 0 is
// always accepted as a sender restart.
class SeqTracker {
 public:
  // Returns false (and counts stale) when seq is not newer than the last accepted one.
  bool accept(std::int64_t seq, LcmLinkStats* stats);

 private:
  std::int64_t last_ = -1;
};

// A subscription that hands the raw bytes of each message to a member function, bypassing
// lcm-cpp's wrappers (which build a std::string channel name per message). Unsubscribes on
// destruction, which must not overlap a handle() call on another thread.
class RawSubscription {
 public:
  using Callback = void (*)(void* context, const std::uint8_t* data, std::size_t size);
  RawSubscription(::lcm::LCM* lcm, const std::string& channel, Callback callback, void* context);
  ~RawSubscription();
  RawSubscription(const RawSubscription&) = delete;
  RawSubscription& operator=(const RawSubscription&) = delete;
  bool ok() const { return subscription_ != nullptr; }

 private:
  static void dispatch(const lcm_recv_buf_t* rbuf, const char* channel, void* user);
  ::lcm::LCM* lcm_;
  lcm_subscription_t* subscription_ = nullptr;
  Callback callback_;
  void* context_;
};

// Encodes messages into a buffer reserved at construction and publishes the bytes with
// lcm.publish(channel, buf, len): no allocation per message (LCM's typed publish allocates).
class RawPublisher {
 public:
  RawPublisher(::lcm::LCM* lcm, std::string channel, std::size_t capacity_bytes);
  // Encodes and publishes msg; kOutOfRange when it does not fit, kIoError when LCM fails.
  template <typename T>
  core::Status publish(const T& msg) {
    const int size = msg.encode(buffer_.data(), 0, static_cast<int>(buffer_.size()));
    if (size < 0) return core::Status(core::StatusCode::kOutOfRange, "encode overflow");
    if (lcm_->publish(channel_, buffer_.data(), static_cast<unsigned>(size)) != 0) {
      return core::Status(core::StatusCode::kIoError, "publish failed");
    }
    ++published_;
    return core::Status::ok();
  }
  // The next per-channel sequence number for header.seq (0, 1, 2, ...).
  std::int64_t nextSeq() { return seq_++; }
  const std::string& channel() const { return channel_; }
  std::uint64_t published() const { return published_; }

 private:
  ::lcm::LCM* lcm_;
  std::string channel_;
  std::vector<std::uint8_t> buffer_;
  std::int64_t seq_ = 0;
  std::uint64_t published_ = 0;
};

}  // namespace deltamap::hal
