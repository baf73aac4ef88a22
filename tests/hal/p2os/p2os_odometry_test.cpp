#include "hal/p2os/p2os_odometry.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

namespace deltamap::hal::p2os {
namespace {

constexpr double kPi = 3.14159265358979323846;

Sip sipAt(double x_mm, double y_mm, double th_rad, const ConversionOptions& o) {
  Sip sip;
  sip.type = kTypeSipMoving;
  sip.x_pos = static_cast<std::uint16_t>(
      static_cast<long long>(std::llround(x_mm / o.dist_conv_factor)) & 0x7FFF);
  sip.y_pos = static_cast<std::uint16_t>(
      static_cast<long long>(std::llround(y_mm / o.dist_conv_factor)) & 0x7FFF);
  sip.th_pos =
      static_cast<std::int16_t>(std::lround(core::normalizeAngle(th_rad) / o.angle_conv_factor));
  return sip;
}

TEST(ConversionOptionsTest, DefaultsAndValidation) {
  const ConversionOptions sh = ConversionOptions::p3dxSh();
  EXPECT_DOUBLE_EQ(sh.dist_conv_factor, 1.0);
  EXPECT_DOUBLE_EQ(sh.angle_conv_factor, 0.001534);
  EXPECT_DOUBLE_EQ(sh.vel_conv_factor, 1.0);
  EXPECT_DOUBLE_EQ(sh.diff_conv_factor, 0.0056);
  EXPECT_DOUBLE_EQ(sh.vel2_divisor, 20.0);
  EXPECT_TRUE(sh.validate().isOk());
  EXPECT_DOUBLE_EQ(ConversionOptions::p3dx().dist_conv_factor, 0.485);
  ConversionOptions bad = sh;
  bad.dist_conv_factor = 0.0;
  EXPECT_FALSE(bad.validate().isOk());
  bad = sh;
  bad.angle_conv_factor = std::nan("");
  EXPECT_FALSE(bad.validate().isOk());
  bad = sh;
  bad.max_step_mm = 5000.0;
  EXPECT_FALSE(bad.validate().isOk());
  ConversionOptions picked;
  EXPECT_TRUE(ConversionOptions::forRobot("pioneer", "P3DX", &picked));
  EXPECT_DOUBLE_EQ(picked.dist_conv_factor, 0.485);
  EXPECT_TRUE(ConversionOptions::forRobot("Pioneer", "p3dx-sh", &picked));
  EXPECT_DOUBLE_EQ(picked.dist_conv_factor, 1.0);
  EXPECT_FALSE(ConversionOptions::forRobot("Pioneer", "p3at-sh", &picked));
}

TEST(OdometryIntegratorTest, FoldsDeltas) {
  EXPECT_EQ(OdometryIntegrator::foldPositionDelta(100), 100);
  EXPECT_EQ(OdometryIntegrator::foldPositionDelta(-15), -15);
  EXPECT_EQ(OdometryIntegrator::foldPositionDelta(5 - 0x7FF0), 21);
  EXPECT_EQ(OdometryIntegrator::foldPositionDelta(0x7FF0 - 5), -21);
}

// Drives many laps of 15-bit wrap-around (straight line, 200 km) and checks the integrated
// distance matches the true distance.
TEST(OdometryIntegratorTest, WrapAroundOverManyLaps) {
  const ConversionOptions o = ConversionOptions::p3dxSh();
  OdometryIntegrator integrator(o);
  core::Odometry odom;
  const double heading = 0.3;
  const double step_mm = 173.0;  // per SIP
  int steps = 0;
  for (double d = 0.0; d < 200e6; d += step_mm) {
    const Sip sip = sipAt(d * std::cos(heading), d * std::sin(heading), heading, o);
    const OdometryUpdate u = integrator.update(sip, &odom);
    EXPECT_NE(u, OdometryUpdate::kDiscontinuity);
    ++steps;
  }
  const double expected_m = (steps - 1) * step_mm * 1e-3;
  EXPECT_NEAR(odom.pose.x_m, expected_m * std::cos(heading), 1e-3 * steps / 1000.0 + 0.01);
  EXPECT_NEAR(odom.pose.y_m, expected_m * std::sin(heading), 1e-3 * steps / 1000.0 + 0.01);
  EXPECT_NEAR(odom.pose.theta_rad, heading, 1e-3);
  EXPECT_EQ(integrator.discontinuities(), 0u);
}

TEST(OdometryIntegratorTest, BackwardAcrossZeroAndP3dxUnits) {
  const ConversionOptions o = ConversionOptions::p3dx();
  OdometryIntegrator integrator(o);
  core::Odometry odom;
  for (int i = 0; i <= 400; ++i) {
    const double x_mm = 50.0 - i * 40.0;  // from +50 mm to -15.95 m, through zero and the wrap
    integrator.update(sipAt(x_mm, 0.0, kPi, o), &odom);
    EXPECT_NEAR(odom.pose.x_m, x_mm * 1e-3, 0.002) << i;
  }
  EXPECT_NEAR(std::fabs(odom.pose.theta_rad), kPi, 2e-3);
}

TEST(OdometryIntegratorTest, VelocitiesFromWheelsOrRotVel) {
  const ConversionOptions o;
  OdometryIntegrator integrator(o);
  Sip sip;
  sip.left_vel = 100;
  sip.right_vel = 300;
  core::Odometry odom;
  integrator.update(sip, &odom);
  EXPECT_DOUBLE_EQ(odom.v_mps, 0.2);
  EXPECT_DOUBLE_EQ(odom.w_radps, 100 * 0.0056);
  sip.has_rot_vel = true;
  sip.rot_vel = 450;  // 45 deg/s
  integrator.update(sip, &odom);
  EXPECT_NEAR(odom.w_radps, kPi / 4, 1e-12);
}

// After a robot reset (positions back to zero, heading back to zero) the output continues.
TEST(OdometryIntegratorTest, ReanchorKeepsOutputContinuous) {
  const ConversionOptions o;
  OdometryIntegrator integrator(o);
  core::Odometry odom;
  integrator.update(sipAt(1000, 2000, kPi / 2, o), &odom);
  integrator.update(sipAt(1000, 2100, kPi / 2, o), &odom);
  EXPECT_NEAR(odom.pose.x_m, 1.0, 1e-9);
  EXPECT_NEAR(odom.pose.y_m, 2.1, 1e-9);
  integrator.reanchor();
  // New robot frame: origin at the robot, heading 0 = old pi/2.
  EXPECT_EQ(integrator.update(sipAt(0, 0, 0, o), &odom), OdometryUpdate::kFirst);
  EXPECT_NEAR(odom.pose.x_m, 1.0, 1e-9);
  EXPECT_NEAR(odom.pose.y_m, 2.1, 1e-9);
  integrator.update(sipAt(100, 0, 0, o), &odom);  // forward in the new frame = +y before
  EXPECT_NEAR(odom.pose.x_m, 1.0, 1e-3);
  EXPECT_NEAR(odom.pose.y_m, 2.2, 1e-3);
  EXPECT_NEAR(odom.pose.theta_rad, kPi / 2, 1e-3);
}

TEST(OdometryIntegratorTest, ImplausibleStepIsADiscontinuityNotAJump) {
  const ConversionOptions o;
  OdometryIntegrator integrator(o);
  core::Odometry odom;
  integrator.update(sipAt(0, 0, 0, o), &odom);
  integrator.update(sipAt(100, 0, 0, o), &odom);
  EXPECT_EQ(integrator.update(sipAt(3100, 0, 0, o), &odom), OdometryUpdate::kDiscontinuity);
  EXPECT_NEAR(odom.pose.x_m, 0.1, 1e-9);
  EXPECT_EQ(integrator.update(sipAt(3200, 0, 0, o), &odom), OdometryUpdate::kIntegrated);
  EXPECT_NEAR(odom.pose.x_m, 0.2, 1e-9);
  EXPECT_EQ(integrator.update(sipAt(3200, 0, 2.0, o), &odom), OdometryUpdate::kDiscontinuity);
  EXPECT_EQ(integrator.discontinuities(), 2u);
}

}  // namespace
}  // namespace deltamap::hal::p2os
