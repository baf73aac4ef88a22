// The P2OS emulator driven by a raw client over a pty (no driver): what a byte-level client
// sees, per spec §B12.

#include "simulator/devices/p2os_emulator.h"

#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <cmath>
#include <functional>
#include <memory>
#include <thread>
#include <vector>

#include "hal/interfaces/clock.h"
#include "hal/p2os/p2os_codec.h"
#include "hal/p2os/p2os_stream_parser.h"
#include "hal/serial/pty.h"
#include "hal/serial/termios_port.h"

namespace deltamap::sim {
namespace {

namespace p2os = hal::p2os;
using Bytes = std::vector<std::uint8_t>;

bool waitFor(const std::function<bool()>& pred, double timeout_s = 5.0) {
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::microseconds(static_cast<long long>(timeout_s * 1e6));
  while (std::chrono::steady_clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return pred();
}

// A byte-level client on the pty slave.
class RawClient {
 public:
  RawClient(P2osEmulatorOptions options = {}, core::Pose2 start = {})
      : model_(start), parser_(buffer_.data(), buffer_.size()) {
    options.sip_cycle_us = 20000;
    if (options.watchdog_us == 2000000) options.watchdog_us = 200000;
    auto device = hal::PtyDevice::create();
    EXPECT_TRUE(device.isOk());
    device_ = std::move(device.value());
    emulator_ = std::make_unique<P2osEmulator>(device_.get(), &clock_, &model_, options);
    EXPECT_TRUE(emulator_->start().isOk());
    auto port = hal::TermiosSerialPort::open(device_->slavePath(), options.initial_baud);
    EXPECT_TRUE(port.isOk());
    port_ = std::move(port.value());
  }
  ~RawClient() { emulator_->stop(); }

  void send(std::uint8_t command) {
    std::array<std::uint8_t, 16> buf{};
    std::size_t n = 0;
    ASSERT_EQ(p2os::encodeCommand(command, buf.data(), buf.size(), &n), p2os::CodecStatus::kOk);
    ASSERT_TRUE(port_->write(buf.data(), n).isOk());
  }
  void sendInt(std::uint8_t command, int value) {
    std::array<std::uint8_t, 16> buf{};
    std::size_t n = 0;
    ASSERT_EQ(p2os::encodeIntCommand(command, value, buf.data(), buf.size(), &n),
              p2os::CodecStatus::kOk);
    ASSERT_TRUE(port_->write(buf.data(), n).isOk());
  }
  // The next packet of the given type within timeout_s (others are skipped); empty if none.
  Bytes waitPacket(std::uint8_t type, double timeout_s = 1.0) {
    const auto deadline = std::chrono::steady_clock::now() +
                          std::chrono::microseconds(static_cast<long long>(timeout_s * 1e6));
    while (std::chrono::steady_clock::now() < deadline) {
      p2os::PacketView view;
      while (parser_.next(&view)) {
        if (view.type() == type) return Bytes(view.data, view.data + view.size);
      }
      std::size_t space = 0;
      std::uint8_t* dst = parser_.writePointer(&space);
      const long n = port_->read(dst, space, 10000);
      if (n > 0) parser_.commit(static_cast<std::size_t>(n));
    }
    return {};
  }
  // Any packet at all within timeout_s.
  bool anyPacket(double timeout_s) {
    const auto deadline = std::chrono::steady_clock::now() +
                          std::chrono::microseconds(static_cast<long long>(timeout_s * 1e6));
    while (std::chrono::steady_clock::now() < deadline) {
      p2os::PacketView view;
      if (parser_.next(&view)) return true;
      std::size_t space = 0;
      std::uint8_t* dst = parser_.writePointer(&space);
      const long n = port_->read(dst, space, 10000);
      if (n > 0) parser_.commit(static_cast<std::size_t>(n));
    }
    return false;
  }
  p2os::Sip nextSip() {
    const Bytes packet = waitPacket(p2os::kTypeSipStopped);
    p2os::Sip sip;
    EXPECT_FALSE(packet.empty());
    if (!packet.empty()) {
      EXPECT_EQ(p2os::parseSip(packet.data(), packet.size(), &sip), p2os::CodecStatus::kOk);
    }
    return sip;
  }
  void open() {
    send(p2os::kSync0);
    ASSERT_FALSE(waitPacket(p2os::kSync0).empty());
    send(p2os::kSync1);
    ASSERT_FALSE(waitPacket(p2os::kSync1).empty());
    send(p2os::kSync2);
    const Bytes reply = waitPacket(p2os::kSync2);
    ASSERT_FALSE(reply.empty());
    p2os::RobotIdentity id;
    ASSERT_EQ(p2os::parseSync2Reply(reply.data(), reply.size(), &id), p2os::CodecStatus::kOk);
    EXPECT_EQ(id.robot_class.view(), "Pioneer");
    EXPECT_EQ(id.subclass.view(), "p3dx-sh");
    send(p2os::kOpen);
    ASSERT_TRUE(waitFor([&] { return emulator_->isOpen(); }));
  }
  void drain() {
    port_->flush();
    parser_.reset();
  }

  hal::SteadyClock clock_;
  IdealDiffDriveModel model_;
  std::unique_ptr<hal::PtyDevice> device_;
  std::unique_ptr<P2osEmulator> emulator_;
  std::unique_ptr<hal::TermiosSerialPort> port_;
  std::array<std::uint8_t, 2 * p2os::kMaxPacketBytes> buffer_{};
  p2os::StreamParser parser_;
};

TEST(P2osEmulatorTest, SilentUntilOpenThenStreamsSips) {
  RawClient client;
  client.send(p2os::kEnable);  // ignored before the handshake
  EXPECT_FALSE(client.anyPacket(0.1));
  client.open();
  const p2os::Sip sip = client.nextSip();
  EXPECT_FALSE(sip.motorsEnabled());
  EXPECT_EQ(sip.battery_dv, 125);
  EXPECT_TRUE(sip.has_rot_vel);
  // CLOSE stops the stream.
  client.send(p2os::kClose);
  ASSERT_TRUE(waitFor([&] { return !client.emulator_->isOpen(); }));
  client.drain();
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  client.drain();
  EXPECT_FALSE(client.anyPacket(0.1));
}

TEST(P2osEmulatorTest, MotionNeedsEnableAndVel2DecodesBothStyles) {
  RawClient client;
  client.open();
  client.sendInt(p2os::kVel, 300);  // motors off: no effect
  ASSERT_TRUE(waitFor([&] { return client.emulator_->counters().ignored_commands >= 1; }));
  double l = 1, r = 1;
  client.model_.wheelSpeeds(&l, &r);
  EXPECT_EQ(l, 0.0);
  client.sendInt(p2os::kEnable, 1);
  ASSERT_TRUE(waitFor([&] { return client.emulator_->motorsEnabled(); }));
  // ARIA-style VEL2 left -200, right +200 (FA FB 06 20 1B F6 09 16 24).
  const std::uint8_t aria[] = {0xFA, 0xFB, 0x06, 0x20, 0x1B, 0xF6, 0x09, 0x16, 0x24};
  ASSERT_TRUE(client.port_->write(aria, sizeof(aria)).isOk());
  ASSERT_TRUE(waitFor([&] {
    client.model_.wheelSpeeds(&l, &r);
    return std::fabs(l + 0.2) < 1e-9 && std::fabs(r - 0.2) < 1e-9;
  }));
  client.sendInt(p2os::kVel, 0);
  // Player-style raw bytes (FA FB 06 20 3B 0A F6 2B 31): the same wheel speeds.
  const std::uint8_t player[] = {0xFA, 0xFB, 0x06, 0x20, 0x3B, 0x0A, 0xF6, 0x2B, 0x31};
  ASSERT_TRUE(client.port_->write(player, sizeof(player)).isOk());
  ASSERT_TRUE(waitFor([&] {
    client.model_.wheelSpeeds(&l, &r);
    return std::fabs(l + 0.2) < 1e-9 && std::fabs(r - 0.2) < 1e-9;
  }));
  client.send(p2os::kStop);
  ASSERT_TRUE(waitFor([&] {
    client.model_.wheelSpeeds(&l, &r);
    return l == 0.0 && r == 0.0;
  }));
}

TEST(P2osEmulatorTest, ConfigEncoderAndSeto) {
  RawClient client;
  client.open();
  client.sendInt(p2os::kConfig, 1);
  const Bytes config_packet = client.waitPacket(p2os::kTypeConfig);
  ASSERT_FALSE(config_packet.empty());
  p2os::ConfigPac config;
  ASSERT_EQ(p2os::parseConfigPac(config_packet.data(), config_packet.size(), &config),
            p2os::CodecStatus::kOk);
  EXPECT_EQ(config.sip_cycle_ms, 20);
  EXPECT_EQ(config.watchdog_ms, 200);
  EXPECT_EQ(config.reset_baud, 2);
  EXPECT_EQ(config.host_baud, 0);
  EXPECT_EQ(config.serial_number.view(), "SIM");

  client.sendInt(p2os::kEnable, 1);
  client.sendInt(p2os::kVel, 500);
  client.sendInt(p2os::kEncoder, 2);
  const Bytes e1 = client.waitPacket(p2os::kTypeEncoder);
  ASSERT_FALSE(e1.empty());
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  client.sendInt(p2os::kVel, 500);  // feeds the 200 ms watchdog
  const Bytes e2 = client.waitPacket(p2os::kTypeEncoder);
  ASSERT_FALSE(e2.empty());
  p2os::EncoderPac a, b;
  ASSERT_EQ(p2os::parseEncoderPac(e1.data(), e1.size(), &a), p2os::CodecStatus::kOk);
  ASSERT_EQ(p2os::parseEncoderPac(e2.data(), e2.size(), &b), p2os::CodecStatus::kOk);
  EXPECT_GT(b.left, a.left);
  EXPECT_GT(b.right, a.right);
  client.sendInt(p2os::kEncoder, 0);
  client.send(p2os::kStop);
  ASSERT_TRUE(waitFor([&] { return client.emulator_->odometryPose().x_m > 0.02; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  const core::Pose2 true_pose = client.model_.pose();
  client.send(p2os::kSetO);
  ASSERT_TRUE(waitFor([&] { return std::fabs(client.emulator_->odometryPose().x_m) < 1e-9; }));
  EXPECT_NEAR(client.model_.pose().x_m, true_pose.x_m, 1e-9);  // the robot did not move
  client.drain();
  const p2os::Sip sip = client.nextSip();
  EXPECT_EQ(sip.x_pos, 0);
  EXPECT_EQ(sip.th_pos, 0);
}

TEST(P2osEmulatorTest, ReconnectWhileOpenKeepsStreamingAndIgnoresSyncs) {
  RawClient client;
  client.open();
  ASSERT_FALSE(client.waitPacket(p2os::kTypeSipStopped).empty());
  const std::uint64_t syncs = client.emulator_->counters().syncs_answered;
  client.send(p2os::kSync0);  // a new client starting a handshake: PULSE to an open robot
  client.send(p2os::kSync1);  // ... and OPEN
  client.drain();
  EXPECT_FALSE(client.waitPacket(p2os::kTypeSipStopped).empty());
  EXPECT_TRUE(client.emulator_->isOpen());
  EXPECT_EQ(client.emulator_->counters().syncs_answered, syncs);
  EXPECT_TRUE(client.waitPacket(p2os::kSync0, 0.1).empty());
}

TEST(P2osEmulatorTest, WatchdogStopsAndResumes) {
  RawClient client;
  client.open();
  client.sendInt(p2os::kEnable, 1);
  client.sendInt(p2os::kVel, 200);
  ASSERT_TRUE(waitFor([&] { return client.emulator_->watchdogTripped(); }));
  double l = 1, r = 1;
  client.model_.wheelSpeeds(&l, &r);
  EXPECT_EQ(l, 0.0);
  client.send(p2os::kPulse);  // resume the last command
  ASSERT_TRUE(waitFor([&] {
    client.model_.wheelSpeeds(&l, &r);
    return std::fabs(l - 0.2) < 1e-9;
  }));
  EXPECT_FALSE(client.emulator_->watchdogTripped());
  EXPECT_EQ(client.emulator_->counters().watchdog_expiries, 1u);
}

TEST(P2osEmulatorTest, HostBaudChangesTheLineAfterTheCurrentSip) {
  RawClient client;
  client.open();
  client.sendInt(p2os::kHostBaud, 4);  // 115200
  ASSERT_TRUE(waitFor([&] { return client.emulator_->hostBaud() == 115200; }));
  // Still at 9600 on our side: we hear noise only.
  client.drain();
  EXPECT_FALSE(client.anyPacket(0.1));
  EXPECT_GT(client.emulator_->counters().line_rate_mismatch_bytes, 0u);
  ASSERT_TRUE(client.port_->setBaud(115200).isOk());
  client.drain();
  client.send(p2os::kPulse);
  EXPECT_FALSE(client.waitPacket(p2os::kTypeSipStopped).empty());
  EXPECT_EQ(client.emulator_->counters().baud_changes, 1u);
}

TEST(P2osEmulatorTest, ResetCommandAndFaultInjection) {
  RawClient client;
  client.open();
  client.emulator_->flipBytes(3);
  client.emulator_->dropBytes(3);
  ASSERT_TRUE(waitFor([&] { return client.emulator_->counters().bytes_dropped == 3; }));
  EXPECT_EQ(client.emulator_->counters().bytes_flipped, 3u);
  client.emulator_->stall(100000);
  client.drain();
  EXPECT_FALSE(client.anyPacket(0.05));
  EXPECT_FALSE(client.waitPacket(p2os::kTypeSipStopped).empty());  // back after the stall
  client.send(p2os::kReset);
  ASSERT_TRUE(waitFor([&] { return !client.emulator_->isOpen(); }));
  EXPECT_EQ(client.emulator_->counters().resets, 1u);
  client.open();  // a fresh handshake works after the reset
}

}  // namespace
}  // namespace deltamap::sim
