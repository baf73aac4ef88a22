// The map exchange engine (daemon/exchange): dispatch, anti-entropy, refusals, restarts, quiet
// steady state, no allocation, and the passive mirror, with real DeltaMappers over a fake
// lossy multicast network (deterministic seeds).

#include "daemon/exchange/map_exchange.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <random>
#include <vector>

#include "core/grid/ray_tracer.h"
#include "daemon/exchange/exchange_config.h"
#include "daemon/exchange/map_mirror.h"
#include "deltamap/map_tiles_t.hpp"
#include "deltamap/tile_digest_t.hpp"
#include "deltamap/tile_request_t.hpp"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/tile_batch.h"
#include "hal/lcm/tile_codec.h"
#include "simulator/sim_hal/sim_network.h"
#include "tests/support/allocation_counter.h"

namespace deltamap::daemon {
namespace {

using core::CellState;
using core::DeltaMapper;
using core::GridGeometry;
using core::OccupancyGrid;
using core::Pose2;
using core::TimestampUs;
using TilesMsg = deltamap::map_tiles_t;

constexpr double kRes = 0.05;
constexpr int kWidth = 700;   // 22 tiles
constexpr int kHeight = 500;  // 16 tiles: 352 tiles, two digest ranges

// A 35 x 25 m hall: outer walls, an inner wall at y = 4 m closing a 4 m corridor where the
// robots stand, and blocks far away (beyond their 6 m laser) where the changes happen.
class TestWorld {
 public:
  TestWorld() : grid_(*GridGeometry::create({0, 0, 0}, kRes, kWidth, kHeight), options()) {
    fill(0, 0, 35, 25, false);
    fill(0, 0, 35, 0.2, true);
    fill(0, 24.8, 35, 25, true);
    fill(0, 0, 0.2, 25, true);
    fill(34.8, 0, 35, 25, true);
    fill(0, 4.0, 12, 4.3, true);
    for (double x = 1.0; x < 11.0; x += 2.5) fill(x, 1.6, x + 0.4, 2.0, true);  // pillars
    for (double x = 16.0; x < 33.0; x += 4.0) fill(x, 12.0, x + 2.0, 13.0, true);
  }
  static core::OccupancyGridOptions options() { return core::OccupancyGridOptions(); }
  void fill(double x0, double y0, double x1, double y1, bool occupied) {
    const auto& o = grid_.options();
    for (int cy = int(std::lround(y0 / kRes)); cy < int(std::lround(y1 / kRes)); ++cy)
      for (int cx = int(std::lround(x0 / kRes)); cx < int(std::lround(x1 / kRes)); ++cx)
        grid_.setLogOdds(grid_.geometry().linear({cx, cy}), occupied ? o.clamp_max : o.clamp_min);
  }
  core::Scan scan(const Pose2& T_world_laser, TimestampUs stamp, bool blind = false) const {
    core::Scan s;
    s.stamp_us = stamp;
    s.beam_count = 181;
    s.angle_min_rad = -M_PI / 2;
    s.angle_increment_rad = M_PI / 180;
    s.range_max_m = 6.0;
    for (int i = 0; i < s.beam_count; ++i) {
      const auto r = core::castRay(grid_, T_world_laser.x_m, T_world_laser.y_m,
                                   T_world_laser.theta_rad + s.angle(i), 6.0);
      const bool hit = r.hit && !blind;
      s.ranges_m[static_cast<std::size_t>(i)] = hit ? float(r.range_m) : 6.0f;
      s.flags[static_cast<std::size_t>(i)] = hit ? core::kBeamOk : core::kBeamOverflow;
    }
    return s;
  }
  const OccupancyGrid& grid() const { return grid_; }

 private:
  OccupancyGrid grid_;
};

const TestWorld& world() {
  static const TestWorld w;
  return w;
}

core::DeltaMapperOptions mapperOptions() {
  core::DeltaMapperOptions o;
  o.time_map.forgetting_time_s = 600.0;
  o.time_map.initial_value = 0.5;  // M0 is older than anything observed during the test
  return o;
}

// One robot: a DeltaMapper tracking at a fixed pose in the corridor, and its exchange.
struct Robot {
  int id = 0;
  Pose2 pose;
  std::unique_ptr<DeltaMapper> mapper;
  std::unique_ptr<MapExchange> exchange;
  TimestampUs last_scan_us = 0;
  bool blind = false;  // the team loop gives it no scans (a test drives them)

  // One scan at the robot's pose (keeps it tracking; blind: no returns, the tracker degrades).
  void scan(TimestampUs now_us, bool blind = false) {
    core::Odometry odom;
    odom.stamp_us = now_us;
    odom.pose = pose;
    mapper->onOdometry(odom);
    mapper->onScan(world().scan(pose, now_us, blind));
    last_scan_us = now_us;
  }
};

std::unique_ptr<Robot> makeRobot(int id, TimestampUs now_us,
                                 MapExchangeOptions options = MapExchangeOptions(),
                                 core::DeltaMapperOptions mapper_options = mapperOptions()) {
  auto r = std::make_unique<Robot>();
  r->id = id;
  r->pose = {2.0 + 1.5 * id, 3.0, 0.3 * id};
  auto mapper = DeltaMapper::create(mapper_options, world().grid());
  EXPECT_TRUE(mapper.isOk()) << mapper.status().toString();
  r->mapper = std::move(*mapper);
  core::Odometry odom;
  odom.stamp_us = now_us;
  odom.pose = r->pose;
  r->mapper->initialize(r->pose, odom);
  r->scan(now_us);
  EXPECT_EQ(r->mapper->estimate().state, core::TrackingState::kTracking);
  EXPECT_GT(r->mapper->estimate().quality, 0.5);
  options.robot_id = id;
  auto exchange = MapExchange::create(options, *r->mapper);
  EXPECT_TRUE(exchange.isOk()) << exchange.status().toString();
  r->exchange = std::move(*exchange);
  return r;
}

// Multicast between robots with per-copy loss and a fixed latency, from a seed; messages also
// loop back to their sender (as LCM multicast does). Every buffer is reserved up front, so the
// network itself never allocates in the steady state.
class FakeNetwork {
 public:
  static constexpr int kSlots = 8192;
  FakeNetwork(double loss, std::uint32_t seed, TimestampUs latency_us = 3000)
      : loss_(loss), rng_(seed), latency_us_(latency_us), slots_(kSlots) {}

  // Joins a member (robot id or any tag) and returns its index.
  int join() {
    pending_.emplace_back();
    pending_.back().reserve(kSlots);
    return static_cast<int>(pending_.size()) - 1;
  }
  void publish(int from, const OutgoingMessage& m, TimestampUs now_us) {
    ++published_[static_cast<std::size_t>(m.channel)];
    bytes_[static_cast<std::size_t>(m.channel)] += m.size;
    for (int to = 0; to < static_cast<int>(pending_.size()); ++to) {
      if (to != from && uniform_(rng_) < loss_) continue;
      if (count_ >= kSlots) {
        ++overflow_;
        continue;
      }
      const int slot = (head_ + count_) % kSlots;
      ++count_;
      Slot& s = slots_[static_cast<std::size_t>(slot)];
      s.channel = m.channel;
      s.size = m.size;
      std::copy(m.data, m.data + m.size, s.bytes.begin());
      s.deliver_us = now_us + latency_us_;
      s.to = to;
      s.live = true;
      pending_[static_cast<std::size_t>(to)].push_back(slot);
    }
  }
  // Hands every message due for `to` to f(channel, data, size).
  template <typename F>
  void deliver(int to, TimestampUs now_us, F&& f) {
    std::vector<int>& q = pending_[static_cast<std::size_t>(to)];
    std::size_t kept = 0;
    for (std::size_t i = 0; i < q.size(); ++i) {
      Slot& s = slots_[static_cast<std::size_t>(q[i])];
      if (s.deliver_us <= now_us) {
        f(s.channel, s.bytes.data(), s.size);
        s.live = false;
      } else {
        q[kept++] = q[i];
      }
    }
    q.resize(kept);
    while (count_ > 0 && !slots_[static_cast<std::size_t>(head_)].live) {
      head_ = (head_ + 1) % kSlots;
      --count_;
    }
  }
  std::uint64_t published(ExchangeChannel c) const {
    return published_[static_cast<std::size_t>(c)];
  }
  std::uint64_t bytes(ExchangeChannel c) const { return bytes_[static_cast<std::size_t>(c)]; }
  std::uint64_t overflow() const { return overflow_; }

 private:
  struct Slot {
    ExchangeChannel channel = ExchangeChannel::kTiles;
    std::size_t size = 0;
    std::array<std::uint8_t, 1400> bytes{};
    TimestampUs deliver_us = 0;
    int to = 0;
    bool live = false;
  };
  double loss_;
  std::mt19937 rng_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  TimestampUs latency_us_;
  std::vector<Slot> slots_;
  std::vector<std::vector<int>> pending_;
  int head_ = 0, count_ = 0;
  std::array<std::uint64_t, kExchangeChannelCount> published_{};
  std::array<std::uint64_t, kExchangeChannelCount> bytes_{};
  std::uint64_t overflow_ = 0;
};

// A team on a network: robots (each a network member) stepped in lockstep.
class Team {
 public:
  explicit Team(double loss, std::uint32_t seed) : net_(loss, seed) {}
  Robot& add(std::unique_ptr<Robot> robot) {
    robot_member_.push_back(net_.join());
    robots_.push_back(std::move(robot));
    return *robots_.back();
  }
  // Replaces robot i (a restart) keeping its network membership.
  void replace(std::size_t i, std::unique_ptr<Robot> robot) { robots_[i] = std::move(robot); }
  // One loop cycle of every robot at now_us; once a second each robot also scans (its
  // time-map decays, as on a robot; the changes lie beyond its laser's reach).
  void step() {
    const bool scan = (step_count_++ % 20) == 0;
    for (std::size_t i = 0; i < robots_.size(); ++i) {
      Robot& r = *robots_[i];
      const int member = robot_member_[i];
      if (scan && !r.blind) r.scan(now_us_);
      net_.deliver(member, now_us_, [&](ExchangeChannel c, const std::uint8_t* d, std::size_t n) {
        r.exchange->onMessage(c, d, n, now_us_, r.mapper.get());
      });
      r.exchange->poll(r.mapper.get(), now_us_);
      r.exchange->drain([&](const OutgoingMessage& m) { net_.publish(member, m, now_us_); });
    }
    now_us_ += kStepUs;
  }
  // Steps until every map holds the same tri-state in every cell (true) or max_s passed.
  bool runUntilConverged(double max_s, double* took_s = nullptr) {
    const TimestampUs start = now_us_;
    while (now_us_ - start < core::secondsToUs(max_s)) {
      step();
      if (step_count_ % 5 == 0 && converged()) {
        if (took_s != nullptr) *took_s = core::usToSeconds(now_us_ - start);
        return true;
      }
    }
    return false;
  }
  void runFor(double seconds) {
    const TimestampUs end = now_us_ + core::secondsToUs(seconds);
    while (now_us_ < end) step();
  }
  bool converged() const {
    for (std::size_t i = 1; i < robots_.size(); ++i) {
      if (differingCells(*robots_[0], *robots_[i]) != 0) return false;
    }
    return true;
  }
  static std::int64_t differingCells(const Robot& a, const Robot& b) {
    const OccupancyGrid& ma = a.mapper->map();
    const OccupancyGrid& mb = b.mapper->map();
    std::int64_t n = 0;
    for (std::int64_t i = 0; i < ma.geometry().cellCount(); ++i) n += ma.state(i) != mb.state(i);
    return n;
  }
  Robot& robot(std::size_t i) { return *robots_[i]; }
  std::size_t size() const { return robots_.size(); }
  FakeNetwork& net() { return net_; }
  TimestampUs now() const { return now_us_; }
  static constexpr TimestampUs kStepUs = 50000;  // a 20 Hz loop

 private:
  FakeNetwork net_;
  std::vector<std::unique_ptr<Robot>> robots_;
  std::vector<int> robot_member_;
  TimestampUs now_us_ = 10000000;
  std::int64_t step_count_ = 0;
};

// A change seen by `robot` (as a merged Δ-map would leave it): a block of cells set to
// `occupied` with a fresh time value, entering through a peer tile of an outside robot so the
// mapper marks the tiles dirty exactly as applyJob does. Returns the cells changed.
// Allocation-free after the first call with the largest window.
std::int64_t changeMap(Robot* robot, const core::CellWindow& w, bool occupied) {
  static std::vector<std::int16_t> log_odds(64 * 64);
  static std::vector<std::uint8_t> times(64 * 64);
  const auto& o = robot->mapper->map().options();
  const std::size_t n = static_cast<std::size_t>(w.width() * w.height());
  EXPECT_LE(n, log_odds.size());
  std::fill(log_odds.begin(), log_odds.begin() + static_cast<std::ptrdiff_t>(n),
            occupied ? o.clamp_max : o.clamp_min);
  std::fill(times.begin(), times.begin() + static_cast<std::ptrdiff_t>(n), 255);
  core::PeerTile tile;
  tile.window = w;
  tile.log_odds = log_odds.data();
  tile.time_quantized = times.data();
  core::PeerTileOutcome outcome;
  EXPECT_TRUE(robot->mapper->onPeerTile(tile, &outcome).isOk());
  return outcome.state_changes;
}

// A container put down at (20, 18) m: 40 x 30 cells across four tiles.
const core::CellWindow kChange{390, 350, 430, 380};

bool holdsChange(const Robot& r, const core::CellWindow& w, CellState state) {
  const GridGeometry& g = r.mapper->map().geometry();
  for (int y = w.y0; y < w.y1; ++y)
    for (int x = w.x0; x < w.x1; ++x)
      if (r.mapper->map().state(g.linear({x, y})) != state) return false;
  return true;
}

std::uint64_t refused(const MapExchange& e, RefuseReason reason) {
  return e.counters().refused[static_cast<std::size_t>(reason)];
}

Team makeTeam(int robots, double loss, std::uint32_t seed) {
  Team team(loss, seed);
  for (int i = 0; i < robots; ++i) team.add(makeRobot(i, team.now()));
  return team;
}

// ---------------------------------------------------------------------------------------------

TEST(MapExchangeTest, RefusesInvalidOptionsAndTileSizes) {
  MapExchangeOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.robot_id = 256;
  EXPECT_FALSE(o.validate().isOk());
  o = MapExchangeOptions();
  o.digest_max_interval_s = 0.5;  // below the minimum
  EXPECT_FALSE(o.validate().isOk());
  o = MapExchangeOptions();
  o.max_request_tiles = 321;
  EXPECT_FALSE(o.validate().isOk());
  core::DeltaMapperOptions m = mapperOptions();
  m.tile_size_cells = 16;
  auto mapper = DeltaMapper::create(m, world().grid());
  ASSERT_TRUE(mapper.isOk());
  EXPECT_FALSE(MapExchange::create(MapExchangeOptions(), **mapper).isOk());
}

TEST(MapExchangeTest, ConfigVisitorReadsAndPrintsTheSameKeys) {
  MapExchangeOptions o;
  o.digest_max_interval_s = 20.0;
  o.disagreement_reply = "ties";
  const std::string text = printMapExchangeOptions(o);
  MapExchangeOptions back;
  ASSERT_TRUE(readMapExchangeOptions(YAML::Load(text), "test", &back).isOk()) << text;
  EXPECT_EQ(back.digest_max_interval_s, 20.0);
  EXPECT_EQ(back.disagreement_reply, "ties");
  EXPECT_EQ(MapExchangeOptions().disagreement_reply, "none");
  MapExchangeOptions wrong;
  wrong.disagreement_reply = "sometimes";
  EXPECT_FALSE(wrong.validate().isOk());
  const core::Status bad = readMapExchangeOptions(YAML::Load("max_peerz: 3"), "test", &back);
  EXPECT_FALSE(bad.isOk());
  EXPECT_NE(bad.message().find("max_peerz"), std::string::npos) << bad.message();
}

TEST(MapExchangeTest, ADispatchReachesEveryRobotAndFitsOneFrame) {
  Team team = makeTeam(3, 0.0, 1);
  Robot& a = team.robot(0);
  ASSERT_EQ(changeMap(&a, kChange, true), 40 * 30);
  a.exchange->afterMapChange(a.mapper.get(), team.now());
  EXPECT_EQ(a.exchange->counters().dispatches, 1u);
  EXPECT_EQ(a.exchange->counters().tiles_dispatched, 4u);
  EXPECT_EQ(a.mapper->dirtyTiles().dirtyCount(), 0);
  // The batch is one message, within one Ethernet frame.
  ASSERT_EQ(a.exchange->pending(), 1);
  OutgoingMessage m;
  ASSERT_TRUE(a.exchange->pop(&m));
  EXPECT_EQ(m.channel, ExchangeChannel::kTiles);
  EXPECT_STREQ(m.channel_name, "DELTAMAP_TILES");
  EXPECT_LE(m.size, static_cast<std::size_t>(TilesMsg::MAX_ENCODED_BYTES));
  TilesMsg decoded;
  ASSERT_TRUE(hal::checkedDecode(m.data, m.size, &decoded).isOk());
  EXPECT_EQ(decoded.tile_count, 4);
  EXPECT_EQ(decoded.tracking_state, +TilesMsg::TRACKING_OK);
  EXPECT_GT(decoded.match_quality, 0.5f);
  EXPECT_EQ(decoded.header.sender_id, 0);
  team.net().publish(0, m, team.now());
  team.step();
  team.step();
  for (std::size_t i = 1; i < team.size(); ++i) {
    EXPECT_TRUE(holdsChange(team.robot(i), kChange, CellState::kOccupied)) << i;
    EXPECT_EQ(team.robot(i).exchange->counters().tiles_received, 4u);
    // They forward what changed their maps (a new version of their own tiles).
    EXPECT_GE(team.robot(i).exchange->counters().tiles_dispatched, 4u);
  }
  EXPECT_TRUE(team.converged());
  // Our own message came back through the multicast loop and was refused.
  EXPECT_GE(refused(*a.exchange, RefuseReason::kOwnMessage), 1u);
}

// The acceptance test of the issue: one robot's change reaches every map cell for cell, under
// 0 %, 30 % and 50 % loss of every multicast copy, through anti-entropy (digests, requests,
// resends). The time it takes is printed (simulated seconds; the loop runs at 20 Hz).
class MapExchangeLossTest : public ::testing::TestWithParam<double> {};

TEST_P(MapExchangeLossTest, OneRobotsChangeConvergesCellForCell) {
  const double loss = GetParam();
  // Two robots (a lost dispatch must come back through digests and requests) and three (peers
  // also forward what changed their maps).
  for (std::uint32_t seed : {3u, 4u, 5u, 6u}) {
    const int robots = seed % 2 == 0 ? 2 : 3;
    Team team = makeTeam(robots, loss, seed);
    Robot& a = team.robot(0);
    ASSERT_GT(changeMap(&a, kChange, true), 0);
    a.exchange->afterMapChange(a.mapper.get(), team.now());
    double took_s = -1.0;
    ASSERT_TRUE(team.runUntilConverged(120.0, &took_s))
        << "loss " << loss << " seed " << seed << ": "
        << Team::differingCells(team.robot(0), team.robot(1)) << " cells differ";
    for (std::size_t i = 0; i < team.size(); ++i) {
      EXPECT_TRUE(holdsChange(team.robot(i), kChange, CellState::kOccupied));
    }
    std::printf(
        "%d robots, loss %.0f %% seed %u: converged after %.2f s, %llu tile / %llu digest / %llu "
        "request messages\n",
        robots, 100 * loss, seed, took_s,
        static_cast<unsigned long long>(team.net().published(ExchangeChannel::kTiles)),
        static_cast<unsigned long long>(team.net().published(ExchangeChannel::kDigest)),
        static_cast<unsigned long long>(team.net().published(ExchangeChannel::kTileRequest)));
    // A removal afterwards (the container taken away again) converges too.
    team.runFor(30.0);
    Robot& b = team.robot(1);
    ASSERT_GT(changeMap(&b, kChange, false), 0);
    b.exchange->afterMapChange(b.mapper.get(), team.now());
    ASSERT_TRUE(team.runUntilConverged(120.0, &took_s)) << "removal, loss " << loss;
    for (std::size_t i = 0; i < team.size(); ++i) {
      EXPECT_TRUE(holdsChange(team.robot(i), kChange, CellState::kFree));
    }
    std::printf("%d robots, loss %.0f %% seed %u: removal converged after %.2f s\n", robots,
                100 * loss, seed, took_s);
    EXPECT_EQ(team.net().overflow(), 0u);
  }
}

INSTANTIATE_TEST_SUITE_P(Loss, MapExchangeLossTest, ::testing::Values(0.0, 0.3, 0.5),
                         [](const ::testing::TestParamInfo<double>& info) {
                           return "Loss" + std::to_string(static_cast<int>(info.param * 100));
                         });

TEST(MapExchangeTest, GoesQuietWhenNothingChanges) {
  Team team = makeTeam(3, 0.3, 7);
  Robot& a = team.robot(0);
  changeMap(&a, kChange, true);
  a.exchange->afterMapChange(a.mapper.get(), team.now());
  ASSERT_TRUE(team.runUntilConverged(120.0));
  team.runFor(60.0);  // the last requests and answers settle; digest intervals grow
  const std::uint64_t tiles0 = team.net().published(ExchangeChannel::kTiles);
  const std::uint64_t requests0 = team.net().published(ExchangeChannel::kTileRequest);
  const std::uint64_t digests0 = team.net().published(ExchangeChannel::kDigest);
  const double quiet_s = 600.0;
  team.runFor(quiet_s);
  EXPECT_EQ(team.net().published(ExchangeChannel::kTiles), tiles0);
  EXPECT_EQ(team.net().published(ExchangeChannel::kTileRequest), requests0);
  // Digests only, at the longest interval: 3 robots x 2 ranges per 8 s.
  const std::uint64_t digests = team.net().published(ExchangeChannel::kDigest) - digests0;
  const double per_s = digests / quiet_s;
  std::printf("quiet team: %llu digest messages in %.0f s (%.3f per s)\n",
              static_cast<unsigned long long>(digests), quiet_s, per_s);
  EXPECT_LE(digests, static_cast<std::uint64_t>(3 * 2 * (quiet_s / 8.0 + 1)));
  EXPECT_GT(digests, 0u);
  for (std::size_t i = 0; i < team.size(); ++i)
    EXPECT_EQ(team.robot(i).exchange->missingTiles(), 0);
}

TEST(MapExchangeTest, ALateJoinerCatchesUp) {
  Team team(0.3, 11);
  team.add(makeRobot(0, team.now()));
  team.add(makeRobot(1, team.now()));
  Robot& a = team.robot(0);
  changeMap(&a, kChange, true);
  a.exchange->afterMapChange(a.mapper.get(), team.now());
  ASSERT_TRUE(team.runUntilConverged(120.0));
  team.runFor(120.0);  // long quiet: digests at their longest interval
  // Robot 2 starts from the prior map, knowing nothing of the team.
  team.add(makeRobot(2, team.now()));
  EXPECT_FALSE(team.converged());
  double took_s = 0.0;
  ASSERT_TRUE(team.runUntilConverged(120.0, &took_s));
  EXPECT_TRUE(holdsChange(team.robot(2), kChange, CellState::kOccupied));
  EXPECT_GT(team.robot(2).exchange->counters().requests_sent, 0u);
  std::printf("late joiner caught up after %.2f s\n", took_s);
}

TEST(MapExchangeTest, ARestartedRobotCatchesUpAndItsNewVersionsAreFetched) {
  Team team = makeTeam(3, 0.3, 13);
  // Several changes by robot 1, so its tile versions climb.
  Robot& b = team.robot(1);
  for (int k = 0; k < 5; ++k) {
    changeMap(&b, {100 + 40 * k, 300, 130 + 40 * k, 320}, k % 2 == 0);
    b.exchange->afterMapChange(b.mapper.get(), team.now());
    ASSERT_TRUE(team.runUntilConverged(120.0));
  }
  // Robot 1 restarts from an old snapshot: the prior map, seq 0, versions 0 again. Meanwhile
  // robot 0 changed the map.
  team.replace(1, makeRobot(1, team.now()));
  Robot& a = team.robot(0);
  changeMap(&a, kChange, true);
  a.exchange->afterMapChange(a.mapper.get(), team.now());
  double took_s = 0.0;
  ASSERT_TRUE(team.runUntilConverged(180.0, &took_s));
  EXPECT_TRUE(holdsChange(team.robot(1), kChange, CellState::kOccupied));
  std::printf("restarted robot caught up after %.2f s\n", took_s);
  // Its new changes carry low versions again (1, 2...): the others noticed the restart and
  // fetch them anyway.
  EXPECT_GE(team.robot(0).exchange->counters().peer_restarts, 1u);
  Robot& b2 = team.robot(1);
  const core::CellWindow removal{110, 300, 120, 320};
  ASSERT_GT(changeMap(&b2, removal, false), 0);
  b2.exchange->afterMapChange(b2.mapper.get(), team.now());
  ASSERT_TRUE(team.runUntilConverged(120.0));
  EXPECT_TRUE(holdsChange(team.robot(0), removal, CellState::kFree));
  EXPECT_TRUE(holdsChange(team.robot(2), removal, CellState::kFree));
}

TEST(MapExchangeTest, ARestartWhoseFirstMessagesWereLostIsStillNoticed) {
  Team team = makeTeam(2, 0.0, 17);
  Robot& b = team.robot(1);
  for (int k = 0; k < 4; ++k) {
    changeMap(&b, {100 + 40 * k, 300, 130 + 40 * k, 320}, true);
    b.exchange->afterMapChange(b.mapper.get(), team.now());
    ASSERT_TRUE(team.runUntilConverged(60.0));
  }
  team.runFor(200.0);  // many digests: robot 1's digest seq is far above 64
  // Restart robot 1 and throw away its first messages (seq 0 of the tile and digest channels).
  team.replace(1, makeRobot(1, team.now()));
  Robot& b2 = team.robot(1);
  const core::CellWindow addition{600, 100, 620, 120};
  ASSERT_GT(changeMap(&b2, addition, true), 0);
  b2.exchange->afterMapChange(b2.mapper.get(), team.now());
  b2.exchange->poll(b2.mapper.get(), team.now() + 2000000);  // its first digests
  OutgoingMessage m;
  int dropped = 0;
  while (b2.exchange->pop(&m)) ++dropped;
  EXPECT_GE(dropped, 3);
  ASSERT_TRUE(team.runUntilConverged(120.0));
  EXPECT_TRUE(holdsChange(team.robot(0), addition, CellState::kOccupied));
  EXPECT_GE(team.robot(0).exchange->counters().peer_restarts, 1u);
}

// Without forwards only the originator sends (and advertises) a change: the others merge it
// but neither dispatch it nor give their tiles a new version; lost copies come back through the
// originator's digests.
TEST(MapExchangeTest, WithoutForwardsOnlyTheOriginatorSendsAChange) {
  for (double loss : {0.0, 0.5}) {
    Team team(loss, 47);
    MapExchangeOptions o;
    o.forward_peer_changes = false;
    for (int i = 0; i < 3; ++i) team.add(makeRobot(i, team.now(), o));
    Robot& a = team.robot(0);
    ASSERT_GT(changeMap(&a, kChange, true), 0);
    a.exchange->afterMapChange(a.mapper.get(), team.now());
    ASSERT_TRUE(team.runUntilConverged(120.0)) << "loss " << loss;
    for (std::size_t i = 1; i < team.size(); ++i) {
      const Robot& r = team.robot(i);
      EXPECT_EQ(r.exchange->counters().tiles_dispatched, 0u);
      EXPECT_GT(r.exchange->counters().cells_changed, 0u);
      for (int t = 0; t < r.mapper->dirtyTiles().tileCount(); ++t) {
        EXPECT_EQ(r.mapper->dirtyTiles().version(t), 0u);
      }
    }
  }
}

// Two robots observed a block at the same moment (equal 8-bit time values) but only one saw it
// gone. The join keeps the larger log-odds on a tie, so the robot that still has the block keeps
// it; unless it answers (disagreement_reply "ties" or "all"; the default "none" does not), the
// other learns it lost the tie only when that tile is sent again, and until then the maps differ.
TEST(MapExchangeTest, ARobotThatWinsTheJoinAnswersSoTiesConverge) {
  const core::CellWindow block{320, 240, 360, 260};  // the block at x 16-18 m, y 12-13 m
  for (const char* reply : {"ties", "all", "none"}) {
    Team team(0.0, 31);
    MapExchangeOptions o;
    o.disagreement_reply = reply;
    team.add(makeRobot(0, team.now(), o));
    team.add(makeRobot(1, team.now(), o));
    Robot& a = team.robot(0);
    Robot& b = team.robot(1);
    a.blind = b.blind = true;  // no scans: no decay, the tie stays a tie
    ASSERT_TRUE(holdsChange(a, block, CellState::kOccupied));
    ASSERT_GT(changeMap(&a, block, false), 0);  // a: gone, observed now
    ASSERT_EQ(changeMap(&b, block, true), 0);   // b: still there, observed now
    a.exchange->afterMapChange(a.mapper.get(), team.now());
    const bool replies = std::string(reply) != "none";
    const bool converged = team.runUntilConverged(60.0);
    EXPECT_EQ(converged, replies) << reply;
    if (replies) {
      EXPECT_GE(b.exchange->counters().disagreement_replies, 1u);
      EXPECT_TRUE(holdsChange(a, block, CellState::kOccupied));  // the join's winner
    } else {
      EXPECT_EQ(b.exchange->counters().disagreement_replies, 0u);
      EXPECT_EQ(Team::differingCells(a, b), block.width() * block.height());
    }
  }
}

// Our time value newer than the peer's (our rays crossed the cells later) but our map differs:
// with "ties" we do not answer (our own Δ-mapping settles it, or the peer's newer evidence
// comes later); with "all" we do, and the peer takes our cells.
TEST(MapExchangeTest, NewerDisagreeingCellsAreAnsweredOnlyWithAll) {
  const core::CellWindow block{320, 240, 360, 260};
  for (const char* reply : {"ties", "all"}) {
    Team team(0.0, 37);
    MapExchangeOptions o;
    o.disagreement_reply = reply;
    team.add(makeRobot(0, team.now(), o));
    team.add(makeRobot(1, team.now(), o));
    Robot& a = team.robot(0);
    Robot& b = team.robot(1);
    a.blind = b.blind = true;
    // a saw the block gone; 20 s later b refreshed its (old) block: b's value is newer.
    ASSERT_GT(changeMap(&a, block, false), 0);
    for (int k = 1; k <= 200; ++k) a.scan(team.now() + k * 100000);
    for (int k = 1; k <= 200; ++k) b.scan(team.now() + k * 100000);
    ASSERT_EQ(changeMap(&b, block, true), 0);
    a.exchange->afterMapChange(a.mapper.get(), team.now() + 20000000);
    team.runFor(30.0);
    const bool all = std::string(reply) == "all";
    EXPECT_EQ(team.converged(), all) << reply;
    EXPECT_EQ(b.exchange->counters().disagreement_replies > 0, all) << reply;
  }
}

TEST(MapExchangeTest, ALostRobotDispatchesNothingAndKeepsItsDirtyTiles) {
  Team team = makeTeam(2, 0.0, 19);
  Robot& a = team.robot(0);
  a.blind = true;
  // Blind scans (no returns): the tracker cannot match and reports itself lost.
  for (int k = 1; k <= 8; ++k) a.scan(team.now() + k * 100000, true);
  ASSERT_NE(a.mapper->estimate().state, core::TrackingState::kTracking);
  changeMap(&a, kChange, true);
  a.exchange->afterMapChange(a.mapper.get(), team.now());
  team.runFor(10.0);
  EXPECT_EQ(a.exchange->counters().channel[0].messages_sent, 0u);
  EXPECT_EQ(a.exchange->counters().digests_sent, 0u);
  EXPECT_GT(a.exchange->counters().dispatches_held, 0u);
  EXPECT_EQ(a.mapper->dirtyTiles().dirtyCount(), 4);
  EXPECT_FALSE(holdsChange(team.robot(1), kChange, CellState::kOccupied));
  // Tracking again (good scans): the held tiles go out.
  for (int k = 1; k <= 6; ++k) a.scan(team.now() + k * 100000);
  ASSERT_EQ(a.mapper->estimate().state, core::TrackingState::kTracking);
  a.blind = false;
  ASSERT_TRUE(team.runUntilConverged(10.0));
  EXPECT_TRUE(holdsChange(team.robot(1), kChange, CellState::kOccupied));
}

// Figures: how long a change takes to reach every map over deltamap-sim's network model
// (sim::SimNetwork: multicast, 5 ms latency + up to 2 ms jitter as config/test1.yaml, per-copy
// loss), with the loop at the simulator's scan rate (10 Hz). 3 robots, 24 changes (additions
// and removals at random places, 30 s apart) per loss rate. Printed; the test asserts that every
// change reaches every map within 60 s.
TEST(MapExchangeFiguresTest, TimeForAChangeToReachEveryMapOverTheSimulatedNetwork) {
  for (double loss : {0.0, 0.3, 0.5}) {
    sim::SimNetworkOptions no;
    no.default_link.latency_s = 0.005;
    no.default_link.jitter_s = 0.002;
    no.default_link.loss_probability = loss;
    sim::SimNetwork net(no, 3, 41);
    TimestampUs now = 10000000;
    std::vector<std::unique_ptr<Robot>> robots;
    for (int i = 0; i < 3; ++i) robots.push_back(makeRobot(i, now));
    std::vector<sim::NetworkMessage> inbox;
    std::int64_t steps = 0;
    const auto step = [&] {
      for (int i = 0; i < 3; ++i) {
        Robot& r = *robots[static_cast<std::size_t>(i)];
        if (steps % 10 == 0) r.scan(now);
        net.receive(i, now, &inbox);
        for (const sim::NetworkMessage& m : inbox) {
          r.exchange->onMessage(m.channel.c_str(), m.bytes.data(), m.bytes.size(), now,
                                r.mapper.get());
        }
        r.exchange->poll(r.mapper.get(), now);
        r.exchange->drain([&](const OutgoingMessage& m) {
          net.broadcast(i, m.channel_name, m.data, m.size, now);
        });
      }
      ++steps;
      now += 100000;
    };
    std::mt19937 rng(43);
    std::vector<double> took;
    for (int k = 0; k < 24; ++k) {
      Robot& r = *robots[static_cast<std::size_t>(k % 3)];
      // A 1.2 m x 0.8 m container somewhere in the open hall (x 13-33 m, y 5-23 m).
      const int x0 = 260 + static_cast<int>(rng() % 380), y0 = 100 + static_cast<int>(rng() % 340);
      const core::CellWindow w{x0, y0, x0 + 24, y0 + 16};
      const bool occupied = !holdsChange(r, w, CellState::kOccupied);
      if (changeMap(&r, w, occupied) == 0) continue;
      r.exchange->afterMapChange(r.mapper.get(), now);
      const TimestampUs start = now;
      const CellState want = occupied ? CellState::kOccupied : CellState::kFree;
      bool reached = false;
      while (!reached && now - start <= 60000000) {
        step();
        reached = true;
        for (const auto& other : robots) reached = reached && holdsChange(*other, w, want);
      }
      EXPECT_TRUE(reached) << "loss " << loss << " change " << k;
      took.push_back(core::usToSeconds(now - start));
      for (int i = 0; i < 300; ++i) step();  // 30 s until the next change
    }
    std::sort(took.begin(), took.end());
    double sum = 0.0;
    for (double t : took) sum += t;
    std::uint64_t bytes = 0;
    for (const auto& r : robots) {
      for (const ChannelCounters& c : r->exchange->counters().channel) bytes += c.bytes_sent;
    }
    std::printf(
        "simulated network, loss %.0f %%: %zu changes reached all 3 maps in mean %.2f s, median "
        "%.2f s, max %.2f s (loop 10 Hz, 5+2 ms latency); %llu bytes sent in %.0f s\n",
        100 * loss, took.size(), sum / std::max<std::size_t>(1, took.size()),
        took.empty() ? 0.0 : took[took.size() / 2], took.empty() ? 0.0 : took.back(),
        static_cast<unsigned long long>(bytes), core::usToSeconds(now - 10000000));
    RecordProperty("mean_s_loss_" + std::to_string(static_cast<int>(100 * loss)),
                   std::to_string(sum / std::max<std::size_t>(1, took.size())));
  }
}

// ---- Refusals --------------------------------------------------------------------------------

// Encodes a message into bytes.
template <typename M>
std::vector<std::uint8_t> encode(const M& m) {
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(m.getEncodedSize()));
  EXPECT_EQ(m.encode(bytes.data(), 0, static_cast<int>(bytes.size())),
            static_cast<int>(bytes.size()));
  return bytes;
}

// A valid batch from robot `sender` with one tile (tile 12, 11: inside kChange) all occupied.
TilesMsg occupiedBatch(int sender, std::int64_t seq, const GridGeometry& g) {
  core::OccupancyGrid map(g, core::OccupancyGridOptions());
  core::TimeMap time(g, core::TimeMapOptions());  // fresh
  for (std::int64_t i = 0; i < g.cellCount(); ++i) map.setLogOdds(i, map.options().clamp_max);
  hal::TileCodec codec;
  hal::TileEntry entry;
  EXPECT_TRUE(codec.encodeTile(map, time, 12, 11, 3, &entry));
  hal::TileBatchBuilder builder;
  deltamap::header_t h{};
  h.schema_version = deltamap::header_t::SCHEMA_VERSION;
  h.sender_id = sender;
  h.seq = seq;
  h.stamp_us = 5;
  builder.reset(h, hal::toWireGeometry(g), TilesMsg::TRACKING_OK, 0.9f);
  EXPECT_TRUE(builder.add(entry));
  return builder.message();
}

TEST(MapExchangeTest, RefusesAndCountsEveryReasonAndMergesNothing) {
  auto r = makeRobot(0, 1000000);
  MapExchange& e = *r->exchange;
  DeltaMapper* mapper = r->mapper.get();
  const GridGeometry& g = mapper->map().geometry();
  const core::CellWindow tile_w = hal::tileWindow(g, 12, 11);
  TimestampUs now = 2000000;
  auto send = [&](ExchangeChannel c, const std::vector<std::uint8_t>& bytes) {
    e.onMessage(c, bytes.data(), bytes.size(), now, mapper);
    now += 1000;
  };
  auto unchanged = [&] { return !holdsChange(*r, tile_w, CellState::kOccupied); };
  const TilesMsg good = occupiedBatch(5, 10, g);

  // Unknown channel.
  const std::vector<std::uint8_t> good_bytes = encode(good);
  e.onMessage("DELTAMAP_TILEZ", good_bytes.data(), good_bytes.size(), now, mapper);
  EXPECT_EQ(refused(e, RefuseReason::kUnknownChannel), 1u);
  // Malformed: garbage, truncation, a zero-length message, on every channel.
  std::vector<std::uint8_t> garbage(200, 0x5a);
  for (int c = 0; c < kExchangeChannelCount; ++c) {
    send(static_cast<ExchangeChannel>(c), garbage);
    send(static_cast<ExchangeChannel>(c), {});
  }
  std::vector<std::uint8_t> cut(good_bytes.begin(), good_bytes.end() - 7);
  send(ExchangeChannel::kTiles, cut);
  EXPECT_EQ(refused(e, RefuseReason::kMalformed), 7u);
  // Bad crc (a valid frame, the tile's checksum wrong).
  TilesMsg bad_crc = good;
  bad_crc.raw_crc32[0] ^= 0x100;
  send(ExchangeChannel::kTiles, encode(bad_crc));
  EXPECT_EQ(refused(e, RefuseReason::kCrc), 1u);
  // A compressed payload that does not inflate (malformed).
  TilesMsg bad_zlib = good;
  bad_zlib.header.seq = 11;
  ASSERT_EQ(bad_zlib.encoding[0], +TilesMsg::ENCODING_ZLIB);
  bad_zlib.payload[bad_zlib.payload_bytes / 2] ^= 0xff;
  bad_zlib.payload[2] ^= 0xff;
  send(ExchangeChannel::kTiles, encode(bad_zlib));
  EXPECT_EQ(refused(e, RefuseReason::kMalformed) + refused(e, RefuseReason::kCrc), 9u);
  // Foreign geometry: a map 5 cm off, and one of another size.
  TilesMsg foreign = good;
  foreign.header.seq = 12;
  foreign.geometry.origin_x_m += 0.05;
  send(ExchangeChannel::kTiles, encode(foreign));
  deltamap::tile_digest_t digest{};
  digest.header = good.header;
  digest.geometry = good.geometry;
  digest.geometry.width_cells = 704;
  digest.total_tiles = 22 * 16;
  digest.entry_count = 1;
  digest.versions = {9};
  send(ExchangeChannel::kDigest, encode(digest));
  EXPECT_EQ(refused(e, RefuseReason::kForeignGeometry), 2u);
  // Our own message.
  TilesMsg own = good;
  own.header.sender_id = 0;
  send(ExchangeChannel::kTiles, encode(own));
  EXPECT_EQ(refused(e, RefuseReason::kOwnMessage), 1u);
  // Not tracking: lost, and tracking with a poor quality, and a POOR state.
  TilesMsg lost = good;
  lost.header.seq = 20;
  lost.tracking_state = TilesMsg::TRACKING_LOST;
  send(ExchangeChannel::kTiles, encode(lost));
  TilesMsg poor = good;
  poor.header.seq = 21;
  poor.match_quality = 0.2f;
  send(ExchangeChannel::kTiles, encode(poor));
  TilesMsg poor_state = good;
  poor_state.header.seq = 22;
  poor_state.tracking_state = TilesMsg::TRACKING_POOR;
  send(ExchangeChannel::kTiles, encode(poor_state));
  EXPECT_EQ(refused(e, RefuseReason::kSenderNotTracking), 3u);
  // Duplicate and out-of-order seq (seq 22 was the last accepted from robot 5).
  TilesMsg dup = good;
  dup.header.seq = 22;
  send(ExchangeChannel::kTiles, encode(dup));
  EXPECT_EQ(refused(e, RefuseReason::kDuplicateSeq), 1u);
  TilesMsg old = good;
  old.header.seq = 15;
  send(ExchangeChannel::kTiles, encode(old));
  EXPECT_EQ(refused(e, RefuseReason::kOutOfOrderSeq), 1u);
  // Requests: not for us; too soon after the previous one.
  deltamap::tile_request_t request{};
  request.header = good.header;
  request.header.sender_id = 6;
  request.target_id = 3;
  request.tile_count = 1;
  request.tile_index = {5};
  send(ExchangeChannel::kTileRequest, encode(request));
  EXPECT_EQ(refused(e, RefuseReason::kNotForUs), 1u);
  request.target_id = 0;
  request.header.seq = 1;
  send(ExchangeChannel::kTileRequest, encode(request));
  request.header.seq = 2;
  send(ExchangeChannel::kTileRequest, encode(request));  // 1 ms later
  EXPECT_EQ(refused(e, RefuseReason::kRateLimited), 1u);
  EXPECT_EQ(e.counters().requests_answered, 1u);
  // A request for a tile beyond our map.
  now += 1000000;
  request.header.seq = 3;
  request.tile_index = {352};
  send(ExchangeChannel::kTileRequest, encode(request));
  EXPECT_EQ(refused(e, RefuseReason::kForeignGeometry), 3u);
  EXPECT_TRUE(unchanged());
  EXPECT_EQ(e.counters().batches_accepted, 0u);
  EXPECT_EQ(e.counters().tiles_received, 0u);
  // Finally a good batch is merged: the refusals did not poison the sender's state.
  TilesMsg fine = good;
  fine.header.seq = 30;
  send(ExchangeChannel::kTiles, encode(fine));
  EXPECT_EQ(e.counters().batches_accepted, 1u);
  EXPECT_TRUE(holdsChange(*r, tile_w, CellState::kOccupied));
}

TEST(MapExchangeTest, RefusesTooManyPeersAndMapsItsRoleDoesNotTake) {
  MapExchangeOptions o;
  o.max_peers = 1;
  auto r = makeRobot(0, 1000000, o);
  const GridGeometry& g = r->mapper->map().geometry();
  const auto one = encode(occupiedBatch(5, 0, g));
  const auto two = encode(occupiedBatch(6, 0, g));
  r->exchange->onMessage(ExchangeChannel::kTiles, one.data(), one.size(), 2000000, r->mapper.get());
  r->exchange->onMessage(ExchangeChannel::kTiles, two.data(), two.size(), 2000000, r->mapper.get());
  EXPECT_EQ(refused(*r->exchange, RefuseReason::kTooManyPeers), 1u);
  EXPECT_EQ(r->exchange->peerCount(), 1);
  core::DeltaMapperOptions m = mapperOptions();
  m.accept_peer_maps = false;
  auto deaf = makeRobot(1, 1000000, MapExchangeOptions(), m);
  deaf->exchange->onMessage(ExchangeChannel::kTiles, one.data(), one.size(), 2000000,
                            deaf->mapper.get());
  EXPECT_EQ(refused(*deaf->exchange, RefuseReason::kRoleIgnoresMaps), 1u);
  EXPECT_FALSE(holdsChange(*deaf, hal::tileWindow(g, 12, 11), CellState::kOccupied));
}

TEST(MapExchangeTest, DigestsDescribeEveryTileInRangesOf320) {
  auto r = makeRobot(0, 1000000);
  changeMap(r.get(), kChange, true);
  r->exchange->afterMapChange(r->mapper.get(), 1000000);
  OutgoingMessage m;
  while (r->exchange->pop(&m)) {
  }
  r->exchange->poll(r->mapper.get(), 3000000);  // the digest interval (1 s) has passed
  std::vector<deltamap::tile_digest_t> digests;
  while (r->exchange->pop(&m)) {
    ASSERT_EQ(m.channel, ExchangeChannel::kDigest);
    deltamap::tile_digest_t d;
    ASSERT_TRUE(hal::checkedDecode(m.data, m.size, &d).isOk());
    EXPECT_LE(m.size, 1400u);
    digests.push_back(d);
  }
  ASSERT_EQ(digests.size(), 2u);
  EXPECT_EQ(digests[0].first_tile, 0);
  EXPECT_EQ(digests[0].entry_count, 320);
  EXPECT_EQ(digests[1].first_tile, 320);
  EXPECT_EQ(digests[1].entry_count, 32);
  int changed = 0;
  for (const auto& d : digests)
    for (std::int32_t v : d.versions) changed += v > 0;
  EXPECT_EQ(changed, 4);  // the four tiles of the change, version 1
}

TEST(MapExchangeTest, SteadyStateAllocatesNothing) {
  Team team = makeTeam(3, 0.3, 23);
  // Warm up: a change converges, every path (dispatch, forward, digest, request, resend,
  // refusal of own messages) has run once.
  Robot& a = team.robot(0);
  changeMap(&a, kChange, true);
  a.exchange->afterMapChange(a.mapper.get(), team.now());
  ASSERT_TRUE(team.runUntilConverged(120.0));
  team.runFor(20.0);
  std::int64_t allocations = 0;
  {
    testing_support::AllocationScope scope;
    for (int k = 0; k < 3; ++k) {
      Robot& r = team.robot(static_cast<std::size_t>(k));
      changeMap(&r, {100 + 60 * k, 200, 140 + 60 * k, 230}, true);
      r.exchange->afterMapChange(r.mapper.get(), team.now());
      team.runFor(40.0);
    }
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_TRUE(team.converged());
}

TEST(MapExchangeTest, CountersHaveStatusNames) {
  ExchangeCounters c;
  c.refused[static_cast<std::size_t>(RefuseReason::kCrc)] = 4;
  int n = 0;
  bool saw_crc = false;
  forEachExchangeCounter(c, [&](const char* name, std::uint64_t value) {
    ++n;
    const std::string s = name;
    EXPECT_LE(s.size(), 48u);
    for (char ch : s) {
      EXPECT_TRUE((ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') || ch == '_' || ch == '.')
          << s;
    }
    if (s == "refused.crc") saw_crc = value == 4;
  });
  EXPECT_EQ(n, 4 * kExchangeChannelCount + kRefuseReasonCount + 18);
  EXPECT_TRUE(saw_crc);
  for (int i = 0; i < kRefuseReasonCount; ++i) {
    EXPECT_STRNE(refuseReasonName(static_cast<RefuseReason>(i)), "unknown");
  }
}

// ---- The mirror ------------------------------------------------------------------------------

TEST(MapMirrorTest, MirrorsEveryRobotsMapAndAsksForWhatItLacks) {
  Team team = makeTeam(2, 0.3, 29);
  const int member = team.net().join();
  auto created = MapMirror::create(MapMirrorOptions());
  ASSERT_TRUE(created.isOk());
  MapMirror& mirror = **created;
  Robot& a = team.robot(0);
  changeMap(&a, kChange, true);
  a.exchange->afterMapChange(a.mapper.get(), team.now());
  const auto step = [&] {
    team.step();
    team.net().deliver(member, team.now(),
                       [&](ExchangeChannel c, const std::uint8_t* d, std::size_t n) {
                         mirror.onMessage(exchangeChannelName(c), d, n, team.now());
                       });
    mirror.poll(team.now());
    OutgoingMessage m;
    while (mirror.pop(&m)) team.net().publish(member, m, team.now());
  };
  bool complete = false;
  for (int k = 0; k < 20 * 120 && !complete; ++k) {
    step();
    complete = mirror.senderCount() == 2 && mirror.sender(0).tilesReceived() == 352 &&
               mirror.sender(1).tilesReceived() == 352 && team.converged();
  }
  ASSERT_TRUE(complete);
  EXPECT_GT(mirror.counters().requests_sent, 0u);
  for (int k = 0; k < 20 * 60; ++k) step();  // later versions reach the mirror too
  ASSERT_TRUE(team.converged());
  // The mirror's copy of each robot is that robot's tri-state, cell for cell.
  for (std::size_t i = 0; i < team.size(); ++i) {
    const Robot& r = team.robot(i);
    const MirroredMap* m = mirror.findSender(r.id);
    ASSERT_NE(m, nullptr);
    std::int64_t differ = 0;
    for (std::int64_t c = 0; c < r.mapper->map().geometry().cellCount(); ++c) {
      differ +=
          m->cells[static_cast<std::size_t>(c)] != hal::wireCellCode(r.mapper->map().state(c));
    }
    EXPECT_EQ(differ, 0) << "robot " << r.id;
    EXPECT_EQ(m->tracking_state, +TilesMsg::TRACKING_OK);
  }
  EXPECT_EQ(mirror.findSender(7), nullptr);
}

}  // namespace
}  // namespace deltamap::daemon
