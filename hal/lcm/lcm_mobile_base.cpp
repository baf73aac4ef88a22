#include "hal/lcm/lcm_mobile_base.h"

#include <chrono>
#include <cmath>

namespace deltamap::hal {
namespace {
// velocity_command_t is fixed-size; twice its size leaves room for future fields.
constexpr std::size_t kCommandBufferBytes = 256;
}  // namespace

core::Result<std::unique_ptr<LcmMobileBase>> LcmMobileBase::create(::lcm::LCM* lcm,
                                                                   const LcmHalOptions& options,
                                                                   const Clock* clock) {
  core::Status s = validateOptions(options);
  if (!s.isOk()) return s;
  if (lcm == nullptr || !lcm->good()) {
    return core::Status(core::StatusCode::kUnavailable, "LCM instance not initialised");
  }
  std::unique_ptr<LcmMobileBase> base(new LcmMobileBase(lcm, options, clock));
  if (!base->subscription_->ok()) {
    return core::Status(core::StatusCode::kUnavailable,
                        "cannot subscribe to " + base->odometry_channel_);
  }
  return base;
}

LcmMobileBase::LcmMobileBase(::lcm::LCM* lcm, const LcmHalOptions& options, const Clock* clock)
    : robot_id_(options.robot_id),
      command_timeout_ms_(options.command_timeout_ms),
      clock_(clock),
      odometry_channel_(simRobotChannel(options.channel_prefix, options.robot_id, kSimOdom)),
      publisher_(lcm, simRobotChannel(options.channel_prefix, options.robot_id, kSimCmdVel),
                 kCommandBufferBytes) {
  command_.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
  command_.header.sender_id = robot_id_;
  command_.target_id = robot_id_;
  command_.timeout_ms = command_timeout_ms_;
  subscription_ =
      std::make_unique<RawSubscription>(lcm, odometry_channel_, &LcmMobileBase::onMessage, this);
}

void LcmMobileBase::onMessage(void* self, const std::uint8_t* data, std::size_t size) {
  static_cast<LcmMobileBase*>(self)->handle(data, size);
}

void LcmMobileBase::handle(const std::uint8_t* data, std::size_t size) {
  const core::Status status = checkedDecode(data, size, &message_);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++link_.received;
    if (!status.isOk()) {
      if (status.code() == core::StatusCode::kDataLoss) {
        ++link_.data_loss;
        ++stats_.checksum_errors;
      } else {
        ++link_.invalid;
        ++stats_.framing_errors;
      }
      return;
    }
    if (message_.header.sender_id != robot_id_) {
      ++link_.wrong_sender;
      ++stats_.framing_errors;
      return;
    }
    if (!seq_.accept(message_.header.seq, &link_)) {
      ++stats_.framing_errors;
      return;
    }
    if (has_pending_) ++link_.overwritten;
    messageToOdometry(message_, &pending_, &status_);
    last_stamp_us_ = pending_.stamp_us;
    has_pending_ = true;
    ++link_.accepted;
    ++stats_.packets;
  }
  ready_.notify_one();
}

core::Status LcmMobileBase::next(core::Odometry* odometry, std::int64_t timeout_us) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (!ready_.wait_for(lock, waitDuration(timeout_us), [this] { return has_pending_; })) {
    ++stats_.timeouts;
    status_.connected = false;
    return core::Status(core::StatusCode::kTimeout, "odom timeout");
  }
  *odometry = pending_;
  has_pending_ = false;
  return core::Status::ok();
}

BaseStatus LcmMobileBase::status() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return status_;
}

core::Status LcmMobileBase::command(double v_mps, double w_radps) {
  if (!std::isfinite(v_mps) || !std::isfinite(w_radps)) {
    return core::invalidArgument("velocity command not finite");
  }
  core::TimestampUs stamp_us = 0;
  if (clock_ != nullptr) {
    stamp_us = clock_->now();
  } else {
    std::lock_guard<std::mutex> lock(mutex_);
    stamp_us = last_stamp_us_;
  }
  std::lock_guard<std::mutex> lock(command_mutex_);
  command_.header.stamp_us = stamp_us;
  command_.v_mps = v_mps;
  command_.w_radps = w_radps;
  command_.enable_motors = true;
  core::Status valid = validateMessage(command_);
  if (!valid.isOk()) return valid;
  // Only commands that go out take a sequence number, so the receiver sees no false gaps.
  command_.header.seq = publisher_.nextSeq();
  return publisher_.publish(command_);
}

core::Status LcmMobileBase::stop() { return command(0.0, 0.0); }

BaseStats LcmMobileBase::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

LcmLinkStats LcmMobileBase::linkStats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return link_;
}

std::uint64_t LcmMobileBase::commandsPublished() const {
  std::lock_guard<std::mutex> lock(command_mutex_);
  return publisher_.published();
}

}  // namespace deltamap::hal
