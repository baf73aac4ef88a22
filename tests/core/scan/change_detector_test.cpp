#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/grid/ray_tracer.h"
#include "core/scan/change_detector.h"

namespace deltamap::core {
namespace {

// A 20 m x 20 m room at 5 cm with walls, fully known (free inside).
class ChangeDetectorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto g = GridGeometry::create({0, 0, 0}, 0.05, 400, 400);
    ASSERT_TRUE(g.isOk());
    map_ = std::make_unique<OccupancyGrid>(*g, OccupancyGridOptions{});
    for (int cy = 0; cy < 400; ++cy) {
      for (int cx = 0; cx < 400; ++cx) {
        const bool wall = cx < 2 || cy < 2 || cx >= 398 || cy >= 398;
        setCell(cx, cy, wall);
      }
    }
  }
  void setCell(int cx, int cy, bool occupied) {
    const auto& o = map_->options();
    map_->setLogOdds(map_->geometry().linear({cx, cy}), occupied ? o.clamp_max : o.clamp_min);
  }
  void setBox(double x0, double y0, double x1, double y1, bool occupied) {
    for (int cy = int(y0 / 0.05); cy < int(y1 / 0.05); ++cy)
      for (int cx = int(x0 / 0.05); cx < int(x1 / 0.05); ++cx) setCell(cx, cy, occupied);
  }
  // Simulated scan of `world` from pose with Gaussian noise.
  Scan simulate(const OccupancyGrid& world, const Pose2& pose, double sigma, std::mt19937* rng) {
    Scan s;
    s.beam_count = 361;
    s.angle_min_rad = -M_PI / 2;
    s.angle_increment_rad = M_PI / 360;
    s.range_max_m = 8.0;
    std::normal_distribution<double> noise(0.0, sigma);
    for (int i = 0; i < s.beam_count; ++i) {
      const auto r = castRay(world, pose.x_m, pose.y_m, pose.theta_rad + s.angle(i), 8.0);
      s.ranges_m[i] = r.hit ? float(r.range_m + noise(*rng)) : 8.0f;
      s.flags[i] = r.hit ? kBeamOk : kBeamOverflow;
    }
    return s;
  }
  std::unique_ptr<OccupancyGrid> map_;
};

TEST_F(ChangeDetectorTest, ValidatesOptions) {
  ChangeDetectorOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.q_off = o.q_on;
  EXPECT_FALSE(o.validate().isOk());
  o = ChangeDetectorOptions();
  o.alpha = 0.0;
  EXPECT_FALSE(o.validate().isOk());
}

TEST_F(ChangeDetectorTest, StaticWorldWithNoiseNeverFlags) {
  ChangeDetector detector(ChangeDetectorOptions{});
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(2.0, 18.0), a(-M_PI, M_PI);
  // One hour at 10 Hz would be 36000 scans; 2000 random poses exercise the same statistics.
  for (int k = 0; k < 2000; ++k) {
    const Pose2 pose{u(rng), u(rng), a(rng)};
    detector.update(*map_, pose, simulate(*map_, pose, 0.01, &rng));
    ASSERT_FALSE(detector.changing()) << "false alarm at scan " << k << " Q=" << detector.average();
  }
}

TEST_F(ChangeDetectorTest, AddedContainerFlaggedWithinFiveScans) {
  OccupancyGrid world = *map_;
  // A 1.2 m container appears 4 m ahead of the robot.
  for (int cy = int(9.4 / 0.05); cy < int(10.6 / 0.05); ++cy)
    for (int cx = int(14.0 / 0.05); cx < int(15.2 / 0.05); ++cx)
      world.setLogOdds(world.geometry().linear({cx, cy}), world.options().clamp_max);
  ChangeDetector detector(ChangeDetectorOptions{});
  std::mt19937 rng(3);
  int flagged_at = -1;
  for (int k = 0; k < 5; ++k) {
    const Pose2 pose{10.0 + 0.05 * k, 10.0, 0.0};
    if (detector.update(*map_, pose, simulate(world, pose, 0.01, &rng))) {
      flagged_at = k;
      break;
    }
  }
  EXPECT_GE(flagged_at, 0) << "Q=" << detector.average();
  EXPECT_GT(detector.lastDiscrepancy().shorter, 0);
  EXPECT_EQ(detector.lastDiscrepancy().longer, 0);
}

TEST_F(ChangeDetectorTest, RemovedContainerFlaggedAndSettlesAfterwards) {
  setBox(14.0, 9.4, 15.2, 10.6, true);  // the map still has the container
  OccupancyGrid world = *map_;
  for (int cy = int(9.4 / 0.05); cy < int(10.6 / 0.05); ++cy)
    for (int cx = int(14.0 / 0.05); cx < int(15.2 / 0.05); ++cx)
      world.setLogOdds(world.geometry().linear({cx, cy}), world.options().clamp_min);
  ChangeDetector detector(ChangeDetectorOptions{});
  std::mt19937 rng(4);
  int flagged_at = -1;
  for (int k = 0; k < 5 && flagged_at < 0; ++k) {
    const Pose2 pose{10.0, 10.0 + 0.02 * k, 0.0};
    if (detector.update(*map_, pose, simulate(world, pose, 0.01, &rng))) flagged_at = k;
  }
  ASSERT_GE(flagged_at, 0);
  EXPECT_GT(detector.lastDiscrepancy().longer, 0);
  // Turning away from the change: the detector settles (hysteresis) within a few scans.
  int settled_after = -1;
  for (int k = 0; k < 30; ++k) {
    const Pose2 pose{10.0, 10.0, M_PI};
    if (!detector.update(*map_, pose, simulate(world, pose, 0.01, &rng))) {
      settled_after = k;
      break;
    }
  }
  EXPECT_GE(settled_after, 1);  // hysteresis: not on the very first agreeing scan
  EXPECT_FALSE(detector.changing());
}

TEST_F(ChangeDetectorTest, UnknownMapRegionsAreNotCompared) {
  // Make the whole right half unknown: beams into it are not compared.
  for (int cy = 0; cy < 400; ++cy)
    for (int cx = 200; cx < 400; ++cx) map_->setLogOdds(map_->geometry().linear({cx, cy}), 0);
  ChangeDetector detector(ChangeDetectorOptions{});
  std::mt19937 rng(5);
  Scan s = simulate(*map_, {9.0, 10.0, 0.0}, 0.0, &rng);
  for (int i = 0; i < s.beam_count; ++i) s.ranges_m[i] = 0.5f;  // everything "appeared"
  detector.update(*map_, {9.0, 10.0, 0.0}, s);
  EXPECT_LT(detector.lastDiscrepancy().compared, 361);
}

TEST_F(ChangeDetectorTest, IsolatedOutliersDoNotCount) {
  ChangeDetector detector(ChangeDetectorOptions{});
  std::mt19937 rng(6);
  const Pose2 pose{10.0, 10.0, 0.0};
  Scan s = simulate(*map_, pose, 0.0, &rng);
  for (int i = 0; i < s.beam_count; i += 10) s.ranges_m[i] = 1.0f;  // isolated short beams
  detector.update(*map_, pose, s);
  EXPECT_EQ(detector.lastDiscrepancy().shorter, 0);
  EXPECT_EQ(detector.average(), 0.0);
}

// Options that leave only the pose-robust test: ordinary runs can never be long enough.
ChangeDetectorOptions unambiguousOnly() {
  ChangeDetectorOptions o;
  o.min_run_beams = 200;
  o.persistence_min_votes = 0.0;
  return o;
}

TEST_F(ChangeDetectorTest, RemovalDeepInsideSolidIsUnambiguousAtAnyIncidence) {
  // A 7 m x 2 m block of containers; the world lost the 1 m slot at the middle of its face.
  setBox(6.0, 12.0, 13.0, 14.0, true);
  OccupancyGrid world = *map_;
  for (int cy = int(12.0 / 0.05); cy < int(13.0 / 0.05); ++cy)
    for (int cx = int(9.0 / 0.05); cx < int(10.0 / 0.05); ++cx)
      world.setLogOdds(world.geometry().linear({cx, cy}), world.options().clamp_min);
  std::mt19937 rng(11);
  const Pose2 pose{9.5, 10.0, M_PI / 2};  // facing the hole across the corridor
  // Without the pose-robust test nothing is counted (ordinary runs are disabled).
  ChangeDetectorOptions off = unambiguousOnly();
  off.strong_scans_on = 0;
  ChangeDetector plain(off, map_->geometry());
  ChangeDetector robust(unambiguousOnly(), map_->geometry());
  int flagged_at = -1;
  for (int k = 0; k < 5; ++k) {
    const Scan s = simulate(world, pose, 0.01, &rng);
    plain.update(*map_, pose, s);
    if (robust.update(*map_, pose, s) && flagged_at < 0) flagged_at = k;
  }
  EXPECT_FALSE(plain.changing());
  EXPECT_EQ(plain.lastDiscrepancy().longer, 0);
  EXPECT_EQ(flagged_at, 0);  // the hole fills much of the view: Q alone crosses q_on at once
  EXPECT_GT(robust.lastDiscrepancy().unambiguous, 5);
  EXPECT_EQ(robust.lastDiscrepancy().longer, robust.lastDiscrepancy().unambiguous);
  EXPECT_EQ(robust.lastDiscrepancy().shorter, 0);
  // The flagged beams are those that run into the hole.
  int into_hole = 0;
  for (int i = 0; i < 361; ++i) {
    if (robust.beamVerdicts()[i] != 2) continue;
    const double a = pose.theta_rad + (-M_PI / 2 + i * M_PI / 360);
    const double x = pose.x_m + 2.0 * std::cos(a) / std::max(1e-9, std::sin(a));
    into_hole += x > 8.9 && x < 10.1;  // where the beam crosses the face line y = 12
  }
  EXPECT_EQ(into_hole, robust.lastDiscrepancy().longer);
}

TEST_F(ChangeDetectorTest, PoseErrorAtThickStructureIsNotUnambiguous) {
  // A 0.2 m pose error along the corridor's normal makes every beam to the block longer by
  // 0.2 m: ordinary disagreement, never "something left" (the walk stays within 0.35 m).
  setBox(2.0, 12.0, 18.0, 15.0, true);
  std::mt19937 rng(12);
  ChangeDetector robust(unambiguousOnly(), map_->geometry());
  for (int k = 0; k < 20; ++k) {
    const Pose2 truth{4.0 + 0.3 * k, 10.0, M_PI / 2};
    const Pose2 believed{truth.x_m, truth.y_m + 0.2, truth.theta_rad};
    robust.update(*map_, believed, simulate(*map_, truth, 0.01, &rng));
    ASSERT_EQ(robust.lastDiscrepancy().unambiguous, 0) << "scan " << k;
    ASSERT_FALSE(robust.changing());
  }
}

TEST_F(ChangeDetectorTest, NewObjectInOpenSpaceIsUnambiguous) {
  OccupancyGrid world = *map_;
  for (int cy = int(9.5 / 0.05); cy < int(10.5 / 0.05); ++cy)
    for (int cx = int(13.0 / 0.05); cx < int(14.0 / 0.05); ++cx)
      world.setLogOdds(world.geometry().linear({cx, cy}), world.options().clamp_max);
  std::mt19937 rng(13);
  ChangeDetector robust(unambiguousOnly(), map_->geometry());
  const Pose2 pose{10.0, 10.0, 0.0};
  robust.update(*map_, pose, simulate(world, pose, 0.01, &rng));
  EXPECT_GT(robust.lastDiscrepancy().unambiguous, 5);
  EXPECT_EQ(robust.lastDiscrepancy().shorter, robust.lastDiscrepancy().unambiguous);
  robust.update(*map_, pose, simulate(world, pose, 0.01, &rng));
  EXPECT_TRUE(robust.changing());
}

TEST_F(ChangeDetectorTest, PersistentGlimpseCountsWhereAOneOffDoesNot) {
  // A thin board in the map (no cell deep inside it): two compared beams that run past it are
  // too few for a run of three, and not unambiguous.
  setBox(13.0, 9.5, 13.3, 10.5, true);
  std::mt19937 rng(14);
  const Pose2 pose{10.0, 10.0, 0.0};
  TimestampUs t_us = 0;
  auto glimpse = [&]() {
    Scan s = simulate(*map_, pose, 0.0, &rng);
    s.stamp_us = (t_us += 100000);  // 10 Hz
    s.ranges_m[180] = 5.0f;         // beam 180 is straight ahead; stride 2 compares 178, 180, 182
    s.ranges_m[182] = 5.0f;
    return s;
  };
  ChangeDetectorOptions off;
  off.persistence_min_votes = 0.0;
  ChangeDetector plain(off, map_->geometry());
  ChangeDetector persistent(ChangeDetectorOptions{}, map_->geometry());
  // Once: isolated, not counted.
  persistent.update(*map_, pose, glimpse());
  EXPECT_EQ(persistent.lastDiscrepancy().persistent, 0);
  EXPECT_EQ(persistent.lastDiscrepancy().longer, 0);
  EXPECT_EQ(persistent.lastDiscrepancy().isolated, 2);
  // The same place keeps disagreeing: its votes (fading by exp(-0.1 s / 2 s) per scan) reach 3
  // on the fourth scan, whose beams then count, and the second strong scan turns the detector on.
  int flagged_at = -1;
  for (int k = 1; k < 6; ++k) {
    const Scan s = glimpse();
    plain.update(*map_, pose, s);
    if (persistent.update(*map_, pose, s) && flagged_at < 0) flagged_at = k;
  }
  EXPECT_EQ(flagged_at, 4);
  EXPECT_EQ(persistent.lastDiscrepancy().persistent, 2);
  EXPECT_EQ(persistent.lastDiscrepancy().longer, 2);
  EXPECT_EQ(persistent.beamVerdicts()[180], 2);
  EXPECT_FALSE(plain.changing());
  EXPECT_EQ(plain.lastDiscrepancy().longer, 0);
  // Votes fade: after the place agrees again for a while, the detector settles and a single
  // glimpse is isolated again.
  for (int k = 0; k < 100; ++k) {
    Scan s = simulate(*map_, pose, 0.0, &rng);
    s.stamp_us = (t_us += 100000);
    persistent.update(*map_, pose, s);
  }
  EXPECT_FALSE(persistent.changing());
  persistent.update(*map_, pose, glimpse());
  EXPECT_EQ(persistent.lastDiscrepancy().persistent, 0);
  EXPECT_EQ(persistent.lastDiscrepancy().isolated, 2);
}

TEST_F(ChangeDetectorTest, StaticWorldWithNoiseAndSmallPoseErrorsNeverFlagsAlongAPath) {
  // Blocks of containers and a robot driving past them scan after scan (so the persistence
  // cells accumulate), with sensor noise and a few cm / mrad of pose error.
  setBox(4.0, 4.0, 9.0, 9.0, true);
  setBox(11.0, 4.0, 16.0, 9.0, true);
  setBox(4.0, 11.0, 9.0, 16.0, true);
  setBox(11.0, 11.0, 16.0, 16.0, true);
  ChangeDetector detector(ChangeDetectorOptions{}, map_->geometry());
  std::mt19937 rng(15);
  std::normal_distribution<double> dxy(0.0, 0.02), dth(0.0, 0.005);
  int k = 0;
  for (int lap = 0; lap < 4; ++lap) {
    for (double t = 0.0; t < 1.0; t += 0.002, ++k) {
      // A square loop through the corridors at x, y = 2.5 and 17.5, and the cross at 10.
      const double u = 4.0 * t;
      const int side = static_cast<int>(u) % 4;
      const double f = u - std::floor(u);
      const double lo = lap % 2 == 0 ? 2.5 : 10.0, hi = 17.5;
      Pose2 truth;
      if (side == 0) truth = {lo + f * (hi - lo), lo, 0.0};
      if (side == 1) truth = {hi, lo + f * (hi - lo), M_PI / 2};
      if (side == 2) truth = {hi - f * (hi - lo), hi, M_PI};
      if (side == 3) truth = {lo, hi - f * (hi - lo), -M_PI / 2};
      Scan s = simulate(*map_, truth, 0.01, &rng);
      s.stamp_us = static_cast<TimestampUs>(k) * 100000;
      const Pose2 believed{truth.x_m + dxy(rng), truth.y_m + dxy(rng), truth.theta_rad + dth(rng)};
      detector.update(*map_, believed, s);
      ASSERT_FALSE(detector.changing())
          << "false alarm at scan " << k << " Q=" << detector.average()
          << " unambiguous=" << detector.lastDiscrepancy().unambiguous
          << " persistent=" << detector.lastDiscrepancy().persistent;
    }
  }
}

}  // namespace
}  // namespace deltamap::core
