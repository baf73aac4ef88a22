#include "core/merge/team_merge.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace deltamap::core {
namespace {

constexpr double kRes = 0.05;

bool sameCell(const MergeCell& a, const MergeCell& b) {
  return a.log_odds == b.log_odds && a.time_value == b.time_value;
}

// Random cells with deliberately frequent time ties.
MergeCell randomCell(std::mt19937* rng) {
  std::uniform_int_distribution<int> log_odds(-5, 5);
  std::uniform_int_distribution<int> time_level(0, 4);
  return {static_cast<std::int16_t>(log_odds(*rng) * 100), time_level(*rng) / 4.0};
}

TEST(TeamMergeTest, CellRuleIsCommutativeAssociativeIdempotent) {
  std::mt19937 rng(7);
  for (int i = 0; i < 20000; ++i) {
    const MergeCell a = randomCell(&rng), b = randomCell(&rng), c = randomCell(&rng);
    EXPECT_TRUE(sameCell(teamMergeCell(a, b), teamMergeCell(b, a)));
    EXPECT_TRUE(
        sameCell(teamMergeCell(teamMergeCell(a, b), c), teamMergeCell(a, teamMergeCell(b, c))));
    EXPECT_TRUE(sameCell(teamMergeCell(a, a), a));
    EXPECT_TRUE(sameCell(teamMergeCell(teamMergeCell(a, b), b), teamMergeCell(a, b)));
  }
}

TEST(TeamMergeTest, CellRuleFollowsThePaper) {
  const MergeCell own{-300, 0.4};
  const MergeCell newer{500, 0.9};
  const MergeCell older{500, 0.1};
  EXPECT_TRUE(sameCell(teamMergeCell(own, newer), newer));  // T' > T: take the peer's cell
  EXPECT_TRUE(sameCell(teamMergeCell(own, older), own));    // otherwise keep ours
}

struct Robot {
  OccupancyGrid map;
  TimeMap time;
  explicit Robot(const GridGeometry& g)
      : map(g, OccupancyGridOptions{}), time(g, TimeMapOptions{}) {}
};

GridGeometry geometry() { return GridGeometry::create({}, kRes, 24, 16).value(); }

// A robot with random log-odds and time values (a few levels, so ties occur).
Robot randomRobot(std::uint32_t seed) {
  Robot r(geometry());
  std::mt19937 rng(seed);
  for (std::int64_t i = 0; i < geometry().cellCount(); ++i) {
    const MergeCell c = randomCell(&rng);
    r.map.setLogOdds(i, c.log_odds);
    r.time.setValue(i, c.time_value);
  }
  return r;
}

void expectSameMaps(const Robot& a, const Robot& b) {
  for (std::int64_t i = 0; i < geometry().cellCount(); ++i) {
    ASSERT_EQ(a.map.logOdds(i), b.map.logOdds(i)) << i;
    ASSERT_NEAR(a.time.value(i), b.time.value(i), 1e-12) << i;
  }
}

TEST(TeamMergeTest, GridMergeTakesNewerCellsOnly) {
  Robot own = randomRobot(1);
  const Robot before = randomRobot(1);
  const Robot peer = randomRobot(2);
  const CellWindow all = geometry().fullWindow();
  const Result<std::int64_t> taken = teamMerge(peer.map, peer.time, all, &own.map, &own.time);
  ASSERT_TRUE(taken.isOk()) << taken.status().toString();
  std::int64_t expected = 0;
  for (std::int64_t i = 0; i < geometry().cellCount(); ++i) {
    const MergeCell mine{before.map.logOdds(i), before.time.value(i)};
    const MergeCell theirs{peer.map.logOdds(i), peer.time.value(i)};
    const MergeCell out = teamMergeCell(mine, theirs);
    if (!sameCell(out, mine)) ++expected;
    EXPECT_EQ(own.map.logOdds(i), out.log_odds);
    EXPECT_NEAR(own.time.value(i), out.time_value, 1e-12);
  }
  EXPECT_EQ(*taken, expected);
  EXPECT_GT(expected, 0);
  // Idempotent: the same message again changes nothing.
  const Result<std::int64_t> again = teamMerge(peer.map, peer.time, all, &own.map, &own.time);
  ASSERT_TRUE(again.isOk());
  EXPECT_EQ(*again, 0);
}

TEST(TeamMergeTest, GridMergeIsCommutativeAndAssociative) {
  const CellWindow all = geometry().fullWindow();
  // a ⊔ b == b ⊔ a
  Robot ab = randomRobot(10), ba = randomRobot(11);
  const Robot a = randomRobot(10), b = randomRobot(11), c = randomRobot(12);
  ASSERT_TRUE(teamMerge(b.map, b.time, all, &ab.map, &ab.time).isOk());
  ASSERT_TRUE(teamMerge(a.map, a.time, all, &ba.map, &ba.time).isOk());
  expectSameMaps(ab, ba);
  // (a ⊔ b) ⊔ c == a ⊔ (b ⊔ c)
  Robot left = randomRobot(10);
  ASSERT_TRUE(teamMerge(b.map, b.time, all, &left.map, &left.time).isOk());
  ASSERT_TRUE(teamMerge(c.map, c.time, all, &left.map, &left.time).isOk());
  Robot bc = randomRobot(11);
  ASSERT_TRUE(teamMerge(c.map, c.time, all, &bc.map, &bc.time).isOk());
  Robot right = randomRobot(10);
  ASSERT_TRUE(teamMerge(bc.map, bc.time, all, &right.map, &right.time).isOk());
  expectSameMaps(left, right);
}

TEST(TeamMergeTest, TileMergeWithQuantisedTimesIsIdempotent) {
  Robot own = randomRobot(20);
  const Robot peer = randomRobot(21);
  const CellWindow window{4, 3, 14, 11};
  std::vector<std::int16_t> log_odds;
  for (int y = window.y0; y < window.y1; ++y) {
    for (int x = window.x0; x < window.x1; ++x) {
      log_odds.push_back(peer.map.logOdds(geometry().linear({x, y})));
    }
  }
  std::vector<std::uint8_t> times(log_odds.size());
  peer.time.exportQuantized(window, times.data());
  PeerTile tile;
  tile.window = window;
  tile.log_odds = log_odds.data();
  tile.time_quantized = times.data();
  const Result<std::int64_t> first = teamMergeTile(tile, &own.map, &own.time);
  ASSERT_TRUE(first.isOk()) << first.status().toString();
  EXPECT_GT(*first, 0);
  const Result<std::int64_t> second = teamMergeTile(tile, &own.map, &own.time);
  ASSERT_TRUE(second.isOk());
  EXPECT_EQ(*second, 0);
  // Outside the tile nothing changed.
  const Robot before = randomRobot(20);
  EXPECT_EQ(own.map.logOdds(geometry().linear({0, 0})), before.map.logOdds(0));
  // Tile with double values: same winners as the cell rule.
  std::vector<double> values;
  for (int y = window.y0; y < window.y1; ++y) {
    for (int x = window.x0; x < window.x1; ++x) {
      values.push_back(peer.time.value(geometry().linear({x, y})));
    }
  }
  Robot other = randomRobot(20);
  PeerTile exact;
  exact.window = window;
  exact.log_odds = log_odds.data();
  exact.time_values = values.data();
  ASSERT_TRUE(teamMergeTile(exact, &other.map, &other.time).isOk());
  for (int y = window.y0; y < window.y1; ++y) {
    for (int x = window.x0; x < window.x1; ++x) {
      const std::int64_t i = geometry().linear({x, y});
      const MergeCell out = teamMergeCell({before.map.logOdds(i), before.time.value(i)},
                                          {peer.map.logOdds(i), peer.time.value(i)});
      EXPECT_EQ(other.map.logOdds(i), out.log_odds);
    }
  }
}

TEST(TeamMergeTest, RefusesBadInput) {
  Robot own = randomRobot(1);
  const Robot peer = randomRobot(2);
  EXPECT_FALSE(
      teamMerge(peer.map, peer.time, CellWindow{0, 0, 100, 5}, &own.map, &own.time).isOk());
  EXPECT_FALSE(teamMerge(peer.map, peer.time, CellWindow{3, 3, 3, 3}, &own.map, &own.time).isOk());
  Robot small(GridGeometry::create({}, kRes, 8, 8).value());
  EXPECT_FALSE(
      teamMerge(small.map, small.time, CellWindow{0, 0, 4, 4}, &own.map, &own.time).isOk());
  std::vector<std::int16_t> log_odds(4, 0);
  std::vector<std::uint8_t> q(4, 255);
  std::vector<double> v(4, 1.0);
  PeerTile both{{0, 0, 2, 2}, log_odds.data(), v.data(), q.data()};
  EXPECT_FALSE(teamMergeTile(both, &own.map, &own.time).isOk());
  PeerTile none{{0, 0, 2, 2}, log_odds.data(), nullptr, nullptr};
  EXPECT_FALSE(teamMergeTile(none, &own.map, &own.time).isOk());
  PeerTile bad_value{{0, 0, 2, 2}, log_odds.data(), v.data(), nullptr};
  v[0] = 7.0;  // out of [0, 1]: skipped, never trusted
  const Result<std::int64_t> r = teamMergeTile(bad_value, &own.map, &own.time);
  ASSERT_TRUE(r.isOk());
  EXPECT_LE(*r, 3);
}

}  // namespace
}  // namespace deltamap::core
