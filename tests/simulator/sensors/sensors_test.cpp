#include <gtest/gtest.h>

#include <cmath>

#include "simulator/dynamics/diff_drive.h"
#include "simulator/sensors/encoder_model.h"
#include "simulator/sensors/laser_model.h"
#include "simulator/sensors/sim_random.h"
#include "simulator/world/world.h"

namespace deltamap::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Drives a square-ish loop with the dynamics and runs encoders + firmware odometry on it;
// returns the final odometry pose error (position) against ground truth.
struct OdoRun {
  core::Pose2 truth;
  core::Pose2 odometry;
  double travelled_m = 0.0;
};

OdoRun driveLoop(const EncoderOptions& enc, const FirmwareOdometryOptions& fw, double seconds) {
  DiffDriveOptions dyn;
  dyn.wheel_base_m = 0.33;
  DiffDrive drive(dyn, {});
  WheelEncoders encoders(enc, 11);
  FirmwareOdometry odo(fw);
  const double dt = 0.01;
  const int steps = static_cast<int>(seconds / dt);
  for (int k = 0; k < steps; ++k) {
    const double t = k * dt;
    drive.command(0.5, std::fmod(t, 10.0) < 7.0 ? 0.0 : 0.7);
    drive.advance(dt, nullptr);
    encoders.update(drive.state().s_left_m, drive.state().s_right_m);
    odo.update(encoders.leftTicks(), encoders.rightTicks(), dt);
  }
  return {drive.state().pose, odo.pose(), 0.5 * (drive.state().s_left_m + drive.state().s_right_m)};
}

TEST(FirmwareOdometryTest, MatchesGroundTruthWithoutErrors) {
  EncoderOptions enc;  // all errors zero
  FirmwareOdometryOptions fw;
  fw.wheel_base_m = 0.33;
  const OdoRun r = driveLoop(enc, fw, 120.0);
  EXPECT_GT(r.travelled_m, 50.0);  // it really moved
  EXPECT_NEAR(r.odometry.x_m, r.truth.x_m, 5e-3);
  EXPECT_NEAR(r.odometry.y_m, r.truth.y_m, 5e-3);
  EXPECT_NEAR(std::remainder(r.odometry.theta_rad - r.truth.theta_rad, 2 * kPi), 0.0, 2e-3);
}

TEST(FirmwareOdometryTest, DriftsWithSystematicErrors) {
  FirmwareOdometryOptions fw;
  fw.wheel_base_m = 0.33;
  const OdoRun exact = driveLoop(EncoderOptions{}, fw, 120.0);
  EncoderOptions enc;
  enc.left_radius_error = 0.004;
  enc.right_radius_error = -0.004;
  const OdoRun wheels = driveLoop(enc, fw, 120.0);
  const double err_exact =
      std::hypot(exact.odometry.x_m - exact.truth.x_m, exact.odometry.y_m - exact.truth.y_m);
  const double err_wheels =
      std::hypot(wheels.odometry.x_m - wheels.truth.x_m, wheels.odometry.y_m - wheels.truth.y_m);
  EXPECT_GT(err_wheels, 0.2);
  EXPECT_GT(err_wheels, 20.0 * err_exact);
  // Unequal radii bias the heading in one direction: the right wheel looks longer, so the
  // odometry turns further left than the truth.
  const double heading_drift =
      std::remainder(wheels.odometry.theta_rad - wheels.truth.theta_rad, 2 * kPi);
  EXPECT_GT(heading_drift, 0.05);

  FirmwareOdometryOptions wrong_base = fw;
  wrong_base.wheel_base_m = 0.33 * 1.03;  // firmware believes a wider base: under-turns
  const OdoRun base = driveLoop(EncoderOptions{}, wrong_base, 120.0);
  EXPECT_GT(std::hypot(base.odometry.x_m - base.truth.x_m, base.odometry.y_m - base.truth.y_m),
            0.2);
}

TEST(FirmwareOdometryTest, RandomErrorsDriftAndAreSeeded) {
  EncoderOptions enc;
  enc.random_sigma_per_sqrt_m = 0.002;
  enc.slip_events_per_m = 0.05;
  enc.slip_fraction_max = 0.2;
  FirmwareOdometryOptions fw;
  const OdoRun a = driveLoop(enc, fw, 120.0);
  const OdoRun b = driveLoop(enc, fw, 120.0);
  EXPECT_EQ(a.odometry.x_m, b.odometry.x_m);  // same seed inside driveLoop
  EXPECT_GT(std::hypot(a.odometry.x_m - a.truth.x_m, a.odometry.y_m - a.truth.y_m), 0.01);
}

TEST(FirmwareOdometryTest, SampleIsQuantisedLikeASip) {
  FirmwareOdometryOptions fw;
  fw.ticks_per_mm = 1.0;
  FirmwareOdometry odo(fw);
  odo.update(0, 0, 0.1);
  odo.update(1234, 1234, 0.1);  // 1.234 m straight ahead
  const core::Odometry s = odo.sample(5);
  EXPECT_EQ(s.stamp_us, 5);
  EXPECT_DOUBLE_EQ(s.pose.x_m, 1.234);
  EXPECT_NEAR(s.v_mps, 12.34, 1e-9);
  odo.update(1234 - 7, 1234 + 7, 0.1);
  const core::Odometry q = odo.sample(6);
  const double unit = 2 * kPi / 4096;
  EXPECT_NEAR(q.pose.theta_rad / unit, std::round(q.pose.theta_rad / unit), 1e-9);
  EXPECT_NE(q.pose.theta_rad, odo.pose().theta_rad);
}

TEST(WheelEncodersTest, CountsTicksPerMillimetre) {
  EncoderOptions enc;
  enc.ticks_per_mm = 128.0;
  WheelEncoders e(enc, 1);
  e.update(0.5, -0.25);
  EXPECT_EQ(e.leftTicks(), 64000);
  EXPECT_EQ(e.rightTicks(), -32000);
  enc.left_radius_error = 0.01;
  WheelEncoders big(enc, 1);
  big.update(1.01, 0.0);
  EXPECT_EQ(big.leftTicks(), 128000);  // a 1 % larger wheel counts 1 % less
  EncoderOptions bad;
  bad.ticks_per_mm = 0.0;
  EXPECT_FALSE(bad.validate().isOk());
}

TEST(SimRandomTest, DeterministicAndRoughlyNormal) {
  SimRandom a(3), b(3), c(4);
  EXPECT_EQ(a.next(), b.next());
  EXPECT_NE(a.next(), c.next());
  double sum = 0, sum2 = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const double x = a.normal();
    sum += x;
    sum2 += x * x;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.05);
  EXPECT_NEAR(sum2 / n, 1.0, 0.05);
}

World boxWorld() {
  Layout layout;
  layout.width_m = 10.0;
  layout.height_m = 6.0;
  layout.resolution_m = 0.05;
  layout.outer_wall_thickness_m = 0.2;
  return *World::create(layout, 1);
}

TEST(LaserModelTest, RangesMatchAnalyticDistanceToWalls) {
  const World world = boxWorld();
  LaserOptions o;
  o.noise_sigma_m = 0.0;
  o.invalid_probability = 0.0;
  o.range_max_m = 20.0;
  o.mount_x_m = 0.0;
  LaserModel laser(o, 1);
  core::Scan scan;
  const core::Pose2 pose{4.0, 3.0, 0.0};
  laser.simulate(world.truth(), pose, nullptr, 0, 77, &scan);
  EXPECT_EQ(scan.beam_count, 181);
  EXPECT_EQ(scan.stamp_us, 77);
  EXPECT_NEAR(scan.angle_increment_rad, kPi / 180.0, 1e-12);
  // Inner faces of the walls: x = 0.2 and 9.8, y = 0.2 and 5.8.
  for (int i = 0; i < scan.beam_count; ++i) {
    const double a = scan.angle(i);
    const double c = std::cos(a), s = std::sin(a);
    double d = 1e9;
    if (c > 1e-9) d = std::min(d, (9.8 - 4.0) / c);
    if (c < -1e-9) d = std::min(d, (0.2 - 4.0) / c);
    if (s > 1e-9) d = std::min(d, (5.8 - 3.0) / s);
    if (s < -1e-9) d = std::min(d, (0.2 - 3.0) / s);
    ASSERT_TRUE(scan.hasReturn(i)) << i;
    EXPECT_NEAR(scan.ranges_m[i], d, 0.002 + 1e-6) << "beam " << i;
  }
}

TEST(LaserModelTest, LimitsNoiseInvalidBeamsAndOtherRobots) {
  const World world = boxWorld();
  LaserOptions o;
  o.beam_count = 361;
  o.noise_sigma_m = 0.01;
  o.invalid_probability = 0.05;
  o.mount_x_m = 0.0;
  o.range_max_m = 5.0;
  LaserModel laser(o, 2);
  core::Scan scan;
  const DiskObstacle other{5.0, 3.0, 0.25};
  laser.simulate(world.truth(), {3.0, 3.0, 0.0}, &other, 1, 0, &scan);
  EXPECT_EQ(scan.beam_count, 361);
  int invalid = 0, overflow = 0;
  double sq = 0;
  int n = 0;
  for (int i = 0; i < scan.beam_count; ++i) {
    invalid += scan.flags[i] == core::kBeamInvalid;
    overflow += scan.flags[i] == core::kBeamOverflow;
    if (std::abs(scan.angle(i) - kPi / 2) < 0.3 && scan.hasReturn(i)) {
      const double d = 2.8 / std::sin(scan.angle(i));
      sq += (scan.ranges_m[i] - d) * (scan.ranges_m[i] - d);
      ++n;
    }
  }
  EXPECT_GT(invalid, 3);
  EXPECT_LT(invalid, 50);
  EXPECT_GT(overflow, 0);  // beams towards x = 9.8 (6.8 m away) exceed 5 m
  ASSERT_GT(n, 10);
  const double rms = std::sqrt(sq / n);
  EXPECT_GT(rms, 0.004);
  EXPECT_LT(rms, 0.02);
  // The centre beam hits the other robot 1.75 m away.
  const int centre = 180;
  if (scan.hasReturn(centre)) {
    EXPECT_NEAR(scan.ranges_m[centre], 1.75, 0.05);
  }
  EXPECT_NEAR(rayDiskDistance(3.0, 3.0, 0.0, other), 1.75, 1e-12);
  EXPECT_LT(rayDiskDistance(3.0, 3.0, kPi, other), 0.0);
}

}  // namespace
}  // namespace deltamap::sim
