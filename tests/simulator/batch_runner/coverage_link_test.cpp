// simulator/batch_runner: the coverage keys, the auction's messages over the simulated network
// (LCM bytes, checked decoding), and the team coverage recorder's ages.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "simulator/batch_runner/coverage_link.h"
#include "simulator/batch_runner/coverage_record.h"
#include "simulator/sim_hal/sim_clock.h"

namespace deltamap::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Keeps every message a robot sends, for hand delivery.
class CapturingLink final : public PeerLink {
 public:
  struct Sent {
    int to;
    std::vector<std::uint8_t> bytes;
  };
  bool send(int to, const std::uint8_t* data, std::size_t size) override {
    sent.push_back({to, std::vector<std::uint8_t>(data, data + size)});
    return true;
  }
  int broadcast(const std::uint8_t* data, std::size_t size) override {
    sent.push_back({-1, std::vector<std::uint8_t>(data, data + size)});
    return 1;
  }
  std::vector<Sent> sent;
};

// A 10 x 10 m room at 0.05 m with a wall around it.
core::TriStateGrid room() {
  core::TriStateGrid g;
  g.geometry = core::GridGeometry::create({}, 0.05, 200, 200).value();
  g.cells.assign(200 * 200, static_cast<std::uint8_t>(core::CellState::kFree));
  for (int i = 0; i < 200; ++i) {
    for (int k : {0, 199}) {
      g.cells[static_cast<std::size_t>(k * 200 + i)] =
          static_cast<std::uint8_t>(core::CellState::kOccupied);
      g.cells[static_cast<std::size_t>(i * 200 + k)] =
          static_cast<std::uint8_t>(core::CellState::kOccupied);
    }
  }
  return g;
}

BrainContext context(int index, PeerLink* link, const hal::Clock* clock) {
  BrainContext c;
  c.robot_index = index;
  c.robot_count = 2;
  c.robot_name = index == 0 ? "r1" : "r2";
  c.peers = link;
  c.clock = clock;
  return c;
}

TEST(CoverageLinkTest, ParsesTheScenarioKeysAndRefusesUnknownOnes) {
  CapturingLink link;
  SimClock clock;
  const BrainContext ctx = context(1, &link, &clock);
  auto o = parseCoverageOptions(
      YAML::Load("{enabled: true, start_s: 30, epoch_interval_s: 12, max_queue: 1, "
                 "reliability_threshold: 0.4, robot_radius_m: 0.3}"),
      ctx);
  ASSERT_TRUE(o.isOk()) << o.status().toString();
  EXPECT_TRUE(o->enabled);
  EXPECT_DOUBLE_EQ(o->start_s, 30.0);
  EXPECT_DOUBLE_EQ(o->motion.auction.epoch_interval_s, 12.0);
  EXPECT_EQ(o->motion.auction.max_queue, 1);
  EXPECT_EQ(o->motion.auction.self_id, 1);
  EXPECT_EQ(o->motion.auction.team_ids, (std::vector<int>{0, 1}));
  EXPECT_DOUBLE_EQ(o->motion.goals.reliability_threshold, 0.4);
  EXPECT_DOUBLE_EQ(o->motion.follower.robot_radius_m, 0.3);
  EXPECT_FALSE(parseCoverageOptions(YAML::Load("{enabeld: true}"), ctx).isOk());
  EXPECT_FALSE(parseCoverageOptions(YAML::Load("{max_queue: 0}"), ctx).isOk());
  EXPECT_FALSE(parseCoverageOptions(YAML::Load("[1, 2]"), ctx).isOk());
}

TEST(CoverageLinkTest, AuctionMessagesTravelAsCheckedLcmBytes) {
  const core::TriStateGrid truth = room();
  core::OccupancyGrid map(truth.geometry, core::OccupancyGridOptions{});
  ASSERT_TRUE(map.fromTriState(truth).isOk());
  core::TimeMap time_map(truth.geometry, core::TimeMapOptions{});
  for (std::int64_t i = 0; i < truth.geometry.cellCount(); ++i) time_map.setValue(i, 0.05);
  CapturingLink link0, link1;
  SimClock clock0, clock1;
  const YAML::Node keys = YAML::Load("{enabled: true, start_s: 0}");
  auto o0 = parseCoverageOptions(keys, context(0, &link0, &clock0));
  auto o1 = parseCoverageOptions(keys, context(1, &link1, &clock1));
  ASSERT_TRUE(o0.isOk() && o1.isOk());
  auto a = CoverageLink::create(context(0, &link0, &clock0), *o0, truth.geometry);
  auto b = CoverageLink::create(context(1, &link1, &clock1), *o1, truth.geometry);
  ASSERT_TRUE(a.isOk() && b.isOk());
  core::Scan scan;
  scan.beam_count = 0;
  // Robot 1 starts covering at its first scan (start_s 0), at (8, 8).
  scan.stamp_us = 0;
  (*b)->onScan(map, time_map, core::Pose2{8.0, 8.0, 0.0}, true, scan, 0.0, 0.0);
  link1.sent.clear();
  // Robot 0 runs epoch 0 at 1 s (start + first_epoch_delay): its calls go to the team.
  for (int k = 0; k <= 12; ++k) {
    scan.stamp_us = core::secondsToUs(0.1 * k);
    clock0.advanceTo(scan.stamp_us);
    (*a)->onScan(map, time_map, core::Pose2{2.0, 2.0, 0.0}, true, scan, 0.0, 0.0);
  }
  ASSERT_FALSE(link0.sent.empty());
  int calls = 0;
  for (const auto& m : link0.sent) {
    EXPECT_EQ(m.to, -1);  // calls go to everyone
    clock1.advanceTo(core::secondsToUs(1.2));
    EXPECT_TRUE((*b)->onPeerMessage(0, m.bytes.data(), m.bytes.size()));
    ++calls;
  }
  EXPECT_GT(calls, 0);
  EXPECT_EQ((*b)->malformed(), 0u);
  // Robot 1 answered with bids addressed to robot 0.
  ASSERT_FALSE(link1.sent.empty());
  for (const auto& m : link1.sent) EXPECT_EQ(m.to, 0);
  // Bytes that are not an auction type are left to the brain; a truncated auction message is
  // consumed and counted, never trusted.
  const std::uint8_t other[12] = {'D', 'T', 1, 0};
  EXPECT_FALSE((*b)->onPeerMessage(0, other, sizeof(other)));
  const auto& first = link0.sent.front().bytes;
  EXPECT_TRUE((*b)->onPeerMessage(0, first.data(), first.size() - 3));
  EXPECT_EQ((*b)->malformed(), 1u);
  // A message whose header names another sender than the link it came by is refused.
  EXPECT_TRUE((*b)->onPeerMessage(1, first.data(), first.size()));
  EXPECT_EQ((*b)->malformed(), 2u);
}

TEST(TeamCoverageRecorderTest, AgesCountFromTheLastSightOrFromFreeing) {
  const core::TriStateGrid truth = room();
  core::TimeMapOptions tm;
  tm.forgetting_time_s = 600.0;
  TeamCoverageRecorder rec(truth.geometry, tm, 1, 0.25);
  const core::Pose2 pose{5.0, 5.0, 0.0};
  rec.onStep(&pose, 1);
  // One scan at 1 s looking along +x: 181 beams over 180 deg, the wall 5 m ahead.
  core::Scan scan;
  scan.beam_count = 181;
  scan.angle_min_rad = -kPi / 2.0;
  scan.angle_increment_rad = kPi / 180.0;
  scan.range_min_m = 0.01;
  scan.range_max_m = 8.0;
  for (int i = 0; i < 181; ++i) {
    scan.ranges_m[static_cast<std::size_t>(i)] = 7.9f;
    scan.flags[static_cast<std::size_t>(i)] = core::kBeamOverflow;
  }
  rec.onScan(pose, scan, core::secondsToUs(1.0));
  rec.onWorldChange(core::CellWindow{20, 20, 40, 40}, core::secondsToUs(6.0));
  rec.sample(core::secondsToUs(11.0), truth, {});
  // The ahead half was seen 10 s ago, the half behind never (11 s, since M0), the freed window
  // (behind the robot) 5 s ago at most.
  const std::string csv = rec.csv();
  const auto last = csv.substr(csv.rfind('\n', csv.size() - 2) + 1);
  double t = 0, cells = 0, mean_t = 0, mean_age = 0, p50 = 0, p95 = 0, p99 = 0, max_age = 0;
  long long never = 0;
  ASSERT_EQ(std::sscanf(last.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lld", &t, &cells, &mean_t,
                        &mean_age, &p50, &p95, &p99, &max_age, &never),
            9);
  EXPECT_DOUBLE_EQ(t, 11.0);
  EXPECT_GT(cells, 190.0 * 190.0);
  EXPECT_NEAR(max_age, 11.0, 0.01);
  EXPECT_NEAR(p50, 10.0, 1.01);  // about half seen at 1 s
  EXPECT_GT(never, 0);
  const cv::Mat img = rec.ageImage(truth, 600.0);
  EXPECT_EQ(img.rows, 200);
  EXPECT_EQ(img.cols, 200);
}

}  // namespace
}  // namespace deltamap::sim
