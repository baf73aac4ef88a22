#include <gtest/gtest.h>

#include <cmath>

#include "simulator/metrics/metrics.h"
#include "simulator/world/world.h"

namespace deltamap::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(MetricsTest, LocalizationErrorIsEq4) {
  EXPECT_DOUBLE_EQ(localizationError({1.0, 2.0, 0.3}, {4.0, 6.0, -2.0}), 5.0);
  EXPECT_DOUBLE_EQ(localizationError({1.0, 2.0, 0.3}, {1.0, 2.0, 3.0}), 0.0);  // heading ignored
}

TEST(AveragedSeriesTest, AveragesOverRobotsAndRunsLikeEq5) {
  AveragedSeries s;
  // Two runs, three robots, two samples: eq. 5 = (1/r) Σ_runs Σ_robots e / n.
  const double e[2][3][2] = {{{0.1, 0.4}, {0.2, 0.5}, {0.3, 0.6}},
                             {{0.0, 1.0}, {0.6, 1.0}, {0.6, 1.0}}};
  for (int run = 0; run < 2; ++run) {
    for (int robot = 0; robot < 3; ++robot) {
      for (int k = 0; k < 2; ++k) s.add(k, k * 10.0, e[run][robot][k]);
    }
  }
  ASSERT_EQ(s.size(), 2);
  EXPECT_NEAR(s.mean(0), ((0.1 + 0.2 + 0.3) / 3 + (0.0 + 0.6 + 0.6) / 3) / 2, 1e-12);
  EXPECT_NEAR(s.mean(1), ((0.4 + 0.5 + 0.6) / 3 + 1.0) / 2, 1e-12);
  EXPECT_EQ(s.count(1), 6);
  EXPECT_EQ(s.time(1), 10.0);
  EXPECT_EQ(s.toCsv("e"), "t_s,e,contributors\n0.000,0.300000,6\n10.000,0.750000,6\n");
}

TEST(MetricsTest, SegmentRectIntersection) {
  const RectM r{2.0, 2.0, 1.0, 1.0};
  EXPECT_TRUE(segmentHitsRect(0.0, 2.5, 5.0, 2.5, r, 0.0));    // through
  EXPECT_TRUE(segmentHitsRect(0.0, 2.5, 2.01, 2.5, r, 0.0));   // ends inside
  EXPECT_FALSE(segmentHitsRect(0.0, 2.5, 1.9, 2.5, r, 0.0));   // stops short
  EXPECT_TRUE(segmentHitsRect(0.0, 2.5, 1.96, 2.5, r, 0.05));  // within the margin
  EXPECT_FALSE(segmentHitsRect(0.0, 0.0, 5.0, 1.0, r, 0.0));   // passes below
  EXPECT_TRUE(segmentHitsRect(2.5, 0.0, 2.5, 9.0, r, 0.0));    // vertical
  EXPECT_FALSE(segmentHitsRect(3.5, 0.0, 3.5, 9.0, r, 0.0));
}

core::Scan fanScan(double range_m) {
  core::Scan s;
  s.beam_count = 181;
  s.angle_min_rad = -kPi / 2;
  s.angle_increment_rad = kPi / 180;
  s.range_max_m = 8.0;
  for (int i = 0; i < s.beam_count; ++i) s.ranges_m[i] = static_cast<float>(range_m);
  return s;
}

TEST(ChangeObserverTest, RecordsFirstSightingOfEachChange) {
  ChangeObserver obs;
  MapChange a;
  a.slot = 3;
  a.area = {5.0, -0.5, 1.0, 1.0};  // straight ahead of a laser at the origin facing +x
  MapChange b;
  b.slot = 4;
  b.area = {-6.0, -0.5, 1.0, 1.0};  // behind it
  obs.addChange(0, a);
  obs.addChange(1, b);
  obs.onScan({0, 0, 0}, fanScan(3.0), 100);  // ranges too short to reach slot 3
  EXPECT_EQ(obs.seenCount(), 0);
  obs.onScan({0, 0, 0}, fanScan(5.2), 200);
  EXPECT_EQ(obs.seenAt()[0], 200);
  EXPECT_EQ(obs.seenAt()[1], -1);
  obs.onScan({0, 0, 0}, fanScan(7.0), 300);  // already seen: time kept
  EXPECT_EQ(obs.seenAt()[0], 200);
  obs.onScan({0, 0, kPi}, fanScan(5.5), 400);  // turned around
  EXPECT_EQ(obs.seenAt()[1], 400);
  EXPECT_EQ(obs.seenCount(), 2);
}

TEST(ChangeObserverTest, OverflowBeamsSeeThroughAndLaterChangeSupersedes) {
  ChangeObserver obs;
  MapChange a;
  a.slot = 7;
  a.area = {4.0, -0.5, 1.0, 1.0};
  obs.addChange(0, a);
  obs.addChange(1, a);  // the same slot changed again before anyone looked
  core::Scan s = fanScan(0.0);
  for (int i = 0; i < s.beam_count; ++i) s.flags[i] = core::kBeamOverflow;  // no return: 8 m
  obs.onScan({0, 0, 0}, s, 50);
  EXPECT_EQ(obs.seenAt()[0], -1);  // superseded
  EXPECT_EQ(obs.seenAt()[1], 50);
  s = fanScan(9.0);
  for (int i = 0; i < s.beam_count; ++i) s.flags[i] = core::kBeamInvalid;
  MapChange c;
  c.slot = 8;
  c.area = {2.0, -0.5, 1.0, 1.0};
  obs.addChange(2, c);
  obs.onScan({0, 0, 0}, s, 60);  // invalid beams see nothing
  EXPECT_EQ(obs.seenAt()[2], -1);
}

TEST(ChangeObserverTest, SeenNeedsBeamsTheChangeAlteredTouchedDoesNot) {
  // A 1 m slot at x 4..5 straight ahead. Removed: beams that now run on past its near face
  // (x = 4) by more than 0.15 m are altered; a beam ending 5 cm short of it only touches it
  // (within the 5 cm margin), and so does a beam ending just inside.
  MapChange removed;
  removed.slot = 1;
  removed.added = false;
  removed.area = {4.0, -0.5, 1.0, 1.0};
  ChangeObserver obs;
  obs.addChange(0, removed);
  obs.onScan({0, 0, 0}, fanScan(3.97), 100);  // touches the margin only
  EXPECT_EQ(obs.touchedAt()[0], 100);
  EXPECT_EQ(obs.seenAt()[0], -1);
  obs.onScan({0, 0, 0}, fanScan(4.10), 200);  // inside, but by less than 0.15 m
  EXPECT_EQ(obs.seenAt()[0], -1);
  obs.onScan({0, 0, 0}, fanScan(4.60), 300);  // well into the vacated slot
  EXPECT_EQ(obs.seenAt()[0], 300);
  EXPECT_GE(obs.peakAlteredBeams()[0], 3);
  EXPECT_EQ(obs.touchedCount(), 1);
  EXPECT_EQ(obs.seenCount(), 1);

  // Added: beams ending on its near face, well short of where they leave it, are altered; a
  // beam that ends far behind it (it cannot: the container stops it) or misses it is not.
  MapChange added = removed;
  added.slot = 2;
  added.added = true;
  added.area = {6.0, -0.5, 1.0, 1.0};
  obs.addChange(1, added);
  obs.onScan({0, 0, 0}, fanScan(7.5), 400);  // past the container: not how it looks
  EXPECT_EQ(obs.seenAt()[1], -1);
  EXPECT_EQ(obs.touchedAt()[1], 400);
  obs.onScan({0, 0, 0}, fanScan(6.02), 500);  // on its face
  EXPECT_EQ(obs.seenAt()[1], 500);
  // The window after being seen sums the altered beams; later scans no longer add.
  const int total = obs.totalAlteredBeams()[1];
  EXPECT_GE(total, 3);
  obs.onScan({0, 0, 0}, fanScan(6.02), 500 + 61000000);
  obs.onScan({0, 0, 0}, fanScan(6.02), 500 + 62000000);
  EXPECT_EQ(obs.totalAlteredBeams()[1], total);
}

TEST(MetricsTest, MapAcceptanceAgainstGroundTruth) {
  Layout layout;
  layout.width_m = 4.0;
  layout.height_m = 4.0;
  layout.resolution_m = 0.1;
  layout.outer_wall_thickness_m = 0.2;
  layout.extra_slots.push_back({{1.0, 1.0, 1.0, 1.0}, true});
  auto world = World::create(layout, 1);
  ASSERT_TRUE(world.isOk());
  core::OccupancyGrid map(world->geometry(), core::OccupancyGridOptions{});
  ASSERT_TRUE(map.fromTriState(world->truth()).isOk());
  core::TriStateGrid scratch;
  auto same = mapAcceptance(map, world->truth(), &scratch);
  ASSERT_TRUE(same.isOk());
  EXPECT_DOUBLE_EQ(same->index(), 1.0);
  EXPECT_EQ(same->agree, world->geometry().cellCount());
  world->setSlotFilled(0, false);  // 100 cells now disagree
  auto changed = mapAcceptance(map, world->truth(), &scratch);
  ASSERT_TRUE(changed.isOk());
  EXPECT_EQ(changed->disagree, 100);
  EXPECT_NEAR(changed->index(), 1.0 - 100.0 / 1600.0, 1e-12);
}

// A 10 m x 10 m free world at 5 cm with one 1 m x 1 m slot at (4, 4).
struct ScorerWorld {
  core::GridGeometry g = *core::GridGeometry::create({0, 0, 0}, 0.05, 200, 200);
  core::TriStateGrid truth{g, std::vector<std::uint8_t>(40000, 0)};
  core::OccupancyGrid map{g, core::OccupancyGridOptions{}};
  core::TimeMap time_map{g, core::TimeMapOptions{}};
  MapChange change;
  ScorerWorld() {
    map.fromTriState(truth);
    change.stamp_us = core::secondsToUs(100);
    change.added = true;
    change.area = {4.0, 4.0, 1.0, 1.0};
  }
  void paint(core::TriStateGrid* t, core::OccupancyGrid* m, bool occupied, bool touch) {
    for (int cy = 80; cy < 100; ++cy)
      for (int cx = 80; cx < 100; ++cx) {
        const auto i = g.linear({cx, cy});
        if (t) t->cells[i] = static_cast<std::uint8_t>(occupied ? 1 : 0);
        if (m) m->setLogOdds(i, occupied ? m->options().clamp_max : m->options().clamp_min);
        if (touch) time_map.touch(i);
      }
  }
};

TEST(ChangeMapScorerTest, ScoresSeenChangesAtTheDeadlineOnly) {
  ScorerWorld w;
  w.time_map.step(100.0);  // t = 100 s: the change happens
  w.paint(&w.truth, nullptr, true, false);
  std::vector<core::TimestampUs> seen = {core::secondsToUs(110)};
  std::vector<MapChange> log = {w.change};
  ChangeMapScorer scorer(60.0, w.time_map.options().forgetting_time_s);
  scorer.check(core::secondsToUs(150), seen, log, w.g, w.truth, w.map, w.time_map);
  EXPECT_TRUE(scorer.scores().empty());  // deadline not reached
  // The robot observed the slot (time-map touched) but its map still says free: not mapped.
  w.time_map.step(60.0);
  w.paint(nullptr, nullptr, false, true);
  scorer.check(core::secondsToUs(170), seen, log, w.g, w.truth, w.map, w.time_map);
  ASSERT_EQ(scorer.scores().size(), 1u);
  EXPECT_FALSE(scorer.scores()[0].mapped);
  EXPECT_GT(scorer.scores()[0].disagree, 100);
  // Scored once only.
  scorer.check(core::secondsToUs(200), seen, log, w.g, w.truth, w.map, w.time_map);
  EXPECT_EQ(scorer.scores().size(), 1u);
}

TEST(ChangeMapScorerTest, MappedWhenObservedCellsAgreeAndUnobservedAreNotJudged) {
  ScorerWorld w;
  w.time_map.step(100.0);
  w.paint(&w.truth, &w.map, true, true);  // the map has the container, observed after it came
  std::vector<core::TimestampUs> seen = {core::secondsToUs(105)};
  ChangeMapScorer scorer(60.0, w.time_map.options().forgetting_time_s);
  w.time_map.step(65.0);
  scorer.check(core::secondsToUs(170), seen, {w.change}, w.g, w.truth, w.map, w.time_map);
  ASSERT_EQ(scorer.scores().size(), 1u);
  EXPECT_TRUE(scorer.scores()[0].mapped);
  EXPECT_EQ(scorer.mappedCount(), 1);
  // A change never seen is never scored; one seen but with nothing observed is not mapped.
  ScorerWorld v;
  v.time_map.step(100.0);
  v.paint(&v.truth, &v.map, true, false);
  v.time_map.step(400.0);  // t = 500 s, nothing observed since t = 0
  ChangeMapScorer blind(60.0, v.time_map.options().forgetting_time_s);
  blind.check(core::secondsToUs(500), {-1}, {v.change}, v.g, v.truth, v.map, v.time_map);
  EXPECT_TRUE(blind.scores().empty());
  blind.check(core::secondsToUs(500), {core::secondsToUs(110)}, {v.change}, v.g, v.truth, v.map,
              v.time_map);
  ASSERT_EQ(blind.scores().size(), 1u);
  EXPECT_FALSE(blind.scores()[0].mapped);
}

TEST(ChangeMapScorerTest, RingCellsOfAnotherChangedSlotAreLeftToThatSlot) {
  // Slot 1 (4..5 m) was added and mapped correctly. Its neighbour, slot 2 (5..6 m), also
  // changed: the map still shows the first column of slot 2 occupied where it is free now.
  ScorerWorld w;
  w.change.slot = 1;
  w.time_map.step(100.0);
  w.paint(&w.truth, &w.map, true, true);
  for (int cy = 80; cy < 100; ++cy) {
    w.map.setLogOdds(w.g.linear({100, cy}), w.map.options().clamp_max);
    w.time_map.touch(w.g.linear({100, cy}));
  }
  MapChange neighbour = w.change;
  neighbour.slot = 2;
  neighbour.added = false;
  neighbour.area = {5.0, 4.0, 1.0, 1.0};
  w.time_map.step(65.0);
  const std::vector<core::TimestampUs> seen = {core::secondsToUs(105), -1};
  // Without the neighbour's change in the log, its column is judged as slot 1's ring.
  ChangeMapScorer alone(60.0, w.time_map.options().forgetting_time_s);
  alone.check(core::secondsToUs(170), seen, {w.change}, w.g, w.truth, w.map, w.time_map);
  ASSERT_EQ(alone.scores().size(), 1u);
  EXPECT_EQ(alone.scores()[0].disagree_strict, 20);
  // With it, that column is slot 2's to score.
  ChangeMapScorer both(60.0, w.time_map.options().forgetting_time_s);
  both.check(core::secondsToUs(170), seen, {w.change, neighbour}, w.g, w.truth, w.map, w.time_map);
  ASSERT_EQ(both.scores().size(), 1u);
  EXPECT_EQ(both.scores()[0].disagree_strict, 0);
  EXPECT_EQ(both.scores()[0].agree_strict, alone.scores()[0].agree_strict);
  EXPECT_TRUE(both.scores()[0].mapped_strict);
}

TEST(ChangeMapScorerTest, SurfaceOneCellOffAgreesWithTheToleranceOnly) {
  ScorerWorld w;
  w.time_map.step(100.0);
  w.paint(&w.truth, &w.map, true, true);  // a container added and mapped, observed after
  // ... but its surface mapped one cell off along x: column 80 free, column 100 occupied.
  for (int cy = 80; cy < 100; ++cy) {
    w.map.setLogOdds(w.g.linear({80, cy}), w.map.options().clamp_min);
    w.map.setLogOdds(w.g.linear({100, cy}), w.map.options().clamp_max);
    w.time_map.touch(w.g.linear({100, cy}));  // observed too
  }
  std::vector<core::TimestampUs> seen = {core::secondsToUs(105)};
  ChangeMapScorer scorer(60.0, w.time_map.options().forgetting_time_s);
  w.time_map.step(65.0);
  scorer.check(core::secondsToUs(170), seen, {w.change}, w.g, w.truth, w.map, w.time_map);
  ASSERT_EQ(scorer.scores().size(), 1u);
  const ChangeScore& s = scorer.scores()[0];
  EXPECT_EQ(s.disagree_strict, 40);  // both columns, cell by cell
  EXPECT_EQ(s.disagree, 0);          // a surface one cell off
  EXPECT_EQ(s.agree + s.disagree, s.agree_strict + s.disagree_strict);
  // Two cells off is not tolerated.
  ScorerWorld v;
  v.time_map.step(100.0);
  v.paint(&v.truth, &v.map, true, true);
  for (int cy = 80; cy < 100; ++cy) {
    for (int cx : {80, 81}) v.map.setLogOdds(v.g.linear({cx, cy}), v.map.options().clamp_min);
  }
  ChangeMapScorer far(60.0, v.time_map.options().forgetting_time_s);
  v.time_map.step(65.0);
  far.check(core::secondsToUs(170), seen, {v.change}, v.g, v.truth, v.map, v.time_map);
  ASSERT_EQ(far.scores().size(), 1u);
  EXPECT_EQ(far.scores()[0].disagree, 20);  // column 80: the nearest mapped surface is 2 away
  EXPECT_EQ(far.scores()[0].disagree_strict, 40);
  EXPECT_TRUE(s.mapped);
  EXPECT_EQ(scorer.mappedCount(), 1);
  EXPECT_EQ(scorer.mappedStrictCount(), s.mapped_strict ? 1 : 0);
}

TEST(FalseChangeTest, CountsMapChangesWhereTheWorldStayedTheSame) {
  ScorerWorld w;
  const core::TriStateGrid m0 = w.truth;
  w.paint(&w.truth, &w.map, true, false);  // a real change, mapped: 400 cells
  w.map.setLogOdds(w.g.linear({10, 10}), w.map.options().clamp_max);  // a false one
  const FalseChangeCount f = countFalseChanges(w.map, m0, w.truth, {w.change});
  EXPECT_EQ(f.changed, 401);
  EXPECT_EQ(f.false_changes, 1);
  EXPECT_EQ(f.stale, 0);
  EXPECT_NEAR(f.ratio(), 1.0 / 401, 1e-12);
  // The false cell at (10, 10) is far from any surface: false with the tolerance too.
  EXPECT_EQ(f.false_changes_tolerant, 1);
  // A cell next to the painted block (occupied truth one cell away) is tolerated.
  w.map.setLogOdds(w.g.linear({79, 85}), w.map.options().clamp_max);
  const FalseChangeCount t = countFalseChanges(w.map, m0, w.truth, {w.change});
  EXPECT_EQ(t.false_changes, 2);
  EXPECT_EQ(t.false_changes_tolerant, 1);
  EXPECT_NEAR(t.toleranceRatio(), 1.0 / 402, 1e-12);
  // Without the change in the log every changed cell is false.
  EXPECT_EQ(countFalseChanges(w.map, m0, w.truth, {}).false_changes, 402);
}

TEST(FalseChangeTest, ASlotChangedAndChangedBackIsStaleNotFalse) {
  ScorerWorld w;
  const core::TriStateGrid m0 = w.truth;
  w.paint(&w.truth, &w.map, true, false);  // the world changed and the map followed
  const core::TriStateGrid changed_truth = w.truth;
  w.truth = m0;  // ... then the world changed back; the map did not see it
  const FalseChangeCount f = countFalseChanges(w.map, m0, w.truth, {w.change, w.change});
  EXPECT_EQ(f.changed, 400);
  EXPECT_EQ(f.false_changes, 0);
  EXPECT_EQ(f.stale, 400);
  // Mapped both ways: nothing stale.
  const FalseChangeCount g = countFalseChanges(w.map, m0, changed_truth, {w.change});
  EXPECT_EQ(g.stale, 0);
  EXPECT_EQ(g.false_changes, 0);
}

}  // namespace
}  // namespace deltamap::sim
