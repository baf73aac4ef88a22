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

}  // namespace
}  // namespace deltamap::core
