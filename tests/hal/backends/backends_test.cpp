#include <gtest/gtest.h>

#include <lcm/lcm-cpp.hpp>

#include "hal/backends/backends.h"
#include "hal/serial/pty.h"
#include "simulator/devices/lms200_emulator.h"
#include "simulator/devices/p2os_emulator.h"

namespace deltamap::hal {
namespace {

TEST(BackendsTest, ParsesKindsAndRefusesUnknownOnes) {
  EXPECT_EQ(*parseBackendKind("serial"), BackendKind::kSerial);
  EXPECT_EQ(*parseBackendKind("lcm"), BackendKind::kLcm);
  EXPECT_FALSE(parseBackendKind("usb").isOk());
  HalConfig c;
  c.laser_port.clear();
  EXPECT_FALSE(c.validate().isOk());
}

TEST(BackendsTest, MissingSerialDeviceIsAClearError) {
  HalConfig c;
  c.laser_port = "/nonexistent/ttyLMS";
  auto b = openBackends(c, nullptr);
  ASSERT_FALSE(b.isOk());
  EXPECT_NE(b.status().message().find("/nonexistent/ttyLMS"), std::string::npos)
      << b.status().message();
  c.laser = BackendKind::kLcm;
  EXPECT_FALSE(openBackends(c, nullptr).isOk());  // LCM backend without an LCM instance
}

TEST(BackendsTest, LcmBackendsOpenOverMemq) {
  ::lcm::LCM lcm("memq://");
  ASSERT_TRUE(lcm.good());
  HalConfig c;
  c.laser = c.base = BackendKind::kLcm;
  c.lcm.robot_id = 2;
  auto b = openBackends(c, &lcm);
  ASSERT_TRUE(b.isOk()) << b.status().toString();
  EXPECT_NE((*b)->laser, nullptr);
  EXPECT_NE((*b)->base, nullptr);
  EXPECT_NE((*b)->clock, nullptr);
  EXPECT_EQ((*b)->laser_port, nullptr);
  core::Scan scan;
  EXPECT_EQ((*b)->laser->next(&scan, 1000).code(), core::StatusCode::kTimeout);
}

// The same configuration type opens real drivers against the byte-exact emulators on ptys:
// the hardware-in-the-loop path of the daemon.
TEST(BackendsTest, SerialBackendsRunAgainstTheEmulators) {
  SteadyClock clock;
  sim::RoomRangeSource room(4.0, 2.0, 3.0, 3.0);
  auto laser_emulator = sim::Lms200Emulator::create(&clock, &room, {});
  ASSERT_TRUE(laser_emulator.isOk()) << laser_emulator.status().toString();
  (*laser_emulator)->start();
  auto base_device = PtyDevice::create();
  ASSERT_TRUE(base_device.isOk());
  sim::IdealDiffDriveModel model;
  sim::P2osEmulatorOptions base_options;
  base_options.sip_cycle_us = 50000;
  sim::P2osEmulator base_emulator(base_device->get(), &clock, &model, base_options);
  ASSERT_TRUE(base_emulator.start().isOk());

  HalConfig c;
  c.laser_port = (*laser_emulator)->slavePath();
  c.base_port = (*base_device)->slavePath();
  c.lms200.baud = 38400;
  {
    auto b = openBackends(c, nullptr);
    ASSERT_TRUE(b.isOk()) << b.status().toString();
    core::Scan scan;
    ASSERT_TRUE((*b)->laser->next(&scan, 3000000).isOk());
    EXPECT_EQ(scan.beam_count, 181);
    int returns = 0;
    for (int i = 0; i < scan.beam_count; ++i) returns += scan.hasReturn(i) ? 1 : 0;
    EXPECT_GT(returns, 170);
    core::Odometry odometry;
    ASSERT_TRUE((*b)->base->next(&odometry, 3000000).isOk());
    EXPECT_TRUE((*b)->base->status().connected);
  }
  base_emulator.stop();
  (*laser_emulator)->stop();
}

}  // namespace
}  // namespace deltamap::hal
