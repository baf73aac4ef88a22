#include <gtest/gtest.h>

#include <lcm/eventlog.h>
#include <unistd.h>
#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include "hal/lcm/channels.h"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/lcm_clock.h"
#include "hal/lcm/lcm_handle_thread.h"
#include "hal/lcm/lcm_laser_scanner.h"
#include "hal/lcm/lcm_link.h"
#include "hal/lcm/lcm_mobile_base.h"
#include "tests/lcmtypes/sample_messages.h"

// Counts C++ heap allocations (operator new) while enabled, for the steady-state tests below.
// LCM's own C internals (malloc in memq://) are not counted: they are the transport's, not ours.
namespace {
std::atomic<bool> g_count_allocations{false};
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  if (g_count_allocations.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
// GCC 12 misreads the inlined malloc/free pair of a replaced operator new/delete as mismatched.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace deltamap::hal {
namespace {

// Generous: next() returns as soon as the message is there; this only bounds a broken test.
constexpr std::int64_t kWaitUs = 5000000;
constexpr int kRobot = 3;

// A fake world server on the same in-process LCM (memq://: no network at all).
class FakeWorldServer {
 public:
  explicit FakeWorldServer(::lcm::LCM* lcm)
      : scan_(lcm, simRobotChannel(kDefaultSimPrefix, kRobot, kSimScan), 4096),
        odom_(lcm, simRobotChannel(kDefaultSimPrefix, kRobot, kSimOdom), 256),
        clock_(lcm, simClockChannel(kDefaultSimPrefix), 256),
        lcm_(lcm) {}

  void publishScan(std::int64_t seq, std::int32_t sender = kRobot, float first_range_m = 1.0f) {
    deltamap::laser_scan_t m = deltamap::testing::sampleLaserScan(sender, seq);
    m.ranges_m[0] = first_range_m;
    ASSERT_TRUE(scan_.publish(m).isOk());
  }
  void publishOdometry(std::int64_t seq, double x_m) {
    deltamap::odometry_t m = deltamap::testing::sampleOdometry(kRobot, seq);
    m.x_m = x_m;
    ASSERT_TRUE(odom_.publish(m).isOk());
  }
  void publishClock(std::int64_t seq, std::int64_t sim_time_us) {
    ASSERT_TRUE(clock_.publish(deltamap::testing::sampleSimClock(sim_time_us, seq)).isOk());
  }
  void publishBytes(const std::string& channel, const std::vector<std::uint8_t>& bytes) {
    ASSERT_EQ(lcm_->publish(channel, bytes.data(), static_cast<unsigned>(bytes.size())), 0);
  }

 private:
  RawPublisher scan_;
  RawPublisher odom_;
  RawPublisher clock_;
  ::lcm::LCM* lcm_;
};

template <typename T>
std::vector<std::uint8_t> encode(const T& msg) {
  std::vector<std::uint8_t> bytes(msg.getEncodedSize());
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  return bytes;
}

LcmHalOptions robotOptions() {
  LcmHalOptions options;
  options.robot_id = kRobot;
  return options;
}

TEST(LcmHalOptionsTest, RefusesBadOptions) {
  ::lcm::LCM lcm("memq://");
  LcmHalOptions options = robotOptions();
  options.robot_id = 256;
  EXPECT_FALSE(LcmLaserScanner::create(&lcm, options).isOk());
  options = robotOptions();
  options.channel_prefix = "";
  EXPECT_FALSE(LcmMobileBase::create(&lcm, options).isOk());
  options = robotOptions();
  options.command_timeout_ms = 0;
  EXPECT_FALSE(LcmMobileBase::create(&lcm, options).isOk());
  EXPECT_FALSE(LcmClock::create(nullptr, robotOptions()).isOk());
  EXPECT_EQ(simRobotChannel("SIM", 3, kSimScan), "SIM_R3_SCAN");
  EXPECT_EQ(simClockChannel("SIM"), "SIM_CLOCK");
  EXPECT_EQ(robotChannel(12, kRobotPose), "DELTAMAP_R12_POSE");
}

TEST(LcmLaserScannerTest, DeliversTheWorldServersScan) {
  ::lcm::LCM lcm("memq://");
  ASSERT_TRUE(lcm.good());
  auto scanner = LcmLaserScanner::create(&lcm, robotOptions());
  ASSERT_TRUE(scanner.isOk()) << scanner.status().toString();
  FakeWorldServer server(&lcm);
  LcmHandleThread handler(&lcm);
  server.publishScan(0, kRobot, 2.5f);
  core::Scan scan;
  ASSERT_TRUE((*scanner)->next(&scan, kWaitUs).isOk());
  const deltamap::laser_scan_t expected = deltamap::testing::sampleLaserScan(kRobot, 0);
  EXPECT_EQ(scan.beam_count, 401);
  EXPECT_EQ(scan.stamp_us, expected.header.stamp_us);
  EXPECT_FLOAT_EQ(scan.ranges_m[0], 2.5f);
  EXPECT_FLOAT_EQ(scan.ranges_m[400], expected.ranges_m[400]);
  EXPECT_EQ(scan.flags[7], core::kBeamOverflow);
  EXPECT_DOUBLE_EQ(scan.angle_increment_rad, expected.angle_increment_rad);
  EXPECT_EQ((*scanner)->stats().scans, 1u);
}

TEST(LcmLaserScannerTest, TimesOutWhenNothingArrives) {
  ::lcm::LCM lcm("memq://");
  auto scanner = LcmLaserScanner::create(&lcm, robotOptions());
  ASSERT_TRUE(scanner.isOk());
  LcmHandleThread handler(&lcm);
  core::Scan scan;
  const core::Status s = (*scanner)->next(&scan, 2000);
  EXPECT_EQ(s.code(), core::StatusCode::kTimeout);
  EXPECT_EQ((*scanner)->stats().timeouts, 1u);
  EXPECT_EQ((*scanner)->next(&scan, 0).code(), core::StatusCode::kTimeout);
  EXPECT_EQ((*scanner)->next(&scan, -5).code(), core::StatusCode::kTimeout);
  EXPECT_EQ((*scanner)->stats().timeouts, 3u);
}

TEST(LcmLaserScannerTest, HugeTimeoutStillReturnsTheScan) {
  ::lcm::LCM lcm("memq://");
  auto scanner = LcmLaserScanner::create(&lcm, robotOptions());
  ASSERT_TRUE(scanner.isOk());
  FakeWorldServer server(&lcm);
  LcmHandleThread handler(&lcm);
  server.publishScan(0);
  core::Scan scan;
  EXPECT_TRUE((*scanner)->next(&scan, std::numeric_limits<std::int64_t>::max()).isOk());
}

TEST(LcmLaserScannerTest, CountsAndDropsCorruptForeignAndStaleMessages) {
  ::lcm::LCM lcm("memq://");
  auto scanner = LcmLaserScanner::create(&lcm, robotOptions());
  ASSERT_TRUE(scanner.isOk());
  FakeWorldServer server(&lcm);
  const std::string channel = (*scanner)->channel();
  auto good = encode(deltamap::testing::sampleLaserScan(kRobot, 5));
  {
    LcmHandleThread handler(&lcm);
    server.publishBytes(channel, std::vector<std::uint8_t>(good.begin(), good.begin() + 100));
    server.publishBytes(channel, {1, 2, 3});
    auto negative_count = good;
    negative_count[54] = 0xff;  // beam_count = -1 (high byte)
    server.publishBytes(channel, negative_count);
    server.publishScan(1, kRobot + 1);  // another robot's laser
    deltamap::laser_scan_t nan_scan = deltamap::testing::sampleLaserScan(kRobot, 2);
    nan_scan.ranges_m[4] = std::nanf("");  // beam 4 is flagged ok
    server.publishBytes(channel, encode(nan_scan));
    server.publishScan(5, kRobot, 1.5f);
    core::Scan scan;
    ASSERT_TRUE((*scanner)->next(&scan, kWaitUs).isOk());
    EXPECT_FLOAT_EQ(scan.ranges_m[0], 1.5f);
    server.publishScan(5, kRobot, 9.0f);  // duplicate seq: stale
    server.publishScan(4, kRobot, 9.0f);  // reordered: stale
    server.publishScan(8, kRobot, 3.5f);  // seq 6 and 7 lost
    ASSERT_TRUE((*scanner)->next(&scan, kWaitUs).isOk());
    EXPECT_FLOAT_EQ(scan.ranges_m[0], 3.5f);
  }
  const LcmLinkStats link = (*scanner)->linkStats();
  EXPECT_EQ(link.received, 9u);
  EXPECT_EQ(link.data_loss, 3u);
  EXPECT_EQ(link.invalid, 1u);
  EXPECT_EQ(link.wrong_sender, 1u);
  EXPECT_EQ(link.stale, 2u);
  EXPECT_EQ(link.lost, 2u);
  EXPECT_EQ(link.accepted, 2u);
  const LaserStats stats = (*scanner)->stats();
  EXPECT_EQ(stats.crc_errors, 3u);
  EXPECT_EQ(stats.framing_errors, 4u);
  EXPECT_EQ(stats.scans, 2u);
}

TEST(LcmLaserScannerTest, KeepsOnlyTheNewestUnreadScan) {
  ::lcm::LCM lcm("memq://");
  auto scanner = LcmLaserScanner::create(&lcm, robotOptions());
  ASSERT_TRUE(scanner.isOk());
  FakeWorldServer server(&lcm);
  server.publishScan(0, kRobot, 1.0f);
  server.publishScan(1, kRobot, 2.0f);
  server.publishScan(2, kRobot, 3.0f);
  // Dispatch on this thread: the caller may own the handle loop itself.
  for (int i = 0; i < 3; ++i) ASSERT_GT(lcm.handleTimeout(1000), 0);
  core::Scan scan;
  ASSERT_TRUE((*scanner)->next(&scan, 0).isOk());
  EXPECT_FLOAT_EQ(scan.ranges_m[0], 3.0f);
  EXPECT_EQ((*scanner)->linkStats().overwritten, 2u);
  EXPECT_EQ((*scanner)->next(&scan, 0).code(), core::StatusCode::kTimeout);
}

TEST(LcmMobileBaseTest, DeliversOdometryAndBaseState) {
  ::lcm::LCM lcm("memq://");
  auto base = LcmMobileBase::create(&lcm, robotOptions());
  ASSERT_TRUE(base.isOk()) << base.status().toString();
  FakeWorldServer server(&lcm);
  EXPECT_FALSE((*base)->status().connected);
  LcmHandleThread handler(&lcm);
  server.publishOdometry(0, 4.5);
  core::Odometry odometry;
  ASSERT_TRUE((*base)->next(&odometry, kWaitUs).isOk());
  const deltamap::odometry_t expected = deltamap::testing::sampleOdometry(kRobot, 0);
  EXPECT_DOUBLE_EQ(odometry.pose.x_m, 4.5);
  EXPECT_DOUBLE_EQ(odometry.pose.theta_rad, expected.theta_rad);
  EXPECT_DOUBLE_EQ(odometry.v_mps, expected.v_mps);
  EXPECT_EQ(odometry.stamp_us, expected.header.stamp_us);
  const BaseStatus status = (*base)->status();
  EXPECT_TRUE(status.connected);
  EXPECT_TRUE(status.motors_enabled);
  EXPECT_TRUE(status.right_stall);
  EXPECT_EQ(status.bumpers, 0x0102);
  EXPECT_NEAR(status.battery_v, 12.5, 1e-6);
  EXPECT_EQ((*base)->next(&odometry, 1000).code(), core::StatusCode::kTimeout);
  EXPECT_FALSE((*base)->status().connected);
  EXPECT_EQ((*base)->stats().packets, 1u);
  EXPECT_EQ((*base)->stats().timeouts, 1u);
}

// Subscribes as the world server would and keeps every checked-decoded command.
class CommandSink {
 public:
  CommandSink(::lcm::LCM* lcm, const std::string& channel)
      : subscription_(lcm, channel, &CommandSink::onMessage, this) {}
  std::vector<deltamap::velocity_command_t> commands() {
    std::lock_guard<std::mutex> lock(mutex_);
    return commands_;
  }
  std::uint64_t failures() {
    std::lock_guard<std::mutex> lock(mutex_);
    return counters_.failures();
  }

 private:
  static void onMessage(void* self, const std::uint8_t* data, std::size_t size) {
    auto* sink = static_cast<CommandSink*>(self);
    deltamap::velocity_command_t command{};
    const core::Status s = checkedDecode(data, size, &command);
    std::lock_guard<std::mutex> lock(sink->mutex_);
    sink->counters_.count(s);
    if (s.isOk()) sink->commands_.push_back(command);
  }
  std::mutex mutex_;
  std::vector<deltamap::velocity_command_t> commands_;
  DecodeCounters counters_;
  RawSubscription subscription_;
};

TEST(LcmMobileBaseTest, PublishesCheckedVelocityCommands) {
  ::lcm::LCM lcm("memq://");
  LcmHalOptions options = robotOptions();
  options.command_timeout_ms = 300;
  auto base = LcmMobileBase::create(&lcm, options);
  ASSERT_TRUE(base.isOk());
  EXPECT_EQ((*base)->commandChannel(), "SIM_R3_CMD_VEL");
  CommandSink sink(&lcm, (*base)->commandChannel());
  EXPECT_TRUE((*base)->command(0.5, -0.25).isOk());
  EXPECT_EQ((*base)->command(std::nan(""), 0.0).code(), core::StatusCode::kInvalidArgument);
  EXPECT_FALSE((*base)->command(50.0, 0.0).isOk());
  EXPECT_TRUE((*base)->stop().isOk());
  EXPECT_EQ((*base)->commandsPublished(), 2u);
  for (int i = 0; i < 2; ++i) ASSERT_GT(lcm.handleTimeout(1000), 0);
  const auto commands = sink.commands();
  ASSERT_EQ(commands.size(), 2u);
  EXPECT_EQ(sink.failures(), 0u);
  EXPECT_DOUBLE_EQ(commands[0].v_mps, 0.5);
  EXPECT_DOUBLE_EQ(commands[0].w_radps, -0.25);
  EXPECT_EQ(commands[0].target_id, kRobot);
  EXPECT_EQ(commands[0].header.sender_id, kRobot);
  EXPECT_EQ(commands[0].timeout_ms, 300);
  EXPECT_TRUE(commands[0].enable_motors);
  EXPECT_EQ(commands[0].header.seq, 0);
  EXPECT_EQ(commands[1].header.seq, 1);
  EXPECT_DOUBLE_EQ(commands[1].v_mps, 0.0);
  EXPECT_DOUBLE_EQ(commands[1].w_radps, 0.0);
}

TEST(LcmMobileBaseTest, StampsCommandsWithTheGivenClock) {
  ::lcm::LCM lcm("memq://");
  auto clock = LcmClock::create(&lcm, robotOptions());
  ASSERT_TRUE(clock.isOk());
  auto base = LcmMobileBase::create(&lcm, robotOptions(), clock->get());
  ASSERT_TRUE(base.isOk());
  FakeWorldServer server(&lcm);
  CommandSink sink(&lcm, (*base)->commandChannel());
  server.publishClock(0, 7000000);
  ASSERT_GT(lcm.handleTimeout(1000), 0);
  ASSERT_TRUE((*base)->command(0.1, 0.0).isOk());
  ASSERT_GT(lcm.handleTimeout(1000), 0);
  const auto commands = sink.commands();
  ASSERT_EQ(commands.size(), 1u);
  EXPECT_EQ(commands[0].header.stamp_us, 7000000);
}

TEST(LcmClockTest, FollowsTheWorldServersClockAndNeverGoesBack) {
  ::lcm::LCM lcm("memq://");
  auto clock = LcmClock::create(&lcm, robotOptions());
  ASSERT_TRUE(clock.isOk());
  EXPECT_EQ((*clock)->now(), 0);
  EXPECT_FALSE((*clock)->hasTime());
  FakeWorldServer server(&lcm);
  LcmHandleThread handler(&lcm);
  server.publishClock(0, 1000000);
  ASSERT_TRUE((*clock)->waitForTime(kWaitUs));
  EXPECT_EQ((*clock)->now(), 1000000);
  server.publishClock(1, 900000);  // backwards: refused
  server.publishClock(2, 1500000);
  (*clock)->sleepUntil(1500000);
  EXPECT_EQ((*clock)->now(), 1500000);
  EXPECT_EQ((*clock)->stalls(), 0u);
  const LcmLinkStats link = (*clock)->linkStats();
  EXPECT_EQ(link.stale, 1u);
  EXPECT_EQ(link.accepted, 2u);
}

TEST(LcmClockTest, SleepUntilWaitsForSimulatedTime) {
  ::lcm::LCM lcm("memq://");
  auto clock = LcmClock::create(&lcm, robotOptions());
  ASSERT_TRUE(clock.isOk());
  FakeWorldServer server(&lcm);
  LcmHandleThread handler(&lcm);
  std::atomic<bool> woke{false};
  std::thread sleeper([&] {
    (*clock)->sleepUntil(300000);
    woke = true;
  });
  // Publish in steps; the sleeper may only wake once time reached 300 ms.
  for (int step = 0; step <= 3; ++step) {
    EXPECT_FALSE(woke.load()) << "woke before simulated time reached the target";
    server.publishClock(step, step * 100000);
    if (step < 3) {
      // Wait until this step was dispatched before checking the sleeper again.
      while ((*clock)->now() < step * 100000) std::this_thread::yield();
    }
  }
  sleeper.join();
  EXPECT_TRUE(woke.load());
  EXPECT_GE((*clock)->now(), 300000);
  EXPECT_EQ((*clock)->stalls(), 0u);
}

TEST(LcmClockTest, SleepUntilGivesUpWhenTheWorldServerIsSilent) {
  ::lcm::LCM lcm("memq://");
  LcmHalOptions options = robotOptions();
  options.clock_stall_us = 20000;
  auto clock = LcmClock::create(&lcm, options);
  ASSERT_TRUE(clock.isOk());
  LcmHandleThread handler(&lcm);
  (*clock)->sleepUntil(1000000);
  EXPECT_EQ((*clock)->stalls(), 1u);
  EXPECT_LT((*clock)->now(), 1000000);
}

TEST(LcmClockTest, RefusesClockMessagesFromRobots) {
  ::lcm::LCM lcm("memq://");
  auto clock = LcmClock::create(&lcm, robotOptions());
  ASSERT_TRUE(clock.isOk());
  RawPublisher publisher(&lcm, (*clock)->channel(), 256);
  deltamap::sim_clock_t forged = deltamap::testing::sampleSimClock(9000000, 0);
  forged.header.sender_id = 2;
  ASSERT_TRUE(publisher.publish(forged).isOk());
  ASSERT_GT(lcm.handleTimeout(1000), 0);
  EXPECT_FALSE((*clock)->hasTime());
  EXPECT_EQ((*clock)->linkStats().invalid, 1u);
}

// Writes one event of an lcm-logger log (same eventlog format).
void writeEvent(lcm_eventlog_t* log, std::int64_t number, std::int64_t stamp_us,
                const std::string& channel, const std::vector<std::uint8_t>& bytes) {
  lcm_eventlog_event_t event{};
  event.eventnum = number;
  event.timestamp = stamp_us;
  event.channellen = static_cast<std::int32_t>(channel.size());
  event.datalen = static_cast<std::int32_t>(bytes.size());
  event.channel = const_cast<char*>(channel.c_str());
  event.data = const_cast<std::uint8_t*>(bytes.data());
  ASSERT_EQ(lcm_eventlog_write_event(log, &event), 0);
}

TEST(LcmReplayTest, TheHalReadsARecordedLogThroughLcmsFileProvider) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("deltamap_hal_replay_" + std::to_string(::getpid()) + ".lcmlog"))
                               .string();
  constexpr int kScans = 5;
  {
    lcm_eventlog_t* log = lcm_eventlog_create(path.c_str(), "w");
    ASSERT_NE(log, nullptr);
    std::int64_t event = 0;
    for (int i = 0; i < kScans; ++i) {
      const std::int64_t t_us = 1000000 + 100000 * i;
      writeEvent(log, event++, t_us, simClockChannel(kDefaultSimPrefix),
                 encode(deltamap::testing::sampleSimClock(t_us, i)));
      deltamap::laser_scan_t scan = deltamap::testing::sampleLaserScan(kRobot, i);
      scan.ranges_m[0] = 1.0f + static_cast<float>(i);
      writeEvent(log, event++, t_us, simRobotChannel(kDefaultSimPrefix, kRobot, kSimScan),
                 encode(scan));
    }
    lcm_eventlog_destroy(log);
  }
  {
    ::lcm::LCM replay("file://" + path + "?speed=0");
    ASSERT_TRUE(replay.good());
    auto clock = LcmClock::create(&replay, robotOptions());
    auto scanner = LcmLaserScanner::create(&replay, robotOptions());
    ASSERT_TRUE(clock.isOk() && scanner.isOk());
    LcmHandleThread handler(&replay);
    // Bounded wait for the whole log (not a timing assertion).
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while ((*scanner)->linkStats().received < kScans &&
           std::chrono::steady_clock::now() < give_up) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    const LcmLinkStats link = (*scanner)->linkStats();
    EXPECT_EQ(link.received, static_cast<std::uint64_t>(kScans));
    EXPECT_EQ(link.accepted, static_cast<std::uint64_t>(kScans));
    EXPECT_EQ(link.lost, 0u);
    core::Scan scan;
    ASSERT_TRUE((*scanner)->next(&scan, kWaitUs).isOk());
    EXPECT_FLOAT_EQ(scan.ranges_m[0], static_cast<float>(kScans));  // the newest one
    EXPECT_TRUE((*clock)->waitForTime(kWaitUs));
    while ((*clock)->linkStats().received < kScans && std::chrono::steady_clock::now() < give_up) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    EXPECT_EQ((*clock)->now(), 1000000 + 100000 * (kScans - 1));
  }
  std::remove(path.c_str());
}

// Runs f with allocation counting on and returns the number of operator new calls.
template <typename F>
long allocationsDuring(F&& f) {
  g_allocations = 0;
  g_count_allocations = true;
  f();
  g_count_allocations = false;
  return g_allocations.load();
}

TEST(LcmHalAllocationTest, CounterSeesAnAllocation) {
  std::size_t size = 0;
  EXPECT_GE(allocationsDuring([&size] {
              std::vector<int> v(1000, 1);
              size = v.size();
            }),
            1);
  EXPECT_EQ(size, 1000u);
}

TEST(LcmHalAllocationTest, SteadyStateScanOdometryCommandAndClockAllocateNothing) {
  ::lcm::LCM lcm("memq://");
  auto clock = LcmClock::create(&lcm, robotOptions());
  auto scanner = LcmLaserScanner::create(&lcm, robotOptions());
  auto base = LcmMobileBase::create(&lcm, robotOptions(), clock->get());
  ASSERT_TRUE(clock.isOk() && scanner.isOk() && base.isOk());
  RawPublisher scan_out(&lcm, (*scanner)->channel(), 4096);
  RawPublisher odom_out(&lcm, (*base)->odometryChannel(), 256);
  RawPublisher clock_out(&lcm, (*clock)->channel(), 256);
  deltamap::laser_scan_t scan_msg = deltamap::testing::sampleLaserScan(kRobot, 0);
  deltamap::odometry_t odom_msg = deltamap::testing::sampleOdometry(kRobot, 0);
  deltamap::sim_clock_t clock_msg = deltamap::testing::sampleSimClock(0, 0);
  core::Scan scan;
  core::Odometry odometry;
  bool all_ok = true;
  auto cycle = [&](std::int64_t seq) {
    scan_msg.header.seq = odom_msg.header.seq = clock_msg.header.seq = seq;
    clock_msg.sim_time_us = clock_msg.header.stamp_us = 1000 * seq;
    all_ok &= clock_out.publish(clock_msg).isOk();
    all_ok &= scan_out.publish(scan_msg).isOk();
    all_ok &= odom_out.publish(odom_msg).isOk();
    for (int i = 0; i < 3; ++i) all_ok &= lcm.handleTimeout(1000) > 0;
    all_ok &= (*scanner)->next(&scan, 0).isOk();
    all_ok &= (*base)->next(&odometry, 0).isOk();
    all_ok &= (*base)->command(0.2, 0.1).isOk();
  };
  cycle(0);  // warm-up: first-use statics
  const long allocations = allocationsDuring([&] {
    for (int seq = 1; seq <= 20; ++seq) cycle(seq);
  });
  EXPECT_TRUE(all_ok);
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ((*scanner)->stats().scans, 21u);
  EXPECT_EQ((*clock)->now(), 20000);
}

TEST(LcmHalAllocationTest, CheckedDecodeIntoReservedTilesAllocatesNothing) {
  std::vector<std::uint8_t> bytes = encode(deltamap::testing::sampleMapTiles());
  deltamap::map_tiles_t tiles{};
  reserveMessage(&tiles);
  ASSERT_TRUE(checkedDecode(bytes.data(), bytes.size(), &tiles).isOk());  // warm-up
  bool ok = true;
  const long allocations = allocationsDuring([&] {
    for (int i = 0; i < 10; ++i) ok &= checkedDecode(bytes.data(), bytes.size(), &tiles).isOk();
  });
  EXPECT_TRUE(ok);
  EXPECT_EQ(allocations, 0);
}

}  // namespace
}  // namespace deltamap::hal
