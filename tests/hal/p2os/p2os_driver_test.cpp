#include "hal/p2os/p2os_driver.h"

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "hal/interfaces/clock.h"
#include "hal/p2os/p2os_codec.h"
#include "hal/p2os/p2os_stream_parser.h"
#include "tests/hal/p2os/fake_serial_port.h"

namespace deltamap::hal {
namespace {

using Bytes = std::vector<std::uint8_t>;
constexpr double kPi = 3.14159265358979323846;

Bytes hex(const std::string& text) {
  std::istringstream in(text);
  Bytes out;
  std::string byte;
  while (in >> byte) out.push_back(static_cast<std::uint8_t>(std::stoul(byte, nullptr, 16)));
  return out;
}

bool contains(const Bytes& haystack, const Bytes& needle) {
  return std::search(haystack.begin(), haystack.end(), needle.begin(), needle.end()) !=
         haystack.end();
}

bool waitFor(const std::function<bool()>& pred, double timeout_s = 5.0) {
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::microseconds(static_cast<long long>(timeout_s * 1e6));
  while (std::chrono::steady_clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return pred();
}

struct Received {
  std::uint8_t command;
  bool has_int;
  int value;
};

// A scripted robot behind a FakeSerialPort: echoes SYNCs and answers SYNC2 unless a test
// hook handles the command first; records every command.
class ScriptedRobot {
 public:
  using Hook = std::function<bool(const Received&)>;  // true: handled, skip the default

  explicit ScriptedRobot(FakeSerialPort* port)
      : port_(port), parser_(buffer_.data(), buffer_.size()) {
    port_->setWriteHook(
        [this](const std::uint8_t* data, std::size_t size) { onWrite(data, size); });
  }
  void setHook(Hook hook) {
    std::lock_guard<std::mutex> lock(mutex_);
    hook_ = std::move(hook);
  }
  std::vector<Received> received() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return received_;
  }
  // Power-on reset: the session is gone, SYNCs are echoed again.
  void reset() {
    opened_.store(false);
    synced_.store(false);
  }
  bool isOpen() const { return opened_.load(); }
  int count(std::uint8_t command) const {
    int n = 0;
    for (const Received& r : received()) n += r.command == command ? 1 : 0;
    return n;
  }
  void sendPacket(const std::uint8_t* body, std::size_t size) {
    std::array<std::uint8_t, p2os::kMaxPacketBytes> out{};
    std::size_t n = 0;
    ASSERT_EQ(p2os::buildPacket(body, size, out.data(), out.size(), &n), p2os::CodecStatus::kOk);
    port_->pushToDriver(out.data(), n);
  }
  void sendType(std::uint8_t type) { sendPacket(&type, 1); }
  void sendSync2Reply() {
    p2os::RobotIdentity id;
    id.name.assign("fake");
    id.robot_class.assign("Pioneer");
    id.subclass.assign("p3dx");
    std::array<std::uint8_t, p2os::kMaxPacketBytes> out{};
    std::size_t n = 0;
    ASSERT_EQ(p2os::buildSync2Reply(id, out.data(), out.size(), &n), p2os::CodecStatus::kOk);
    port_->pushToDriver(out.data(), n);
  }
  void sendSip(const p2os::Sip& sip) {
    std::array<std::uint8_t, p2os::kMaxPacketBytes> out{};
    std::size_t n = 0;
    ASSERT_EQ(p2os::buildSip(sip, out.data(), out.size(), &n), p2os::CodecStatus::kOk);
    port_->pushToDriver(out.data(), n);
  }

 private:
  void onWrite(const std::uint8_t* data, std::size_t size) {
    std::vector<Received> batch;
    Hook hook;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      parser_.append(data, size);
      p2os::PacketView packet;
      while (parser_.next(&packet)) {
        p2os::CommandView view;
        if (p2os::decodeCommand(packet.data, packet.size, &view) != p2os::CodecStatus::kOk) {
          continue;
        }
        batch.push_back(Received{view.command, view.has_int, view.int_value});
        received_.push_back(batch.back());
      }
      hook = hook_;
    }
    for (const Received& r : batch) {
      if (hook && hook(r)) continue;
      if (opened_.load()) {
        if (r.command == p2os::kClose) opened_.store(false);
        continue;  // an open robot does not echo SYNCs
      }
      if (r.command == p2os::kSync1 && synced_.load()) {
        opened_.store(true);  // OPEN
        synced_.store(false);
      } else if (r.command == p2os::kSync0 || r.command == p2os::kSync1) {
        sendType(r.command);
      } else if (r.command == p2os::kSync2) {
        sendSync2Reply();
        synced_.store(true);
      }
    }
  }

  FakeSerialPort* port_;
  mutable std::mutex mutex_;
  std::array<std::uint8_t, 2 * p2os::kMaxPacketBytes> buffer_{};
  p2os::StreamParser parser_;
  std::vector<Received> received_;
  Hook hook_;
  std::atomic<bool> synced_{false};
  std::atomic<bool> opened_{false};
};

P2osDriverOptions fastOptions() {
  P2osDriverOptions o;
  o.sync_reply_timeout_us = 30000;
  o.sync_attempts = 6;
  o.close_wait_us = 5000;
  o.config_timeout_us = 20000;
  o.keepalive_period_us = 30000;
  o.link_timeout_us = 150000;
  o.reconnect_backoff_min_us = 10000;
  o.reconnect_backoff_max_us = 40000;
  o.command_spacing_us = 0;
  o.poll_slice_us = 2000;
  return o;
}

// Pushes a stopped SIP every 10 ms from a background thread (keeps the link alive).
class SipPump {
 public:
  SipPump(ScriptedRobot* robot, p2os::Sip sip) : robot_(robot), sip_(sip) {
    thread_ = std::thread([this] {
      while (!stop_.load()) {
        robot_->sendSip(sip_);
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
    });
  }
  ~SipPump() { stop(); }
  void stop() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
  }

 private:
  ScriptedRobot* robot_;
  p2os::Sip sip_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

p2os::Sip stoppedSip() {
  p2os::Sip sip;
  sip.type = p2os::kTypeSipStopped;
  sip.battery_dv = 125;
  sip.flags = p2os::kFlagMotorsEnabled;
  return sip;
}

TEST(P2osDriverTest, OptionsValidate) {
  EXPECT_TRUE(P2osDriverOptions{}.validate().isOk());
  P2osDriverOptions o;
  o.keepalive_period_us = o.link_timeout_us;
  EXPECT_FALSE(o.validate().isOk());
  o = P2osDriverOptions{};
  o.switch_to_baud = 12345;
  EXPECT_FALSE(o.validate().isOk());
  o = P2osDriverOptions{};
  o.sync_attempts = 1;
  EXPECT_FALSE(o.validate().isOk());
  o = P2osDriverOptions{};
  o.conversion.vel2_divisor = -1.0;
  EXPECT_FALSE(o.validate().isOk());
}

TEST(P2osDriverTest, NothingAnswersGivesUnavailableWithMessage) {
  FakeSerialPort port;
  SteadyClock clock;
  P2osDriverOptions options = fastOptions();
  options.sync_attempts = 3;
  options.probe_attempts = 0;
  P2osDriver driver(&port, &clock, options);
  const core::Status s = driver.start();
  EXPECT_EQ(s.code(), core::StatusCode::kUnavailable);
  EXPECT_NE(s.message().find("no SYNC answer from the robot after 3 attempts at 9600 baud"),
            std::string::npos)
      << s.message();
  EXPECT_EQ(driver.counters().sync_timeouts, 3u);
  // Three SYNC0 and nothing else.
  EXPECT_EQ(port.written(), hex("FA FB 03 00 00 00 FA FB 03 00 00 00 FA FB 03 00 00 00"));
}

TEST(P2osDriverTest, ProbesOtherRatesThenRestoresTheStartRate) {
  FakeSerialPort port;
  SteadyClock clock;
  P2osDriverOptions options = fastOptions();
  options.sync_attempts = 3;
  options.probe_attempts = 2;
  P2osDriver driver(&port, &clock, options);
  const core::Status s = driver.start();
  EXPECT_EQ(s.code(), core::StatusCode::kUnavailable);
  EXPECT_NE(s.message().find("also probed"), std::string::npos) << s.message();
  EXPECT_EQ(driver.counters().baud_probes, 4u);  // 38400, 19200, 115200, 57600
  EXPECT_EQ(driver.counters().sync_timeouts, 3u + 4u * 2u);
  EXPECT_EQ(port.baud(), 9600);
}

TEST(P2osDriverTest, FindsARobotLeftAtAnotherRate) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  robot.setHook([&](const Received&) { return port.baud() != 19200; });  // deaf elsewhere
  SteadyClock clock;
  P2osDriverOptions options = fastOptions();
  options.sync_attempts = 3;
  P2osDriver driver(&port, &clock, options);
  ASSERT_TRUE(driver.start().isOk());
  EXPECT_EQ(port.baud(), 19200);
  EXPECT_EQ(driver.counters().baud_probes, 2u);  // 38400, then 19200
}

TEST(P2osDriverTest, HandshakeSendsTheSpecSequence) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  SteadyClock clock;
  P2osDriver driver(&port, &clock, fastOptions());
  ASSERT_TRUE(driver.start().isOk());
  EXPECT_EQ(port.written(), hex("FA FB 03 00 00 00  FA FB 03 01 00 01  FA FB 03 02 00 02 "
                                "FA FB 03 01 00 01  FA FB 06 12 3B 01 00 13 3B "
                                "FA FB 06 04 3B 01 00 05 3B"));
  EXPECT_EQ(driver.identity().name.view(), "fake");
  EXPECT_EQ(driver.identity().subclass.view(), "p3dx");
  // Subclass p3dx selects the older controller's DistConvFactor.
  EXPECT_DOUBLE_EQ(driver.conversion().dist_conv_factor, 0.485);
  p2os::ConfigPac config;
  EXPECT_FALSE(driver.config(&config));
  driver.shutdown();
}

TEST(P2osDriverTest, OutOfSequenceEchoRestartsAtSync0) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  std::atomic<int> first{1};
  robot.setHook([&](const Received& r) {
    if (r.command == p2os::kSync0 && first.exchange(0) == 1) {
      robot.sendType(p2os::kSync1);  // echo of the wrong step
      return true;
    }
    return false;
  });
  SteadyClock clock;
  P2osDriver driver(&port, &clock, fastOptions());
  ASSERT_TRUE(driver.start().isOk());
  EXPECT_EQ(driver.counters().out_of_sequence, 1u);
  EXPECT_EQ(robot.count(p2os::kSync0), 2);
}

TEST(P2osDriverTest, RobotStillOpenGetsCloseFlushAndRestart) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  std::atomic<bool> open{true};
  robot.setHook([&](const Received& r) {
    if (!open.load()) return false;
    if (r.command == p2os::kClose) {
      open.store(false);
      return true;
    }
    robot.sendSip(stoppedSip());  // an open robot answers anything with its SIP stream
    return true;
  });
  SteadyClock clock;
  P2osDriver driver(&port, &clock, fastOptions());
  ASSERT_TRUE(driver.start().isOk());
  EXPECT_EQ(driver.counters().stale_sessions_closed, 1u);
  EXPECT_GE(port.flushes(), 2);
  const std::vector<Received> r = robot.received();
  ASSERT_GE(r.size(), 3u);
  EXPECT_EQ(r[0].command, p2os::kSync0);
  EXPECT_EQ(r[1].command, p2os::kClose);
  EXPECT_EQ(r[2].command, p2os::kSync0);
}

TEST(P2osDriverTest, MalformedSync2ReplyRestarts) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  std::atomic<int> first{1};
  robot.setHook([&](const Received& r) {
    if (r.command == p2os::kSync2 && first.exchange(0) == 1) {
      const std::uint8_t body[] = {p2os::kSync2, 'x', 'y'};  // no NUL-terminated strings
      robot.sendPacket(body, sizeof(body));
      return true;
    }
    return false;
  });
  SteadyClock clock;
  P2osDriver driver(&port, &clock, fastOptions());
  ASSERT_TRUE(driver.start().isOk());
  EXPECT_EQ(robot.count(p2os::kSync2), 2);
  EXPECT_EQ(driver.identity().name.view(), "fake");
}

TEST(P2osDriverTest, VelRvelCommandBytesMatchSpec) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  SteadyClock clock;
  P2osDriver driver(&port, &clock, fastOptions());
  ASSERT_TRUE(driver.start().isOk());
  SipPump pump(&robot, stoppedSip());
  ASSERT_TRUE(driver.command(0.3, -20.0 * kPi / 180.0).isOk());
  EXPECT_TRUE(waitFor([&] {
    const Bytes w = port.written();
    return contains(w, hex("FA FB 06 0B 3B 2C 01 37 3C")) &&
           contains(w, hex("FA FB 06 15 1B 14 00 29 1B"));
  }));
  ASSERT_TRUE(driver.stop().isOk());
  EXPECT_TRUE(waitFor([&] { return contains(port.written(), hex("FA FB 03 1D 00 1D")); }));
  pump.stop();
  driver.shutdown();
}

TEST(P2osDriverTest, Vel2CommandBytesMatchSpec) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  SteadyClock clock;
  P2osDriverOptions options = fastOptions();
  options.use_vel2 = true;
  options.conversion_from_robot = false;  // keep p3dx-sh factors
  P2osDriver driver(&port, &clock, options);
  ASSERT_TRUE(driver.start().isOk());
  SipPump pump(&robot, stoppedSip());
  // left +200 mm/s, right +100 mm/s: v = 0.15 m/s, w = (R - L) / 2 * 0.0056 = -0.28 rad/s.
  ASSERT_TRUE(driver.command(0.15, -0.28).isOk());
  EXPECT_TRUE(waitFor([&] { return contains(port.written(), hex("FA FB 06 20 3B 05 0A 25 45")); }));
  pump.stop();
}

TEST(P2osDriverTest, KeepAliveIsPulseWhenIdleAndCommandWhenMoving) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  SteadyClock clock;
  P2osDriverOptions options = fastOptions();
  options.link_timeout_us = 2000000;  // no reconnect (its SYNC0s would look like PULSEs)
  P2osDriver driver(&port, &clock, options);
  ASSERT_TRUE(driver.start().isOk());
  SipPump pump(&robot, stoppedSip());
  const int pulses_before = robot.count(p2os::kPulse);
  EXPECT_TRUE(waitFor([&] { return robot.count(p2os::kPulse) >= pulses_before + 3; }));
  driver.command(0.1, 0.0);
  const int vel_before = robot.count(p2os::kVel);
  EXPECT_TRUE(waitFor([&] { return robot.count(p2os::kVel) >= vel_before + 3; }));
  EXPECT_EQ(driver.stats().reconnects, 0u);
  // 3 PULSEs and at least 2 VELs beyond the command itself were keep-alives; the robot may see
  // a packet a moment before the driver's counter moves, so wait for the counter too.
  EXPECT_TRUE(waitFor([&] { return driver.counters().keepalives >= 5u; }))
      << driver.counters().keepalives;
  pump.stop();
}

TEST(P2osDriverTest, SipBecomesOdometryAndStatus) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  SteadyClock clock;
  P2osDriverOptions options = fastOptions();
  options.conversion_from_robot = false;
  P2osDriver driver(&port, &clock, options);
  ASSERT_TRUE(driver.start().isOk());
  p2os::Sip sip = stoppedSip();
  sip.x_pos = 1000;
  sip.y_pos = 0x7FFF;  // -1 mm
  sip.th_pos = 1024;   // quarter turn
  sip.left_vel = 100;
  sip.right_vel = 300;
  sip.stall_bumpers = 0x0001 | (0x01 << 9);
  sip.battery_x10 = 118;
  robot.sendSip(sip);
  core::Odometry odom;
  ASSERT_TRUE(driver.next(&odom, 1000000).isOk());
  EXPECT_NEAR(odom.pose.x_m, 1.0, 1e-9);
  EXPECT_NEAR(odom.pose.y_m, -0.001, 1e-9);
  EXPECT_NEAR(odom.pose.theta_rad, 1024 * 0.001534, 1e-9);
  EXPECT_DOUBLE_EQ(odom.v_mps, 0.2);
  EXPECT_GT(odom.stamp_us, 0);
  const BaseStatus st = driver.status();
  EXPECT_TRUE(st.motors_enabled);
  EXPECT_TRUE(st.left_stall);
  EXPECT_FALSE(st.right_stall);
  EXPECT_EQ(st.bumpers, 0x0100);
  EXPECT_DOUBLE_EQ(st.battery_v, 11.8);
  EXPECT_TRUE(st.connected);
  EXPECT_EQ(driver.next(&odom, 1000).code(), core::StatusCode::kTimeout);
  EXPECT_EQ(driver.counters().sips, 1u);
}

TEST(P2osDriverTest, LinkTimeoutReconnects) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  SteadyClock clock;
  P2osDriver driver(&port, &clock, fastOptions());
  ASSERT_TRUE(driver.start().isOk());
  // An open robot that sends nothing: after the link timeout the driver tries to reconnect,
  // and keeps trying (with backoff) while the robot stays silent.
  EXPECT_TRUE(waitFor([&] { return driver.stats().timeouts >= 1; }));
  EXPECT_TRUE(waitFor([&] { return driver.stats().reconnects >= 2; }));
  EXPECT_FALSE(driver.status().connected);
  // The robot comes back from a power cycle: the next attempt succeeds.
  robot.reset();
  EXPECT_TRUE(waitFor([&] { return driver.status().connected && robot.isOpen(); }));
  EXPECT_GE(robot.count(p2os::kSync2), 2);
}

TEST(P2osDriverTest, SyncEchoWhileConnectedMeansTheRobotResetAndReconnects) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  SteadyClock clock;
  P2osDriver driver(&port, &clock, fastOptions());
  ASSERT_TRUE(driver.start().isOk());
  SipPump pump(&robot, stoppedSip());
  ASSERT_TRUE(robot.isOpen());
  robot.reset();  // the next PULSE is echoed as a SYNC0 reply
  EXPECT_TRUE(waitFor([&] { return driver.counters().session_losses >= 1; }));
  EXPECT_TRUE(waitFor([&] { return robot.isOpen() && driver.status().connected; }));
  EXPECT_GE(robot.count(p2os::kOpen), 2);
  EXPECT_EQ(driver.stats().timeouts, 0u);
  pump.stop();
}

TEST(P2osDriverTest, VanishedDeviceIsReopened) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  SteadyClock clock;
  P2osDriver driver(&port, &clock, fastOptions());
  ASSERT_TRUE(driver.start().isOk());
  SipPump pump(&robot, stoppedSip());
  port.setVanished(true);
  EXPECT_TRUE(waitFor([&] { return port.reopens() >= 1; }));
  EXPECT_TRUE(waitFor([&] { return driver.status().connected; }));
  pump.stop();
}

TEST(P2osDriverTest, ShutdownSendsStopDisableClose) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  SteadyClock clock;
  P2osDriver driver(&port, &clock, fastOptions());
  ASSERT_TRUE(driver.start().isOk());
  driver.shutdown();
  const Bytes w = port.written();
  const Bytes tail = hex("FA FB 03 1D 00 1D  FA FB 06 04 3B 00 00 04 3B  FA FB 03 02 00 02");
  ASSERT_GE(w.size(), tail.size());
  EXPECT_EQ(Bytes(w.end() - static_cast<long>(tail.size()), w.end()), tail);
  EXPECT_FALSE(driver.status().connected);
  const std::size_t size_after = port.written().size();
  driver.shutdown();
  EXPECT_EQ(port.written().size(), size_after);  // idempotent
}

TEST(P2osDriverTest, CommandsAreCheckedAndClamped) {
  FakeSerialPort port;
  ScriptedRobot robot(&port);
  SteadyClock clock;
  P2osDriverOptions options = fastOptions();
  options.max_v_mps = 0.5;
  P2osDriver driver(&port, &clock, options);
  EXPECT_EQ(driver.command(std::nan(""), 0.0).code(), core::StatusCode::kInvalidArgument);
  ASSERT_TRUE(driver.start().isOk());
  SipPump pump(&robot, stoppedSip());
  ASSERT_TRUE(driver.command(3.0, 0.0).isOk());
  // Clamped to 500 mm/s: VEL 0x01F4.
  EXPECT_TRUE(waitFor([&] { return contains(port.written(), hex("FA FB 06 0B 3B F4 01")); }));
  pump.stop();
}

}  // namespace
}  // namespace deltamap::hal
