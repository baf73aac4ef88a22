#pragma once

#include <cstdint>

#include "hal/interfaces/clock.h"

namespace deltamap::sim {

// Simulated time for one robot: advances only when the runner calls advanceTo(); never reads
// the wall clock. Each robot may have its own offset (no common time base, paper §3).
class SimClock final : public hal::Clock {
 public:
  explicit SimClock(core::TimestampUs offset_us = 0) : offset_us_(offset_us) {}

  // Local time: simulation time plus this robot's offset.
  core::TimestampUs now() const override { return sim_us_ + offset_us_; }
  // Returns at once: in lockstep the runner owns time and calls the robot again after it has
  // advanced. Counts the calls whose target lies in the future.
  void sleepUntil(core::TimestampUs t) override {
    if (t > now()) ++early_wakeups_;
  }
  // Runner side: sets simulation time (never backwards).
  void advanceTo(core::TimestampUs sim_us) {
    if (sim_us > sim_us_) sim_us_ = sim_us;
  }
  core::TimestampUs simulationTime() const { return sim_us_; }
  std::uint64_t earlyWakeups() const { return early_wakeups_; }

 private:
  core::TimestampUs sim_us_ = 0;
  core::TimestampUs offset_us_ = 0;
  std::uint64_t early_wakeups_ = 0;
};

}  // namespace deltamap::sim
