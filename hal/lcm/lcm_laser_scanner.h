#pragma once

#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>

#include "core/types/scan.h"
#include "deltamap/laser_scan_t.hpp"
#include "hal/interfaces/laser_scanner.h"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/conversions.h"
#include "hal/lcm/lcm_link.h"

namespace deltamap::hal {

// A robot's laser served by the simulator's world server over LCM (laser_scan_t on
// <prefix>_R<id>_SCAN). Threading: the caller owns the thread that calls lcm->handle*() (e.g.
// LcmHandleThread); the subscription callback runs there, decodes into a preallocated message
// and leaves the newest scan in a one-slot mailbox that next() waits on. Destroy this object
// only while no handle() call is running.
class LcmLaserScanner final : public LaserScanner {
 public:
  // Subscribes on lcm (which must outlive the scanner); fails on bad options or a bad LCM.
  static core::Result<std::unique_ptr<LcmLaserScanner>> create(::lcm::LCM* lcm,
                                                               const LcmHalOptions& options);

  // Waits up to timeout_us (real time) for a scan newer than the last one returned.
  core::Status next(core::Scan* scan, std::int64_t timeout_us) override;
  // scans = returned by next(); crc_errors = undecodable messages; framing_errors = messages
  // refused by validation, sender or sequence checks; timeouts = next() timeouts.
  LaserStats stats() const override;
  LcmLinkStats linkStats() const;
  const std::string& channel() const { return channel_; }

 private:
  LcmLaserScanner(::lcm::LCM* lcm, const LcmHalOptions& options);
  static void onMessage(void* self, const std::uint8_t* data, std::size_t size);
  void handle(const std::uint8_t* data, std::size_t size);

  const int robot_id_;
  const std::string channel_;
  deltamap::laser_scan_t message_{};  // decode target, touched only by the handle thread
  SeqTracker seq_;                    // handle thread only
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  core::Scan pending_;  // guarded by mutex_
  bool has_pending_ = false;
  LaserStats stats_;
  LcmLinkStats link_;
  std::unique_ptr<RawSubscription> subscription_;  // last: unsubscribed first
};

}  // namespace deltamap::hal
