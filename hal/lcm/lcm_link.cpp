#include "hal/lcm/lcm_link.h"

#include "deltamap/header_t.hpp"

namespace deltamap::hal {

core::Status validateOptions(const LcmHalOptions& options) {
  if (options.robot_id < 0 || options.robot_id > deltamap::header_t::MAX_ROBOT_ID) {
    return core::invalidArgument("robot_id " + std::to_string(options.robot_id) + " not in 0..255");
  }
  if (options.channel_prefix.empty() || options.channel_prefix.size() > 32) {
    return core::invalidArgument("channel_prefix must have 1..32 characters");
  }
  if (options.command_timeout_ms < 1 || options.command_timeout_ms > 10000) {
    return core::invalidArgument("command_timeout_ms not in 1..10000");
  }
  if (options.clock_stall_us < 1000) return core::invalidArgument("clock_stall_us < 1000");
  return core::Status::ok();
}

bool SeqTracker::accept(std::int64_t seq, LcmLinkStats* stats) {
  if (seq != 0 && seq <= last_) {
    ++stats->stale;
    return false;
  }
  if (last_ >= 0 && seq > last_ + 1) stats->lost += static_cast<std::uint64_t>(seq - last_ - 1);
  last_ = seq;
  return true;
}

RawSubscription::RawSubscription(::lcm::LCM* lcm, const std::string& channel, Callback callback,
                                 void* context)
    : lcm_(lcm), callback_(callback), context_(context) {
  if (lcm_ != nullptr && lcm_->good()) {
    subscription_ = lcm_subscribe(lcm_->getUnderlyingLCM(), channel.c_str(), &dispatch, this);
  }
}

RawSubscription::~RawSubscription() {
  if (subscription_ != nullptr) lcm_unsubscribe(lcm_->getUnderlyingLCM(), subscription_);
}

void RawSubscription::dispatch(const lcm_recv_buf_t* rbuf, const char*, void* user) {
  auto* self = static_cast<RawSubscription*>(user);
  self->callback_(self->context_, static_cast<const std::uint8_t*>(rbuf->data), rbuf->data_size);
}

RawPublisher::RawPublisher(::lcm::LCM* lcm, std::string channel, std::size_t capacity_bytes)
    : lcm_(lcm), channel_(std::move(channel)), buffer_(capacity_bytes) {}

}  // namespace deltamap::hal
