#include "hal/p2os/p2os_odometry.h"

#include <cctype>
#include <cmath>
#include <string>

namespace deltamap::hal::p2os {
namespace {

bool equalsIgnoreCase(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) !=
        std::tolower(static_cast<unsigned char>(b[i]))) {
      return false;
    }
  }
  return true;
}

// 15-bit position as a signed value, so a robot just behind its origin starts near zero.
int signExtend15(std::uint16_t raw) {
  const int v = raw & 0x7FFF;
  return v >= 0x4000 ? v - 0x8000 : v;
}

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

}  // namespace

ConversionOptions ConversionOptions::p3dxSh() { return ConversionOptions{}; }

ConversionOptions ConversionOptions::p3dx() {
  ConversionOptions o;
  o.dist_conv_factor = 0.485;
  return o;
}

bool ConversionOptions::forRobot(std::string_view robot_class, std::string_view subclass,
                                 ConversionOptions* out) {
  *out = p3dxSh();
  if (!equalsIgnoreCase(robot_class, "Pioneer")) return false;
  if (equalsIgnoreCase(subclass, "p3dx-sh")) return true;
  if (equalsIgnoreCase(subclass, "p3dx")) {
    *out = p3dx();
    return true;
  }
  return false;
}

core::Status ConversionOptions::validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(dist_conv_factor)) return core::invalidArgument("dist_conv_factor must be > 0");
  if (!positive(angle_conv_factor)) {
    return core::invalidArgument("angle_conv_factor must be > 0");
  }
  if (!positive(vel_conv_factor)) return core::invalidArgument("vel_conv_factor must be > 0");
  if (!positive(diff_conv_factor)) return core::invalidArgument("diff_conv_factor must be > 0");
  if (!positive(vel2_divisor)) return core::invalidArgument("vel2_divisor must be > 0");
  if (!positive(max_step_mm) || max_step_mm / dist_conv_factor >= 0x1000) {
    return core::invalidArgument("max_step_mm must be > 0 and below 4096 position units");
  }
  if (!positive(max_step_rad) || max_step_rad >= 3.14159265358979323846) {
    return core::invalidArgument("max_step_rad must be in (0, pi)");
  }
  return core::Status::ok();
}

OdometryIntegrator::OdometryIntegrator(const ConversionOptions& options) : options_(options) {}

int OdometryIntegrator::foldPositionDelta(int delta) {
  if (delta > 0x1000) return delta - 0x8000;
  if (delta < -0x1000) return delta + 0x8000;
  return delta;
}

void OdometryIntegrator::anchor(const Sip& sip) {
  last_x_ = sip.x_pos & 0x7FFF;
  last_y_ = sip.y_pos & 0x7FFF;
  robot_x_mm_ = signExtend15(sip.x_pos) * options_.dist_conv_factor;
  robot_y_mm_ = signExtend15(sip.y_pos) * options_.dist_conv_factor;
  last_th_rad_ = core::normalizeAngle(sip.th_pos * options_.angle_conv_factor);
  const core::Pose2 robot{robot_x_mm_ * 1e-3, robot_y_mm_ * 1e-3, last_th_rad_};
  if (ever_anchored_) {
    // Output stays where it was: T_out_robotframe = pose_ * robot^-1.
    T_out_robotframe_ = pose_.compose(robot.inverse());
  } else {
    // The very first sample: the output frame is the robot's odometry frame.
    T_out_robotframe_ = core::Pose2{};
    pose_ = robot;
  }
  anchored_ = true;
  ever_anchored_ = true;
}

OdometryUpdate OdometryIntegrator::update(const Sip& sip, core::Odometry* out) {
  const double left_mmps = sip.left_vel * options_.vel_conv_factor;
  const double right_mmps = sip.right_vel * options_.vel_conv_factor;
  out->v_mps = 0.5 * (left_mmps + right_mmps) * 1e-3;
  out->w_radps = sip.has_rot_vel ? sip.rot_vel * 0.1 * kDegToRad
                                 : 0.5 * (right_mmps - left_mmps) * options_.diff_conv_factor;
  OdometryUpdate result = OdometryUpdate::kIntegrated;
  if (!anchored_) {
    anchor(sip);
    result = OdometryUpdate::kFirst;
  } else {
    const int x = sip.x_pos & 0x7FFF;
    const int y = sip.y_pos & 0x7FFF;
    const double dx_mm = foldPositionDelta(x - last_x_) * options_.dist_conv_factor;
    const double dy_mm = foldPositionDelta(y - last_y_) * options_.dist_conv_factor;
    const double th = core::normalizeAngle(sip.th_pos * options_.angle_conv_factor);
    const double dth = core::normalizeAngle(th - last_th_rad_);
    if (std::fabs(dx_mm) > options_.max_step_mm || std::fabs(dy_mm) > options_.max_step_mm ||
        std::fabs(dth) > options_.max_step_rad) {
      ++discontinuities_;
      anchor(sip);
      result = OdometryUpdate::kDiscontinuity;
    } else {
      last_x_ = x;
      last_y_ = y;
      robot_x_mm_ += dx_mm;
      robot_y_mm_ += dy_mm;
      last_th_rad_ = th;
      pose_ = T_out_robotframe_.compose(core::Pose2{robot_x_mm_ * 1e-3, robot_y_mm_ * 1e-3, th});
    }
  }
  out->pose = pose_;
  return result;
}

}  // namespace deltamap::hal::p2os
