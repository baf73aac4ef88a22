#include "simulator/world_server/world_server.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <new>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "hal/backends/backends.h"
#include "hal/lcm/channels.h"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/lcm_clock.h"
#include "hal/lcm/lcm_handle_thread.h"
#include "simulator/batch_runner/scenario.h"
#include "simulator/world_server/team_world.h"
#include "simulator/world_server/truth_channels.h"
#include "tests/support/allocation_counter.h"

extern char** environ;

namespace deltamap::sim {
namespace {

// Generous bounds on waiting for a message (they only bound a broken test; nothing asserts
// on how long anything took).
constexpr std::int64_t kWaitUs = 5000000;
constexpr std::int64_t kSerialWaitUs = 20000000;

Scenario demoScenario(int robots) {
  auto s = loadScenarioFile(std::string(DELTAMAP_SOURCE_DIR) + "/config/demo.yaml");
  EXPECT_TRUE(s.isOk()) << s.status().toString();
  Scenario scenario = *s;
  scenario.robots.resize(robots);
  return scenario;
}

// Polls cond (real time, bounded) until it holds.
template <typename Cond>
bool eventually(Cond cond, std::int64_t timeout_us = kWaitUs) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::microseconds(timeout_us);
  while (std::chrono::steady_clock::now() < end) {
    if (cond()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return cond();
}

// The robot side of robot id over LCM, exactly as a daemon opens it (hal/backends).
std::unique_ptr<hal::HalBackends> openLcmRobot(::lcm::LCM* lcm, int id, int timeout_ms = 500) {
  hal::HalConfig config;
  config.laser = config.base = hal::BackendKind::kLcm;
  config.lcm.robot_id = id;
  config.lcm.command_timeout_ms = timeout_ms;
  auto b = hal::openBackends(config, lcm);
  EXPECT_TRUE(b.isOk()) << b.status().toString();
  return b.isOk() ? std::move(b).value() : nullptr;
}

// Takes scans until one stamped at least stamp_us arrives (the mailbox keeps the newest).
core::Status scanStampedFrom(hal::LaserScanner* laser, core::TimestampUs stamp_us,
                             core::Scan* scan) {
  for (int k = 0; k < 100; ++k) {
    core::Status s = laser->next(scan, kWaitUs);
    if (!s.isOk()) return s;
    if (scan->stamp_us >= stamp_us) return s;
  }
  return core::Status(core::StatusCode::kTimeout, "no scan that new");
}

core::Status odometryStampedFrom(hal::MobileBase* base, core::TimestampUs stamp_us,
                                 core::Odometry* odometry) {
  for (int k = 0; k < 100; ++k) {
    core::Status s = base->next(odometry, kWaitUs);
    if (!s.isOk()) return s;
    if (odometry->stamp_us >= stamp_us) return s;
  }
  return core::Status(core::StatusCode::kTimeout, "no odometry that new");
}

void stepUntil(WorldServer* server, core::TimestampUs sim_us) {
  while (server->simulationTimeUs() < sim_us) server->stepOnce();
}

TEST(TeamWorldTest, SameSeedSameTeamDifferentSeedOtherNoise) {
  const Scenario scenario = demoScenario(2);
  auto a = TeamWorld::create(scenario, 7);
  auto b = TeamWorld::create(scenario, 7);
  auto c = TeamWorld::create(scenario, 8);
  ASSERT_TRUE(a.isOk() && b.isOk() && c.isOk());
  core::Scan sa, sb, sc;
  bool noise_differs = false;
  MapChange change;
  for (int k = 0; k < 300; ++k) {
    for (TeamWorld* t : {a->get(), b->get(), c->get()}) {
      t->command(0, 0.4, 0.1);
      t->command(1, 0.3, -0.2);
      t->step(&change);
    }
    if ((*a)->laserDue(0)) {
      (*a)->simulateScan(0, &sa);
      (*b)->simulateScan(0, &sb);
      (*c)->simulateScan(0, &sc);
      for (int i = 0; i < sa.beam_count; ++i) {
        ASSERT_EQ(sa.ranges_m[i], sb.ranges_m[i]);
        noise_differs = noise_differs || sa.ranges_m[i] != sc.ranges_m[i];
      }
      EXPECT_EQ(sa.stamp_us, (*a)->nowUs());
    }
  }
  EXPECT_TRUE(noise_differs);
  for (int i = 0; i < 2; ++i) {
    const core::Pose2 pa = (*a)->robot(i).drive->state().pose;
    const core::Pose2 pb = (*b)->robot(i).drive->state().pose;
    EXPECT_EQ(pa.x_m, pb.x_m);
    EXPECT_EQ(pa.y_m, pb.y_m);
    EXPECT_EQ((*a)->odometrySample(i).pose.x_m, (*b)->odometrySample(i).pose.x_m);
  }
  EXPECT_GT((*a)->robot(0).drive->state().pose.x_m, scenario.robots[0].start.x_m + 0.5);
}

TEST(WorldServerTest, RefusesBadOptionsWithClearErrors) {
  const Scenario scenario = demoScenario(1);
  ::lcm::LCM lcm("memq://");
  WorldServerOptions options;
  options.serial = true;
  options.speed = 4.0;
  auto s = WorldServer::create(scenario, 1, options, &lcm);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.status().message().find("real time"), std::string::npos) << s.status().message();
  options = WorldServerOptions();
  options.speed = -1.0;
  EXPECT_FALSE(WorldServer::create(scenario, 1, options, &lcm).isOk());
  EXPECT_FALSE(WorldServer::create(scenario, 1, WorldServerOptions(), nullptr).isOk());
  Scenario blocked = scenario;
  blocked.robots[0].start = {10.0, 10.0, 0.0};  // inside a storage block
  auto b = WorldServer::create(blocked, 1, WorldServerOptions(), &lcm);
  ASSERT_FALSE(b.isOk());
  EXPECT_NE(b.status().message().find("obstacle"), std::string::npos) << b.status().message();
}

TEST(WorldServerTest, ScansOdometryAndClockCarrySimulatedTime) {
  Scenario scenario = demoScenario(2);
  scenario.robots[1].clock_offset_s = 5.0;  // r2's local clock runs 5 s ahead
  ::lcm::LCM lcm("memq://");
  auto server = WorldServer::create(scenario, 1, WorldServerOptions(), &lcm);
  ASSERT_TRUE(server.isOk()) << server.status().toString();
  auto r1 = openLcmRobot(&lcm, 1);
  auto r2 = openLcmRobot(&lcm, 2);
  ASSERT_TRUE(r1 && r2);
  hal::LcmHandleThread handler(&lcm);

  // r1's first scan is due at 0.1 s, r2's (phase-shifted by half a period) at 0.05 s.
  stepUntil(server->get(), 100000);
  core::Scan scan;
  ASSERT_TRUE(scanStampedFrom(r1->laser.get(), 0, &scan).isOk());
  EXPECT_EQ(scan.stamp_us, 100000);
  EXPECT_EQ(scan.beam_count, scenario.laser.beam_count);
  int returns = 0;
  for (int i = 0; i < scan.beam_count; ++i) returns += scan.hasReturn(i) ? 1 : 0;
  EXPECT_GT(returns, scan.beam_count / 2);
  ASSERT_TRUE(scanStampedFrom(r2->laser.get(), 0, &scan).isOk());
  EXPECT_EQ(scan.stamp_us, 5000000 + 50000);
  core::Odometry odometry;
  ASSERT_TRUE(odometryStampedFrom(r1->base.get(), 0, &odometry).isOk());
  EXPECT_EQ(odometry.stamp_us, 100000);
  EXPECT_TRUE(r1->base->status().connected);
  // The clock follows the world: LcmClock reads the simulated time after every step.
  EXPECT_TRUE(eventually([&] { return r1->clock->now() == 100000; })) << r1->clock->now();
  stepUntil(server->get(), 1230000);
  EXPECT_TRUE(eventually([&] { return r1->clock->now() == 1230000; })) << r1->clock->now();
  ASSERT_TRUE(scanStampedFrom(r1->laser.get(), 1200000, &scan).isOk());
  EXPECT_EQ(scan.stamp_us, 1200000);
  const WorldServerStats stats = (*server)->stats();
  EXPECT_EQ(stats.steps, 123u);
  EXPECT_EQ(stats.scans_published, 2u * 12u);
  EXPECT_EQ(stats.publish_errors, 0u);
}

// Collects every decoded message of one channel (LCM handle thread), for the truth tests.
template <typename T>
struct Collector {
  Collector(::lcm::LCM* lcm, const std::string& channel)
      : subscription(lcm, channel, &Collector::onMessage, this) {}
  static void onMessage(void* self, const std::uint8_t* data, std::size_t size) {
    auto* c = static_cast<Collector*>(self);
    T m;
    const core::Status s = hal::checkedDecode(data, size, &m);
    std::lock_guard<std::mutex> lock(c->mutex);
    if (s.isOk()) {
      c->messages.push_back(m);
    } else {
      ++c->refused;
    }
  }
  std::vector<T> take() {
    std::lock_guard<std::mutex> lock(mutex);
    return messages;
  }
  std::size_t count() {
    std::lock_guard<std::mutex> lock(mutex);
    return messages.size();
  }
  std::mutex mutex;
  std::vector<T> messages;
  int refused = 0;
  hal::RawSubscription subscription;
};

TEST(WorldServerTest, TruthPosePairsWithEachScanByItsStamp) {
  Scenario scenario = demoScenario(2);
  scenario.robots[1].clock_offset_s = 3.0;  // pairing must follow the robot's own clock
  ::lcm::LCM lcm("memq://");
  auto server = WorldServer::create(scenario, 1, WorldServerOptions(), &lcm);
  ASSERT_TRUE(server.isOk()) << server.status().toString();
  WorldServer& world = **server;
  Collector<deltamap::laser_scan_t> scans(&lcm, hal::simRobotChannel("SIM", 2, hal::kSimScan));
  Collector<deltamap::pose_t> truth(&lcm, simTruthPoseChannel("SIM", 2));
  auto r2 = openLcmRobot(&lcm, 2, 2000);
  ASSERT_TRUE(r2);
  hal::LcmHandleThread handler(&lcm);
  ASSERT_TRUE(r2->base->command(0.3, 0.3).isOk());  // the truth must follow a moving robot
  ASSERT_TRUE(eventually([&] { return world.commandStats(1).link.accepted == 1; }));
  // Record the true pose at each of r2's scan steps while stepping 2 s.
  std::vector<core::Pose2> expected;
  while (world.simulationTimeUs() < 2000000) {
    world.stepOnce();
    if (world.team().laserDue(1)) expected.push_back(world.truePose(1));
  }
  ASSERT_EQ(expected.size(), 20u);
  ASSERT_TRUE(eventually([&] { return truth.count() == 20 && scans.count() == 20; }));
  const auto poses = truth.take();
  const auto laser = scans.take();
  EXPECT_EQ(truth.refused, 0);
  for (std::size_t k = 0; k < poses.size(); ++k) {
    EXPECT_EQ(poses[k].header.sender_id, 2);
    EXPECT_EQ(poses[k].header.seq, static_cast<std::int64_t>(k));
    EXPECT_EQ(poses[k].header.stamp_us, laser[k].header.stamp_us) << k;
    EXPECT_DOUBLE_EQ(poses[k].x_m, expected[k].x_m) << k;
    EXPECT_DOUBLE_EQ(poses[k].y_m, expected[k].y_m) << k;
    EXPECT_NEAR(poses[k].theta_rad, core::normalizeAngle(expected[k].theta_rad), 1e-12) << k;
    EXPECT_EQ(poses[k].tracking_state, +deltamap::pose_t::TRACKING_OK);
  }
  EXPECT_GT(poses.back().header.stamp_us, 3000000);  // r2's clock runs 3 s ahead
  EXPECT_GT(std::hypot(poses.back().x_m - poses.front().x_m, poses.back().y_m - poses.front().y_m),
            0.2);
  EXPECT_EQ(world.stats().truth_poses_published, 40u);  // both robots, 10 Hz

  // With publish_truth off nothing goes out on the truth channels.
  WorldServerOptions quiet;
  quiet.publish_truth = false;
  quiet.prefix = "QUIET";
  auto silent = WorldServer::create(scenario, 1, quiet, &lcm);
  ASSERT_TRUE(silent.isOk());
  Collector<deltamap::pose_t> none(&lcm, simTruthPoseChannel("QUIET", 1));
  stepUntil(silent->get(), 1000000);
  EXPECT_GT((*silent)->stats().scans_published, 0u);
  EXPECT_EQ((*silent)->stats().truth_poses_published, 0u);
  EXPECT_EQ(none.count(), 0u);
}

// Raw truth batches (their checked decoding is under test).
struct RawCollector {
  RawCollector(::lcm::LCM* lcm, const std::string& channel)
      : subscription(lcm, channel, &RawCollector::onMessage, this) {}
  static void onMessage(void* self, const std::uint8_t* data, std::size_t size) {
    auto* c = static_cast<RawCollector*>(self);
    std::lock_guard<std::mutex> lock(c->mutex);
    c->messages.emplace_back(data, data + size);
  }
  std::vector<std::vector<std::uint8_t>> take() {
    std::lock_guard<std::mutex> lock(mutex);
    std::vector<std::vector<std::uint8_t>> out;
    out.swap(messages);
    return out;
  }
  std::mutex mutex;
  std::vector<std::vector<std::uint8_t>> messages;
  hal::RawSubscription subscription;
};

TEST(WorldServerTest, TruthTilesCarryTheWholeTruthThenEachForkliftChange) {
  Scenario scenario = demoScenario(1);
  scenario.forklift.start_s = 2.0;  // first change at 2 s, then every 30 s
  ::lcm::LCM lcm("memq://");
  WorldServerOptions options;
  options.truth_refresh_period_s = 10.0;
  auto server = WorldServer::create(scenario, 3, options, &lcm);
  ASSERT_TRUE(server.isOk()) << server.status().toString();
  WorldServer& world = **server;
  RawCollector raw(&lcm, simTruthTilesChannel("SIM"));
  hal::LcmHandleThread handler(&lcm);
  TruthMapMirror mirror;
  std::vector<std::uint8_t> scratch;
  deltamap::map_tiles_t batch;
  int batches = 0;
  // Applies what arrived; returns the tiles of the batches taken, by linear index.
  auto drain = [&] {
    std::vector<int> tiles;
    for (const auto& bytes : raw.take()) {
      const core::Status s = checkedDecodeTruthTiles(bytes.data(), bytes.size(), &batch, &scratch);
      EXPECT_TRUE(s.isOk()) << s.toString();
      if (!s.isOk()) continue;
      EXPECT_EQ(batch.header.sender_id, +deltamap::header_t::WORLD_SERVER_ID);
      EXPECT_EQ(batch.header.seq, batches);
      EXPECT_LE(batch.getEncodedSize(), +deltamap::map_tiles_t::MAX_ENCODED_BYTES);
      ++batches;
      EXPECT_TRUE(mirror.apply(batch).isOk());
      for (int i = 0; i < batch.tile_count; ++i) {
        tiles.push_back(batch.tile_y[i] * hal::tilesAlong(batch.geometry.width_cells) +
                        batch.tile_x[i]);
      }
    }
    return tiles;
  };
  std::vector<std::uint8_t> first_batch;
  world.stepOnce();  // the first step sends the whole truth
  ASSERT_TRUE(eventually([&] {
    std::lock_guard<std::mutex> lock(raw.mutex);
    if (!raw.messages.empty()) first_batch = raw.messages.front();
    return !first_batch.empty();
  }));
  stepUntil(&world, 1000000);
  ASSERT_TRUE(eventually([&] {
    drain();
    return mirror.hasGeometry() && mirror.tilesReceived() == mirror.tileCount();
  })) << mirror.tilesReceived();
  const core::TriStateGrid& truth = world.team().world().truth();
  std::printf("[ figure ] whole truth: %d tiles in %llu batches, %llu bytes\n", mirror.tileCount(),
              static_cast<unsigned long long>(world.stats().truth_tile_batches),
              static_cast<unsigned long long>(world.stats().truth_tile_bytes));
  EXPECT_TRUE(mirror.grid().geometry.sameAs(truth.geometry));
  EXPECT_EQ(mirror.grid().cells, truth.cells);
  const core::TriStateGrid before = truth;
  // The change at 2 s: only the tiles it touched go out, with version 1, and the mirror holds
  // the new truth cell for cell.
  stepUntil(&world, 2100000);
  ASSERT_EQ(world.stats().changes, 1);
  std::vector<int> sent;
  ASSERT_TRUE(eventually([&] {
    for (int t : drain()) sent.push_back(t);
    return !sent.empty();
  }));
  EXPECT_EQ(mirror.grid().cells, truth.cells);
  EXPECT_NE(before.cells, truth.cells);
  const core::CellWindow slot =
      world.team().world().slotWindow(world.team().forklift().log()[0].slot);
  for (int t : sent) {
    const int tx = t % hal::tilesAlong(truth.geometry.width());
    const int ty = t / hal::tilesAlong(truth.geometry.width());
    EXPECT_TRUE(tx * 32 < slot.x1 && (tx + 1) * 32 > slot.x0 && ty * 32 < slot.y1 &&
                (ty + 1) * 32 > slot.y0)
        << "tile " << t << " outside the changed slot";
  }
  EXPECT_LE(sent.size(), 9u);  // a container of a few metres spans a few 1.6 m tiles
  // Garbage, a truncated batch and the same batch from a robot are refused by the truth decoder.
  std::vector<std::uint8_t> garbage(40, 0xA5);
  EXPECT_FALSE(checkedDecodeTruthTiles(garbage.data(), garbage.size(), &batch, &scratch).isOk());
  EXPECT_FALSE(
      checkedDecodeTruthTiles(first_batch.data(), first_batch.size() - 3, &batch, &scratch).isOk());
  std::vector<std::uint8_t> robot_batch = first_batch;
  robot_batch[10] = robot_batch[11] = robot_batch[12] = 0;
  robot_batch[13] = 1;
  EXPECT_FALSE(
      checkedDecodeTruthTiles(robot_batch.data(), robot_batch.size(), &batch, &scratch).isOk());
  EXPECT_TRUE(
      checkedDecodeTruthTiles(first_batch.data(), first_batch.size(), &batch, &scratch).isOk());
  // Every refresh period the whole truth again.
  stepUntil(&world, 10000000);
  std::size_t refreshed = 0;
  ASSERT_TRUE(eventually([&] {
    refreshed += drain().size();
    return refreshed == static_cast<std::size_t>(mirror.tileCount());
  })) << refreshed;
  EXPECT_GE(world.stats().truth_tile_batches, 3u);
  EXPECT_EQ(world.stats().publish_errors, 0u);
}

TEST(WorldServerTest, CommandedVelocityMovesTheRobotUntilTheWatchdogStopsIt) {
  const Scenario scenario = demoScenario(2);
  ::lcm::LCM lcm("memq://");
  auto server = WorldServer::create(scenario, 1, WorldServerOptions(), &lcm);
  ASSERT_TRUE(server.isOk()) << server.status().toString();
  WorldServer& world = **server;
  auto r1 = openLcmRobot(&lcm, 1, /*timeout_ms=*/2000);
  ASSERT_TRUE(r1);
  hal::LcmHandleThread handler(&lcm);

  ASSERT_TRUE(r1->base->command(0.4, 0.0).isOk());
  ASSERT_TRUE(eventually([&] { return world.commandStats(0).link.accepted == 1; }));
  const core::Pose2 start = world.truePose(0);
  stepUntil(&world, 1900000);  // within the 2 s command timeout: driving forward (+x)
  const core::Pose2 driving = world.truePose(0);
  EXPECT_GT(driving.x_m - start.x_m, 0.3);
  EXPECT_NEAR(driving.y_m, start.y_m, 0.05);
  EXPECT_EQ(world.commandStats(0).watchdog_stops, 0u);
  core::Odometry odometry;
  ASSERT_TRUE(odometryStampedFrom(r1->base.get(), 1900000, &odometry).isOk());
  EXPECT_NEAR(odometry.pose.x_m, driving.x_m - start.x_m, 0.05);  // firmware odometry drifts
  EXPECT_GT(odometry.v_mps, 0.2);
  // No further command: 2 s after the last one the base stops, and stays where it stopped.
  stepUntil(&world, 3500000);
  EXPECT_EQ(world.commandStats(0).watchdog_stops, 1u);
  const core::Pose2 stopped = world.truePose(0);
  EXPECT_GT(stopped.x_m, driving.x_m);
  stepUntil(&world, 5000000);
  EXPECT_NEAR(world.truePose(0).x_m, stopped.x_m, 1e-4);  // first-order lag: creeps to 0
  EXPECT_EQ(world.team().robot(0).drive->commandLeft(), 0.0);
  // The other robot never moved.
  EXPECT_EQ(world.truePose(1).x_m, scenario.robots[1].start.x_m);
  EXPECT_EQ(world.truePose(1).y_m, scenario.robots[1].start.y_m);
}

TEST(WorldServerTest, HostileCommandsAreCountedAndIgnored) {
  const Scenario scenario = demoScenario(1);
  ::lcm::LCM lcm("memq://");
  auto server = WorldServer::create(scenario, 1, WorldServerOptions(), &lcm);
  ASSERT_TRUE(server.isOk()) << server.status().toString();
  WorldServer& world = **server;
  hal::LcmHandleThread handler(&lcm);
  const std::string channel = hal::simRobotChannel("SIM", 1, hal::kSimCmdVel);

  deltamap::velocity_command_t m{};
  m.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
  m.header.sender_id = 1;
  m.target_id = 1;
  m.v_mps = 0.5;
  m.timeout_ms = 1000;
  m.enable_motors = true;
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(m.getEncodedSize()));
  ASSERT_EQ(m.encode(bytes.data(), 0, static_cast<int>(bytes.size())),
            static_cast<int>(bytes.size()));
  // Truncated, garbage, empty.
  ASSERT_EQ(lcm.publish(channel, bytes.data(), static_cast<unsigned>(bytes.size() - 5)), 0);
  std::vector<std::uint8_t> garbage(bytes.size(), 0xA5);
  ASSERT_EQ(lcm.publish(channel, garbage.data(), static_cast<unsigned>(garbage.size())), 0);
  ASSERT_EQ(lcm.publish(channel, garbage.data(), 0u), 0);
  // Well-formed but beyond the limits, and for another robot.
  deltamap::velocity_command_t fast = m;
  fast.v_mps = 1e6;
  fast.header.seq = 1;
  ASSERT_EQ(lcm.publish(channel, &fast), 0);
  deltamap::velocity_command_t other = m;
  other.target_id = 2;
  other.header.seq = 2;
  ASSERT_EQ(lcm.publish(channel, &other), 0);
  ASSERT_TRUE(eventually([&] { return world.commandStats(0).link.received == 5; }));
  const CommandStats c = world.commandStats(0);
  EXPECT_EQ(c.link.data_loss, 3u);
  EXPECT_EQ(c.link.invalid, 1u);
  EXPECT_EQ(c.wrong_target, 1u);
  EXPECT_EQ(c.link.accepted, 0u);
  stepUntil(&world, 1000000);
  EXPECT_EQ(world.truePose(0).x_m, scenario.robots[0].start.x_m);

  // A good command after all that is obeyed.
  m.header.seq = 3;
  ASSERT_EQ(lcm.publish(channel, &m), 0);
  ASSERT_TRUE(eventually([&] { return world.commandStats(0).link.accepted == 1; }));
  stepUntil(&world, 2000000);
  EXPECT_GT(world.truePose(0).x_m, scenario.robots[0].start.x_m + 0.1);
}

TEST(WorldServerTest, StepsAllocateNothingAfterStartUp) {
  const Scenario scenario = demoScenario(3);
  ::lcm::LCM lcm("memq://");
  WorldServerOptions options;
  options.out_dir = ::testing::TempDir() + "/world_server_alloc." + std::to_string(::getpid());
  auto server = WorldServer::create(scenario, 1, options, &lcm);
  ASSERT_TRUE(server.isOk()) << server.status().toString();
  WorldServer& world = **server;
  auto r1 = openLcmRobot(&lcm, 1, 200);
  ASSERT_TRUE(r1);
  hal::LcmHandleThread handler(&lcm);
  stepUntil(&world, 500000);  // warm-up: first scans, odometry, CSV buffers
  ASSERT_TRUE(r1->base->command(0.3, 0.2).isOk());
  ASSERT_TRUE(eventually([&] { return world.commandStats(0).link.accepted == 1; }));
  std::int64_t allocations = 0;
  {
    testing_support::AllocationScope scope;
    stepUntil(&world, 10000000);  // 9.5 s: scans, odometry, clock, a command, its watchdog stop
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(world.commandStats(0).watchdog_stops, 1u);
  EXPECT_EQ(world.stats().publish_errors, 0u);
}

TEST(WorldServerTest, RunPacesUntilTheDurationAndWritesTheOutputs) {
  const Scenario scenario = demoScenario(2);
  ::lcm::LCM lcm("memq://");
  const std::string out = ::testing::TempDir() + "/world_server_run." + std::to_string(::getpid());
  std::filesystem::remove_all(out);
  WorldServerOptions options;
  options.speed = 200.0;
  options.duration_s = 2.0;
  options.out_dir = out;
  auto server = WorldServer::create(scenario, 1, options, &lcm);
  ASSERT_TRUE(server.isOk()) << server.status().toString();
  auto r1 = openLcmRobot(&lcm, 1);
  ASSERT_TRUE(r1);
  {
    hal::LcmHandleThread handler(&lcm);
    ASSERT_TRUE((*server)->run(nullptr).isOk());
  }
  const WorldServerStats stats = (*server)->stats();
  EXPECT_DOUBLE_EQ(stats.simulated_s, 2.0);
  EXPECT_GT(stats.achieved_speed, 0.0);
  EXPECT_EQ(stats.scans_published, 2u * 20u);
  EXPECT_EQ(r1->clock->now(), 2000000);
  for (const char* f : {"changes.csv", "world_truth.yaml", "world_truth.pgm", "world_initial.yaml",
                        "robot_r1_truth.csv", "robot_r2_truth.csv"}) {
    EXPECT_TRUE(std::filesystem::exists(out + "/" + f)) << f;
  }
  EXPECT_GT(std::filesystem::file_size(out + "/robot_r1_truth.csv"), 100u);

  // A stop request ends an unbounded run.
  options.duration_s = 0.0;
  options.out_dir.clear();
  auto endless = WorldServer::create(scenario, 1, options, &lcm);
  ASSERT_TRUE(endless.isOk());
  std::atomic<bool> stop{false};
  std::thread stopper([&] {
    eventually([&] { return (*endless)->simulationTimeUs() >= 500000; });
    stop.store(true);
  });
  EXPECT_TRUE((*endless)->run(&stop).isOk());
  stopper.join();
  EXPECT_GE((*endless)->simulationTimeUs(), 500000);
}

// Hardware in the loop: the real LMS200 and P2OS drivers, opened by hal/backends on the world
// server's ptys (through the --serial-dir symlinks), get scans and odometry of the simulated
// robot, and a velocity command moves it.
TEST(WorldServerTest, SerialModeServesTheRealDriversOnPtys) {
  const Scenario scenario = demoScenario(1);
  const std::string dir = ::testing::TempDir() + "/world_server_ptys." + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  WorldServerOptions options;
  options.serial = true;
  options.serial_dir = dir;
  auto server = WorldServer::create(scenario, 1, options, nullptr);
  ASSERT_TRUE(server.isOk()) << server.status().toString();
  WorldServer& world = **server;
  EXPECT_FALSE(world.laserPort(0).empty());
  EXPECT_EQ(std::filesystem::read_symlink(dir + "/r1-laser").string(), world.laserPort(0));
  EXPECT_EQ(std::filesystem::read_symlink(dir + "/r1-base").string(), world.basePort(0));
  std::atomic<bool> stop{false};
  std::thread runner([&] { EXPECT_TRUE(world.run(&stop).isOk()); });
  {
    hal::HalConfig config;
    config.laser_port = dir + "/r1-laser";
    config.base_port = dir + "/r1-base";
    config.lms200.baud = 38400;
    auto robot = hal::openBackends(config, nullptr);
    ASSERT_TRUE(robot.isOk()) << robot.status().toString();
    hal::HalBackends& hal = **robot;
    core::Scan scan;
    ASSERT_TRUE(hal.laser->next(&scan, kSerialWaitUs).isOk());
    EXPECT_EQ(scan.beam_count, 181);
    int returns = 0;
    for (int i = 0; i < scan.beam_count; ++i) returns += scan.hasReturn(i) ? 1 : 0;
    EXPECT_GT(returns, 90);  // the corridor's walls and containers within 8 m
    core::Odometry odometry;
    ASSERT_TRUE(hal.base->next(&odometry, kSerialWaitUs).isOk());
    EXPECT_TRUE(hal.base->status().connected);

    const core::Pose2 start = world.truePose(0);
    ASSERT_TRUE(hal.base->command(0.3, 0.2).isOk());
    EXPECT_TRUE(eventually([&] { return world.truePose(0).x_m > start.x_m + 0.2; }, kSerialWaitUs));
    // VEL / RVEL are obeyed as commanded: once both are in force, the path curves at
    // 0.2 rad/s / 0.3 m/s (RVEL goes out in whole degrees per second).
    const core::Pose2 a = world.truePose(0);
    EXPECT_TRUE(eventually(
        [&] {
          return std::hypot(world.truePose(0).x_m - a.x_m, world.truePose(0).y_m - a.y_m) > 0.2;
        },
        kSerialWaitUs));
    const core::Pose2 b = world.truePose(0);
    const double curvature = (b.theta_rad - a.theta_rad) / std::hypot(b.x_m - a.x_m, b.y_m - a.y_m);
    EXPECT_NEAR(curvature, 0.2 / 0.3, 0.1);
    // The SIPs (queued by the driver) report the firmware odometry catching up.
    for (int k = 0; k < 100 && odometry.pose.x_m <= 0.1; ++k) {
      ASSERT_TRUE(hal.base->next(&odometry, kSerialWaitUs).isOk());
    }
    EXPECT_GT(odometry.pose.x_m, 0.1);
    EXPECT_GT(odometry.pose.theta_rad, 0.02);
    hal.base->stop();
  }
  stop.store(true);
  runner.join();
}

// The deltamap-world process end to end over UDP multicast: the test re-runs itself inside a
// private network namespace (only lo, multicast routed there: nothing leaves the machine), and
// there starts deltamap-world, drives robot 1 through hal/backends' LCM HAL, stops the server
// with SIGTERM and reads the ground truth it wrote.
TEST(WorldServerProcessTest, ServesRobotsOverMulticastInItsOwnNamespace) {
  const char* inner = std::getenv("DELTAMAP_WORLD_NETNS_CHILD");
  if (inner == nullptr) {
    char self[4096];
    const ssize_t n = ::readlink("/proc/self/exe", self, sizeof(self) - 1);
    ASSERT_GT(n, 0);
    self[n] = '\0';
    const std::string command =
        std::string("DELTAMAP_WORLD_NETNS_CHILD=1 unshare ") + (::geteuid() == 0 ? "-n" : "-rn") +
        " sh -c 'ip link set lo up multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$0\" "
        "--gtest_filter=WorldServerProcessTest.ServesRobotsOverMulticastInItsOwnNamespace' " +
        self;
    const int status = std::system(command.c_str());
    ASSERT_TRUE(WIFEXITED(status)) << command;
    EXPECT_EQ(WEXITSTATUS(status), 0) << "the run inside the namespace failed (output above)";
    return;
  }
  // Inside the namespace.
  const std::string out =
      ::testing::TempDir() + "/world_server_process." + std::to_string(::getpid());
  std::filesystem::remove_all(out);
  const std::string binary = std::string(DELTAMAP_BINARY_DIR) + "/bin/deltamap-world";
  const std::string scenario = std::string(DELTAMAP_SOURCE_DIR) + "/config/demo.yaml";
  const std::string url = "udpm://239.255.76.67:7667?ttl=0";
  std::vector<std::string> args = {binary,      scenario, "--speed", "10", "--duration", "0",
                                   "--lcm-url", url,      "--out",   out,  "--quiet"};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(::posix_spawn(&pid, binary.c_str(), nullptr, nullptr, argv.data(), environ), 0)
      << binary;
  struct Reaper {
    pid_t pid;
    ~Reaper() {
      if (pid > 0) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, nullptr, 0);
      }
    }
  } reaper{pid};
  {
    ::lcm::LCM lcm(url);
    ASSERT_TRUE(lcm.good());
    auto r1 = openLcmRobot(&lcm, 1, 1000);
    ASSERT_TRUE(r1);
    hal::LcmHandleThread handler(&lcm);
    core::Scan scan;
    ASSERT_TRUE(r1->laser->next(&scan, kSerialWaitUs).isOk());
    EXPECT_EQ(scan.beam_count, 181);
    ASSERT_TRUE(static_cast<hal::LcmClock*>(r1->clock.get())->waitForTime(kWaitUs));
    // Drive forward for 2 s of simulated time, one command per scan (the robot's loop).
    const core::TimestampUs until_us = scan.stamp_us + 2000000;
    while (scan.stamp_us < until_us) {
      ASSERT_TRUE(r1->base->command(0.4, 0.0).isOk());
      ASSERT_TRUE(r1->laser->next(&scan, kWaitUs).isOk());
    }
    ASSERT_TRUE(r1->base->stop().isOk());
    core::Odometry odometry;
    ASSERT_TRUE(r1->base->next(&odometry, kWaitUs).isOk());
    EXPECT_GT(odometry.pose.x_m, 0.3);
    EXPECT_GE(r1->clock->now(), until_us);
  }
  ASSERT_EQ(::kill(pid, SIGTERM), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  reaper.pid = 0;
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  // The outputs written at shutdown: the last ground-truth row shows r1 moved forward.
  std::ifstream csv(out + "/robot_r1_truth.csv");
  ASSERT_TRUE(csv.good());
  std::string line, last;
  while (std::getline(csv, line)) last = line;
  std::stringstream row(last);
  std::string t_s, x_m;
  std::getline(row, t_s, ',');
  std::getline(row, x_m, ',');
  EXPECT_GT(std::stod(x_m), 2.5 + 0.3) << last;
  EXPECT_TRUE(std::filesystem::exists(out + "/changes.csv"));
  EXPECT_TRUE(std::filesystem::exists(out + "/world_truth.yaml"));
}

// A pulled laser cable (serial mode): the pty closes under the driver that holds it (reads fail,
// as when a USB adapter is unplugged), the link goes, and at the end of the outage a new laser
// (a new pty, as after power-up) appears behind the same link, where the real driver starts.
TEST(WorldServerTest, PulledLaserCableClosesThePtyAndANewLaserAppearsBehindTheLink) {
  const Scenario scenario = demoScenario(1);
  const std::string dir =
      ::testing::TempDir() + "/world_server_outage." + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  WorldServerOptions options;
  options.serial = true;
  options.serial_dir = dir;
  options.laser_outages = {{"r1", 1.0, 3.0}};
  auto server = WorldServer::create(scenario, 1, options, nullptr);
  ASSERT_TRUE(server.isOk()) << server.status().toString();
  WorldServer& world = **server;
  WorldServerOptions bad = options;
  bad.laser_outages = {{"r9", 1.0, 3.0}};
  EXPECT_FALSE(WorldServer::create(scenario, 1, bad, nullptr).isOk());  // no such robot
  bad.laser_outages = {{"r1", 3.0, 1.0}};
  EXPECT_FALSE(WorldServer::create(scenario, 1, bad, nullptr).isOk());
  const std::string link = dir + "/r1-laser";
  const int fd = ::open(link.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
  ASSERT_GE(fd, 0) << link;
  std::atomic<bool> stop{false};
  std::thread runner([&] { EXPECT_TRUE(world.run(&stop).isOk()); });
  // The cable goes: the open port hangs up and the link disappears.
  EXPECT_TRUE(eventually(
      [&] {
        pollfd p{fd, POLLIN, 0};
        return ::poll(&p, 1, 0) == 1 && (p.revents & (POLLHUP | POLLERR)) != 0;
      },
      kSerialWaitUs));
  EXPECT_TRUE(eventually([&] { return world.stats().laser_unplugs == 1; }, kSerialWaitUs));
  EXPECT_FALSE(std::filesystem::exists(link));
  ::close(fd);
  // It comes back: the driver starts on the new laser behind the same link.
  ASSERT_TRUE(eventually([&] { return world.stats().laser_replugs == 1; }, kSerialWaitUs));
  ASSERT_TRUE(std::filesystem::exists(link));
  {
    hal::HalConfig config;
    config.laser_port = link;
    config.base_port = dir + "/r1-base";
    config.lms200.baud = 38400;
    auto robot = hal::openBackends(config, nullptr);
    ASSERT_TRUE(robot.isOk()) << robot.status().toString();
    core::Scan scan;
    ASSERT_TRUE((*robot)->laser->next(&scan, kSerialWaitUs).isOk());
    EXPECT_EQ(scan.beam_count, 181);
  }
  stop.store(true);
  runner.join();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace deltamap::sim
