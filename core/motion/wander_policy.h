#pragma once

#include <cstdint>

#include "core/motion/seeded_random.h"
#include "core/types/scan.h"
#include "core/types/status.h"

namespace deltamap::core {

// Parameters of the wander policy (the paper's starting obstacle avoidance).
struct WanderOptions {
  double cruise_v_mps = 0.5;
  double turn_w_radps = 0.8;
  double avoid_distance_m = 1.2;  // start turning when something is this close ahead
  double stop_distance_m = 0.6;   // turn in place when something is this close ahead
  double front_half_angle_deg = 35.0;
  double wander_change_s = 8.0;  // mean time between random heading nudges
  // Time between scans the policy is fed (its nudges and stall escapes count scans): 0.1 s for
  // the simulator's 10 Hz laser, 1/75 s for an LMS200 streaming at 500 kbaud.
  double scan_period_s = 0.1;
  bool keep_time_map = true;  // simulator WanderBrain only: false = no map / time-map
  // Ok when every distance, rate and time is positive and avoid_distance_m > stop_distance_m.
  Status validate() const;
};

// The paper's starting obstacle-avoidance policy, shared by the daemon and the simulator's
// brains: drive forward, turn away from near laser returns towards the side with more room,
// random heading nudges. Pure (no clock: time advances by scan_period_s per scan); no allocation.
class WanderPolicy {
 public:
  WanderPolicy(const WanderOptions& options, std::uint64_t seed);
  // Updates the command from a scan (laser frame, x forward).
  void onScan(const Scan& scan);
  // The base reported a stall: for a second, turn while backing off (way ahead blocked) or
  // creeping forward (way ahead clear).
  void onStall();
  // The current command: forward velocity (m/s) and turn rate (rad/s, counter-clockwise).
  void command(double* v_mps, double* w_radps) const {
    *v_mps = v_;
    *w_radps = w_;
  }
  const WanderOptions& options() const { return options_; }

 private:
  // A duration given in 0.1 s units (the original 10 Hz scan counts) as a number of scans.
  int scansFor(int tenths_of_second) const;

  WanderOptions options_;
  SeededRandom random_;
  double v_ = 0.0, w_ = 0.0;
  int turn_sign_ = 1;
  double nudge_w_ = 0.0;
  int nudge_scans_ = 0;
  int stall_escape_ = 0;
};

}  // namespace deltamap::core
