#include "hal/lcm/lcm_clock.h"

#include <chrono>

namespace deltamap::hal {

core::Result<std::unique_ptr<LcmClock>> LcmClock::create(::lcm::LCM* lcm,
                                                         const LcmHalOptions& options) {
  core::Status s = validateOptions(options);
  if (!s.isOk()) return s;
  if (lcm == nullptr || !lcm->good()) {
    return core::Status(core::StatusCode::kUnavailable, "LCM instance not initialised");
  }
  std::unique_ptr<LcmClock> clock(new LcmClock(lcm, options));
  if (!clock->subscription_->ok()) {
    return core::Status(core::StatusCode::kUnavailable, "cannot subscribe to " + clock->channel_);
  }
  return clock;
}

LcmClock::LcmClock(::lcm::LCM* lcm, const LcmHalOptions& options)
    : channel_(simClockChannel(options.channel_prefix)), stall_us_(options.clock_stall_us) {
  subscription_ = std::make_unique<RawSubscription>(lcm, channel_, &LcmClock::onMessage, this);
}

void LcmClock::onMessage(void* self, const std::uint8_t* data, std::size_t size) {
  static_cast<LcmClock*>(self)->handle(data, size);
}

void LcmClock::handle(const std::uint8_t* data, std::size_t size) {
  const core::Status status = checkedDecode(data, size, &message_);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++link_.received;
    if (!status.isOk()) {
      if (status.code() == core::StatusCode::kDataLoss) {
        ++link_.data_loss;
      } else {
        ++link_.invalid;
      }
      return;
    }
    if (has_time_.load(std::memory_order_relaxed) &&
        message_.sim_time_us < now_us_.load(std::memory_order_relaxed)) {
      ++link_.stale;  // time never goes backwards, whatever the sequence number says
      return;
    }
    if (!seq_.accept(message_.header.seq, &link_)) return;
    now_us_.store(message_.sim_time_us, std::memory_order_release);
    paused_.store(message_.paused, std::memory_order_relaxed);
    has_time_.store(true, std::memory_order_release);
    ++updates_;
    ++link_.accepted;
  }
  advanced_.notify_all();
}

core::TimestampUs LcmClock::now() const { return now_us_.load(std::memory_order_acquire); }

void LcmClock::sleepUntil(core::TimestampUs t) {
  std::unique_lock<std::mutex> lock(mutex_);
  while (now_us_.load(std::memory_order_acquire) < t) {
    const std::uint64_t seen = updates_;
    if (!advanced_.wait_for(lock, waitDuration(stall_us_), [&] { return updates_ != seen; })) {
      stalls_.fetch_add(1, std::memory_order_relaxed);
      return;
    }
  }
}

bool LcmClock::waitForTime(std::int64_t timeout_us) {
  std::unique_lock<std::mutex> lock(mutex_);
  return advanced_.wait_for(lock, waitDuration(timeout_us),
                            [this] { return has_time_.load(std::memory_order_acquire); });
}

LcmLinkStats LcmClock::linkStats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return link_;
}

}  // namespace deltamap::hal
