#include "simulator/sensors/encoder_model.h"

#include <algorithm>
#include <cmath>

namespace deltamap::sim {

core::Status EncoderOptions::validate() const {
  if (!std::isfinite(ticks_per_mm) || ticks_per_mm <= 0.0) {
    return core::invalidArgument("encoders.ticks_per_mm: must be > 0");
  }
  if (!std::isfinite(left_radius_error) || !std::isfinite(right_radius_error) ||
      std::abs(left_radius_error) >= 0.5 || std::abs(right_radius_error) >= 0.5) {
    return core::invalidArgument("encoders.*_radius_error: must be in (-0.5, 0.5)");
  }
  if (!std::isfinite(random_sigma_per_sqrt_m) || random_sigma_per_sqrt_m < 0.0 ||
      !std::isfinite(slip_events_per_m) || slip_events_per_m < 0.0 ||
      !std::isfinite(slip_fraction_max) || slip_fraction_max < 0.0 || slip_fraction_max > 1.0) {
    return core::invalidArgument("encoders: random error parameters must be >= 0 (slip <= 1)");
  }
  if (!std::isfinite(wheel_base_error) || std::abs(wheel_base_error) >= 0.5) {
    return core::invalidArgument("encoders.wheel_base_error: must be in (-0.5, 0.5)");
  }
  if (slip_model == SlipModel::kTraction) {
    if (!std::isfinite(slip_duration_min_s) || !std::isfinite(slip_duration_max_s) ||
        slip_duration_min_s <= 0.0 || slip_duration_max_s < slip_duration_min_s ||
        slip_duration_max_s > 60.0) {
      return core::invalidArgument(
          "encoders.slip_duration_min_s/max_s: need 0 < min <= max <= 60 s");
    }
    if (!std::isfinite(slip_traction_loss_min) || slip_traction_loss_min < 0.0 ||
        slip_traction_loss_min > slip_fraction_max || slip_fraction_max > 0.95) {
      return core::invalidArgument(
          "encoders.slip_traction_loss_min/slip_fraction_max: need 0 <= min <= max <= 0.95");
    }
    if (!std::isfinite(slip_both_wheels_probability) || slip_both_wheels_probability < 0.0 ||
        slip_both_wheels_probability > 1.0) {
      return core::invalidArgument("encoders.slip_both_wheels_probability: must be in [0, 1]");
    }
  }
  return core::Status::ok();
}

core::Status FirmwareOdometryOptions::validate() const {
  if (!std::isfinite(ticks_per_mm) || ticks_per_mm <= 0.0) {
    return core::invalidArgument("odometry.ticks_per_mm: must be > 0");
  }
  if (!std::isfinite(wheel_base_m) || wheel_base_m <= 0.0) {
    return core::invalidArgument("odometry.wheel_base_m: must be > 0");
  }
  return core::Status::ok();
}

WheelEncoders::WheelEncoders(const EncoderOptions& options, std::uint64_t seed)
    : options_(options), random_(seed ^ 0xe4c0de5ULL) {}

double WheelEncoders::wheelTicks(double ds_true_m, double radius_error) {
  // A wheel whose true radius is (1 + e) times nominal turns 1 / (1 + e) times as far as
  // nominal for the same ground travel: the firmware sees less (or more) distance.
  double ds_wheel = ds_true_m / (1.0 + radius_error);
  const double dist = std::abs(ds_true_m);
  if (dist > 0.0) {
    if (options_.random_sigma_per_sqrt_m > 0.0) {
      ds_wheel += options_.random_sigma_per_sqrt_m * std::sqrt(dist) * random_.normal();
    }
    if (options_.slip_model == SlipModel::kStep && options_.slip_events_per_m > 0.0 &&
        random_.uniform() < options_.slip_events_per_m * dist) {
      // Slip: the wheel turns without the ground moving (spins further than it rolls).
      ds_wheel += ds_wheel * options_.slip_fraction_max * random_.uniform();
    }
  }
  return ds_wheel * 1000.0 * options_.ticks_per_mm;
}

void WheelEncoders::update(double s_left_true_m, double s_right_true_m) {
  const double dl = s_left_true_m - last_left_m_;
  const double dr = s_right_true_m - last_right_m_;
  last_left_m_ = s_left_true_m;
  last_right_m_ = s_right_true_m;
  left_acc_ += wheelTicks(dl, options_.left_radius_error);
  right_acc_ += wheelTicks(dr, options_.right_radius_error);
  const double lf = std::floor(left_acc_), rf = std::floor(right_acc_);
  left_ticks_ += static_cast<std::int64_t>(lf);
  right_ticks_ += static_cast<std::int64_t>(rf);
  left_acc_ -= lf;
  right_acc_ -= rf;
}

FirmwareOdometry::FirmwareOdometry(const FirmwareOdometryOptions& options) : options_(options) {}

void FirmwareOdometry::update(std::int64_t left_ticks, std::int64_t right_ticks, double dt_s) {
  if (!primed_) {
    last_left_ = left_ticks;
    last_right_ = right_ticks;
    primed_ = true;
  }
  const double to_m = 1.0 / (options_.ticks_per_mm * 1000.0);
  const double dl = static_cast<double>(left_ticks - last_left_) * to_m;
  const double dr = static_cast<double>(right_ticks - last_right_) * to_m;
  last_left_ = left_ticks;
  last_right_ = right_ticks;
  const double ds = 0.5 * (dl + dr);
  const double dth = (dr - dl) / options_.wheel_base_m;
  const double mid = pose_.theta_rad + 0.5 * dth;
  pose_.x_m += ds * std::cos(mid);
  pose_.y_m += ds * std::sin(mid);
  pose_.theta_rad = core::normalizeAngle(pose_.theta_rad + dth);
  if (dt_s > 0.0) {
    v_mps_ = ds / dt_s;
    w_radps_ = dth / dt_s;
  }
}

core::Odometry FirmwareOdometry::sample(core::TimestampUs stamp_us) const {
  core::Odometry o;
  o.stamp_us = stamp_us;
  o.pose = pose_;
  o.v_mps = v_mps_;
  o.w_radps = w_radps_;
  if (options_.quantize_like_sip) {
    constexpr double kAngleUnit = 2.0 * 3.14159265358979323846 / 4096.0;
    o.pose.x_m = std::round(pose_.x_m * 1000.0) / 1000.0;
    o.pose.y_m = std::round(pose_.y_m * 1000.0) / 1000.0;
    o.pose.theta_rad = core::normalizeAngle(std::round(pose_.theta_rad / kAngleUnit) * kAngleUnit);
    o.v_mps = std::round(v_mps_ * 1000.0) / 1000.0;
  }
  return o;
}

}  // namespace deltamap::sim
