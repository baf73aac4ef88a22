#include "simulator/sim_hal/sim_devices.h"

#include <cmath>

namespace deltamap::sim {

void SimLaserScanner::deliver(const core::Scan& scan) { queue_.push(scan); }

core::Status SimLaserScanner::next(core::Scan* scan, std::int64_t /*timeout_us*/) {
  if (!queue_.pop(scan)) {
    ++stats_.timeouts;
    return core::Status(core::StatusCode::kTimeout, "no simulated scan pending");
  }
  ++stats_.scans;
  return core::Status::ok();
}

void SimMobileBase::deliver(const core::Odometry& odometry) { queue_.push(odometry); }

core::Status SimMobileBase::next(core::Odometry* odometry, std::int64_t /*timeout_us*/) {
  if (!queue_.pop(odometry)) {
    ++stats_.timeouts;
    return core::Status(core::StatusCode::kTimeout, "no simulated odometry pending");
  }
  ++stats_.packets;
  return core::Status::ok();
}

core::Status SimMobileBase::command(double v_mps, double w_radps) {
  if (!std::isfinite(v_mps) || !std::isfinite(w_radps)) {
    return core::invalidArgument("velocity command must be finite");
  }
  v_mps_ = v_mps;
  w_radps_ = w_radps;
  return core::Status::ok();
}

}  // namespace deltamap::sim
