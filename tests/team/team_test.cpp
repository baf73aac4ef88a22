// The team as separate processes over real LCM UDP multicast: deltamap-world in the test's
// private namespace, three deltamapd, each in its own network namespace (tests/team/netns_team.h),
// loss injected with nftables, and deltamap-view's TeamMonitor listening in the hub. The tests
// never assert on wall-clock time: waits are bounded generously and the measured times are
// printed as "[ figure ]" lines.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "deltamap/auction_call_t.hpp"
#include "deltamap/award_t.hpp"
#include "deltamap/goal_t.hpp"
#include "deltamap/header_t.hpp"
#include "deltamap/map_tiles_t.hpp"
#include "deltamap/robot_status_t.hpp"
#include "deltamap/tile_digest_t.hpp"
#include "deltamap/tile_request_t.hpp"
#include "hal/lcm/channels.h"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/tile_batch.h"
#include "hal/lcm/tile_codec.h"
#include "tests/team/netns_team.h"
#include "tests/team/team_run.h"

namespace deltamap::team {
namespace {

const std::string kSource = DELTAMAP_SOURCE_DIR;
const std::string kTwoRooms = kSource + "/tests/team/worlds/two_rooms.yaml";
const std::string kDaemonConfig = kSource + "/config/deltamapd/sim-r1.yaml";
// The container the forklift removes in room A (two_rooms.yaml), and when.
constexpr double kSlotX = 5.25, kSlotY = 5.25, kSlotSide = 1.5;
constexpr double kChangeAtS = 40.0;
// A change "seen": at least this many cells of r1's map around the slot differ from M0.
constexpr int kSeenCells = 20;
// Generous bounds on waiting (wall seconds); they only bound a broken run.
constexpr double kStartTimeoutS = 120.0;
constexpr double kReachTimeoutS = 400.0;
// Polling the monitor while a change spreads (bounds the resolution of the measured times).
constexpr int kPollMs = 5;

#define DELTAMAP_REQUIRE_NETNS(test_name)                                                        \
  if (!insidePrivateNetns()) {                                                                   \
    const std::string missing = missingCapability();                                             \
    if (!missing.empty()) GTEST_SKIP() << "no network namespaces here: " << missing;             \
    ASSERT_EQ(runInPrivateNetns(test_name), 0) << "the run inside the namespace failed (above)"; \
    return;                                                                                      \
  }

// A fresh folder for one test's logs and outputs (CTest runs tests in parallel), removed when
// the test passed and kept for a look when it failed.
struct TestDir {
  explicit TestDir(const std::string& name)
      : path(::testing::TempDir() + "/" + name + "." + std::to_string(::getpid())) {
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~TestDir() {
    if (!::testing::Test::HasFailure()) {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    } else {
      std::printf("logs and outputs kept in %s\n", path.c_str());
    }
  }
  std::string path;
};

double wallS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

bool everyRobotMirrored(const tools::TeamMonitor& m, int robots) {
  core::TriStateGrid map;
  for (int id = 1; id <= robots; ++id) {
    const daemon::MirroredMap* mirror = m.mirror().findSender(id);
    if (mirror == nullptr || mirror->tilesReceived() < mirror->tiles_x * mirror->tiles_y) {
      return false;
    }
  }
  return true;
}

// Every robot tracking (its newest pose says so) and every map mirrored.
bool teamReady(const tools::TeamMonitor& m, int robots) {
  for (int id = 1; id <= robots; ++id) {
    auto it = m.robots().find(id);
    if (it == m.robots().end() || !it->second.has_pose ||
        it->second.pose.tracking_state != deltamap::pose_t::TRACKING_OK) {
      return false;
    }
  }
  return everyRobotMirrored(m, robots) && m.truth().hasGeometry();
}

// One robot sees a change; how long until every map holds it cell for cell, at loss_percent %
// of the team's datagrams dropped at each robot's receiver.
void changeReachesEveryMap(int loss_percent, const std::string& name) {
  const TestDir test_dir(name);
  const std::string& dir = test_dir.path;
  TeamRunOptions options;
  options.scenario_path = kTwoRooms;
  options.daemon_config = kDaemonConfig;
  options.speed = 2.0;
  auto started = TeamRun::start(options, dir);
  ASSERT_TRUE(started.isOk()) << started.status().toString();
  TeamRun& run = **started;
  for (int k = 0; k < run.robots(); ++k) ASSERT_TRUE(run.netns().setLoss(k, loss_percent).isOk());
  ASSERT_TRUE(run.waitUntil([&](tools::TeamMonitor& m) { return teamReady(m, 3); }, kStartTimeoutS))
      << "the team never got ready\n"
      << run.logs();
  const core::CellWindow slot = run.windowOf(kSlotX, kSlotY, kSlotSide, kSlotSide, 1);
  double seen_wall = 0.0, seen_sim = 0.0;
  ChangeReach at_seen;
  ASSERT_TRUE(run.waitUntil(
      [&](tools::TeamMonitor& m) {
        at_seen = changeReach(m, run.prior(), slot, 1, 3);
        if (at_seen.changed_cells < kSeenCells) return false;
        seen_wall = wallS();
        seen_sim = m.teamTimeS();
        return true;
      },
      kReachTimeoutS, kPollMs))
      << "r1 never mapped the removed container\n"
      << run.logs();
  ChangeReach held;
  double held_wall = 0.0, held_sim = 0.0;
  const bool reached = run.waitUntil(
      [&](tools::TeamMonitor& m) {
        held = changeReach(m, run.prior(), slot, 1, 3);
        if (!held.heldByAll()) return false;
        held_wall = wallS();
        held_sim = m.teamTimeS();
        return true;
      },
      kReachTimeoutS, kPollMs);
  ASSERT_TRUE(reached) << "the change never reached every map: cells differing from r1's: r2 "
                       << held.differing[1] << ", r3 " << held.differing[2] << "\n"
                       << run.logs();
  std::printf(
      "[ figure ] loss %d %%: r1's change (%d cells of the %dx%d window, %d agree with the truth) "
      "seen at %.1f s simulated; held by all three maps %.2f s simulated / %.2f s wall later "
      "(monitor polled every %d ms)\n",
      loss_percent, held.changed_cells, slot.width(), slot.height(), held.changed_agree_truth,
      seen_sim, held_sim - seen_sim, held_wall - seen_wall, kPollMs);
  EXPECT_GE(seen_sim, kChangeAtS);  // nothing "changed" before the forklift moved
  // Every message on every channel is of a deltamap type, so lcm-spy (its jar holds every type
  // of lcmtypes/, test lcmtypes_java_load) decodes the whole team.
  run.withMonitor([&](tools::TeamMonitor& m) {
    std::uint64_t foreign = 0, messages = 0;
    std::string where;
    for (const auto& [key, t] : m.traffic()) {
      foreign += t.foreign_type;
      messages += t.messages;
      if (t.foreign_type > 0) where += " " + key.first;
    }
    EXPECT_EQ(foreign, 0u) << "of " << messages << " messages, on" << where;
    EXPECT_GE(m.traffic().size(), 3u * 6u);  // tiles, digests, poses, status, SIM_* per robot
  });
  EXPECT_GE(held.changed_agree_truth, held.changed_cells * 8 / 10)
      << "r1's merged change is mostly wrong";
  for (int k = 0; k < run.robots() && loss_percent > 0; ++k) {
    auto c = run.netns().lossCounters(k);
    ASSERT_TRUE(c.isOk());
    std::printf("[ figure ] loss %d %%: r%d's receiver dropped %llu of %llu team datagrams\n",
                loss_percent, k + 1, static_cast<unsigned long long>(c->dropped),
                static_cast<unsigned long long>(c->team_packets));
    EXPECT_GT(c->dropped, 0u);
  }
  std::string why;
  EXPECT_TRUE(run.stopAll(&why)) << why << "\n" << run.logs();
  for (const char* r : {"r1", "r2", "r3"}) {
    EXPECT_FALSE(std::filesystem::is_empty(dir + "/" + r + "/out")) << r << " wrote no map";
  }
}

TEST(TeamTest, AChangeOneRobotSeesReachesEveryMapCellForCell) {
  DELTAMAP_REQUIRE_NETNS("TeamTest.AChangeOneRobotSeesReachesEveryMapCellForCell");
  changeReachesEveryMap(0, "team_change_0");
}

TEST(TeamTest, AChangeReachesEveryMapWith30PercentLoss) {
  DELTAMAP_REQUIRE_NETNS("TeamTest.AChangeReachesEveryMapWith30PercentLoss");
  changeReachesEveryMap(30, "team_change_30");
}

TEST(TeamTest, AChangeReachesEveryMapWith50PercentLoss) {
  DELTAMAP_REQUIRE_NETNS("TeamTest.AChangeReachesEveryMapWith50PercentLoss");
  changeReachesEveryMap(50, "team_change_50");
}

// kill -9 of r3 before the change, restart after it reached r1 and r2: r3 resumes from its
// newest snapshot (no unreadable snapshot left behind) and catches up through anti-entropy.
TEST(TeamTest, AKilledDaemonResumesFromItsSnapshotAndCatchesUp) {
  DELTAMAP_REQUIRE_NETNS("TeamTest.AKilledDaemonResumesFromItsSnapshotAndCatchesUp");
  const TestDir test_dir("team_kill9");
  const std::string& dir = test_dir.path;
  TeamRunOptions options;
  options.scenario_path = kTwoRooms;
  options.daemon_config = kDaemonConfig;
  options.speed = 2.0;
  options.snapshot_period_s = 5.0;
  auto started = TeamRun::start(options, dir);
  ASSERT_TRUE(started.isOk()) << started.status().toString();
  TeamRun& run = **started;
  ASSERT_TRUE(run.waitUntil([&](tools::TeamMonitor& m) { return teamReady(m, 3); }, kStartTimeoutS))
      << run.logs();
  // Let r3 write a few snapshots, then kill it mid-run, before the change.
  ASSERT_TRUE(
      run.waitUntil([&](tools::TeamMonitor& m) { return m.teamTimeS() >= 25.0; }, kStartTimeoutS));
  ASSERT_TRUE(run.killDaemon(2, SIGKILL));
  const core::CellWindow slot = run.windowOf(kSlotX, kSlotY, kSlotSide, kSlotSide, 1);
  ChangeReach reach;
  ASSERT_TRUE(run.waitUntil(
      [&](tools::TeamMonitor& m) {
        reach = changeReach(m, run.prior(), slot, 1, 3);
        return reach.mirrored && reach.changed_cells >= kSeenCells && reach.differing[1] == 0;
      },
      kReachTimeoutS, 100))
      << "the change never reached r2 while r3 was down\n"
      << run.logs();
  // r3 was down, so its (stale) mirrored map lacks the change.
  EXPECT_GT(reach.differing[2], 0);
  double restart_sim = 0.0;
  run.withMonitor([&](tools::TeamMonitor& m) { restart_sim = m.teamTimeS(); });
  const double restart_wall = wallS();
  ASSERT_TRUE(run.startDaemon(2).isOk());
  ChangeReach held;
  const bool caught_up = run.waitUntil(
      [&](tools::TeamMonitor& m) {
        held = changeReach(m, run.prior(), slot, 1, 3);
        return held.heldByAll();
      },
      kReachTimeoutS);
  ASSERT_TRUE(caught_up) << "r3 never caught up: " << held.differing[2] << " cells differ\n"
                         << run.logs();
  double caught_sim = 0.0;
  run.withMonitor([&](tools::TeamMonitor& m) { caught_sim = m.teamTimeS(); });
  std::printf(
      "[ figure ] r3 restarted at %.1f s simulated; held the change %.1f s simulated / "
      "%.1f s wall later\n",
      restart_sim, caught_sim - restart_sim, wallS() - restart_wall);
  const std::string log = run.daemonLog(2);
  EXPECT_NE(log.find("resuming from snapshot"), std::string::npos) << log;
  // After the restart r3 is localised (its pose error against the truth stays small).
  ASSERT_TRUE(run.waitUntil(
      [&](tools::TeamMonitor& m) { return m.teamTimeS() >= restart_sim + 20.0; }, 120.0));
  run.withMonitor([&](tools::TeamMonitor& m) {
    const tools::MonitoredRobot& r3 = m.robots().at(3);
    double sum = 0.0;
    int n = 0;
    for (const tools::ErrorSample& e : r3.errors) {
      if (e.t_s > restart_sim + 5.0) {
        sum += e.error_m;
        ++n;
      }
    }
    ASSERT_GT(n, 10);
    std::printf("[ figure ] r3 after its restart: mean localisation error %.3f m over %d scans\n",
                sum / n, n);
    EXPECT_LT(sum / n, 0.3);
  });
  std::string why;
  EXPECT_TRUE(run.stopAll(&why)) << why << "\n" << run.logs();
}

// ---------------------------------------------------------------------------------------------
// Hostile messages.

template <typename T>
std::vector<std::uint8_t> encodeMessage(const T& msg) {
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(msg.getEncodedSize()));
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  return bytes;
}

deltamap::header_t hostileHeader(int sender, std::int64_t seq) {
  deltamap::header_t h{};
  h.schema_version = deltamap::header_t::SCHEMA_VERSION;
  h.sender_id = sender;
  h.seq = seq;
  h.stamp_us = 1;
  return h;
}

// A batch of `tiles` all-occupied, fresh tiles at the map's origin corner from `sender`, with the
// given geometry and tracking state: merged, it would wall up that corner.
std::vector<std::uint8_t> wallBatch(int sender, std::int64_t seq,
                                    const core::GridGeometry& geometry, std::int8_t tracking,
                                    int tiles) {
  hal::TileCodec codec;
  hal::TileBatchBuilder builder;
  builder.reset(hostileHeader(sender, seq), hal::toWireGeometry(geometry), tracking, 1.0f);
  std::vector<std::uint8_t> raw(hal::kMaxRawTileBytes);
  for (int t = 0; t < tiles; ++t) {
    const core::CellWindow w = hal::tileWindow(geometry, t, 0);
    const int cells = w.width() * w.height();
    const int code_bytes = (cells + 3) / 4;
    for (int k = 0; k < code_bytes; ++k) raw[static_cast<std::size_t>(k)] = 0xAA;  // occupied
    const int used = cells % 4;
    if (used != 0) raw[static_cast<std::size_t>(code_bytes - 1)] &= (1 << (2 * used)) - 1;
    std::fill(raw.begin() + code_bytes, raw.begin() + code_bytes + cells, 255);
    hal::TileEntry entry;
    codec.encodeRaw(raw.data(), cells, &entry);
    entry.tile_x = t;
    entry.tile_y = 0;
    entry.width_cells = w.width();
    entry.height_cells = w.height();
    entry.version = 1000000;
    builder.add(entry);
  }
  return encodeMessage(builder.message());
}

// Garbage, truncated, oversized and foreign-geometry messages (and batches from a robot that is
// not tracking) on every channel a daemon listens to: the daemons keep running and tracking,
// count them by reason (their own messages, looped back by multicast, too), and merge nothing
// from them.
TEST(TeamTest, HostileMessagesOnEveryChannelAreCountedAndNeverMerged) {
  DELTAMAP_REQUIRE_NETNS("TeamTest.HostileMessagesOnEveryChannelAreCountedAndNeverMerged");
  const TestDir test_dir("team_hostile");
  const std::string& dir = test_dir.path;
  TeamRunOptions options;
  options.scenario_path = kTwoRooms;
  options.daemon_config = kDaemonConfig;
  options.speed = 2.0;
  auto started = TeamRun::start(options, dir);
  ASSERT_TRUE(started.isOk()) << started.status().toString();
  TeamRun& run = **started;
  ASSERT_TRUE(run.waitUntil([&](tools::TeamMonitor& m) { return teamReady(m, 3); }, kStartTimeoutS))
      << run.logs();
  std::vector<std::map<std::string, std::int64_t>> before(4);
  std::vector<std::size_t> poses_before(4, 0);
  run.withMonitor([&](tools::TeamMonitor& m) {
    for (int id = 1; id <= 3; ++id) {
      for (const auto& [name, value] : m.robots().at(id).counters) {
        before[static_cast<std::size_t>(id)][name] = value;
      }
      poses_before[static_cast<std::size_t>(id)] = m.robots().at(id).errors.size();
    }
  });
  const core::GridGeometry& ours = run.prior().geometry;
  const core::GridGeometry foreign =
      *core::GridGeometry::create({ours.origin().x_m + 0.5, ours.origin().y_m, 0.0},
                                  ours.resolution(), ours.width(), ours.height());
  const auto good_batch = wallBatch(9, 0, ours, deltamap::map_tiles_t::TRACKING_OK, 3);
  std::vector<std::uint8_t> garbage(300);
  for (std::size_t i = 0; i < garbage.size(); ++i) garbage[i] = static_cast<std::uint8_t>(i * 37);
  deltamap::tile_digest_t digest{};
  digest.header = hostileHeader(9, 0);
  digest.geometry = hal::toWireGeometry(foreign);
  digest.total_tiles = hal::tilesAlong(foreign.width()) * hal::tilesAlong(foreign.height());
  digest.entry_count = 3;
  digest.versions = {7, 7, 7};
  deltamap::tile_request_t request{};
  request.header = hostileHeader(9, 0);
  request.target_id = 1;
  request.tile_count = 2;
  request.tile_index = {0, 1 << 30};  // beyond any map
  // Oversized: two raw tiles do not fit one frame (checked decoders refuse > 1400 bytes).
  std::vector<std::uint8_t> oversized = good_batch;
  oversized.resize(3000, 0x55);
  for (int round = 0; round < 10; ++round) {
    const std::int64_t seq = 1 + round;
    const std::vector<std::pair<std::string, std::vector<std::uint8_t>>> hostile = {
        {hal::kChannelTiles, garbage},
        {hal::kChannelTiles, std::vector<std::uint8_t>(good_batch.begin(), good_batch.end() - 9)},
        {hal::kChannelTiles, oversized},
        {hal::kChannelTiles, wallBatch(9, seq, foreign, deltamap::map_tiles_t::TRACKING_OK, 3)},
        {hal::kChannelTiles, wallBatch(8, seq, ours, deltamap::map_tiles_t::TRACKING_LOST, 3)},
        {hal::kChannelDigest, garbage},
        {hal::kChannelDigest, encodeMessage(digest)},
        {hal::kChannelTileRequest, garbage},
        {hal::kChannelTileRequest, encodeMessage(request)},
        {hal::simClockChannel("SIM"), garbage},
    };
    for (const auto& [channel, bytes] : hostile) run.publish(channel, bytes);
    for (int id = 1; id <= 3; ++id) {
      // The HAL's channels: a garbled scan and odometry for each robot.
      run.publish(hal::simRobotChannel("SIM", id, hal::kSimScan), garbage);
      run.publish(hal::simRobotChannel("SIM", id, hal::kSimOdom), garbage);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  // What each daemon counted since, by counter (status is 1 Hz of robot time).
  auto delta = [&](const tools::TeamMonitor& m, int id, const std::string& name) {
    const std::int64_t now = m.robots().at(id).counter(name);
    std::int64_t was = 0;
    for (const auto& [key, value] : before[static_cast<std::size_t>(id)]) {
      if (key == name || (key.size() > name.size() &&
                          key.compare(key.size() - name.size(), name.size(), name) == 0 &&
                          key[key.size() - name.size() - 1] == '.')) {
        was = value;
      }
    }
    return now < 0 ? -1 : now - was;
  };
  // Per round every daemon got 5 malformed team messages (garbage tiles, digest and request,
  // a truncated batch, a request for a tile beyond any map), 1 oversized batch (refused by the
  // transport before decoding), 2 of a foreign geometry (tiles and digest) and 1 batch from a
  // robot that is not tracking. UDP may lose a few: 80 % of each must be counted.
  const std::vector<std::pair<std::string, int>> expected = {{"refused.malformed", 5 * 8},
                                                             {"queue.inbound_oversized", 1 * 8},
                                                             {"refused.foreign_geometry", 2 * 8},
                                                             {"refused.not_tracking", 1 * 8}};
  const bool counted = run.waitUntil(
      [&](tools::TeamMonitor& m) {
        for (int id = 1; id <= 3; ++id) {
          for (const auto& [name, minimum] : expected) {
            if (delta(m, id, name) < minimum) return false;
          }
        }
        return true;
      },
      120.0);
  run.withMonitor([&](tools::TeamMonitor& m) {
    for (int id = 1; id <= 3; ++id) {
      const tools::MonitoredRobot& r = m.robots().at(id);
      std::printf("[ figure ] r%d counted during the 10 hostile rounds:", id);
      for (const auto& [name, value] : r.counters) {
        const std::int64_t d = delta(m, id, name);
        const bool health = name.find("refused.") != std::string::npos ||
                            name.rfind("queue.", 0) == 0 || name.rfind("laser.", 0) == 0 ||
                            name.rfind("scans_rejected", 0) == 0;
        if (health && d > 0) std::printf(" %s +%lld", name.c_str(), static_cast<long long>(d));
      }
      std::printf("\n");
      for (const auto& [name, minimum] : expected) {
        EXPECT_GE(delta(m, id, name), minimum) << "r" << id << " " << name;
      }
      // Their own messages, looped back by multicast, are refused too.
      EXPECT_GT(r.counter("refused.own_message"), 0) << id;
      // Still tracking, still publishing poses.
      EXPECT_GT(r.errors.size(), poses_before[static_cast<std::size_t>(id)] + 10) << id;
      EXPECT_EQ(r.pose.tracking_state, +deltamap::pose_t::TRACKING_OK) << id;
    }
  });
  EXPECT_TRUE(counted) << run.logs();
  // Nothing walled up the corner tiles: every robot's map there is as before (M0).
  const core::CellWindow corner{0, 0, 3 * 32, 32};
  run.withMonitor([&](tools::TeamMonitor& m) {
    core::TriStateGrid map;
    for (int id = 1; id <= 3; ++id) {
      ASSERT_TRUE(m.robotMap(id, &map));
      int walled = 0;
      for (int cy = corner.y0; cy < corner.y1; ++cy) {
        for (int cx = corner.x0; cx < corner.x1; ++cx) {
          const std::int64_t i = ours.linear({cx, cy});
          walled += map.cells[i] != run.prior().cells[i];
        }
      }
      EXPECT_EQ(walled, 0) << "r" << id << " merged hostile cells";
    }
  });
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(run.daemon(k)->running()) << k;
  std::string why;
  EXPECT_TRUE(run.stopAll(&why)) << why << "\n" << run.logs();
}

// ---------------------------------------------------------------------------------------------
// A scenario file with only the first robot of `path` (written into dir).
std::string oneRobotScenario(const std::string& path, const std::string& dir) {
  YAML::Node root = YAML::LoadFile(path);
  YAML::Node robots = root["scenario"]["robots"];
  YAML::Node first(YAML::NodeType::Sequence);
  first.push_back(robots[0]);
  root["scenario"]["robots"] = first;
  const std::string out = dir + "/one_robot.yaml";
  std::ofstream(out) << root;
  return out;
}

// The world server's per-robot ground-truth CSV: (t_s, cmd_v_mps, cmd_w_radps) rows.
struct CommandRow {
  double t_s, v, w;
};
std::vector<CommandRow> commandRows(const std::string& csv_path) {
  std::vector<CommandRow> rows;
  std::ifstream in(csv_path);
  std::string line;
  std::getline(in, line);  // t_s,gt_x_m,gt_y_m,gt_theta_rad,odom_x_m,odom_y_m,odom_theta_rad,
                           // cmd_v_mps,cmd_w_radps,stalled
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string field;
    std::vector<double> f;
    while (std::getline(ss, field, ',')) f.push_back(std::stod(field));
    if (f.size() >= 9) rows.push_back({f[0], f[7], f[8]});
  }
  return rows;
}

// Hardware in the loop: a daemon on the serial backend against the world server's byte-exact
// LMS200 and P2OS emulators (real time). Its laser cable is pulled (the pty closes) for 15 s:
// the daemon reports the fault, stops the base and keeps it stopped, and when the laser is back
// (a new device behind the same link, as after power-up) it re-initialises it and drives again.
// two_rooms.yaml with a 2 m door in the wall between the rooms (y 5..7 m), so every robot can
// reach every room (the coverage test: goals anywhere, bids from everyone).
std::string doorScenario(const std::string& path, const std::string& dir) {
  YAML::Node root = YAML::LoadFile(path);
  YAML::Node walls(YAML::NodeType::Sequence);
  YAML::Node lower, upper;
  lower["from"] = std::vector<double>{12.0, 0.0};
  lower["to"] = std::vector<double>{12.0, 5.0};
  lower["thickness_m"] = 0.3;
  upper["from"] = std::vector<double>{12.0, 7.0};
  upper["to"] = std::vector<double>{12.0, 12.0};
  upper["thickness_m"] = 0.3;
  walls.push_back(lower);
  walls.push_back(upper);
  root["scenario"]["layout"]["walls"] = walls;
  const std::string out = dir + "/two_rooms_door.yaml";
  std::ofstream(out) << root;
  return out;
}

// The auction as heard in the hub (no loss there): calls, awards and every robot's goal_t
// leases, stamped with the sender's clock (the team's simulated time).
class AuctionWatch {
 public:
  struct Call {
    int auctioneer, goal_id;
    double t_s;
  };
  struct Award {
    int auctioneer, goal_id, winner;
    double t_s;
  };
  struct Lease {
    int owner = 0, goal_id = 0, state = 0;
    double x_m = 0.0, y_m = 0.0, t_s = 0.0;
  };
  AuctionWatch() : lcm_(kLcmUrl) {
    lcm_.subscribe("DELTAMAP_AUCTION", &AuctionWatch::onCall, this);
    lcm_.subscribe("DELTAMAP_AWARD", &AuctionWatch::onAward, this);
    lcm_.subscribe("DELTAMAP_R[0-9]+_GOAL", &AuctionWatch::onGoal, this);
    thread_ = std::thread([this] {
      while (!stop_.load()) lcm_.handleTimeout(50);
    });
  }
  ~AuctionWatch() {
    stop_.store(true);
    thread_.join();
  }
  bool good() { return lcm_.good(); }
  template <typename F>
  auto locked(F&& f) {
    std::lock_guard<std::mutex> lock(mutex_);
    return f(*this);
  }
  // Goals robot r holds at t_s: its newest goal_t per goal says assigned or active and was heard
  // within lease_s (what every teammate's lease table keeps).
  std::vector<Lease> heldBy(int r, double t_s, double lease_s) const {
    std::vector<Lease> held;
    auto it = leases_.find(r);
    if (it == leases_.end()) return held;
    for (const auto& [key, l] : it->second) {
      if (l.t_s <= t_s && t_s - l.t_s <= lease_s && l.state <= deltamap::goal_t::STATE_ACTIVE) {
        held.push_back(l);
      }
    }
    return held;
  }
  double newestS() const { return newest_s_; }
  std::vector<Call> calls;
  std::vector<Award> awards;
  std::map<int, std::map<std::pair<int, int>, Lease>> leases_;  // robot -> (owner, goal)
  std::map<int, std::vector<std::pair<double, std::pair<int, int>>>> firstHeld;  // per robot

 private:
  template <typename T>
  static bool decode(const ::lcm::ReceiveBuffer* rbuf, T* out) {
    return hal::checkedDecode(rbuf->data, rbuf->data_size, out).isOk();
  }
  void onCall(const ::lcm::ReceiveBuffer* rbuf, const std::string&) {
    deltamap::auction_call_t m;
    if (!decode(rbuf, &m)) return;
    std::lock_guard<std::mutex> lock(mutex_);
    const double t = m.header.stamp_us * 1e-6;
    newest_s_ = std::max(newest_s_, t);
    calls.push_back({m.header.sender_id, m.goal_id, t});
  }
  void onAward(const ::lcm::ReceiveBuffer* rbuf, const std::string&) {
    deltamap::award_t m;
    if (!decode(rbuf, &m)) return;
    std::lock_guard<std::mutex> lock(mutex_);
    const double t = m.header.stamp_us * 1e-6;
    newest_s_ = std::max(newest_s_, t);
    awards.push_back({m.header.sender_id, m.goal_id, m.winner_id, t});
  }
  void onGoal(const ::lcm::ReceiveBuffer* rbuf, const std::string&) {
    deltamap::goal_t m;
    if (!decode(rbuf, &m) || m.source != deltamap::goal_t::SOURCE_AUCTION) return;
    std::lock_guard<std::mutex> lock(mutex_);
    const double t = m.header.stamp_us * 1e-6;
    newest_s_ = std::max(newest_s_, t);
    auto& mine = leases_[m.robot_id];
    const auto key = std::make_pair(m.owner_id, m.goal_id);
    if (mine.count(key) == 0) firstHeld[m.robot_id].push_back({t, key});
    Lease& l = mine[key];
    if (t >= l.t_s) l = {m.owner_id, m.goal_id, m.state, m.x_m, m.y_m, t};
  }

  ::lcm::LCM lcm_;
  std::mutex mutex_;
  std::atomic<bool> stop_{false};
  double newest_s_ = 0.0;
  std::thread thread_;
};

// Three deltamapd with motion.policy coverage over real multicast, 30 % of the team's datagrams
// dropped at every robot's receiver; r2 is SIGKILLed while it runs an epoch as the auctioneer.
// The auction goes on without it: the next auctioneers' goals are awarded to live robots (never
// to r2 once its last awards' re-sends are over), both live robots take new goals, and no goal
// is held by two robots for longer than a lease.
TEST(TeamTest, CoverageAuctionSurvives30PercentLossAndAKilledAuctioneer) {
  DELTAMAP_REQUIRE_NETNS("TeamTest.CoverageAuctionSurvives30PercentLossAndAKilledAuctioneer");
  const TestDir test_dir("team_coverage");
  const std::string& dir = test_dir.path;
  constexpr double kLeaseS = 7.0;        // core::AuctionOptions::lease_s (default)
  constexpr double kAfterKillS = 100.0;  // simulated seconds watched after the kill
  constexpr double kTakeBoundS = 30.0;   // a goal called after the kill is held within this
  constexpr double kHoldBoundS = 10.0;   // an awarded goal is held by a live robot within this
  TeamRunOptions options;
  options.scenario_path = doorScenario(kTwoRooms, dir);
  options.daemon_config = kDaemonConfig;
  options.speed = 2.0;
  options.daemon_sets = {"motion.policy=coverage", "motion.coverage.team=[1, 2, 3]",
                         "motion.coverage.start_s=5"};
  auto started = TeamRun::start(options, dir);
  ASSERT_TRUE(started.isOk()) << started.status().toString();
  TeamRun& run = **started;
  // After the team's bridge exists: the watch joins the multicast group on it (a socket opened
  // before joins it on lo, where the robots' datagrams never arrive).
  auto watch_ptr = std::make_unique<AuctionWatch>();
  AuctionWatch& watch = *watch_ptr;
  ASSERT_TRUE(watch.good());
  for (int k = 0; k < run.robots(); ++k) ASSERT_TRUE(run.netns().setLoss(k, 30).isOk());
  ASSERT_TRUE(run.waitUntil([&](tools::TeamMonitor& m) { return teamReady(m, 3); }, kStartTimeoutS))
      << "the team never got ready\n"
      << run.logs();
  // Every robot has held a goal, then r2 calls an epoch: kill it in the middle of it.
  double kill_s = -1.0;
  ASSERT_TRUE(run.waitUntil(
      [&](tools::TeamMonitor&) {
        return watch.locked([&](AuctionWatch& w) {
          for (int r = 1; r <= 3; ++r) {
            if (w.firstHeld[r].empty()) return false;
          }
          for (const auto& c : w.calls) {
            if (c.auctioneer == 2 && c.t_s > w.firstHeld[2].front().first) {
              kill_s = c.t_s;
              return true;
            }
          }
          return false;
        });
      },
      kReachTimeoutS, 5))
      << "never every robot holding a goal and then r2 auctioneering\n"
      << run.logs();
  ASSERT_TRUE(run.killDaemon(1, SIGKILL));
  // Watch: goals held by the live robots, duplicates among them (held by two at once).
  double dup_since = -1.0, longest_dup = 0.0, now_s = kill_s;
  const bool watched = run.waitUntil(
      [&](tools::TeamMonitor&) {
        return watch.locked([&](AuctionWatch& w) {
          now_s = w.newestS();
          std::vector<AuctionWatch::Lease> a = w.heldBy(1, now_s, kLeaseS);
          std::vector<AuctionWatch::Lease> b = w.heldBy(3, now_s, kLeaseS);
          bool dup = false;
          for (const auto& x : a) {
            for (const auto& y : b) {
              dup = dup || (x.owner == y.owner && x.goal_id == y.goal_id) ||
                    std::hypot(x.x_m - y.x_m, x.y_m - y.y_m) < 1.0;
            }
          }
          if (dup && dup_since < 0) dup_since = now_s;
          if (!dup) dup_since = -1.0;
          if (dup) longest_dup = std::max(longest_dup, now_s - dup_since);
          return now_s >= kill_s + kAfterKillS;
        });
      },
      kReachTimeoutS, 50);
  ASSERT_TRUE(watched) << "the team's time stopped after the kill\n" << run.logs();
  watch.locked([&](AuctionWatch& w) {
    int calls_after = 0, taken = 0, awards_to_dead = 0;
    std::map<int, int> auctioneers_after;
    std::set<std::pair<int, int>> seen;
    for (const auto& c : w.calls) {
      if (c.t_s <= kill_s + 1.0 || c.t_s > kill_s + kAfterKillS - kTakeBoundS) continue;
      if (!seen.insert({c.auctioneer, c.goal_id}).second) continue;  // re-announcements
      ++calls_after;
      ++auctioneers_after[c.auctioneer];
      bool held = false;
      for (int r : {1, 3}) {
        for (const auto& [t, key] : w.firstHeld[r]) {
          held = held || (key == std::make_pair(c.auctioneer, c.goal_id) && t >= c.t_s &&
                          t <= c.t_s + kTakeBoundS);
        }
      }
      taken += held;
    }
    // r2's awards are re-sent for at most max_award_attempts * ack_timeout (1.2 s) after death.
    for (const auto& a : w.awards) awards_to_dead += a.winner == 2 && a.t_s > kill_s + 3.0;
    // Every goal awarded after the kill is held by a live robot (its goal_t lease, which the
    // winner publishes on accepting and renews every 2 s) within kHoldBoundS of the award.
    int awarded = 0, awarded_held = 0;
    std::set<std::pair<int, int>> awarded_seen;
    for (const auto& a : w.awards) {
      if (a.t_s <= kill_s + 1.0 || a.t_s > kill_s + kAfterKillS - kTakeBoundS) continue;
      if (!awarded_seen.insert({a.auctioneer, a.goal_id}).second) continue;
      ++awarded;
      bool held = false;
      for (int r : {1, 3}) {
        for (const auto& [key, l] : w.leases_[r]) {
          (void)l;
          if (key != std::make_pair(a.auctioneer, a.goal_id)) continue;
          for (const auto& [t, k2] : w.firstHeld[r]) {
            held = held || (k2 == key && t <= a.t_s + kHoldBoundS);
          }
        }
      }
      awarded_held += held;
    }
    int new_goals[4] = {0, 0, 0, 0};
    for (int r : {1, 3}) {
      for (const auto& [t, key] : w.firstHeld[r]) new_goals[r] += t > kill_s + 1.0;
    }
    std::printf(
        "[ figure ] coverage, 30 %% loss, r2 killed at %.1f s (mid-epoch as auctioneer): in the "
        "next %.0f s, %d goals called (by r1: %d, r3: %d), %d held by a live robot within %.0f s; "
        "new goals r1 %d, r3 %d; awards to r2 after its death %d; longest goal held by two "
        "robots %.1f s; %d goals awarded, %d of them held by a live robot within %.0f s\n",
        kill_s, kAfterKillS, calls_after, auctioneers_after[1], auctioneers_after[3], taken,
        kTakeBoundS, new_goals[1], new_goals[3], awards_to_dead, longest_dup, awarded, awarded_held,
        kHoldBoundS);
    EXPECT_EQ(auctioneers_after[2], 0);
    EXPECT_GE(auctioneers_after[1], 1);  // the rotation passes r2's turn by
    EXPECT_GE(auctioneers_after[3], 1);
    EXPECT_GE(calls_after, 2);
    // A called goal nobody bids for (every queue full, no path) stays open: calls are a figure;
    // awards are the bound.
    EXPECT_GE(awarded, 2);
    EXPECT_EQ(awarded_held, awarded);
    EXPECT_GE(new_goals[1], 1);
    EXPECT_GE(new_goals[3], 1);
    EXPECT_EQ(awards_to_dead, 0);
    EXPECT_LE(longest_dup, kLeaseS + 3.0);
  });
  for (int k : {0, 2}) {
    auto c = run.netns().lossCounters(k);
    ASSERT_TRUE(c.isOk());
    EXPECT_GT(c->dropped, 0u);
  }
  watch_ptr.reset();
  std::string why;
  EXPECT_TRUE(run.stopAll(&why)) << why << "\n" << run.logs();
}

TEST(TeamTest, APulledLaserCableStopsTheBaseUntilTheLaserIsBack) {
  DELTAMAP_REQUIRE_NETNS("TeamTest.APulledLaserCableStopsTheBaseUntilTheLaserIsBack");
  const TestDir test_dir("team_laser_cable");
  const std::string& dir = test_dir.path;
  constexpr double kOutFromS = 30.0, kOutUntilS = 45.0;
  TeamRunOptions options;
  options.scenario_path = oneRobotScenario(kTwoRooms, dir);
  options.daemon_config = kDaemonConfig;
  options.serial = true;
  options.world_args = {"--laser-outage",
                        "r1:" + std::to_string(kOutFromS) + ":" + std::to_string(kOutUntilS)};
  const double launched_s = wallS();  // the serial world runs in real time from about here
  auto started = TeamRun::start(options, dir);
  ASSERT_TRUE(started.isOk()) << started.status().toString();
  TeamRun& run = **started;
  auto mode = [](const tools::TeamMonitor& m) {
    auto it = m.robots().find(1);
    return it == m.robots().end() || !it->second.has_status ? -1 : it->second.mode;
  };
  ASSERT_TRUE(run.waitUntil(
      [&](tools::TeamMonitor& m) {
        auto it = m.robots().find(1);
        return it != m.robots().end() && it->second.has_pose &&
               it->second.pose.tracking_state == deltamap::pose_t::TRACKING_OK &&
               mode(m) == deltamap::robot_status_t::MODE_MONITORING;
      },
      kStartTimeoutS))
      << "r1 never started tracking on the serial devices\n"
      << run.logs();
  std::int64_t faults_before = 0;
  run.withMonitor([&](tools::TeamMonitor& m) {
    faults_before = std::max<std::int64_t>(0, m.robots().at(1).counter("laser.faults"));
  });
  // The cable goes: the daemon reports a fault. Wait for the outage itself first: on a loaded
  // machine the emulator may go quiet long enough for an earlier fault of its own, which the
  // daemon recovers from, and that one must not pass for the outage.
  const double outage_wall_s = launched_s + kOutFromS + 1.0;
  while (wallS() < outage_wall_s) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(run.waitUntil(
      [&](tools::TeamMonitor& m) { return mode(m) == deltamap::robot_status_t::MODE_FAULT; },
      kOutUntilS + 30.0))
      << "r1 never reported the laser fault\n"
      << run.logs();
  std::int64_t faults = 0;
  run.withMonitor(
      [&](tools::TeamMonitor& m) { faults = m.robots().at(1).counter("laser.faults"); });
  EXPECT_GT(faults, faults_before);
  // It comes back: the daemon recovers by itself.
  ASSERT_TRUE(run.waitUntil(
      [&](tools::TeamMonitor& m) {
        return mode(m) != deltamap::robot_status_t::MODE_FAULT && mode(m) != -1 &&
               m.robots().at(1).pose.tracking_state == deltamap::pose_t::TRACKING_OK;
      },
      120.0))
      << "r1 never recovered from the laser fault\n"
      << run.logs();
  // Let it drive a while, then stop everything (the world server writes its CSV).
  std::this_thread::sleep_for(std::chrono::seconds(10));
  std::string why;
  EXPECT_TRUE(run.stopAll(&why)) << why << "\n" << run.logs();
  const std::vector<CommandRow> rows = commandRows(dir + "/world/robot_r1_truth.csv");
  ASSERT_GT(rows.size(), 20u);
  // Before the outage it drove; from some moment in the outage until its end the base got no
  // motion at all; after it, it drove again.
  bool drove_before = false, drove_after = false;
  double stopped_at = -1.0;
  for (const CommandRow& r : rows) {
    const bool moving = r.v != 0.0 || r.w != 0.0;
    if (r.t_s < kOutFromS && moving) drove_before = true;
    if (r.t_s >= kOutFromS && r.t_s < kOutUntilS) {
      if (!moving && stopped_at < 0.0) stopped_at = r.t_s;
      if (moving) stopped_at = -1.0;  // moving again inside the outage: not stopped (yet)
    }
    if (r.t_s > kOutUntilS && moving) drove_after = true;
  }
  EXPECT_TRUE(drove_before);
  ASSERT_GE(stopped_at, 0.0) << "the base was still commanded to move at the end of the outage";
  std::printf(
      "[ figure ] laser cable pulled at %.0f s: base stopped by %.1f s (rows every %.1f s) "
      "and kept stopped until the laser came back at %.0f s\n",
      kOutFromS, stopped_at, rows[1].t_s - rows[0].t_s, kOutUntilS);
  EXPECT_LT(stopped_at, kOutUntilS - 5.0) << "stopped only at the very end of the outage";
  EXPECT_TRUE(drove_after) << "the base never moved again after the laser came back";
}

// The documented record / replay commands (scripts/team-log.sh): a run recorded with lcm-logger,
// then robot 1's sensors replayed from the log into a fresh daemon with lcm-logplayer. The
// replayed daemon localises on the recorded scans as the live one did (the monitor pairs its
// poses with the recorded truth) and writes its map at the end.
TEST(TeamTest, ARecordedRunReplaysIntoADaemon) {
  DELTAMAP_REQUIRE_NETNS("TeamTest.ARecordedRunReplaysIntoADaemon");
  const TestDir test_dir("team_replay");
  const std::string& dir = test_dir.path;
  const std::string script = kSource + "/scripts/team-log.sh";
  const std::string log = dir + "/run.lcmlog";
  TeamRunOptions options;
  options.scenario_path = oneRobotScenario(kTwoRooms, dir);
  options.daemon_config = kDaemonConfig;
  options.speed = 2.0;
  auto started = TeamRun::start(options, dir);
  ASSERT_TRUE(started.isOk()) << started.status().toString();
  TeamRun& run = **started;
  auto recorder =
      run.netns().spawn(-1, "record", {"/bin/bash", script, "record", log, "--lcm-url", kLcmUrl});
  ASSERT_TRUE(recorder.isOk());
  ASSERT_TRUE(
      run.waitUntil([&](tools::TeamMonitor& m) { return m.teamTimeS() >= 30.0; }, kStartTimeoutS))
      << run.logs();
  std::size_t live_pairs = 0;
  double live_sum = 0.0;
  run.withMonitor([&](tools::TeamMonitor& m) {
    for (const tools::ErrorSample& e : m.robots().at(1).errors) live_sum += e.error_m;
    live_pairs = m.robots().at(1).errors.size();
  });
  (*recorder)->signal(SIGINT);
  ASSERT_TRUE((*recorder)->wait(20000));
  std::string why;
  ASSERT_TRUE(run.stopAll(&why)) << why;
  ASSERT_GT(std::filesystem::file_size(log), 100000u) << (*recorder)->logTail();
  ASSERT_GT(live_pairs, 100u);

  // The replay, in robot 1's namespace (the monitor in the hub hears it).
  const sim::RobotSpec& r1 = run.scenario().robots[0];
  char pose[3][32];
  std::snprintf(pose[0], sizeof(pose[0]), "%.9g", r1.start.x_m);
  std::snprintf(pose[1], sizeof(pose[1]), "%.9g", r1.start.y_m);
  std::snprintf(pose[2], sizeof(pose[2]), "%.9g", r1.start.theta_rad);
  auto replay = run.netns().spawn(0, "replay",
                                  {"/bin/bash",
                                   script,
                                   "replay",
                                   log,
                                   kDaemonConfig,
                                   "--robot-id",
                                   "1",
                                   "--here",
                                   "--lcm-url",
                                   kLcmUrl,
                                   "--build-dir",
                                   DELTAMAP_BINARY_DIR,
                                   "--",
                                   "--map",
                                   dir + "/world/world_initial.yaml",
                                   "--initial-pose",
                                   pose[0],
                                   pose[1],
                                   pose[2],
                                   "--output-dir",
                                   dir + "/replay-out",
                                   "--snapshot-dir",
                                   dir + "/replay-snapshots"});
  ASSERT_TRUE(replay.isOk());
  int status = -1;
  ASSERT_TRUE((*replay)->wait(300000, &status)) << (*replay)->logTail();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << (*replay)->logTail();
  std::size_t pairs = 0;
  double sum = 0.0;
  run.withMonitor([&](tools::TeamMonitor& m) {
    const auto& errors = m.robots().at(1).errors;
    for (std::size_t k = live_pairs; k < errors.size(); ++k) sum += errors[k].error_m;
    pairs = errors.size() - live_pairs;
  });
  std::printf(
      "[ figure ] live r1: %zu scans, mean error %.3f m; replayed into a new daemon: %zu "
      "scans, mean error %.3f m\n",
      live_pairs, live_sum / live_pairs, pairs, pairs > 0 ? sum / pairs : 0.0);
  ASSERT_GT(pairs, live_pairs / 2) << (*replay)->logTail();
  EXPECT_LT(sum / pairs, 0.1);
  EXPECT_FALSE(std::filesystem::is_empty(dir + "/replay-out"));
}

}  // namespace
}  // namespace deltamap::team
