#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>
#include <new>
#include <random>
#include <string>
#include <vector>

#include "core/delta_mapper/delta_mapper.h"
#include "core/grid/ray_tracer.h"
#include "core/scan/change_detector.h"
#include "core/scan/scan_store.h"
#include "tests/support/allocation_counter.h"

namespace deltamap::core {
namespace {

constexpr double kRes = 0.05;

// A 20 m x 20 m hall with walls, pillars and racks (structure for scan matching).
class World {
 public:
  World() : grid_(*GridGeometry::create({0, 0, 0}, kRes, 400, 400), OccupancyGridOptions{}) {
    fill(0, 0, 20, 20, false);
    fill(0, 0, 20, 0.2, true);
    fill(0, 19.8, 20, 20, true);
    fill(0, 0, 0.2, 20, true);
    fill(19.8, 0, 20, 20, true);
    for (double x = 2.0; x < 19.0; x += 3.0) {
      fill(x, 14.0, x + 1.5, 15.0, true);      // racks along the top
      fill(x + 0.5, 5.0, x + 0.9, 5.4, true);  // pillars along the bottom
    }
  }
  void fill(double x0, double y0, double x1, double y1, bool occupied) {
    const auto& o = grid_.options();
    for (int cy = int(std::lround(y0 / kRes)); cy < int(std::lround(y1 / kRes)); ++cy)
      for (int cx = int(std::lround(x0 / kRes)); cx < int(std::lround(x1 / kRes)); ++cx)
        grid_.setLogOdds(grid_.geometry().linear({cx, cy}), occupied ? o.clamp_max : o.clamp_min);
  }
  Scan scan(const Pose2& T_world_laser, TimestampUs stamp, std::mt19937* rng) const {
    Scan s;
    s.stamp_us = stamp;
    s.beam_count = 361;
    s.angle_min_rad = -M_PI / 2;
    s.angle_increment_rad = M_PI / 360;
    s.range_max_m = 8.0;
    std::normal_distribution<double> noise(0.0, 0.01);
    for (int i = 0; i < s.beam_count; ++i) {
      const auto r = castRay(grid_, T_world_laser.x_m, T_world_laser.y_m,
                             T_world_laser.theta_rad + s.angle(i), 8.0);
      s.ranges_m[i] = r.hit ? float(r.range_m + noise(*rng)) : 8.0f;
      s.flags[i] = r.hit ? kBeamOk : kBeamOverflow;
    }
    return s;
  }
  OccupancyGrid& grid() { return grid_; }

 private:
  OccupancyGrid grid_;
};

DeltaMapperOptions testOptions() {
  DeltaMapperOptions o;
  o.time_map.forgetting_time_s = 300.0;
  return o;
}

class DeltaMapperTest : public ::testing::Test {
 protected:
  // Drives along y = 10 from x0 to x1 at 5 cm per scan; odometry with a small drift.
  void drive(DeltaMapper* mapper, const World& world, double x0, double x1, bool run_jobs,
             int* jobs_applied, bool count_allocations = false) {
    std::mt19937 rng(11);
    const int steps = int((x1 - x0) / 0.05);
    auto job = mapper->createJob();
    for (int k = 0; k <= steps; ++k) {
      const Pose2 truth{x0 + 0.05 * k, 10.0, 0.0};
      Odometry odom;
      odom.stamp_us = stamp_;
      odom.pose = {truth.x_m * 1.01, 10.0 + 0.002 * k * 0.05, 0.001 * k * 0.05};
      mapper->onOdometry(odom);
      const Scan s = world.scan(truth, stamp_, &rng);
      std::int64_t before = testing_support::countedAllocations();
      ScanOutcome out;
      if (count_allocations) {
        testing_support::AllocationScope scope;
        out = mapper->onScan(s);
      } else {
        out = mapper->onScan(s);
      }
      allocations_ += testing_support::countedAllocations() - before;
      ASSERT_TRUE(out.processed);
      errors_.push_back(std::hypot(out.estimate.T_map_robot.x_m - truth.x_m,
                                   out.estimate.T_map_robot.y_m - truth.y_m));
      if (run_jobs && mapper->phase() == DeltaMapperPhase::kJobReady) {
        ASSERT_TRUE(mapper->takeJob(job.get()).isOk());
        ASSERT_TRUE(job->run().isOk());
        last_reason_ = job->reason();
        if (job->accepted()) accepted_fractions_.push_back(job->changedStructureFraction());
        ASSERT_TRUE(mapper->applyJob(*job).isOk());
        if (job->accepted()) ++*jobs_applied;
      }
      stamp_ += 100000;
    }
  }
  TimestampUs stamp_ = 1000000;
  std::vector<double> errors_;
  std::string last_reason_;
  std::vector<double> accepted_fractions_;  // changedStructureFraction() of accepted jobs
  std::int64_t allocations_ = 0;
};

TEST_F(DeltaMapperTest, RefusesInvalidOptions) {
  World world;
  DeltaMapperOptions o = testOptions();
  o.change.q_off = o.change.q_on + 1.0;
  EXPECT_FALSE(DeltaMapper::create(o, world.grid()).isOk());
  o = testOptions();
  o.tile_size_cells = 0;
  EXPECT_FALSE(DeltaMapper::create(o, world.grid()).isOk());
}

TEST_F(DeltaMapperTest, StaticWorldTracksAndNeverCollects) {
  World world;
  auto mapper = DeltaMapper::create(testOptions(), world.grid());
  ASSERT_TRUE(mapper.isOk()) << mapper.status().toString();
  Odometry o0;
  o0.stamp_us = stamp_;
  o0.pose = {3.0 * 1.01, 10.0, 0.0};
  (*mapper)->initialize({3.0, 10.0, 0.0}, o0);
  int jobs = 0;
  drive(mapper->get(), world, 3.0, 16.0, true, &jobs);
  EXPECT_EQ((*mapper)->counters().stored_scans, 0u);
  EXPECT_EQ(jobs, 0);
  double mean = 0;
  for (double e : errors_) mean += e;
  mean /= errors_.size();
  EXPECT_LT(mean, 0.05);
}

TEST_F(DeltaMapperTest, AddedContainerIsDetectedMappedAndDispatched) {
  World world;
  const OccupancyGrid m0 = world.grid();
  auto created = DeltaMapper::create(testOptions(), m0);
  ASSERT_TRUE(created.isOk());
  DeltaMapper& mapper = **created;
  Odometry o0;
  o0.stamp_us = stamp_;
  o0.pose = {3.0 * 1.01, 10.0, 0.0};
  mapper.initialize({3.0, 10.0, 0.0}, o0);
  // A 1.2 m container appears at (9.4..10.6, 11.0..12.2), beside the robot's path.
  world.fill(9.4, 11.0, 10.6, 12.2, true);
  int jobs = 0;
  drive(&mapper, world, 3.0, 17.0, true, &jobs);
  EXPECT_GT(mapper.counters().stored_scans, 5u);
  double max_error = 0.0, mean_error = 0.0;
  for (double e : errors_) {
    max_error = std::max(max_error, e);
    mean_error += e / errors_.size();
  }
  EXPECT_LT(mean_error, 0.05);
  ASSERT_GE(mapper.counters().jobs_started, 1u);
  ASSERT_GE(jobs, 1) << "last job: " << last_reason_;
  // A container beside the path changes a small part of what the laser saw.
  ASSERT_EQ(accepted_fractions_.size(), static_cast<std::size_t>(jobs));
  for (double f : accepted_fractions_) {
    EXPECT_GE(f, 0.0);
    EXPECT_LE(f, testOptions().local.max_changed_structure_fraction);
  }
  // The container's faces seen from the path (its bottom side, y = 11.0) are occupied now.
  int occupied = 0, total = 0;
  for (int cx = int(9.5 / kRes); cx < int(10.5 / kRes); ++cx) {
    ++total;
    bool hit = false;
    for (int cy = int(10.9 / kRes); cy <= int(11.15 / kRes); ++cy) {
      hit |= mapper.map().state(mapper.map().geometry().linear({cx, cy})) == CellState::kOccupied;
    }
    occupied += hit;
  }
  EXPECT_GE(occupied, total * 8 / 10) << occupied << " of " << total;
  // Cells changed far from the container are rare.
  std::int64_t changed_far = 0, changed = 0;
  for (int cy = 0; cy < 400; ++cy) {
    for (int cx = 0; cx < 400; ++cx) {
      const auto i = m0.geometry().linear({cx, cy});
      if (m0.state(i) == mapper.map().state(i)) continue;
      ++changed;
      const double x = (cx + 0.5) * kRes, y = (cy + 0.5) * kRes;
      if (x < 8.9 || x > 11.1 || y < 10.5 || y > 12.7) {
        ++changed_far;
      }
    }
  }
  EXPECT_GT(changed, 0);
  // The merge writes only change-supported cells (and no surface jitter): with every observed
  // cell written, as the paper does, about half of the changed cells were static structure.
  EXPECT_LE(changed_far, changed / 20) << changed_far << " of " << changed;
  // The merged window is marked for dispatch, with the time-map fresh there.
  EXPECT_GT(mapper.dirtyTiles().dirtyCount(), 0);
  EXPECT_GT(mapper.timeMap().value(m0.geometry().linear({int(10.0 / kRes), int(11.0 / kRes)})),
            0.9);
}

TEST_F(DeltaMapperTest, LeadInScansAreStoredWhenAwarenessTurnsOn) {
  // The same drive past a new container with and without the lead-in ring: when Δ-awareness
  // turns on, the scans just before are stored with the one that turned it on.
  std::vector<int> stored_at_onset;
  for (const int lead_in : {0, 5}) {
    World world;
    const OccupancyGrid m0 = world.grid();
    DeltaMapperOptions o = testOptions();
    o.lead_in_scans = lead_in;
    auto created = DeltaMapper::create(o, m0);
    ASSERT_TRUE(created.isOk());
    DeltaMapper& mapper = **created;
    TimestampUs stamp = 1000000;
    Odometry o0;
    o0.stamp_us = stamp;
    o0.pose = {1.0, 10.0, 0.0};  // the container is out of range (8.4 m) at the start
    mapper.initialize({1.0, 10.0, 0.0}, o0);
    world.fill(9.4, 11.0, 10.6, 12.2, true);
    std::mt19937 rng(21);
    int onset = -1;
    for (int k = 0; k < 200 && onset < 0; ++k) {
      const Pose2 truth{1.0 + 0.05 * k, 10.0, 0.0};
      Odometry odom;
      odom.stamp_us = stamp;
      odom.pose = truth;
      mapper.onOdometry(odom);
      const ScanOutcome out = mapper.onScan(world.scan(truth, stamp, &rng));
      if (out.changing) onset = mapper.store().size();
      stamp += 100000;
    }
    ASSERT_GE(onset, 1) << "lead-in " << lead_in;
    stored_at_onset.push_back(onset);
  }
  EXPECT_EQ(stored_at_onset[0], 1);
  // Five scans 5 cm apart before the onset: the store's 10 cm motion gate keeps every second.
  EXPECT_GE(stored_at_onset[1], 3);
  EXPECT_LE(stored_at_onset[1], 4);
  DeltaMapperOptions bad = testOptions();
  bad.lead_in_scans = -1;
  EXPECT_FALSE(bad.validate().isOk());
}

TEST_F(DeltaMapperTest, PerScanPathAllocatesNothing) {
  World world;
  const OccupancyGrid m0 = world.grid();
  auto created = DeltaMapper::create(testOptions(), m0);
  ASSERT_TRUE(created.isOk());
  Odometry o0;
  o0.stamp_us = stamp_;
  o0.pose = {3.0 * 1.01, 10.0, 0.0};
  (*created)->initialize({3.0, 10.0, 0.0}, o0);
  world.fill(9.4, 11.0, 10.6, 12.2, true);  // so the store path is exercised too
  int jobs = 0;
  drive(created->get(), world, 3.0, 12.0, false, &jobs, /*count_allocations=*/true);
  EXPECT_GT((*created)->counters().stored_scans, 0u);
  EXPECT_EQ(allocations_, 0);
}

TEST_F(DeltaMapperTest, BadInputIsCountedNotTrusted) {
  World world;
  auto created = DeltaMapper::create(testOptions(), world.grid());
  ASSERT_TRUE(created.isOk());
  DeltaMapper& mapper = **created;
  Scan s;
  s.beam_count = 361;
  s.angle_increment_rad = M_PI / 360;
  s.range_max_m = 8.0;
  EXPECT_FALSE(mapper.onScan(s).processed);  // not initialised, no odometry
  EXPECT_EQ(mapper.counters().scans_without_odometry, 1u);
  Odometry bad;
  bad.pose = {NAN, 0, 0};
  mapper.onOdometry(bad);
  EXPECT_EQ(mapper.counters().odometry_rejected, 1u);
  s.beam_count = 5000;
  EXPECT_FALSE(mapper.onScan(s).processed);
  EXPECT_EQ(mapper.counters().scans_rejected, 1u);
  s.beam_count = 361;
  s.range_max_m = NAN;
  EXPECT_FALSE(mapper.onScan(s).processed);
  EXPECT_EQ(mapper.counters().scans_rejected, 2u);
  auto job = mapper.createJob();
  EXPECT_FALSE(mapper.takeJob(job.get()).isOk());  // nothing ready
  EXPECT_FALSE(mapper.applyJob(*job).isOk());
}

TEST_F(DeltaMapperTest, PeerTilesMergeByTimeMap) {
  World world;
  DeltaMapperOptions o = testOptions();
  auto created = DeltaMapper::create(o, world.grid());
  ASSERT_TRUE(created.isOk());
  DeltaMapper& mapper = **created;
  // A peer saw a container at cells [100,110) x [100,110) more recently (T' = 1 > T).
  std::vector<std::int16_t> log_odds(100, o.grid.clamp_max);
  std::vector<double> times(100, 1.0);
  PeerTile tile;
  tile.window = {100, 100, 110, 110};
  tile.log_odds = log_odds.data();
  tile.time_values = times.data();
  // Our own time-map has decayed meanwhile.
  Odometry o0;
  mapper.initialize({3.0, 10.0, 0.0}, o0);
  ASSERT_TRUE(mapper.onPeerTile(tile).isOk());
  EXPECT_EQ(mapper.counters().peer_tiles_merged, 1u);
  // Our time-map starts at 1 everywhere; a tie keeps the larger log-odds, i.e. the peer's.
  EXPECT_EQ(mapper.map().state(mapper.map().geometry().linear({105, 105})), CellState::kOccupied);
  PeerTile outside = tile;
  outside.window = {395, 395, 405, 405};
  EXPECT_FALSE(mapper.onPeerTile(outside).isOk());
  EXPECT_EQ(mapper.counters().peer_tiles_rejected, 1u);
}

// The map exchange forwards what a peer merge changed: onPeerTile reports tri-state changes,
// marks their tiles dirty (a new version), and leaves time-only changes alone (two robots would
// otherwise resend the same tile forever).
TEST_F(DeltaMapperTest, PeerTileOutcomeMarksOnlyTriStateChangesDirty) {
  World world;
  DeltaMapperOptions o = testOptions();
  o.time_map.initial_value = 0.5;  // our cells are older than the peer's
  auto created = DeltaMapper::create(o, world.grid());
  ASSERT_TRUE(created.isOk());
  DeltaMapper& mapper = **created;
  const GridGeometry& g = mapper.map().geometry();
  // The peer says: cells [66,76) x [180,190) are occupied (they are free in our map), and
  // [76,96) x [180,190) free (as ours), both observed more recently than ours.
  std::vector<std::int16_t> log_odds(30 * 10, o.grid.clamp_min);
  std::vector<std::uint8_t> times(30 * 10, 255);
  for (int y = 0; y < 10; ++y) {
    for (int x = 0; x < 10; ++x) log_odds[static_cast<std::size_t>(y * 30 + x)] = o.grid.clamp_max;
  }
  PeerTile tile;
  tile.window = {66, 180, 96, 190};
  tile.log_odds = log_odds.data();
  tile.time_quantized = times.data();
  ASSERT_EQ(mapper.map().state(g.linear({70, 185})), CellState::kFree);
  PeerTileOutcome outcome;
  ASSERT_TRUE(mapper.onPeerTile(tile, &outcome).isOk());
  EXPECT_EQ(outcome.state_changes, 100);
  EXPECT_EQ(outcome.cells_taken, 300);
  EXPECT_EQ(outcome.kept_disagreeing, 0);
  EXPECT_EQ(mapper.map().state(g.linear({70, 185})), CellState::kOccupied);
  // Only the tile holding the changed cells (32-cell tiles: tile (2, 5)) is dirty, version 1.
  const DirtyTiles& dirty = mapper.dirtyTiles();
  EXPECT_EQ(dirty.dirtyCount(), 1);
  const int changed_tile = 5 * dirty.tilesX() + 2;
  EXPECT_TRUE(dirty.isDirty(changed_tile));
  EXPECT_EQ(dirty.version(changed_tile), 1u);
  mapper.mutableDirtyTiles().clearDirty();
  // The same tile again: nothing changes, nothing is dirty (idempotent).
  ASSERT_TRUE(mapper.onPeerTile(tile, &outcome).isOk());
  EXPECT_EQ(outcome.state_changes, 0);
  EXPECT_EQ(mapper.dirtyTiles().dirtyCount(), 0);
  // Same tri-state, newer time values: cells are taken, but no tile is dirty.
  std::vector<std::int16_t> free_lo(30 * 10, o.grid.clamp_min);
  std::vector<double> fresher(30 * 10, 1.0);
  PeerTile time_only;
  time_only.window = {200, 200, 230, 210};
  time_only.log_odds = free_lo.data();
  time_only.time_values = fresher.data();
  ASSERT_EQ(mapper.map().state(g.linear({210, 205})), CellState::kFree);
  ASSERT_TRUE(mapper.onPeerTile(time_only, &outcome).isOk());
  EXPECT_GT(outcome.cells_taken, 0);
  EXPECT_EQ(outcome.state_changes, 0);
  EXPECT_EQ(mapper.dirtyTiles().dirtyCount(), 0);
  // An older peer saying "unknown" where we know: ours wins, and the peer lacks it.
  std::vector<std::int16_t> unknown(30 * 10, 0);
  std::vector<std::uint8_t> old_times(30 * 10, 10);
  PeerTile stale;
  stale.window = {66, 180, 96, 190};
  stale.log_odds = unknown.data();
  stale.time_quantized = old_times.data();
  ASSERT_TRUE(mapper.onPeerTile(stale, &outcome).isOk());
  EXPECT_EQ(outcome.cells_taken, 0);
  EXPECT_EQ(outcome.kept_disagreeing, 300);
  // A window wider than a tile row block (the whole map width) merges in blocks.
  std::vector<std::int16_t> row(400 * 3, o.grid.clamp_max);
  std::vector<std::uint8_t> row_times(400 * 3, 255);
  PeerTile wide;
  wide.window = {0, 300, 400, 303};
  wide.log_odds = row.data();
  wide.time_quantized = row_times.data();
  ASSERT_TRUE(mapper.onPeerTile(wide, &outcome).isOk());
  EXPECT_EQ(outcome.cells_taken, 1200);
  EXPECT_EQ(mapper.map().state(g.linear({399, 302})), CellState::kOccupied);
  EXPECT_EQ(mapper.dirtyTiles().dirtyCount(), 13);  // one row of 13 tiles
}

// ---------------------------------------------------------------------------------------------
// Local Δ-mapping jobs on episodes built directly: scans cast in the world from the true poses,
// stored at the poses the tracker had (the truth composed with `tracker_error`), with the
// change detector's verdicts at those poses against the map.

struct Episode {
  ScanStore store{ScanStoreOptions()};
  int scans_with_verdicts = 0;  // stored scans with at least one disagreeing beam
  int disagreeing_beams = 0;
  int compared_beams = 0;
};

// after / switch_at: from scan switch_at on the scans see `after` (a change while the robot
// watched).
void buildEpisode(const World& world, const OccupancyGrid& map, const Pose2& tracker_error,
                  Episode* episode, const World* after = nullptr, int switch_at = -1) {
  std::mt19937 rng(5);
  ChangeDetector detector{ChangeDetectorOptions()};
  const Pose2 T_odom_map{2.0, -1.0, 0.2};  // the odometry frame is arbitrary
  for (int k = 0; k <= 50; ++k) {
    const Pose2 truth{7.0 + 0.12 * k, 10.0, 0.0};
    const Pose2 recorded = truth.compose(tracker_error);
    const World& seen = after != nullptr && k >= switch_at ? *after : world;
    const Scan scan = seen.scan(truth, 1000000 + 100000 * k, &rng);
    detector.update(map, recorded, scan);  // the laser sits at the robot's origin
    const auto& verdicts = detector.beamVerdicts();
    ASSERT_TRUE(episode->store.offer(recorded, T_odom_map.compose(truth), scan, &verdicts));
    int disagreeing = 0;
    for (int b = 0; b < scan.beam_count; ++b) disagreeing += verdicts[b] != 0 ? 1 : 0;
    episode->disagreeing_beams += disagreeing;
    episode->compared_beams += detector.lastDiscrepancy().compared;
    if (disagreeing > 0) ++episode->scans_with_verdicts;
  }
}

std::unique_ptr<LocalDeltaMappingJob> jobFor(const OccupancyGrid& map) {
  const DeltaMapperOptions o = testOptions();
  return std::make_unique<LocalDeltaMappingJob>(map.geometry(), o.grid, o.local, o.store.capacity,
                                                o.tracker.T_robot_laser);
}

// The map: the hall with a container at (6.4..7.6, 11.0..12.2); the world: the container
// moved to (9.4..10.6, 11.0..12.2), beside the robot's path.
struct MovedBox {
  MovedBox() {
    world.fill(6.4, 11.0, 7.6, 12.2, true);
    map = world.grid();
    world.fill(6.4, 11.0, 7.6, 12.2, false);
    world.fill(9.4, 11.0, 10.6, 12.2, true);
  }
  World world;
  OccupancyGrid map{*GridGeometry::create({0, 0, 0}, kRes, 400, 400), OccupancyGridOptions{}};
};

TEST(LocalDeltaMappingJobTest, MovedBoxEpisodeChangesLittleStructureAndIsMerged) {
  MovedBox m;
  Episode episode;
  buildEpisode(m.world, m.map, Pose2{}, &episode);
  ASSERT_GT(episode.scans_with_verdicts, 10);  // the detector saw the move
  auto job = jobFor(m.map);
  EXPECT_EQ(job->changedStructureFraction(), -1.0);  // before a run
  ASSERT_TRUE(job->load(episode.store, m.map).isOk());
  ASSERT_TRUE(job->run().isOk());
  std::printf("moved box: %d of %d compared beams disagree; changed-structure fraction %.3f (%s)\n",
              episode.disagreeing_beams, episode.compared_beams, job->changedStructureFraction(),
              job->reason().c_str());
  EXPECT_GE(job->changedStructureFraction(), 0.0);
  EXPECT_LE(job->changedStructureFraction(), 0.5);
  ASSERT_TRUE(job->accepted()) << job->reason();
  OccupancyGrid merged = m.map;
  TimeMap time_map(m.map.geometry(), testOptions().time_map);
  CellWindow changed;
  ASSERT_TRUE(job->mergeInto(&merged, &time_map, &changed).isOk());
  // The box's new face seen from the path (y = 11.0) is occupied now.
  int occupied = 0, total = 0;
  for (int cx = int(9.5 / kRes); cx < int(10.5 / kRes); ++cx) {
    ++total;
    bool hit = false;
    for (int cy = int(10.9 / kRes); cy <= int(11.15 / kRes); ++cy) {
      hit |= merged.state(merged.geometry().linear({cx, cy})) == CellState::kOccupied;
    }
    occupied += hit;
  }
  EXPECT_GE(occupied, total * 8 / 10) << occupied << " of " << total;
}

TEST(LocalDeltaMappingJobTest, EpisodeStoredAtShiftedPosesIsRefusedAsAPoseError) {
  // Every scan was taken 0.3 m from where the store says: along the path, and to its side.
  for (const Pose2& shift : {Pose2{0.3, 0.0, 0.0}, Pose2{0.0, 0.3, 0.0}}) {
    SCOPED_TRACE(::testing::Message() << "shift " << shift.x_m << ", " << shift.y_m);
    MovedBox m;
    Episode episode;
    buildEpisode(m.world, m.map, shift, &episode);
    Episode exact;
    buildEpisode(m.world, m.map, Pose2{}, &exact);
    auto job = jobFor(m.map);
    ASSERT_TRUE(job->load(episode.store, m.map).isOk());
    ASSERT_TRUE(job->run().isOk());
    std::printf(
        "shift (%.1f, %.1f): %d of %d compared beams disagree (%d at the true poses) in %d of %d "
        "scans; changed-structure fraction %.3f: %s\n",
        shift.x_m, shift.y_m, episode.disagreeing_beams, episode.compared_beams,
        exact.disagreeing_beams, episode.scans_with_verdicts, episode.store.size(),
        job->changedStructureFraction(), job->reason().c_str());
    // The walls disagree in every scan, more beams than the moved box alone explains (at the
    // true poses the box's beams count in full: runs, unambiguous and persistent evidence).
    ASSERT_EQ(episode.scans_with_verdicts, episode.store.size());
    ASSERT_GT(episode.disagreeing_beams, exact.disagreeing_beams * 4 / 3);
    EXPECT_FALSE(job->accepted());
    EXPECT_EQ(job->reason().rfind("refused:", 0), 0u) << job->reason();
    EXPECT_NE(job->reason().find("pose error"), std::string::npos) << job->reason();
    EXPECT_GT(job->changedStructureFraction(), 0.5);
    // Nothing is merged.
    OccupancyGrid merged = m.map;
    TimeMap time_map(m.map.geometry(), testOptions().time_map);
    CellWindow changed;
    EXPECT_FALSE(job->mergeInto(&merged, &time_map, &changed).isOk());
    EXPECT_EQ(merged.data(), m.map.data());
    // With the gate opened fully the same episode gets past it, to the aligner's verdict.
    LocalDeltaMappingOptions open = testOptions().local;
    open.max_changed_structure_fraction = 1.0;
    LocalDeltaMappingJob lenient(m.map.geometry(), testOptions().grid, open,
                                 testOptions().store.capacity, Pose2{});
    ASSERT_TRUE(lenient.load(episode.store, m.map).isOk());
    ASSERT_TRUE(lenient.run().isOk());
    std::printf("  gate open: %s (%s), overlay (%.3f, %.3f, %.4f)\n",
                lenient.accepted() ? "accepted" : "not accepted", lenient.reason().c_str(),
                lenient.alignment().transform().x_m, lenient.alignment().transform().y_m,
                lenient.alignment().transform().theta_rad);
    EXPECT_EQ(lenient.changedStructureFraction(), job->changedStructureFraction());
    EXPECT_EQ(lenient.reason().find("refused:"), std::string::npos) << lenient.reason();
  }
}

// Three scans from `truth`, turning 0.1 rad each (so the store keeps every one), stored at
// `recorded` with the same detector verdicts, run as one job with `local` (the changed-structure
// gate opened: these episodes look at nothing but the change).
std::unique_ptr<LocalDeltaMappingJob> runTurningEpisode(
    const World& world, const OccupancyGrid& map, const Pose2& truth, const Pose2& recorded,
    const std::array<std::uint8_t, kMaxBeams>& verdicts, LocalDeltaMappingOptions local,
    std::mt19937* rng) {
  ScanStore store{ScanStoreOptions()};
  for (int k = 0; k < 3; ++k) {
    const Pose2 step{0.0, 0.0, 0.1 * k};
    const Scan scan = world.scan(truth.compose(step), 1000000 + 100000 * k, rng);
    EXPECT_TRUE(store.offer(recorded.compose(step), truth.compose(step), scan, &verdicts));
  }
  local.max_changed_structure_fraction = 1.0;
  const DeltaMapperOptions o = testOptions();
  auto job = std::make_unique<LocalDeltaMappingJob>(map.geometry(), o.grid, local, o.store.capacity,
                                                    Pose2{});
  EXPECT_TRUE(job->load(store, map).isOk());
  EXPECT_TRUE(job->run().isOk());
  return job;
}

TEST(LocalDeltaMappingJobTest, ShallowOvershootSupportsNoRemovalButARemovedBlockDoes) {
  // A 2 m x 2 m block at (8..10, 12..14) in the map. Beams straight up from x = 9 that the
  // detector called "longer" support a removal only when they ran deep into the block.
  World hall;
  hall.fill(8.0, 12.0, 10.0, 14.0, true);
  const OccupancyGrid map = hall.grid();
  World without;  // the world after the block left
  std::mt19937 rng(9);
  auto supportOf = [&](const World& world, const Pose2& truth, const Pose2& recorded,
                       double min_depth_m) {
    std::array<std::uint8_t, kMaxBeams> verdicts{};
    for (int b = 150; b <= 210; b += 2) verdicts[b] = 2;  // ±15° around straight up
    LocalDeltaMappingOptions local = testOptions().local;
    local.min_removal_depth_m = min_depth_m;
    return runTurningEpisode(world, map, truth, recorded, verdicts, local, &rng)->shallowBeams();
  };
  const Pose2 truth{9.0, 10.0, M_PI / 2};
  // The tracker 0.2 m off toward the block: the measured ranges put the returns 0.2 m inside it.
  const Pose2 off{9.0, 10.2, M_PI / 2};
  const std::int64_t shallow = supportOf(hall, truth, off, 0.25);
  EXPECT_GT(shallow, 60);                          // most of the 3 x 31 flagged beams
  EXPECT_EQ(supportOf(hall, truth, off, 0.0), 0);  // the test disabled
  // The block really left: the beams run 2 m through it, deep inside.
  EXPECT_EQ(supportOf(without, truth, truth, 0.25), 0);
}

// A container put down beside the path while the robot drove past: the episode's early scans
// saw its place empty, the later ones its face. Its interior stays free in the Δ-map (nothing
// later saw it), but with merge_recency the merged interior carries the time-map value of
// those early scans, not 1: the robot does not claim to have seen it after the change.
TEST(LocalDeltaMappingJobTest, CellsSeenOnlyBeforeAChangeAreNotMergedAsFresh) {
  World before;
  const OccupancyGrid map = before.grid();
  World after;
  after.fill(9.4, 11.0, 10.6, 12.2, true);
  constexpr int kSwitch = 15;  // scans 0..14 see the empty place (x <= 8.7), 15..50 the container
  Episode episode;
  buildEpisode(before, map, Pose2{}, &episode, &after, kSwitch);
  ASSERT_GE(episode.scans_with_verdicts, 3);
  const DeltaMapperOptions base = testOptions();
  const double C = base.time_map.forgetting_time_s;
  auto merged = [&](bool recency, TimeMap* time_map, OccupancyGrid* out) {
    LocalDeltaMappingOptions o = base.local;
    o.merge_recency = recency;
    o.renderer.recency_forgetting_time_s = recency ? C : 0.0;
    LocalDeltaMappingJob job(map.geometry(), base.grid, o, base.store.capacity,
                             base.tracker.T_robot_laser);
    ASSERT_TRUE(job.load(episode.store, map).isOk());
    ASSERT_TRUE(job.run().isOk());
    ASSERT_TRUE(job.accepted()) << job.reason();
    *out = map;
    CellWindow changed;
    // Merged 1 s after the last stored scan (stamp 1 s + 50 x 0.1 s).
    ASSERT_TRUE(job.mergeInto(out, time_map, &changed, 7000000).isOk());
  };
  TimeMap fresh(map.geometry(), base.time_map), stamped(map.geometry(), base.time_map);
  fresh.step(100.0);
  stamped.step(100.0);
  const double untouched = stamped.value(0);
  OccupancyGrid m1 = map, m2 = map;
  merged(false, &fresh, &m1);
  merged(true, &stamped, &m2);
  EXPECT_EQ(m1.data(), m2.data());  // the same cells merged either way
  // The last scan that can have seen the interior was scan kSwitch - 1 (t = 2.4 s): merged
  // 4.6 s later its value is at most exp(-4.6 / C) (eq. 3's product is a little below).
  const double limit = std::exp(-4.6 / C) + 1e-9;
  int interior = 0, face = 0;
  const GridGeometry& g = map.geometry();
  for (int cy = int(11.125 / kRes); cy < int(12.1 / kRes); ++cy) {  // behind the face row
    for (int cx = int(9.5 / kRes); cx < int(10.5 / kRes); ++cx) {
      const std::int64_t i = g.linear({cx, cy});
      if (stamped.value(i) == untouched) continue;  // not merged
      ++interior;
      EXPECT_NEAR(fresh.value(i), 1.0, 1e-9);
      EXPECT_LE(stamped.value(i), limit) << cx << "," << cy;
      EXPECT_EQ(m2.state(i), CellState::kFree);  // what the early scans saw
    }
  }
  // The face row the later scans hit is fresher than anything only the early scans saw.
  for (int cx = int(9.5 / kRes); cx < int(10.5 / kRes); ++cx) {
    const std::int64_t i = g.linear({cx, int(11.025 / kRes)});
    if (m2.state(i) == CellState::kOccupied && stamped.value(i) > limit) ++face;
  }
  EXPECT_GE(interior, 10);
  EXPECT_GE(face, 10);
}

// The job's own evidence: beams the detector did not flag support a removal when they ran
// deep into the map's structure, never when a pose error put their returns just inside it.
TEST(LocalDeltaMappingJobTest, UnflaggedBeamsSupportARemovalOnlyWhenTheyRunDeep) {
  World hall;
  hall.fill(8.0, 12.0, 10.0, 14.0, true);
  const OccupancyGrid map = hall.grid();
  World without;
  std::mt19937 rng(13);
  auto supportOf = [&](const World& world, const Pose2& truth, const Pose2& recorded,
                       double depth_m) {
    const std::array<std::uint8_t, kMaxBeams> verdicts{};  // the detector flagged nothing
    LocalDeltaMappingOptions local = testOptions().local;
    local.unflagged_removal_depth_m = depth_m;
    local.unflagged_addition_clearance_m = 0.0;
    return runTurningEpisode(world, map, truth, recorded, verdicts, local, &rng)
        ->unflaggedSupportBeams();
  };
  const Pose2 truth{9.0, 10.0, M_PI / 2};
  const Pose2 off{9.0, 10.2, M_PI / 2};                   // returns 0.2 m inside the block
  EXPECT_GT(supportOf(without, truth, truth, 0.35), 30);  // the block left: deep beams
  EXPECT_EQ(supportOf(without, truth, truth, 0.0), 0);    // the evidence disabled
  EXPECT_EQ(supportOf(hall, truth, off, 0.35), 0);        // a pose error's overshoot
}

TEST(LocalDeltaMappingJobTest, MaxChangedStructureFractionOptionValidates) {
  for (const double v : {-0.01, 1.01, std::nan(""), std::numeric_limits<double>::infinity()}) {
    LocalDeltaMappingOptions o;
    o.max_changed_structure_fraction = v;
    const Status s = o.validate();
    EXPECT_FALSE(s.isOk()) << v;
    EXPECT_NE(s.message().find("max_changed_structure_fraction"), std::string::npos) << s.message();
    DeltaMapperOptions d = testOptions();
    d.local.max_changed_structure_fraction = v;
    World world;
    EXPECT_FALSE(DeltaMapper::create(d, world.grid()).isOk()) << v;
  }
  for (const double v : {0.0, 0.5, 1.0}) {
    LocalDeltaMappingOptions o;
    o.max_changed_structure_fraction = v;
    EXPECT_TRUE(o.validate().isOk()) << v;
  }
}

}  // namespace
}  // namespace deltamap::core
