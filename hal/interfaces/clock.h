#pragma once

#include "core/types/time.h"

namespace deltamap::hal {

// Source of time for everything outside core/: the steady clock on a robot, simulated time in
// the simulator. Only hal/ reads real clocks.
class Clock {
 public:
  virtual ~Clock() = default;
  // Current time in microseconds (monotonic, arbitrary epoch).
  virtual core::TimestampUs now() const = 0;
  // Blocks until now() >= t (simulated clocks may return at once after advancing).
  virtual void sleepUntil(core::TimestampUs t) = 0;
};

// The monotonic system clock (CLOCK_MONOTONIC).
class SteadyClock final : public Clock {
 public:
  core::TimestampUs now() const override;
  void sleepUntil(core::TimestampUs t) override;
};

}  // namespace deltamap::hal
