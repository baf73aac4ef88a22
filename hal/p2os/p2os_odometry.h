#pragma once

#include <cstdint>
#include <string_view>

#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"
#include "hal/p2os/p2os_codec.h"

namespace deltamap::hal::p2os {

// Robot conversion factors (ARIA parameter files, spec §B10) and odometry sanity limits.
struct ConversionOptions {
  double dist_conv_factor = 1.0;        // mm per XPOS/YPOS unit (p3dx-sh 1.0, p3dx 0.485)
  double angle_conv_factor = 0.001534;  // rad per THPOS unit (2 pi / 4096)
  double vel_conv_factor = 1.0;         // mm/s per wheel-velocity unit
  double diff_conv_factor = 0.0056;     // (R - L) / 2 [mm/s] -> rad/s
  double vel2_divisor = 20.0;           // mm/s per VEL2 byte unit
  // A SIP whose position step exceeds these is treated as a discontinuity (robot reset or an
  // undetected corruption): the integrator re-anchors instead of jumping.
  double max_step_mm = 1000.0;
  double max_step_rad = 1.0;

  // Parameters of a P3-DX with the SH/ARCOS controller (subclass "p3dx-sh").
  static ConversionOptions p3dxSh();
  // Parameters of an older P3-DX with a P2OS controller (subclass "p3dx").
  static ConversionOptions p3dx();
  // Picks the row for a SYNC2 (class, subclass), case-insensitively; false (and p3dx-sh
  // values) when the subclass is unknown.
  static bool forRobot(std::string_view robot_class, std::string_view subclass,
                       ConversionOptions* out);
  // Ok when every factor is finite and positive and the step limits stay below the 15-bit
  // fold threshold.
  core::Status validate() const;
};

// Result of feeding one SIP to the integrator.
enum class OdometryUpdate {
  kFirst,          // first sample after construction or reanchor(): pose unchanged
  kIntegrated,     // deltas integrated
  kDiscontinuity,  // step beyond the limits: re-anchored, pose unchanged
};

// Integrates SIP positions into a continuous pose: 15-bit XPOS/YPOS differences folded by
// +-0x8000 beyond +-0x1000 (ARIA processMotorPacket) and summed in double, THPOS taken as the
// heading of the robot's odometry frame; the output frame is kept continuous across robot
// resets and reconnects by re-anchoring.
class OdometryIntegrator {
 public:
  // options must have passed validate().
  explicit OdometryIntegrator(const ConversionOptions& options);

  // Feeds one SIP and writes pose (metres, radians) and velocities (m/s, rad/s) into *out
  // (stamp_us untouched).
  OdometryUpdate update(const Sip& sip, core::Odometry* out);
  // The next SIP starts a new robot frame, continuing from the current pose (after a
  // reconnect, when the robot may have reset its odometry).
  void reanchor() { anchored_ = false; }
  // Changes the conversion factors (after SYNC2 named the robot); implies reanchor().
  void setOptions(const ConversionOptions& options) {
    options_ = options;
    anchored_ = false;
  }
  // The current integrated pose (metres, radians).
  const core::Pose2& pose() const { return pose_; }
  // How many SIP steps exceeded the plausibility limits so far.
  std::uint64_t discontinuities() const { return discontinuities_; }

  // Folds a 15-bit position difference into -0x1000..0x1000 per ARIA (differences beyond
  // +-0x1000 are taken to have wrapped).
  static int foldPositionDelta(int delta);

 private:
  void anchor(const Sip& sip);

  ConversionOptions options_;
  bool anchored_ = false;
  bool ever_anchored_ = false;
  int last_x_ = 0;
  int last_y_ = 0;
  double robot_x_mm_ = 0.0;  // integrated position in the robot's odometry frame
  double robot_y_mm_ = 0.0;
  double last_th_rad_ = 0.0;
  core::Pose2 T_out_robotframe_;  // maps the robot's odometry frame into the output frame
  core::Pose2 pose_;
  std::uint64_t discontinuities_ = 0;
};

}  // namespace deltamap::hal::p2os
