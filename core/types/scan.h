#pragma once

#include <array>
#include <cstdint>

#include "core/types/pose2.h"
#include "core/types/time.h"

namespace deltamap::core {

// Largest scan any supported laser produces (SICK LMS200, 100° at 0.25°: 401 values).
constexpr int kMaxBeams = 401;

// Per-beam flags; a beam with any flag set carries no usable range.
enum BeamFlag : std::uint8_t {
  kBeamOk = 0,
  kBeamInvalid = 1 << 0,   // device reported "measurement not valid" or a decoding error
  kBeamDazzle = 1 << 1,    // dazzled by a light source
  kBeamOverflow = 1 << 2,  // operation overflow / value beyond the maximum / no return
};

// One laser scan with fixed capacity (no allocation): beam i points at
// angle_min_rad + i * angle_increment_rad in the laser frame (counter-clockwise, x forward).
struct Scan {
  TimestampUs stamp_us = 0;  // time of the (middle of the) sweep, local clock
  double angle_min_rad = 0.0;
  double angle_increment_rad = 0.0;
  double range_min_m = 0.0;
  double range_max_m = 0.0;  // beams at or beyond this carry no return
  int beam_count = 0;        // 0..kMaxBeams
  std::array<float, kMaxBeams> ranges_m{};
  std::array<std::uint8_t, kMaxBeams> flags{};

  double angle(int i) const { return angle_min_rad + i * angle_increment_rad; }
  // True when beam i has a finite measured range inside [range_min_m, range_max_m).
  bool hasReturn(int i) const {
    return flags[i] == kBeamOk && ranges_m[i] >= range_min_m && ranges_m[i] < range_max_m;
  }
};

// Wheel odometry sample from the base.
struct Odometry {
  TimestampUs stamp_us = 0;
  Pose2 pose;  // T_odom_robot, integrated from wheel encoders (drifts)
  double v_mps = 0.0;
  double w_radps = 0.0;
};

}  // namespace deltamap::core
