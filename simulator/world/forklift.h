#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "core/types/status.h"
#include "core/types/time.h"
#include "simulator/world/world.h"

namespace deltamap::sim {

struct ForkliftOptions {
  double period_s = 60.0;    // one change every period (paper: 60 s test 1, 120 s test 2)
  double start_s = 60.0;     // time of the first change
  double clearance_m = 1.0;  // minimum distance between a changed slot and a robot's disk
  double robot_radius_m = 0.25;
  // Probability of adding (vs removing); negative: 1 - fill fraction of accessible slots,
  // which keeps the fill near one half in the long run.
  double add_probability = -1.0;
  core::Status validate() const;
};

// One ground-truth change of the map (logged for scoring).
struct MapChange {
  core::TimestampUs stamp_us = 0;
  int slot = -1;
  bool added = false;  // true: container placed, false: removed
  RectM area;
  int filled_after = 0;  // containers in the world after the change
};

// Position of a robot as the forklift sees it.
struct RobotDisk {
  double x_m = 0.0;
  double y_m = 0.0;
};

// The virtual fork-lift of paper §5: every period it adds or removes one container at a slot
// no robot is near, and logs the change with its time. Seeded, so runs are reproducible.
class Forklift {
 public:
  Forklift(const ForkliftOptions& options, std::uint64_t seed);

  // Acts when a period has elapsed at now_us; returns true and fills *change when it changed
  // the world (false when not due, or when no slot is clear of robots).
  bool step(core::TimestampUs now_us, const std::vector<RobotDisk>& robots, World* world,
            MapChange* change);

  const std::vector<MapChange>& log() const { return log_; }
  std::uint64_t skipped() const { return skipped_; }
  const ForkliftOptions& options() const { return options_; }

 private:
  bool clearOfRobots(const RectM& area, const std::vector<RobotDisk>& robots) const;

  ForkliftOptions options_;
  std::mt19937_64 rng_;
  core::TimestampUs next_us_;
  std::vector<MapChange> log_;
  std::vector<int> candidates_;
  std::uint64_t skipped_ = 0;
};

}  // namespace deltamap::sim
