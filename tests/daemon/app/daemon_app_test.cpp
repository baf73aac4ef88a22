#include "daemon/app/daemon_app.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "hal/files/ros_map.h"
#include "hal/lcm/checked_decode.h"
#include "hal/serial/pty.h"
#include "simulator/devices/lms200_emulator.h"
#include "simulator/devices/p2os_emulator.h"
#include "tests/daemon/support/fake_world.h"
#include "tests/daemon/support/fake_world_server.h"
#include "tests/daemon/support/temp_folder.h"

namespace deltamap::daemon {
namespace {

using testing::FakeHall;
using testing::FakeWorld;
using testing::FakeWorldOptions;
using testing::FakeWorldServer;
using testing::TempFolder;

constexpr std::int8_t kModeMonitoring = deltamap::robot_status_t::MODE_MONITORING;
constexpr std::int8_t kModeFault = deltamap::robot_status_t::MODE_FAULT;

template <typename P>
bool eventually(P pred, int tenths_of_second = 300) {
  for (int i = 0; i < tenths_of_second * 10 && !pred(); ++i) usleep(10000);
  return pred();
}

// The latest status of one robot, decoded on the daemon's LCM thread.
class StatusWatch {
 public:
  StatusWatch(::lcm::LCM* lcm, int robot_id) : lcm_(lcm->getUnderlyingLCM()) {
    subscription_ = lcm_subscribe(lcm_, hal::robotChannel(robot_id, hal::kRobotStatus).c_str(),
                                  &StatusWatch::onMessage, this);
  }
  // Unsubscribing waits for a callback in progress on the daemon's LCM thread, so none runs
  // on a destroyed watch.
  ~StatusWatch() { detach(); }
  // Before the daemon (and its LCM) goes, when the watch outlives it.
  void detach() {
    if (subscription_ != nullptr) lcm_unsubscribe(lcm_, subscription_);
    subscription_ = nullptr;
  }
  StatusWatch(const StatusWatch&) = delete;
  StatusWatch& operator=(const StatusWatch&) = delete;
  static void onMessage(const lcm_recv_buf_t* rbuf, const char*, void* user) {
    auto* self = static_cast<StatusWatch*>(user);
    deltamap::robot_status_t m;
    if (!hal::checkedDecode(rbuf->data, rbuf->data_size, &m).isOk()) return;
    std::lock_guard<std::mutex> lock(self->mutex_);
    self->last_ = m;
    ++self->count_;
  }
  int count() {
    std::lock_guard<std::mutex> lock(mutex_);
    return count_;
  }
  std::int8_t mode() {
    std::lock_guard<std::mutex> lock(mutex_);
    return count_ == 0 ? -1 : last_.mode;
  }
  std::int64_t counter(const std::string& name) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (int i = 0; i < last_.counter_count; ++i) {
      if (last_.counter_name[i] == name) return last_.counter_value[i];
    }
    return -1;
  }

 private:
  lcm_t* lcm_;
  lcm_subscription_t* subscription_ = nullptr;
  std::mutex mutex_;
  deltamap::robot_status_t last_{};
  int count_ = 0;
};

std::string writeMap(const core::OccupancyGrid& grid, const std::string& path) {
  core::ProbabilityGrid p;
  grid.toProbability(&p);
  EXPECT_TRUE(hal::saveRosMap(path, p).isOk());
  return path;
}

// A daemon served by the fake hall's world server over memq://.
DaemonConfig hallConfig(const TempFolder& dir, const FakeHall& hall) {
  DaemonConfig c;
  c.robot_id = 1;
  c.map_file = writeMap(hall.grid(), dir.file("hall.yaml"));
  c.initial_pose = {10.0, 10.0, 0.0};
  c.lcm_url = "memq://";
  c.hal.laser = hal::BackendKind::kLcm;
  c.hal.base = hal::BackendKind::kLcm;
  c.hal.lcm.robot_id = 1;
  c.exchange.robot_id = 1;
  c.mapping.time_map.forgetting_time_s = 300.0;
  c.persistence.snapshot_dir = dir.file("snapshots");
  c.persistence.snapshot_period_s = 5.0;
  c.persistence.output_dir = dir.file("out");
  c.loop.status_period_s = 0.5;
  // The fake world server runs at 5-10x real time: deadlines in robot time get tight on a
  // loaded machine (or under a sanitizer); this test is about persistence, not lateness.
  c.loop.max_scan_age_ms = 5000;
  c.loop.watchdog_deadline_ms = 5000;
  return c;
}

TEST(DaemonTest, ShutdownWritesSnapshotAndExportsAndARestartResumesFromIt) {
  TempFolder dir("daemon_resume");
  FakeHall hall;
  FakeWorld world(&hall, FakeWorldOptions{});
  const DaemonConfig config = hallConfig(dir, hall);
  std::vector<std::int16_t> saved_map;
  std::vector<double> saved_times;
  {
    int code = -1;
    auto d = Daemon::start(config, &code);
    ASSERT_TRUE(d.isOk()) << d.status().toString();
    EXPECT_FALSE((*d)->startReport().resumed);
    StatusWatch status((*d)->lcm(), 1);
    FakeWorldServer server((*d)->lcm(), &world, 1, 2000);
    std::atomic<bool> stop{false};
    int exit_code = -1;
    std::thread loop([&] { exit_code = (*d)->run(&stop); });
    ASSERT_TRUE(eventually([&] { return server.steps() >= 300; }));  // 30 s of robot time
    ASSERT_TRUE(eventually([&] { return status.mode() == kModeMonitoring; }));
    EXPECT_GT(status.counter("motion.commands"), 100);
    EXPECT_GT(server.commandsReceived(), 100u);
    EXPECT_GE(status.counter("snapshots.written"), 3);
    stop.store(true);
    loop.join();
    server.stop();
    EXPECT_EQ(exit_code, 0);
    EXPECT_GT(world.travelled(), 3.0);
    saved_map = (*d)->mapper().map().data();
    for (std::int64_t i = 0; i < (*d)->mapper().timeMap().geometry().cellCount(); ++i) {
      saved_times.push_back((*d)->mapper().timeMap().value(i));
    }
  }
  for (const char* f : {"r1_map.yaml", "r1_map.pgm", "r1_map.png", "r1_timemap.yaml",
                        "r1_timemap.pgm", "r1_timemap.png"}) {
    EXPECT_TRUE(std::filesystem::exists(dir.file("out/") + f)) << f;
  }
  // Some cells are fresher than others after 30 s of driving: the test can tell.
  const auto [lo, hi] = std::minmax_element(saved_times.begin(), saved_times.end());
  ASSERT_LT(*lo, 0.95);
  ASSERT_GT(*hi, 0.99);

  int code = -1;
  auto d = Daemon::start(config, &code);
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  const StartReport& report = (*d)->startReport();
  EXPECT_TRUE(report.resumed);
  EXPECT_TRUE(report.time_map_restored);
  EXPECT_EQ(report.snapshots_skipped, 0);
  EXPECT_EQ((*d)->mapper().map().data(), saved_map);
  double worst = 0.0;
  for (std::size_t i = 0; i < saved_times.size(); ++i) {
    worst = std::max(worst, std::abs((*d)->mapper().timeMap().value(static_cast<std::int64_t>(i)) -
                                     saved_times[i]));
  }
  EXPECT_LT(worst, 1e-6);
  // It carries on: the pose comes from the snapshot through odometry, tracking holds.
  StatusWatch status((*d)->lcm(), 1);
  FakeWorldServer server((*d)->lcm(), &world, 1, 2000);
  std::atomic<bool> stop{false};
  std::thread loop([&] { (*d)->run(&stop); });
  ASSERT_TRUE(eventually([&] { return server.steps() >= 100; }));
  ASSERT_TRUE(eventually([&] { return status.count() >= 3; }));
  EXPECT_EQ(status.mode(), kModeMonitoring);
  stop.store(true);
  loop.join();
  server.stop();
}

TEST(DaemonTest, ACorruptNewestSnapshotIsSkippedWithALogLine) {
  TempFolder dir("daemon_corrupt");
  FakeHall hall;
  FakeWorld world(&hall, FakeWorldOptions{});
  const DaemonConfig config = hallConfig(dir, hall);
  {
    int code = -1;
    auto d = Daemon::start(config, &code);
    ASSERT_TRUE(d.isOk());
    FakeWorldServer server((*d)->lcm(), &world, 1, 2000);
    std::atomic<bool> stop{false};
    std::thread loop([&] { (*d)->run(&stop); });
    ASSERT_TRUE(eventually([&] { return server.steps() >= 120; }));
    stop.store(true);
    loop.join();
    server.stop();
  }
  auto store = SnapshotStore::open(config.persistence.snapshot_dir, 3);
  ASSERT_TRUE(store.isOk());
  auto files = (*store)->list();
  ASSERT_GE(files.size(), 2u);
  {
    std::FILE* f = std::fopen(files[0].path.c_str(), "r+b");  // tear the newest in half
    ASSERT_NE(f, nullptr);
    ASSERT_EQ(::ftruncate(fileno(f), 1000), 0);
    std::fclose(f);
  }
  int code = -1;
  auto d = Daemon::start(config, &code);
  ASSERT_TRUE(d.isOk());
  EXPECT_TRUE((*d)->startReport().resumed);
  EXPECT_EQ((*d)->startReport().snapshots_skipped, 1);
  EXPECT_EQ((*d)->startReport().snapshot_sequence, files[1].sequence);
}

TEST(DaemonTest, ASnapshotOfAnotherMapIsNotUsed) {
  TempFolder dir("daemon_other_map");
  FakeHall hall;
  DaemonConfig config = hallConfig(dir, hall);
  {
    int code = -1;
    auto d = Daemon::start(config, &code);
    ASSERT_TRUE(d.isOk());
  }  // shutdown without running still writes a snapshot
  core::OccupancyGrid smaller(*core::GridGeometry::create({0, 0, 0}, 0.05, 300, 300),
                              core::OccupancyGridOptions{});
  config.map_file = writeMap(smaller, dir.file("smaller.yaml"));
  int code = -1;
  auto d = Daemon::start(config, &code);
  ASSERT_TRUE(d.isOk());
  EXPECT_FALSE((*d)->startReport().resumed);
}

TEST(DaemonTest, ConfigurationErrorsAreExitCodeTwoAndDeviceErrorsOne) {
  TempFolder dir("daemon_errors");
  FakeHall hall;
  DaemonConfig config = hallConfig(dir, hall);
  config.initial_pose = {50.0, 10.0, 0.0};  // outside the 20 m hall
  int code = -1;
  auto d = Daemon::start(config, &code);
  EXPECT_FALSE(d.isOk());
  EXPECT_EQ(code, kExitConfig);
  config = hallConfig(dir, hall);
  config.hal.laser = hal::BackendKind::kSerial;
  config.hal.laser_port = dir.file("no-such-tty");
  d = Daemon::start(config, &code);
  ASSERT_FALSE(d.isOk());
  EXPECT_EQ(code, kExitRuntime);
  EXPECT_NE(d.status().message().find("no-such-tty"), std::string::npos) << d.status().message();
}

// The LMS200 emulator's room (tools' scene: 6 m ahead, 2 m behind, 3 m left, 4 m right of the
// laser, a 0.3 m pillar at (2, 0.5)) as a map, laser at the origin.
core::OccupancyGrid roomMap() {
  core::OccupancyGrid g(*core::GridGeometry::create({-3.0, -5.0, 0.0}, 0.05, 200, 180),
                        core::OccupancyGridOptions{});
  const auto& o = g.options();
  for (int cy = 0; cy < 180; ++cy) {
    for (int cx = 0; cx < 200; ++cx) {
      double x, y;
      g.geometry().cellCenter({cx, cy}, &x, &y);
      const bool inside = x > -2.0 && x < 6.0 && y > -4.0 && y < 3.0;
      const bool pillar = std::hypot(x - 2.0, y - 0.5) < 0.3;
      const bool wall = !inside && x > -2.3 && x < 6.3 && y > -4.3 && y < 3.3;
      const std::int64_t i = g.geometry().linear({cx, cy});
      if (wall || pillar) {
        g.setLogOdds(i, o.clamp_max);
      } else if (inside) {
        g.setLogOdds(i, o.clamp_min);
      }
    }
  }
  return g;
}

// Hardware in the loop: the daemon's serial backend on the byte-exact LMS200 and P2OS
// emulators. Pulling the laser's cable (the emulator and its pty gone) stops the base and
// turns the status to MODE_FAULT; plugging a laser back in resumes driving.
TEST(DaemonHilTest, PulledLaserCableStopsTheBaseReportsFaultAndResumes) {
  TempFolder dir("daemon_hil");
  const std::string laser_link = dir.file("laser");
  const std::string base_link = dir.file("base");
  hal::SteadyClock clock;
  sim::RoomRangeSource scene(6.0, 2.0, 3.0, 4.0);
  auto laser = sim::Lms200Emulator::create(&clock, &scene, {});
  ASSERT_TRUE(laser.isOk());
  ASSERT_TRUE((*laser)->linkSlave(laser_link).isOk());
  (*laser)->start();
  auto pty = hal::PtyDevice::create();
  ASSERT_TRUE(pty.isOk());
  ASSERT_TRUE((*pty)->linkSlave(base_link).isOk());
  sim::IdealDiffDriveModel model;
  sim::P2osEmulator base(pty->get(), &clock, &model, sim::P2osEmulatorOptions{});
  ASSERT_TRUE(base.start().isOk());

  DaemonConfig c;
  c.robot_id = 2;
  c.map_file = writeMap(roomMap(), dir.file("room.yaml"));
  c.lcm_url = "memq://";
  c.hal.laser_port = laser_link;
  c.hal.base_port = base_link;
  c.hal.lms200.baud = 500000;
  c.hal.lms200.reinit_backoff_max_us = 500000;
  c.exchange.robot_id = 2;
  c.loop.status_period_s = 0.2;
  c.motion.wander.cruise_v_mps = 0.02;  // creeps: the emulated room does not move with it
  c.motion.wander.scan_period_s = 1.0 / 75.0;
  int code = -1;
  auto d = Daemon::start(c, &code);
  ASSERT_TRUE(d.isOk()) << d.status().toString();
  StatusWatch status((*d)->lcm(), 2);
  std::atomic<bool> stop{false};
  std::thread loop([&] { (*d)->run(&stop); });
  auto wheels = [&] {
    double l = 0, r = 0;
    model.wheelSpeeds(&l, &r);
    return std::abs(l) + std::abs(r);
  };
  EXPECT_TRUE(eventually([&] { return status.mode() == kModeMonitoring && wheels() > 0.0; }))
      << "mode " << int(status.mode());
  laser = core::Status(core::StatusCode::kUnavailable, "cable pulled");  // pty closed
  EXPECT_TRUE(eventually([&] { return status.mode() == kModeFault; }));
  EXPECT_TRUE(eventually([&] { return wheels() == 0.0; })) << "the base still drives";
  EXPECT_GE(status.counter("laser.faults"), 1);
  usleep(500000);
  EXPECT_EQ(wheels(), 0.0);
  EXPECT_EQ(status.mode(), kModeFault);
  auto replacement = sim::Lms200Emulator::create(&clock, &scene, {});
  ASSERT_TRUE(replacement.isOk());
  ASSERT_TRUE((*replacement)->linkSlave(laser_link).isOk());
  (*replacement)->start();
  EXPECT_TRUE(eventually([&] { return status.mode() == kModeMonitoring && wheels() > 0.0; }))
      << "mode " << int(status.mode());
  EXPECT_GE(status.counter("laser.reinitialisations"), 1);
  stop.store(true);
  loop.join();
  EXPECT_TRUE(eventually([&] { return wheels() == 0.0; }, 30));  // stopped at shutdown
  status.detach();
  d = core::Status(core::StatusCode::kUnavailable, "done");
  base.stop();
}

}  // namespace
}  // namespace deltamap::daemon
