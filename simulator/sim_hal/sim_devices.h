#pragma once

#include <cstdint>

#include "core/common/spsc_ring.h"
#include "hal/interfaces/laser_scanner.h"
#include "hal/interfaces/mobile_base.h"

namespace deltamap::sim {

// hal::LaserScanner served by the in-process simulator: the runner deliver()s scans, the
// robot's code takes them with next(), which never blocks (empty: kTimeout at once, since
// simulated time cannot pass while the caller waits).
class SimLaserScanner final : public hal::LaserScanner {
 public:
  // Runner side: queues a scan (dropped and counted if the robot did not keep up).
  void deliver(const core::Scan& scan);
  core::Status next(core::Scan* scan, std::int64_t timeout_us) override;
  hal::LaserStats stats() const override { return stats_; }
  std::uint64_t dropped() const { return queue_.dropped(); }

 private:
  core::SpscRing<core::Scan, 4> queue_;
  hal::LaserStats stats_;
};

// hal::MobileBase served by the in-process simulator: odometry samples in, the last velocity
// command out (read by the runner and applied to the dynamics).
class SimMobileBase final : public hal::MobileBase {
 public:
  // Runner side: queues one odometry sample (a SIP cycle).
  void deliver(const core::Odometry& odometry);
  // Runner side: publishes the base status (stall flags etc.).
  void setStatus(const hal::BaseStatus& status) { status_ = status; }
  // Runner side: the velocity the robot asked for.
  double commandedV() const { return v_mps_; }
  double commandedW() const { return w_radps_; }

  core::Status next(core::Odometry* odometry, std::int64_t timeout_us) override;
  hal::BaseStatus status() const override { return status_; }
  core::Status command(double v_mps, double w_radps) override;
  core::Status stop() override { return command(0.0, 0.0); }
  hal::BaseStats stats() const override { return stats_; }

 private:
  core::SpscRing<core::Odometry, 16> queue_;
  hal::BaseStatus status_{true, false, false, 0, 12.5, true};
  hal::BaseStats stats_;
  double v_mps_ = 0.0;
  double w_radps_ = 0.0;
};

}  // namespace deltamap::sim
