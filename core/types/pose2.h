#pragma once

#include <cmath>

namespace deltamap::core {

// Wraps an angle to (-pi, pi].
inline double normalizeAngle(double angle_rad) {
  constexpr double kPi = 3.14159265358979323846;
  double a = std::fmod(angle_rad + kPi, 2.0 * kPi);
  if (a <= 0.0) a += 2.0 * kPi;
  return a - kPi;
}

// A rigid 2-D transform / pose: T_a_b maps points of frame b into frame a.
struct Pose2 {
  double x_m = 0.0;
  double y_m = 0.0;
  double theta_rad = 0.0;

  // this ⊕ other: the pose `other`, expressed in this frame, brought to the parent frame.
  Pose2 compose(const Pose2& other) const {
    const double c = std::cos(theta_rad), s = std::sin(theta_rad);
    return {x_m + c * other.x_m - s * other.y_m, y_m + s * other.x_m + c * other.y_m,
            normalizeAngle(theta_rad + other.theta_rad)};
  }
  // The inverse transform.
  Pose2 inverse() const {
    const double c = std::cos(theta_rad), s = std::sin(theta_rad);
    return {-c * x_m - s * y_m, s * x_m - c * y_m, normalizeAngle(-theta_rad)};
  }
  // this⁻¹ ⊕ other: `other` expressed in this frame (the relative pose from this to other).
  Pose2 between(const Pose2& other) const { return inverse().compose(other); }
  // Applies the transform to a point.
  void transformPoint(double px, double py, double* out_x, double* out_y) const {
    const double c = std::cos(theta_rad), s = std::sin(theta_rad);
    *out_x = x_m + c * px - s * py;
    *out_y = y_m + s * px + c * py;
  }
  bool isFinite() const {
    return std::isfinite(x_m) && std::isfinite(y_m) && std::isfinite(theta_rad);
  }
};

}  // namespace deltamap::core
