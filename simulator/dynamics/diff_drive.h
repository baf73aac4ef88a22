#pragma once

#include "core/types/pose2.h"
#include "core/types/status.h"

namespace deltamap::sim {

// Physical parameters of a Pioneer P3-DX for the simulated dynamics.
struct DiffDriveOptions {
  double wheel_base_m = 0.33;          // true distance between the wheel contact points
  double motor_time_constant_s = 0.1;  // first-order response of each wheel to its command
  double max_accel_mps2 = 0.6;         // wheel acceleration limit (speeding up)
  double max_decel_mps2 = 1.2;         // wheel deceleration limit (slowing down / reversing)
  double max_wheel_speed_mps = 1.2;    // commanded wheel speeds are clipped to this
  double robot_radius_m = 0.25;
  double relative_tolerance = 1e-5;  // CVODE tolerances
  double absolute_tolerance = 1e-8;
  core::Status validate() const;
};

// Full state of one simulated base.
struct DiffDriveState {
  core::Pose2 pose;  // T_world_robot
  double v_left_mps = 0.0;
  double v_right_mps = 0.0;
  double s_left_m = 0.0;  // distance each wheel's contact point moved over the ground
  double s_right_m = 0.0;
  // Turning beyond that while the wheel slipped (setTraction < 1): the encoders count
  // s_*_m + spin_*_m. Exactly 0 with full traction.
  double spin_left_m = 0.0;
  double spin_right_m = 0.0;
  // Distance each wheel's tread turned (what its encoder sees).
  double wheelLeftM() const { return s_left_m + spin_left_m; }
  double wheelRightM() const { return s_right_m + spin_right_m; }
};

// Tells the dynamics whether the robot's disk centred at (x, y) overlaps an obstacle.
class CollisionChecker {
 public:
  virtual ~CollisionChecker() = default;
  // True when a robot centred at (x_m, y_m) would collide.
  virtual bool collides(double x_m, double y_m) const = 0;
};

// Differential-drive dynamics integrated with SUNDIALS CVODE (Adams, fixed-point solver):
// unicycle kinematics, each wheel speed following its command with a first-order lag whose
// rate is clipped by the acceleration limits; with a traction below 1 (wheel slip) a wheel's
// contact point moves that share of its tread speed. One CVODE instance per robot is created at
// construction and re-initialised on discontinuities (new command, collision); advance()
// does not allocate.
class DiffDrive {
 public:
  DiffDrive(const DiffDriveOptions& options, const core::Pose2& start_pose);
  ~DiffDrive();
  DiffDrive(const DiffDrive&) = delete;
  DiffDrive& operator=(const DiffDrive&) = delete;

  // Sets the commanded forward speed and turn rate (converted to wheel speeds and clipped).
  void command(double v_mps, double w_radps);
  // Integrates dt_s seconds. If collisions reports the new position as colliding the robot keeps
  // its position (only the heading change is applied: a disk can always turn in place), its
  // wheels stop and stalled() becomes true until a step succeeds again. Returns false
  // if CVODE failed (the state is then left unchanged and the failure counted).
  bool advance(double dt_s, const CollisionChecker* collisions);
  // Share of each wheel's turning that moves its contact point, from the next step on (wheel
  // slip: 1 is full traction; clamped to [0.02, 1]). The wheel speeds stay those the motors
  // hold, the base moves by the contact points' speeds.
  void setTraction(double left, double right);
  double tractionLeft() const { return traction_left_; }
  double tractionRight() const { return traction_right_; }
  // Overwrites the state (tests, teleport) and re-initialises the integrator.
  void setState(const DiffDriveState& state);

  const DiffDriveState& state() const { return state_; }
  bool stalled() const { return stalled_; }
  double time() const { return t_s_; }
  long reinitCount() const { return reinits_; }
  long failureCount() const { return failures_; }
  const DiffDriveOptions& options() const { return options_; }
  double commandLeft() const { return cmd_left_; }
  double commandRight() const { return cmd_right_; }

  // Right-hand side of the ODE (public so the C callback can reach it).
  void rhs(const double* y, double* ydot) const;

 private:
  void reinit();
  void loadState(double* y) const;

  DiffDriveOptions options_;
  DiffDriveState state_;
  double cmd_left_ = 0.0;
  double cmd_right_ = 0.0;
  double traction_left_ = 1.0;
  double traction_right_ = 1.0;
  double t_s_ = 0.0;
  bool stalled_ = false;
  bool needs_reinit_ = true;
  long reinits_ = 0;
  long failures_ = 0;
  struct Cvode;
  Cvode* cv_ = nullptr;
};

}  // namespace deltamap::sim
