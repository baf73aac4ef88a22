#pragma once

#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>

#include "deltamap/odometry_t.hpp"
#include "deltamap/velocity_command_t.hpp"
#include "hal/interfaces/clock.h"
#include "hal/interfaces/mobile_base.h"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/conversions.h"
#include "hal/lcm/lcm_link.h"

namespace deltamap::hal {

// A robot's base served by the simulator's world server over LCM: odometry_t in on
// <prefix>_R<id>_ODOM, velocity_command_t out on <prefix>_R<id>_CMD_VEL (pre-encoded into a
// reserved buffer). Threading as LcmLaserScanner: the caller's thread calls lcm->handle*();
// next() waits on a one-slot mailbox; command() may be called from any thread.
class LcmMobileBase final : public MobileBase {
 public:
  // Subscribes on lcm (which must outlive the base). Command stamps come from clock when given
  // (e.g. an LcmClock), otherwise from the latest odometry stamp.
  static core::Result<std::unique_ptr<LcmMobileBase>> create(::lcm::LCM* lcm,
                                                             const LcmHalOptions& options,
                                                             const Clock* clock = nullptr);

  // Waits up to timeout_us (real time) for odometry newer than the last one returned.
  core::Status next(core::Odometry* odometry, std::int64_t timeout_us) override;
  // Latest base state; connected turns false when next() times out, true on new odometry.
  BaseStatus status() const override;
  // Publishes a velocity command (motors enabled, timeout from the options); refuses values
  // that are not finite or beyond the message limits (10 m/s, 20 rad/s).
  core::Status command(double v_mps, double w_radps) override;
  // Publishes a zero-velocity command.
  core::Status stop() override;
  // packets = accepted odometry; checksum_errors = undecodable; framing_errors = refused by
  // validation, sender or sequence checks; timeouts = next() timeouts.
  BaseStats stats() const override;
  LcmLinkStats linkStats() const;
  std::uint64_t commandsPublished() const;
  const std::string& odometryChannel() const { return odometry_channel_; }
  const std::string& commandChannel() const { return publisher_.channel(); }

 private:
  LcmMobileBase(::lcm::LCM* lcm, const LcmHalOptions& options, const Clock* clock);
  static void onMessage(void* self, const std::uint8_t* data, std::size_t size);
  void handle(const std::uint8_t* data, std::size_t size);

  const int robot_id_;
  const int command_timeout_ms_;
  const Clock* clock_;
  const std::string odometry_channel_;
  deltamap::odometry_t message_{};  // decode target, handle thread only
  SeqTracker seq_;                  // handle thread only
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  core::Odometry pending_;  // guarded by mutex_
  bool has_pending_ = false;
  BaseStatus status_;
  BaseStats stats_;
  LcmLinkStats link_;
  core::TimestampUs last_stamp_us_ = 0;
  mutable std::mutex command_mutex_;
  deltamap::velocity_command_t command_{};         // guarded by command_mutex_
  RawPublisher publisher_;                         // guarded by command_mutex_
  std::unique_ptr<RawSubscription> subscription_;  // last: unsubscribed first
};

}  // namespace deltamap::hal
