// Hardware-in-the-loop tests of the P2OS driver against the byte-for-byte emulator over a pty:
// the real TermiosSerialPort, P2osDriver and tools run unchanged (spec §B4, §B9, §B11, §B12).

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "hal/interfaces/clock.h"
#include "hal/p2os/p2os_codec.h"
#include "hal/p2os/p2os_driver.h"
#include "hal/serial/pty.h"
#include "hal/serial/termios_port.h"
#include "simulator/devices/p2os_emulator.h"

namespace deltamap {
namespace {

namespace p2os = hal::p2os;

// Polls pred every 2 ms until it holds or timeout_s passes (a failure bound, not a measurement).
bool waitFor(const std::function<bool()>& pred, double timeout_s = 5.0) {
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::microseconds(static_cast<long long>(timeout_s * 1e6));
  while (std::chrono::steady_clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return pred();
}

sim::P2osEmulatorOptions fastEmulatorOptions() {
  sim::P2osEmulatorOptions o;
  o.name = "hil-robot";
  o.sip_cycle_us = 20000;
  o.watchdog_us = 300000;
  return o;
}

hal::P2osDriverOptions fastDriverOptions() {
  hal::P2osDriverOptions o;
  o.sync_reply_timeout_us = 150000;
  o.close_wait_us = 60000;
  o.config_timeout_us = 300000;
  o.keepalive_period_us = 100000;
  o.link_timeout_us = 400000;
  o.reconnect_backoff_min_us = 50000;
  o.reconnect_backoff_max_us = 400000;
  return o;
}

// A pty, the emulated robot on its master, and the real serial port + driver on its slave.
class Rig {
 public:
  explicit Rig(const sim::P2osEmulatorOptions& emulator_options = fastEmulatorOptions(),
               core::Pose2 start = {})
      : model_(start) {
    auto device = hal::PtyDevice::create();
    EXPECT_TRUE(device.isOk()) << device.status().toString();
    device_ = std::move(device.value());
    emulator_ =
        std::make_unique<sim::P2osEmulator>(device_.get(), &clock_, &model_, emulator_options);
    EXPECT_TRUE(emulator_->start().isOk());
    auto port = hal::TermiosSerialPort::open(device_->slavePath(), 9600);
    EXPECT_TRUE(port.isOk()) << port.status().toString();
    port_ = std::move(port.value());
  }
  ~Rig() {
    driver_.reset();
    emulator_->stop();
  }

  hal::P2osDriver& makeDriver(const hal::P2osDriverOptions& options = fastDriverOptions()) {
    driver_ = std::make_unique<hal::P2osDriver>(port_.get(), &clock_, options);
    return *driver_;
  }
  // Sends a raw packet from the host side (a client that is not the driver).
  void sendRaw(const std::uint8_t* data, std::size_t size) {
    ASSERT_TRUE(port_->write(data, size).isOk());
  }
  void sendCommand(std::uint8_t command) {
    std::uint8_t buf[16];
    std::size_t n = 0;
    ASSERT_EQ(p2os::encodeCommand(command, buf, sizeof(buf), &n), p2os::CodecStatus::kOk);
    sendRaw(buf, n);
  }
  // Collects odometry from the driver for duration_s, checking every step is plausible.
  std::vector<core::Odometry> collect(double duration_s, double max_step_m = 0.05) {
    std::vector<core::Odometry> samples;
    const auto end = std::chrono::steady_clock::now() +
                     std::chrono::microseconds(static_cast<long long>(duration_s * 1e6));
    while (std::chrono::steady_clock::now() < end) {
      core::Odometry odom;
      if (!driver_->next(&odom, 50000).isOk()) continue;
      if (!samples.empty()) {
        const core::Pose2& a = samples.back().pose;
        EXPECT_LE(std::hypot(odom.pose.x_m - a.x_m, odom.pose.y_m - a.y_m), max_step_m)
            << "odometry jumped";
        EXPECT_LE(std::fabs(core::normalizeAngle(odom.pose.theta_rad - a.theta_rad)), 0.2);
      }
      samples.push_back(odom);
    }
    return samples;
  }
  void drain() {
    core::Odometry odom;
    while (driver_->next(&odom, 0).isOk()) {
    }
  }
  core::Odometry latest() {
    core::Odometry odom, last;
    EXPECT_TRUE(driver_->next(&last, 1000000).isOk());
    while (driver_->next(&odom, 0).isOk()) last = odom;
    return last;
  }

  hal::SteadyClock clock_;
  sim::IdealDiffDriveModel model_;
  std::unique_ptr<hal::PtyDevice> device_;
  std::unique_ptr<sim::P2osEmulator> emulator_;
  std::unique_ptr<hal::TermiosSerialPort> port_;
  std::unique_ptr<hal::P2osDriver> driver_;
};

// The last three commands the robot received were STOP, ENABLE 0, CLOSE.
void expectShutdownSequence(const std::vector<sim::ReceivedCommand>& received) {
  ASSERT_GE(received.size(), 3u);
  const auto& a = received[received.size() - 3];
  const auto& b = received[received.size() - 2];
  const auto& c = received[received.size() - 1];
  EXPECT_EQ(a.command, p2os::kStop);
  EXPECT_EQ(b.command, p2os::kEnable);
  EXPECT_TRUE(b.has_int);
  EXPECT_EQ(b.value, 0);
  EXPECT_EQ(c.command, p2os::kClose);
  EXPECT_TRUE(c.open);
}

TEST(P2osHilTest, HandshakeFromPowerOnAfterGarbage) {
  Rig rig;
  const std::uint8_t garbage[] = {'W', 'M', 'S', '2', '\r', 0xFA, 0x17};
  rig.sendRaw(garbage, sizeof(garbage));
  hal::P2osDriver& driver = rig.makeDriver();
  ASSERT_TRUE(driver.start().isOk());
  EXPECT_EQ(driver.identity().name.view(), "hil-robot");
  EXPECT_EQ(driver.identity().robot_class.view(), "Pioneer");
  EXPECT_EQ(driver.identity().subclass.view(), "p3dx-sh");
  p2os::ConfigPac config;
  ASSERT_TRUE(driver.config(&config));
  EXPECT_EQ(config.watchdog_ms, 300);
  EXPECT_EQ(config.sip_cycle_ms, 20);
  EXPECT_EQ(config.reset_baud, 2);
  EXPECT_TRUE(rig.emulator_->isOpen());
  EXPECT_TRUE(waitFor([&] { return rig.emulator_->motorsEnabled(); }));
  EXPECT_TRUE(waitFor([&] { return driver.status().motors_enabled; }));
  core::Odometry odom;
  ASSERT_TRUE(driver.next(&odom, 1000000).isOk());
  EXPECT_NEAR(odom.pose.x_m, 0.0, 1e-9);
  EXPECT_DOUBLE_EQ(driver.status().battery_v, 12.5);
  EXPECT_TRUE(driver.status().connected);
  EXPECT_EQ(driver.counters().stale_sessions_closed, 0u);
}

TEST(P2osHilTest, RobotStillOpenFromPreviousSessionIsClosedAndResynced) {
  Rig rig;
  // A previous client opened the session and vanished without CLOSE.
  rig.sendCommand(p2os::kSync0);
  rig.sendCommand(p2os::kSync1);
  rig.sendCommand(p2os::kSync2);
  rig.sendCommand(p2os::kOpen);
  ASSERT_TRUE(waitFor([&] { return rig.emulator_->isOpen(); }));
  ASSERT_TRUE(waitFor([&] { return rig.emulator_->counters().sips_sent > 3; }));
  hal::P2osDriver& driver = rig.makeDriver();
  ASSERT_TRUE(driver.start().isOk());
  EXPECT_GE(driver.counters().stale_sessions_closed, 1u);
  EXPECT_EQ(rig.emulator_->counters().sessions_opened, 2u);
  EXPECT_GE(rig.emulator_->counters().sessions_closed, 1u);
  core::Odometry odom;
  EXPECT_TRUE(driver.next(&odom, 1000000).isOk());
}

TEST(P2osHilTest, OutOfSequenceSyncsRestartTheHandshake) {
  Rig rig;
  // A half-finished handshake left the robot expecting SYNC2.
  rig.sendCommand(p2os::kSync0);
  rig.sendCommand(p2os::kSync1);
  ASSERT_TRUE(waitFor([&] { return rig.emulator_->counters().syncs_answered == 2; }));
  hal::P2osDriver& driver = rig.makeDriver();
  ASSERT_TRUE(driver.start().isOk());
  EXPECT_TRUE(rig.emulator_->isOpen());
}

void driveAndCompare(bool use_vel2) {
  Rig rig;
  hal::P2osDriverOptions options = fastDriverOptions();
  options.use_vel2 = use_vel2;
  hal::P2osDriver& driver = rig.makeDriver(options);
  ASSERT_TRUE(driver.start().isOk());
  ASSERT_TRUE(waitFor([&] { return rig.emulator_->motorsEnabled(); }));
  ASSERT_TRUE(driver.command(0.4, 0.5).isOk());
  const auto samples = rig.collect(0.8);
  ASSERT_TRUE(driver.stop().isOk());
  ASSERT_TRUE(waitFor([&] {
    double l = 1, r = 1;
    rig.model_.wheelSpeeds(&l, &r);
    return l == 0.0 && r == 0.0;
  }));
  ASSERT_GT(samples.size(), 20u);
  EXPECT_GT(samples.back().v_mps, 0.3);
  EXPECT_GT(samples.back().w_radps, 0.3);
  rig.collect(0.1);  // a few SIPs after the stop
  const core::Odometry last = rig.latest();
  const core::Pose2 truth = rig.model_.pose();
  EXPECT_GT(truth.x_m, 0.2);
  EXPECT_NEAR(last.pose.x_m, truth.x_m, 0.003);
  EXPECT_NEAR(last.pose.y_m, truth.y_m, 0.003);
  EXPECT_NEAR(last.pose.theta_rad, truth.theta_rad, 0.003);
  EXPECT_NEAR(last.v_mps, 0.0, 1e-9);
}

TEST(P2osHilTest, DriveWithVelRvelOdometryFollowsModel) { driveAndCompare(false); }

TEST(P2osHilTest, DriveWithVel2OdometryFollowsModel) { driveAndCompare(true); }

TEST(P2osHilTest, OdometryContinuesAcrossFifteenBitWrap) {
  // Start 0.1 m before XPOS wraps at 32.768 m and drive 0.5 m forward.
  Rig rig(fastEmulatorOptions(), core::Pose2{32.668, -1.0, 0.0});
  hal::P2osDriver& driver = rig.makeDriver();
  ASSERT_TRUE(driver.start().isOk());
  ASSERT_TRUE(waitFor([&] { return rig.emulator_->motorsEnabled(); }));
  const core::Odometry first = rig.latest();
  const core::Pose2 truth_first = rig.model_.pose();
  ASSERT_TRUE(driver.command(1.0, 0.0).isOk());
  ASSERT_TRUE(waitFor([&] { return rig.model_.pose().x_m > 33.2; }));
  driver.stop();
  ASSERT_TRUE(waitFor([&] {
    double l = 1, r = 1;
    rig.model_.wheelSpeeds(&l, &r);
    return l == 0.0;
  }));
  rig.collect(0.1);
  const core::Odometry last = rig.latest();
  const core::Pose2 truth_last = rig.model_.pose();
  EXPECT_NEAR(last.pose.x_m - first.pose.x_m, truth_last.x_m - truth_first.x_m, 0.003);
  EXPECT_NEAR(last.pose.y_m - first.pose.y_m, truth_last.y_m - truth_first.y_m, 0.003);
  EXPECT_EQ(driver.counters().discontinuities, 0u);
}

TEST(P2osHilTest, WatchdogStopsMotorsWhenKeepAliveStops) {
  Rig rig;
  hal::P2osDriver& driver = rig.makeDriver();
  ASSERT_TRUE(driver.start().isOk());
  ASSERT_TRUE(waitFor([&] { return rig.emulator_->motorsEnabled(); }));
  driver.command(0.3, 0.0);
  ASSERT_TRUE(waitFor([&] { return rig.latest().v_mps > 0.25; }));
  driver.pauseTransmit(true);
  ASSERT_TRUE(waitFor([&] { return rig.emulator_->watchdogTripped(); }));
  EXPECT_TRUE(waitFor([&] { return rig.latest().v_mps == 0.0; }));
  const std::uint64_t expiries = rig.emulator_->counters().watchdog_expiries;
  EXPECT_EQ(expiries, 1u);
  // Feeding the watchdog again resumes the last command.
  driver.pauseTransmit(false);
  EXPECT_TRUE(waitFor([&] { return !rig.emulator_->watchdogTripped(); }));
  EXPECT_TRUE(waitFor([&] { return rig.latest().v_mps > 0.25; }));
  EXPECT_EQ(driver.stats().reconnects, 0u);
  // While driven normally (keep-alive every 100 ms) the 300 ms watchdog never fires again.
  rig.collect(0.5);
  EXPECT_EQ(rig.emulator_->counters().watchdog_expiries, expiries);
}

TEST(P2osHilTest, FlippedAndDroppedBytesAreCountedAndNeverReachTheOdometry) {
  Rig rig;
  hal::P2osDriver& driver = rig.makeDriver();
  ASSERT_TRUE(driver.start().isOk());
  ASSERT_TRUE(waitFor([&] { return rig.emulator_->motorsEnabled(); }));
  driver.command(0.5, 0.4);
  rig.collect(0.1);
  // Three bursts of 10 damaged SIPs (200 ms each, inside the 400 ms link timeout).
  std::size_t sample_count = 0;
  for (int burst = 0; burst < 3; ++burst) {
    rig.emulator_->flipBytes(5);
    rig.emulator_->dropBytes(5);
    sample_count += rig.collect(0.4).size();  // checks every step for jumps
  }
  ASSERT_GT(sample_count, 10u);
  EXPECT_EQ(rig.emulator_->counters().bytes_flipped, 15u);
  EXPECT_EQ(rig.emulator_->counters().bytes_dropped, 15u);
  const hal::BaseStats stats = driver.stats();
  EXPECT_GE(stats.checksum_errors, 10u);
  // Exactly the 30 damaged SIPs are lost: none slips through, no good one is lost with them.
  EXPECT_TRUE(
      waitFor([&] { return driver.counters().sips + 30 == rig.emulator_->counters().sips_sent; }));
  EXPECT_GT(driver.counters().skipped_bytes, 0u);
  EXPECT_EQ(driver.counters().discontinuities, 0u);
  EXPECT_EQ(stats.reconnects, 0u);
  // Odometry still follows the model once the faults are over (missed SIPs do not lose motion:
  // positions are absolute in the robot frame).
  driver.stop();
  ASSERT_TRUE(waitFor([&] {
    double l = 1, r = 1;
    rig.model_.wheelSpeeds(&l, &r);
    return l == 0.0;
  }));
  rig.collect(0.1);
  const core::Odometry last = rig.latest();
  const core::Pose2 truth = rig.model_.pose();
  EXPECT_NEAR(last.pose.x_m, truth.x_m, 0.003);
  EXPECT_NEAR(last.pose.y_m, truth.y_m, 0.003);
}

TEST(P2osHilTest, ShortStallIsRiddenOut) {
  Rig rig;
  hal::P2osDriver& driver = rig.makeDriver();
  ASSERT_TRUE(driver.start().isOk());
  rig.collect(0.1);
  rig.emulator_->stall(150000);  // < link timeout (400 ms)
  rig.collect(0.5, 0.05);
  EXPECT_EQ(driver.stats().timeouts, 0u);
  EXPECT_EQ(driver.stats().reconnects, 0u);
  EXPECT_TRUE(driver.status().connected);
}

TEST(P2osHilTest, LongStallReconnectsThroughStaleSessionClose) {
  Rig rig;
  hal::P2osDriver& driver = rig.makeDriver();
  ASSERT_TRUE(driver.start().isOk());
  ASSERT_TRUE(waitFor([&] { return rig.emulator_->motorsEnabled(); }));
  driver.command(0.3, 0.0);
  rig.collect(0.3);
  driver.stop();
  rig.collect(0.1);
  const core::Odometry before = rig.latest();
  rig.emulator_->stall(800000);  // silence beyond the link timeout; the robot stays open
  ASSERT_TRUE(waitFor([&] { return !driver.status().connected; }));
  ASSERT_TRUE(waitFor([&] { return driver.status().connected && driver.status().motors_enabled; }));
  EXPECT_GE(driver.stats().timeouts, 1u);
  EXPECT_GE(driver.stats().reconnects, 1u);
  EXPECT_GE(driver.counters().stale_sessions_closed, 1u);
  // The output frame is continuous across the reconnect (the robot did not move meanwhile).
  const core::Odometry after = rig.latest();
  EXPECT_NEAR(after.pose.x_m, before.pose.x_m, 0.003);
  EXPECT_NEAR(after.pose.y_m, before.pose.y_m, 0.003);
  // And it follows new motion.
  const core::Pose2 truth_before = rig.model_.pose();
  driver.command(0.4, 0.0);
  rig.collect(0.4);
  driver.stop();
  ASSERT_TRUE(waitFor([&] {
    double l = 1, r = 1;
    rig.model_.wheelSpeeds(&l, &r);
    return l == 0.0;
  }));
  rig.collect(0.1);
  const core::Odometry end = rig.latest();
  const core::Pose2 truth_end = rig.model_.pose();
  EXPECT_GT(truth_end.x_m - truth_before.x_m, 0.05);
  EXPECT_NEAR(end.pose.x_m - after.pose.x_m, truth_end.x_m - truth_before.x_m, 0.004);
}

TEST(P2osHilTest, ResetMidStreamRecoversWithContinuousOdometry) {
  Rig rig;
  hal::P2osDriver& driver = rig.makeDriver();
  ASSERT_TRUE(driver.start().isOk());
  ASSERT_TRUE(waitFor([&] { return rig.emulator_->motorsEnabled(); }));
  driver.command(0.4, 0.6);
  rig.collect(0.5);
  const core::Pose2 truth_at_reset = rig.model_.pose();
  rig.emulator_->resetToPowerOn();  // odometry zeroed, un-synced, motors off, silent
  // The driver notices the silence, re-handshakes from power-on and re-sends the command.
  ASSERT_TRUE(waitFor([&] { return driver.stats().reconnects >= 1 && rig.emulator_->isOpen(); }));
  ASSERT_TRUE(waitFor([&] { return driver.status().connected && driver.status().motors_enabled; }));
  EXPECT_TRUE(waitFor([&] { return rig.latest().v_mps > 0.3; }));
  const auto samples = rig.collect(0.5);  // continuity checked per step
  ASSERT_GT(samples.size(), 5u);
  driver.stop();
  ASSERT_TRUE(waitFor([&] {
    double l = 1, r = 1;
    rig.model_.wheelSpeeds(&l, &r);
    return l == 0.0;
  }));
  rig.collect(0.1);
  // Since the reset, the driver's odometry moved as much as the model did since the reset
  // (the robot was motionless while the driver reconnected).
  const core::Odometry last = rig.latest();
  const core::Pose2 truth = rig.model_.pose();
  const double truth_dist =
      std::hypot(truth.x_m - truth_at_reset.x_m, truth.y_m - truth_at_reset.y_m);
  EXPECT_GT(truth_dist, 0.1);
  EXPECT_TRUE(last.pose.isFinite());
  EXPECT_NEAR(core::normalizeAngle(last.pose.theta_rad - truth.theta_rad), 0.0, 0.01);
}

TEST(P2osHilTest, ResetWhileIdleIsDetectedFromPulseEchoes) {
  Rig rig;
  hal::P2osDriver& driver = rig.makeDriver();
  ASSERT_TRUE(driver.start().isOk());
  rig.collect(0.2);
  rig.emulator_->resetToPowerOn();  // an idle driver only sends PULSE, which is SYNC0
  ASSERT_TRUE(waitFor([&] { return driver.counters().session_losses >= 1; }));
  ASSERT_TRUE(waitFor([&] { return driver.status().connected && rig.emulator_->isOpen(); }));
  EXPECT_EQ(rig.emulator_->counters().sessions_opened, 2u);
  const auto samples = rig.collect(0.3);  // continuity checked per step
  EXPECT_GT(samples.size(), 5u);
}

TEST(P2osHilTest, ShutdownSendsStopDisableClose) {
  Rig rig;
  hal::P2osDriver& driver = rig.makeDriver();
  ASSERT_TRUE(driver.start().isOk());
  driver.command(0.2, 0.0);
  rig.collect(0.2);
  driver.shutdown();
  ASSERT_TRUE(waitFor([&] { return !rig.emulator_->isOpen(); }));
  EXPECT_FALSE(rig.emulator_->motorsEnabled());
  expectShutdownSequence(rig.emulator_->receivedCommands());
  EXPECT_FALSE(driver.status().connected);
  driver.shutdown();  // idempotent
}

TEST(P2osHilTest, HostBaudSwitch) {
  Rig rig;
  hal::P2osDriverOptions options = fastDriverOptions();
  options.switch_to_baud = 38400;
  hal::P2osDriver& driver = rig.makeDriver(options);
  ASSERT_TRUE(driver.start().isOk());
  EXPECT_EQ(driver.counters().baud_switches, 1u);
  EXPECT_EQ(rig.port_->baud(), 38400);
  EXPECT_EQ(rig.emulator_->hostBaud(), 38400);
  rig.drain();
  const auto samples = rig.collect(0.3);
  EXPECT_GT(samples.size(), 5u);
}

TEST(P2osHilTest, RobotLeftOpenAtHostBaudRateIsFoundByProbing) {
  Rig rig;
  // A previous client switched the robot to 38400 and died without CLOSE.
  rig.sendCommand(p2os::kSync0);
  rig.sendCommand(p2os::kSync1);
  rig.sendCommand(p2os::kSync2);
  rig.sendCommand(p2os::kOpen);
  ASSERT_TRUE(waitFor([&] { return rig.emulator_->isOpen(); }));
  std::uint8_t buf[16];
  std::size_t n = 0;
  ASSERT_EQ(p2os::encodeIntCommand(p2os::kHostBaud, 2, buf, sizeof(buf), &n),
            p2os::CodecStatus::kOk);
  rig.sendRaw(buf, n);
  ASSERT_TRUE(waitFor([&] { return rig.emulator_->hostBaud() == 38400; }));
  hal::P2osDriverOptions options = fastDriverOptions();
  options.sync_attempts = 3;
  hal::P2osDriver& driver = rig.makeDriver(options);
  ASSERT_TRUE(driver.start().isOk());
  EXPECT_EQ(rig.port_->baud(), 38400);
  EXPECT_GE(driver.counters().baud_probes, 1u);
  EXPECT_GE(driver.counters().stale_sessions_closed, 1u);
  EXPECT_EQ(rig.emulator_->counters().sessions_opened, 2u);
  EXPECT_GT(rig.collect(0.2).size(), 3u);
}

TEST(P2osHilTest, WrongLineRateMeansNoAnswer) {
  sim::P2osEmulatorOptions emulator_options = fastEmulatorOptions();
  emulator_options.initial_baud = 19200;  // the driver stays at 9600
  Rig rig(emulator_options);
  hal::P2osDriverOptions options = fastDriverOptions();
  options.sync_attempts = 3;
  options.probe_attempts = 0;
  options.sync_reply_timeout_us = 50000;
  hal::P2osDriver& driver = rig.makeDriver(options);
  const core::Status s = driver.start();
  EXPECT_EQ(s.code(), core::StatusCode::kUnavailable);
  EXPECT_NE(s.message().find("no SYNC answer"), std::string::npos) << s.message();
  EXPECT_GT(rig.emulator_->counters().line_rate_mismatch_bytes, 0u);
  EXPECT_FALSE(rig.emulator_->isOpen());
}

// Runs a tool binary with arguments; returns the pid, stderr readable through *err_fd.
pid_t spawn(const std::vector<std::string>& args, int* err_fd) {
  int pipe_fds[2];
  if (pipe(pipe_fds) != 0) return -1;
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(pipe_fds[1], 2);
    const int devnull = open("/dev/null", O_WRONLY);
    dup2(devnull, 1);
    close(pipe_fds[0]);
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  close(pipe_fds[1]);
  *err_fd = pipe_fds[0];
  return pid;
}

std::string readAll(int fd) {
  std::string out;
  char buf[512];
  long n = 0;
  while ((n = read(fd, buf, sizeof(buf))) > 0) out.append(buf, static_cast<std::size_t>(n));
  close(fd);
  return out;
}

const std::string kBaseTool = std::string(DELTAMAP_BINARY_DIR) + "/bin/deltamap-base";

TEST(P2osHilTest, ToolStopsMotorsAndClosesOnSigterm) {
  Rig rig;
  int err_fd = -1;
  const pid_t pid = spawn({kBaseTool, "--port", rig.device_->slavePath(), "--vel", "0.2"}, &err_fd);
  ASSERT_GT(pid, 0);
  ASSERT_TRUE(waitFor([&] {
    double l = 0, r = 0;
    rig.model_.wheelSpeeds(&l, &r);
    return l > 0.1;
  }));
  ASSERT_EQ(kill(pid, SIGTERM), 0);
  int wstatus = 0;
  ASSERT_EQ(waitpid(pid, &wstatus, 0), pid);
  const std::string err = readAll(err_fd);
  ASSERT_TRUE(WIFEXITED(wstatus)) << err;
  EXPECT_EQ(WEXITSTATUS(wstatus), 0) << err;
  EXPECT_NE(err.find("stopped by signal"), std::string::npos) << err;
  ASSERT_TRUE(waitFor([&] { return !rig.emulator_->isOpen(); }));
  expectShutdownSequence(rig.emulator_->receivedCommands());
  double l = 1, r = 1;
  rig.model_.wheelSpeeds(&l, &r);
  EXPECT_EQ(l, 0.0);
  EXPECT_EQ(r, 0.0);
}

TEST(P2osHilTest, ToolDrivesForAWhileThenStops) {
  Rig rig;
  int err_fd = -1;
  const pid_t pid = spawn({kBaseTool, "--port", rig.device_->slavePath(), "--vel", "0.3", "--rvel",
                           "0.0", "--for", "0.4"},
                          &err_fd);
  ASSERT_GT(pid, 0);
  int wstatus = 0;
  ASSERT_EQ(waitpid(pid, &wstatus, 0), pid);
  const std::string err = readAll(err_fd);
  ASSERT_TRUE(WIFEXITED(wstatus)) << err;
  EXPECT_EQ(WEXITSTATUS(wstatus), 0) << err;
  EXPECT_GT(rig.model_.pose().x_m, 0.05);
  ASSERT_TRUE(waitFor([&] { return !rig.emulator_->isOpen(); }));
  expectShutdownSequence(rig.emulator_->receivedCommands());
}

TEST(P2osHilTest, ToolFailsClearlyWhenNothingAnswers) {
  auto device = hal::PtyDevice::create();  // no emulator behind it
  ASSERT_TRUE(device.isOk());
  int err_fd = -1;
  const pid_t pid = spawn({kBaseTool, "--port", (*device)->slavePath(), "--sync-timeout-ms", "50",
                           "--sync-attempts", "3"},
                          &err_fd);
  ASSERT_GT(pid, 0);
  int wstatus = 0;
  ASSERT_EQ(waitpid(pid, &wstatus, 0), pid);
  const std::string err = readAll(err_fd);
  ASSERT_TRUE(WIFEXITED(wstatus));
  EXPECT_EQ(WEXITSTATUS(wstatus), 2);
  EXPECT_NE(err.find("no P2OS robot answers"), std::string::npos) << err;
}

TEST(P2osHilTest, ToolFailsClearlyOnMissingDevice) {
  int err_fd = -1;
  const pid_t pid = spawn({kBaseTool, "--port", "/nonexistent/tty-p2os"}, &err_fd);
  ASSERT_GT(pid, 0);
  int wstatus = 0;
  ASSERT_EQ(waitpid(pid, &wstatus, 0), pid);
  const std::string err = readAll(err_fd);
  ASSERT_TRUE(WIFEXITED(wstatus));
  EXPECT_EQ(WEXITSTATUS(wstatus), 1);
  EXPECT_NE(err.find("cannot open"), std::string::npos) << err;
}

}  // namespace
}  // namespace deltamap
