#include "hal/lcm/lcm_laser_scanner.h"

#include <chrono>

namespace deltamap::hal {

core::Result<std::unique_ptr<LcmLaserScanner>> LcmLaserScanner::create(
    ::lcm::LCM* lcm, const LcmHalOptions& options) {
  core::Status s = validateOptions(options);
  if (!s.isOk()) return s;
  if (lcm == nullptr || !lcm->good()) {
    return core::Status(core::StatusCode::kUnavailable, "LCM instance not initialised");
  }
  std::unique_ptr<LcmLaserScanner> scanner(new LcmLaserScanner(lcm, options));
  if (!scanner->subscription_->ok()) {
    return core::Status(core::StatusCode::kUnavailable, "cannot subscribe to " + scanner->channel_);
  }
  return scanner;
}

LcmLaserScanner::LcmLaserScanner(::lcm::LCM* lcm, const LcmHalOptions& options)
    : robot_id_(options.robot_id),
      channel_(simRobotChannel(options.channel_prefix, options.robot_id, kSimScan)) {
  reserveMessage(&message_);
  subscription_ =
      std::make_unique<RawSubscription>(lcm, channel_, &LcmLaserScanner::onMessage, this);
}

void LcmLaserScanner::onMessage(void* self, const std::uint8_t* data, std::size_t size) {
  static_cast<LcmLaserScanner*>(self)->handle(data, size);
}

void LcmLaserScanner::handle(const std::uint8_t* data, std::size_t size) {
  const core::Status status = checkedDecode(data, size, &message_);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++link_.received;
    if (!status.isOk()) {
      if (status.code() == core::StatusCode::kDataLoss) {
        ++link_.data_loss;
        ++stats_.crc_errors;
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
    messageToScan(message_, &pending_);
    has_pending_ = true;
    ++link_.accepted;
  }
  ready_.notify_one();
}

core::Status LcmLaserScanner::next(core::Scan* scan, std::int64_t timeout_us) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (!ready_.wait_for(lock, waitDuration(timeout_us), [this] { return has_pending_; })) {
    ++stats_.timeouts;
    return core::Status(core::StatusCode::kTimeout, "scan timeout");
  }
  *scan = pending_;
  has_pending_ = false;
  ++stats_.scans;
  return core::Status::ok();
}

LaserStats LcmLaserScanner::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

LcmLinkStats LcmLaserScanner::linkStats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return link_;
}

}  // namespace deltamap::hal
