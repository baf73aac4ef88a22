#include "simulator/dynamics/diff_drive.h"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <algorithm>
#include <cmath>

#include "core/common/check.h"

namespace deltamap::sim {
namespace {

constexpr int kStateSize = 7;  // x, y, theta, vl, vr, sl, sr

int cvodeRhs(sunrealtype /*t*/, N_Vector y, N_Vector ydot, void* user_data) {
  static_cast<const DiffDrive*>(user_data)->rhs(N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
  return 0;
}

double wheelRate(double v, double cmd, const DiffDriveOptions& o) {
  const double rate = (cmd - v) / o.motor_time_constant_s;
  // Speeding up (|v| growing in the direction of motion) uses the acceleration limit,
  // everything else the deceleration limit.
  const bool speeding_up = (rate > 0.0 && v >= 0.0) || (rate < 0.0 && v <= 0.0);
  const double limit = speeding_up ? o.max_accel_mps2 : o.max_decel_mps2;
  return std::clamp(rate, -limit, limit);
}

}  // namespace

struct DiffDrive::Cvode {
  SUNContext context = nullptr;
  N_Vector y = nullptr;
  SUNNonlinearSolver solver = nullptr;
  void* mem = nullptr;
};

core::Status DiffDriveOptions::validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(wheel_base_m)) return core::invalidArgument("dynamics.wheel_base_m: must be > 0");
  if (!positive(motor_time_constant_s)) {
    return core::invalidArgument("dynamics.motor_time_constant_s: must be > 0");
  }
  if (!positive(max_accel_mps2) || !positive(max_decel_mps2)) {
    return core::invalidArgument("dynamics.max_accel_mps2/max_decel_mps2: must be > 0");
  }
  if (!positive(max_wheel_speed_mps)) {
    return core::invalidArgument("dynamics.max_wheel_speed_mps: must be > 0");
  }
  if (!positive(robot_radius_m)) return core::invalidArgument("dynamics.robot_radius_m: > 0");
  if (!positive(relative_tolerance) || !positive(absolute_tolerance)) {
    return core::invalidArgument("dynamics tolerances must be > 0");
  }
  return core::Status::ok();
}

DiffDrive::DiffDrive(const DiffDriveOptions& options, const core::Pose2& start_pose)
    : options_(options), cv_(new Cvode) {
  DELTAMAP_CHECK(options.validate().isOk());
  state_.pose = start_pose;
  DELTAMAP_CHECK(SUNContext_Create(nullptr, &cv_->context) == 0);
  cv_->y = N_VNew_Serial(kStateSize, cv_->context);
  DELTAMAP_CHECK(cv_->y != nullptr);
  loadState(N_VGetArrayPointer(cv_->y));
  cv_->mem = CVodeCreate(CV_ADAMS, cv_->context);
  DELTAMAP_CHECK(cv_->mem != nullptr);
  DELTAMAP_CHECK(CVodeInit(cv_->mem, cvodeRhs, 0.0, cv_->y) == CV_SUCCESS);
  DELTAMAP_CHECK(CVodeSStolerances(cv_->mem, options.relative_tolerance,
                                   options.absolute_tolerance) == CV_SUCCESS);
  DELTAMAP_CHECK(CVodeSetUserData(cv_->mem, this) == CV_SUCCESS);
  cv_->solver = SUNNonlinSol_FixedPoint(cv_->y, 0, cv_->context);
  DELTAMAP_CHECK(cv_->solver != nullptr);
  DELTAMAP_CHECK(CVodeSetNonlinearSolver(cv_->mem, cv_->solver) == CV_SUCCESS);
  DELTAMAP_CHECK(CVodeSetMaxNumSteps(cv_->mem, 5000) == CV_SUCCESS);
  needs_reinit_ = false;
}

DiffDrive::~DiffDrive() {
  CVodeFree(&cv_->mem);
  SUNNonlinSolFree(cv_->solver);
  N_VDestroy(cv_->y);
  SUNContext_Free(&cv_->context);
  delete cv_;
}

void DiffDrive::loadState(double* y) const {
  y[0] = state_.pose.x_m;
  y[1] = state_.pose.y_m;
  y[2] = state_.pose.theta_rad;
  y[3] = state_.v_left_mps;
  y[4] = state_.v_right_mps;
  y[5] = state_.s_left_m;
  y[6] = state_.s_right_m;
}

void DiffDrive::rhs(const double* y, double* ydot) const {
  // Contact-point speeds (tread speed times traction; times 1.0 exactly without slip).
  const double ground_left = traction_left_ * y[3];
  const double ground_right = traction_right_ * y[4];
  const double v = 0.5 * (ground_left + ground_right);
  const double w = (ground_right - ground_left) / options_.wheel_base_m;
  ydot[0] = v * std::cos(y[2]);
  ydot[1] = v * std::sin(y[2]);
  ydot[2] = w;
  ydot[3] = wheelRate(y[3], cmd_left_, options_);
  ydot[4] = wheelRate(y[4], cmd_right_, options_);
  ydot[5] = ground_left;
  ydot[6] = ground_right;
}

void DiffDrive::setTraction(double left, double right) {
  if (!std::isfinite(left)) left = 1.0;
  if (!std::isfinite(right)) right = 1.0;
  left = std::clamp(left, 0.02, 1.0);
  right = std::clamp(right, 0.02, 1.0);
  if (left != traction_left_ || right != traction_right_) {
    traction_left_ = left;
    traction_right_ = right;
    needs_reinit_ = true;
  }
}

void DiffDrive::reinit() {
  // Heading is kept wrapped so long runs never lose precision.
  state_.pose.theta_rad = core::normalizeAngle(state_.pose.theta_rad);
  loadState(N_VGetArrayPointer(cv_->y));
  DELTAMAP_CHECK(CVodeReInit(cv_->mem, t_s_, cv_->y) == CV_SUCCESS);
  // A first step of a few ms spares CVODE its start-up step estimation after each restart
  // (the lag time constant is ~0.1 s, so the error test accepts it).
  CVodeSetInitStep(cv_->mem, 0.1 * options_.motor_time_constant_s);
  needs_reinit_ = false;
  ++reinits_;
}

void DiffDrive::command(double v_mps, double w_radps) {
  if (!std::isfinite(v_mps) || !std::isfinite(w_radps)) {
    v_mps = 0.0;
    w_radps = 0.0;
  }
  const double half = 0.5 * w_radps * options_.wheel_base_m;
  double left = v_mps - half, right = v_mps + half;
  // Scale both wheels together so the turn radius is kept when clipping.
  const double peak = std::max(std::abs(left), std::abs(right));
  if (peak > options_.max_wheel_speed_mps) {
    const double k = options_.max_wheel_speed_mps / peak;
    left *= k;
    right *= k;
  }
  if (left != cmd_left_ || right != cmd_right_) {
    cmd_left_ = left;
    cmd_right_ = right;
    needs_reinit_ = true;
  }
}

void DiffDrive::setState(const DiffDriveState& state) {
  state_ = state;
  needs_reinit_ = true;
}

bool DiffDrive::advance(double dt_s, const CollisionChecker* collisions) {
  if (!(dt_s > 0.0)) return true;
  if (needs_reinit_) reinit();
  const double t_out = t_s_ + dt_s;
  CVodeSetStopTime(cv_->mem, t_out);
  sunrealtype t_reached = t_s_;
  const int flag = CVode(cv_->mem, t_out, cv_->y, &t_reached, CV_NORMAL);
  if (flag < 0) {
    ++failures_;
    t_s_ = t_out;
    needs_reinit_ = true;
    return false;
  }
  const double* y = N_VGetArrayPointer(cv_->y);
  const double nx = y[0], ny = y[1];
  t_s_ = t_out;
  if (collisions != nullptr && collisions->collides(nx, ny)) {
    // Stop against the obstacle: the translation is refused, the turn is kept (a disk robot
    // can always turn in place, and must, to get away): the wheels keep their differential
    // part (turn rate), lose their common part (forward speed), and rolled only the turn's arc.
    // The integrator restarts from there.
    const double new_theta = core::normalizeAngle(y[2]);
    const double dtheta = core::normalizeAngle(new_theta - state_.pose.theta_rad);
    state_.pose.theta_rad = new_theta;
    state_.s_left_m -= 0.5 * dtheta * options_.wheel_base_m;
    state_.s_right_m += 0.5 * dtheta * options_.wheel_base_m;
    const double spin = 0.5 * (y[4] - y[3]);
    state_.v_left_mps = -spin;
    state_.v_right_mps = spin;
    stalled_ = true;
    needs_reinit_ = true;
    return true;
  }
  state_.pose = {nx, ny, core::normalizeAngle(y[2])};
  state_.v_left_mps = y[3];
  state_.v_right_mps = y[4];
  // A slipping wheel turned 1 / traction times as far as its contact point moved.
  if (traction_left_ != 1.0) {
    state_.spin_left_m += (y[5] - state_.s_left_m) * (1.0 / traction_left_ - 1.0);
  }
  if (traction_right_ != 1.0) {
    state_.spin_right_m += (y[6] - state_.s_right_m) * (1.0 / traction_right_ - 1.0);
  }
  state_.s_left_m = y[5];
  state_.s_right_m = y[6];
  stalled_ = false;
  return true;
}

}  // namespace deltamap::sim
