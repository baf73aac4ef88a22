#pragma once

#include <cstdint>

#include "core/types/scan.h"
#include "core/types/status.h"

namespace deltamap::hal {

// Status of a differential-drive base besides its odometry.
struct BaseStatus {
  bool motors_enabled = false;
  bool left_stall = false;
  bool right_stall = false;
  std::uint16_t bumpers = 0;  // bit per bumper segment, front in the high byte
  double battery_v = 0.0;
  bool connected = false;
};

struct BaseStats {
  std::uint64_t packets = 0;
  std::uint64_t checksum_errors = 0;
  std::uint64_t framing_errors = 0;
  std::uint64_t timeouts = 0;
  std::uint64_t reconnects = 0;
};

// A mobile base: odometry in, velocity commands out.
class MobileBase {
 public:
  virtual ~MobileBase() = default;
  // Waits up to timeout_us for the next odometry sample (one per controller cycle).
  virtual core::Status next(core::Odometry* odometry, std::int64_t timeout_us) = 0;
  virtual BaseStatus status() const = 0;
  // Commands forward velocity (m/s) and turn rate (rad/s, counter-clockwise positive).
  virtual core::Status command(double v_mps, double w_radps) = 0;
  // Stops the motors (zero velocity).
  virtual core::Status stop() = 0;
  virtual BaseStats stats() const = 0;
};

}  // namespace deltamap::hal
