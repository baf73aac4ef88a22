#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "deltamap/header_t.hpp"
#include "deltamap/pose_t.hpp"
#include "deltamap/robot_status_t.hpp"
#include "deltamap/sim_clock_t.hpp"
#include "hal/lcm/channels.h"
#include "hal/lcm/tile_batch.h"
#include "hal/lcm/tile_codec.h"
#include "simulator/world_server/truth_channels.h"
#include "tools/deltamap_view/team_monitor.h"

namespace deltamap::tools {
namespace {

constexpr core::TimestampUs kWall0 = 1000000000;

std::string uniqueDir(const std::string& name) {
  const std::string dir = ::testing::TempDir() + "/" + name + "." + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

template <typename T>
std::vector<std::uint8_t> encode(const T& msg) {
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(msg.getEncodedSize()));
  EXPECT_EQ(msg.encode(bytes.data(), 0, static_cast<int>(bytes.size())),
            static_cast<int>(bytes.size()));
  return bytes;
}

deltamap::header_t header(int sender, std::int64_t seq, core::TimestampUs stamp_us) {
  deltamap::header_t h{};
  h.schema_version = deltamap::header_t::SCHEMA_VERSION;
  h.sender_id = sender;
  h.seq = seq;
  h.stamp_us = stamp_us;
  return h;
}

deltamap::pose_t pose(int sender, std::int64_t seq, core::TimestampUs stamp_us, double x,
                      double y) {
  deltamap::pose_t p{};
  p.header = header(sender, seq, stamp_us);
  p.x_m = x;
  p.y_m = y;
  p.match_quality = 0.9f;
  p.tracking_state = deltamap::pose_t::TRACKING_OK;
  return p;
}

void feed(TeamMonitor* m, const std::string& channel, const std::vector<std::uint8_t>& bytes,
          core::TimestampUs wall_us = kWall0) {
  m->onMessage(channel, bytes.data(), bytes.size(), wall_us);
}

void feedClock(TeamMonitor* m, core::TimestampUs sim_us) {
  deltamap::sim_clock_t c{};
  c.header = header(deltamap::header_t::WORLD_SERVER_ID, sim_us / 10000, sim_us);
  c.sim_time_us = sim_us;
  c.real_time_factor = 5.0f;
  feed(m, "SIM_CLOCK", encode(c));
}

std::unique_ptr<TeamMonitor> makeMonitor() {
  TeamMonitorOptions options;
  options.mirror.request_missing = false;
  auto m = TeamMonitor::create(options);
  EXPECT_TRUE(m.isOk()) << m.status().toString();
  return m.isOk() ? std::move(*m) : nullptr;
}

TEST(TeamMonitorTest, PairsEachPoseWithTheTruthOfItsScanForEquationFour) {
  auto monitor = makeMonitor();
  ASSERT_TRUE(monitor);
  // Robot 1's clock runs 7 s ahead of the simulation: pairing is by stamp, never by time.
  const core::TimestampUs offset = 7000000;
  for (int k = 0; k < 30; ++k) {
    const core::TimestampUs sim_us = 100000 * (k + 1);
    feedClock(monitor.get(), sim_us);
    const core::TimestampUs stamp = offset + sim_us;
    const double x = 2.0 + 0.1 * k;
    // Robot 1: 0.3 m off in y; robot 2: 0.1 m off in x, its pose arriving before its truth.
    feed(monitor.get(), sim::simTruthPoseChannel("SIM", 1), encode(pose(1, k, stamp, x, 5.0)));
    feed(monitor.get(), hal::robotChannel(1, hal::kRobotPose), encode(pose(1, k, stamp, x, 5.3)));
    feed(monitor.get(), hal::robotChannel(2, hal::kRobotPose),
         encode(pose(2, k, sim_us, x + 0.1, 1.0)));
    feed(monitor.get(), sim::simTruthPoseChannel("SIM", 2), encode(pose(2, k, sim_us, x, 1.0)));
  }
  // A pose without a truth (a truth lost) pairs with nothing.
  feed(monitor.get(), hal::robotChannel(2, hal::kRobotPose), encode(pose(2, 99, 42, 0.0, 0.0)));
  ASSERT_EQ(monitor->robots().size(), 2u);
  const MonitoredRobot& r1 = monitor->robots().at(1);
  const MonitoredRobot& r2 = monitor->robots().at(2);
  ASSERT_EQ(r1.errors.size(), 30u);
  ASSERT_EQ(r2.errors.size(), 30u);
  for (const ErrorSample& e : r1.errors) EXPECT_NEAR(e.error_m, 0.3, 1e-9);
  for (const ErrorSample& e : r2.errors) EXPECT_NEAR(e.error_m, 0.1, 1e-9);
  EXPECT_EQ(r1.errors.front().stamp_us, offset + 100000);
  EXPECT_NEAR(r1.errors.back().t_s, 3.0, 1e-9);  // team time = simulated time
  EXPECT_NEAR(r1.pose.y_m, 5.3, 1e-12);
  EXPECT_NEAR(r1.truth.y_m, 5.0, 1e-12);
  EXPECT_GT(r1.trace.size(), 20u);
  // Eq. 5 (one run): per 1 s bin the mean over robots of each robot's mean error.
  const auto bins = monitor->errorBins();
  ASSERT_GE(bins.size(), 3u);
  for (const auto& b : bins) {
    ASSERT_EQ(b.robot_mean_m.size(), 2u);
    EXPECT_NEAR(b.team_mean_m, 0.2, 1e-9);
  }
}

TEST(TeamMonitorTest, CountsBytesPerChannelAndSenderAndRefusesMalformedMessages) {
  // The README's one-frame budget: a 1376-byte batch on DELTAMAP_TILES is 1427 IP bytes.
  EXPECT_EQ(wireBytes("DELTAMAP_TILES", 1376), 1427u);
  // Above one frame: the second fragment pays another IPv4 header.
  EXPECT_EQ(wireBytes("SIM_R1_SCAN", 2061), 8u + 12u + 2061u + 8u + 40u);
  auto monitor = makeMonitor();
  ASSERT_TRUE(monitor);
  const auto p = encode(pose(3, 0, 100, 1.0, 1.0));
  feed(monitor.get(), hal::robotChannel(3, hal::kRobotPose), p);
  feed(monitor.get(), hal::robotChannel(3, hal::kRobotPose), p);
  // Garbage, a truncated pose, a pose whose sender is not the channel's robot, bad status.
  std::vector<std::uint8_t> garbage(50, 0x5A);
  feed(monitor.get(), hal::robotChannel(4, hal::kRobotPose), garbage);
  feed(monitor.get(), hal::robotChannel(4, hal::kRobotPose),
       std::vector<std::uint8_t>(p.begin(), p.end() - 4));
  feed(monitor.get(), hal::robotChannel(4, hal::kRobotPose), encode(pose(3, 1, 200, 0.0, 0.0)));
  feed(monitor.get(), hal::robotChannel(4, hal::kRobotStatus), garbage);
  feed(monitor.get(), sim::simTruthTilesChannel("SIM"), garbage);
  feed(monitor.get(), "SIM_CLOCK", garbage);
  const auto& traffic = monitor->traffic();
  const Traffic& good = traffic.at({hal::robotChannel(3, hal::kRobotPose), 3});
  EXPECT_EQ(good.messages, 2u);
  EXPECT_EQ(good.payload_bytes, 2 * p.size());
  EXPECT_EQ(good.wire_bytes, 2 * wireBytes(hal::robotChannel(3, hal::kRobotPose), p.size()));
  EXPECT_EQ(good.foreign_type, 0u);  // a deltamap type: lcm-spy decodes it
  // Garbage is of no deltamap type (whatever its channel).
  EXPECT_EQ(traffic.at({hal::robotChannel(4, hal::kRobotStatus), 0x5A5A5A5A}).foreign_type, 1u);
  const auto& refused = monitor->refused();
  EXPECT_EQ(refused.at(hal::robotChannel(4, hal::kRobotPose)), 3u);
  EXPECT_EQ(refused.at(hal::robotChannel(4, hal::kRobotStatus)), 1u);
  EXPECT_EQ(refused.at(sim::simTruthTilesChannel("SIM")), 1u);
  EXPECT_EQ(refused.at("SIM_CLOCK"), 1u);
  // Nothing of the refused messages was trusted: robot 4 does not exist, no clock was taken.
  EXPECT_EQ(monitor->robots().count(4), 0u);
  EXPECT_FALSE(monitor->hasSimClock());
  EXPECT_EQ(monitor->robots().at(3).errors.size(), 0u);
}

// A 96 x 64-cell world (3 x 2 tiles): the truth, and a robot map that differs in one block.
struct SmallWorld {
  core::GridGeometry geometry = *core::GridGeometry::create({0.0, 0.0, 0.0}, 0.1, 96, 64);
  core::OccupancyGridOptions grid_options;
  core::TriStateGrid truth;
  std::unique_ptr<core::OccupancyGrid> map;
  std::unique_ptr<core::TimeMap> time_map;
  SmallWorld() {
    truth.geometry = geometry;
    truth.cells.assign(static_cast<std::size_t>(geometry.cellCount()),
                       static_cast<std::uint8_t>(core::CellState::kFree));
    for (int cx = 0; cx < 96; ++cx) {
      truth.cells[geometry.linear({cx, 0})] = static_cast<std::uint8_t>(core::CellState::kOccupied);
    }
    map = std::make_unique<core::OccupancyGrid>(geometry, grid_options);
    EXPECT_TRUE(map->fromTriState(truth).isOk());
    // The robot believes a 10 x 10 block at (40..50, 20..30) is occupied; it is free.
    for (int cy = 20; cy < 30; ++cy) {
      for (int cx = 40; cx < 50; ++cx) map->setLogOdds(geometry.linear({cx, cy}), 500);
    }
    time_map = std::make_unique<core::TimeMap>(geometry, core::TimeMapOptions());
  }
  // The robot's whole map as batches from sender id.
  std::vector<std::vector<std::uint8_t>> robotBatches(int id) {
    hal::TileCodec codec;
    hal::TileBatchBuilder builder;
    std::vector<std::vector<std::uint8_t>> out;
    int seq = 0;
    for (int ty = 0; ty < 2; ++ty) {
      for (int tx = 0; tx < 3; ++tx) {
        hal::TileEntry entry;
        EXPECT_TRUE(codec.encodeTile(*map, *time_map, tx, ty, 1, &entry));
        builder.reset(header(id, seq++, 1000), hal::toWireGeometry(geometry),
                      deltamap::map_tiles_t::TRACKING_OK, 0.9f);
        EXPECT_TRUE(builder.add(entry));
        out.push_back(encode(builder.message()));
      }
    }
    return out;
  }
  // The truth as the world server sends it (one batch per tile, sender WORLD_SERVER_ID).
  std::vector<std::vector<std::uint8_t>> truthBatches() {
    core::OccupancyGrid t(geometry, grid_options);
    EXPECT_TRUE(t.fromTriState(truth).isOk());
    std::vector<std::vector<std::uint8_t>> out = [&] {
      SmallWorld copy;
      copy.map = std::make_unique<core::OccupancyGrid>(t);
      return copy.robotBatches(0);
    }();
    for (auto& bytes : out) {
      // Sender bytes (offset 10..13) = -1: the world server.
      bytes[10] = bytes[11] = bytes[12] = bytes[13] = 0xFF;
    }
    return out;
  }
};

TEST(TeamMonitorTest, ScoresEachMirroredMapAgainstTheTruth) {
  auto monitor = makeMonitor();
  ASSERT_TRUE(monitor);
  SmallWorld world;
  feedClock(monitor.get(), 5000000);
  for (const auto& b : world.truthBatches())
    feed(monitor.get(), sim::simTruthTilesChannel("SIM"), b);
  ASSERT_TRUE(monitor->truth().hasGeometry());
  EXPECT_EQ(monitor->truth().tilesReceived(), 6);
  EXPECT_EQ(monitor->truth().grid().cells, world.truth.cells);
  ASSERT_TRUE(monitor->hasInitialTruth());
  const auto robot_batches = world.robotBatches(1);
  // Half of robot 1's map: not scored (its missing tiles would count as unknown).
  for (int k = 0; k < 3; ++k) feed(monitor.get(), hal::kChannelTiles, robot_batches[k]);
  monitor->sampleAcceptance();
  EXPECT_TRUE(monitor->robots().at(1).acceptance.empty());
  for (int k = 3; k < 6; ++k) feed(monitor.get(), hal::kChannelTiles, robot_batches[k]);
  core::TriStateGrid mirrored;
  ASSERT_TRUE(monitor->robotMap(1, &mirrored)) << "the mirror holds no map of robot 1";
  monitor->sampleAcceptance();
  const MonitoredRobot& r1 = monitor->robots().at(1);
  ASSERT_EQ(r1.acceptance.size(), 1u);
  // The initial truth against the (unchanged) truth: a perfect score, twice sampled.
  ASSERT_EQ(monitor->initialTruthAcceptance().size(), 2u);
  EXPECT_EQ(monitor->initialTruthAcceptance()[1].index, 1.0);
  EXPECT_EQ(monitor->initialTruthAcceptance()[1].disagree, 0);
  // 100 of 96 * 64 cells disagree; every cell is known in both.
  EXPECT_EQ(r1.acceptance[0].disagree, 100);
  EXPECT_EQ(r1.acceptance[0].agree, 96 * 64 - 100);
  EXPECT_NEAR(r1.acceptance[0].index, (96.0 * 64 - 100) / (96 * 64), 1e-12);
  EXPECT_EQ(r1.acceptance[0].tiles_mirrored, 6);
  EXPECT_EQ(r1.arrivals.size(), 6u);
  // The whole map + time-map as the paper would send it, raw and compressed.
  std::uint64_t raw = 0, compressed = 0;
  ASSERT_TRUE(monitor->wholeMapBytes(1, &raw, &compressed));
  EXPECT_EQ(raw, 6u * (hal::kTileBatchFixedBytes + hal::kTileBatchPerTileBytes + 1280));
  EXPECT_LT(compressed, raw);
  EXPECT_GT(compressed, 0u);
}

TEST(TeamMonitorTest, WritesTheFiguresAndDrawsOnePanelPerRobotAndTheTruth) {
  auto monitor = makeMonitor();
  ASSERT_TRUE(monitor);
  SmallWorld world;
  for (const auto& b : world.truthBatches())
    feed(monitor.get(), sim::simTruthTilesChannel("SIM"), b);
  for (const auto& b : world.robotBatches(1)) feed(monitor.get(), hal::kChannelTiles, b);
  for (int k = 0; k < 50; ++k) {
    const core::TimestampUs sim_us = 200000 * (k + 1);
    feedClock(monitor.get(), sim_us);
    feed(monitor.get(), sim::simTruthPoseChannel("SIM", 1),
         encode(pose(1, k, sim_us, 1 + 0.1 * k, 3.0)));
    feed(monitor.get(), hal::robotChannel(1, hal::kRobotPose),
         encode(pose(1, k, sim_us, 1 + 0.1 * k, 3.0 + 0.01 * k)));
    monitor->poll(kWall0 + sim_us);
  }
  deltamap::robot_status_t status{};
  status.header = header(1, 0, 10000000);
  status.mode = deltamap::robot_status_t::MODE_MONITORING;
  status.counter_count = 2;
  status.counter_name = {"exchange.dispatches", "exchange.dispatch_bytes"};
  status.counter_value = {4, 4000};
  feed(monitor.get(), hal::robotChannel(1, hal::kRobotStatus), encode(status));
  EXPECT_EQ(monitor->robots().at(1).counter("dispatches"), 4);
  EXPECT_EQ(monitor->robots().at(1).counter("patches"), -1);  // whole names only
  const std::string dir = uniqueDir("deltamap_view_metrics");
  ASSERT_TRUE(monitor->writeMetrics(dir).isOk());
  for (const char* f :
       {"localization_error.csv", "localization_error_mean.csv", "acceptance_index.csv",
        "bytes.csv", "dispatch.csv", "localization_error.png", "acceptance_index.png"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + f)) << f;
  }
  std::ifstream errors(dir + "/localization_error.csv");
  std::string line;
  int rows = -1;
  double last_error = 0.0;
  while (std::getline(errors, line)) {
    ++rows;
    if (rows > 0) last_error = std::stod(line.substr(line.rfind(',', line.rfind(',') - 1) + 1));
  }
  EXPECT_EQ(rows, 50);
  EXPECT_NEAR(last_error, 0.49, 1e-3);
  std::ifstream acceptance(dir + "/acceptance_index.csv");
  rows = -1;
  while (std::getline(acceptance, line)) ++rows;
  EXPECT_GE(rows, 1);  // sampled every 10 s of team time (0..10 s: at 0.2 s and 10 s)
  std::ifstream dispatch(dir + "/dispatch.csv");
  std::getline(dispatch, line);
  ASSERT_TRUE(std::getline(dispatch, line));
  EXPECT_EQ(line.rfind("1,4,4000,1000.0,", 0), 0u) << line;
  const cv::Mat frame = monitor->render(200);
  EXPECT_EQ(frame.cols, 2 * 200);            // robot 1 and the truth
  EXPECT_GT(frame.rows, 2 * 200 * 64 / 96);  // map above time-map, plus titles
  // The robot's false block is drawn red where it disagrees with the truth.
  int red = 0;
  for (int y = 0; y < frame.rows; ++y) {
    for (int x = 0; x < 200; ++x) {
      const cv::Vec3b c = frame.at<cv::Vec3b>(y, x);
      red += c[2] > 150 && c[0] < 80 && c[1] < 80;
    }
  }
  EXPECT_GT(red, 50);
  const auto summary = monitor->summary();
  ASSERT_FALSE(summary.empty());
  EXPECT_NE(summary[0].find("R1"), std::string::npos);
}

}  // namespace
}  // namespace deltamap::tools
