#pragma once

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>

#include "deltamap/sim_clock_t.hpp"
#include "hal/interfaces/clock.h"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/lcm_link.h"

namespace deltamap::hal {

// Simulated time from the world server's sim_clock_t messages on <prefix>_CLOCK. now() is the
// newest simulated time received (0 before the first message; it never goes backwards: older
// times are refused and counted stale). Threading as LcmLaserScanner: the caller's thread
// calls lcm->handle*(); now() and sleepUntil() may be called from any thread.
class LcmClock final : public Clock {
 public:
  // Subscribes on lcm (which must outlive the clock).
  static core::Result<std::unique_ptr<LcmClock>> create(::lcm::LCM* lcm,
                                                        const LcmHalOptions& options);

  core::TimestampUs now() const override;
  // Blocks until simulated time reaches t, or returns early (counted in stalls()) when no
  // clock message arrived for options.clock_stall_us of real time, so a dead world server
  // never hangs the caller.
  void sleepUntil(core::TimestampUs t) override;
  // Waits up to timeout_us (real time) for the first clock message; true once time is known.
  bool waitForTime(std::int64_t timeout_us);
  bool hasTime() const { return has_time_.load(std::memory_order_acquire); }
  bool paused() const { return paused_.load(std::memory_order_relaxed); }
  std::uint64_t stalls() const { return stalls_.load(std::memory_order_relaxed); }
  LcmLinkStats linkStats() const;
  const std::string& channel() const { return channel_; }

 private:
  LcmClock(::lcm::LCM* lcm, const LcmHalOptions& options);
  static void onMessage(void* self, const std::uint8_t* data, std::size_t size);
  void handle(const std::uint8_t* data, std::size_t size);

  const std::string channel_;
  const std::int64_t stall_us_;
  deltamap::sim_clock_t message_{};  // handle thread only
  SeqTracker seq_;                   // handle thread only
  std::atomic<core::TimestampUs> now_us_{0};
  std::atomic<bool> has_time_{false};
  std::atomic<bool> paused_{false};
  std::atomic<std::uint64_t> stalls_{0};
  mutable std::mutex mutex_;
  std::condition_variable advanced_;
  std::uint64_t updates_ = 0;                      // guarded by mutex_
  LcmLinkStats link_;                              // guarded by mutex_
  std::unique_ptr<RawSubscription> subscription_;  // last: unsubscribed first
};

}  // namespace deltamap::hal
