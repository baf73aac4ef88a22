#include "core/slam/trajectory_evaluation.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace deltamap::core {
namespace {

// A square loop of 0.5 m steps with 90° turns in place, 4 × 20 steps.
std::vector<Pose2> squareLoop() {
  std::vector<Pose2> out;
  Pose2 p{1.0, 2.0, 0.3};
  out.push_back(p);
  for (int side = 0; side < 4; ++side) {
    for (int k = 0; k < 20; ++k) {
      p = p.compose(Pose2{0.5, 0.0, 0.0});
      out.push_back(p);
    }
    p = p.compose(Pose2{0.0, 0.0, M_PI / 2});
    out.push_back(p);
  }
  return out;
}

TEST(OdometryCorruptionTest, OptionsValidate) {
  OdometryCorruptionOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.scale_sigma = -0.1;
  EXPECT_FALSE(o.validate().isOk());
  o = OdometryCorruptionOptions();
  o.rotation_bias_per_m = std::nan("");
  EXPECT_FALSE(o.validate().isOk());
}

TEST(OdometryCorruptionTest, ZeroNoiseKeepsTheTrajectoryAndNoiseHasTheStatedSpread) {
  const std::vector<Pose2> truth = squareLoop();
  OdometryCorruptionOptions none;
  none.scale_sigma = none.lateral_sigma = none.rotation_sigma = 0.0;
  const std::vector<Pose2> same = corruptOdometry(truth, none, 3);
  ASSERT_EQ(same.size(), truth.size());
  EXPECT_LT(trajectoryError(same, truth).max_position_m, 1e-9);

  // Step statistics over many seeds: along-track scale σ 5 %, sideways 1 %, turn 2 %.
  OdometryCorruptionOptions o;
  double sum_scale_sq = 0.0, sum_lateral_sq = 0.0, sum_turn_sq = 0.0;
  int straight = 0, turns = 0;
  for (std::uint64_t seed = 1; seed <= 200; ++seed) {
    const std::vector<Pose2> odo = corruptOdometry(truth, o, seed);
    EXPECT_EQ(odo.front().x_m, truth.front().x_m);
    for (std::size_t i = 1; i < truth.size(); ++i) {
      const Pose2 t = truth[i - 1].between(truth[i]);
      const Pose2 c = odo[i - 1].between(odo[i]);
      if (std::abs(t.theta_rad) < 1e-9) {
        sum_scale_sq += (c.x_m / t.x_m - 1.0) * (c.x_m / t.x_m - 1.0);
        sum_lateral_sq += (c.y_m / t.x_m) * (c.y_m / t.x_m);
        ++straight;
      } else {
        const double e = normalizeAngle(c.theta_rad - t.theta_rad) / std::abs(t.theta_rad);
        sum_turn_sq += e * e;
        ++turns;
      }
    }
  }
  EXPECT_NEAR(std::sqrt(sum_scale_sq / straight), 0.05, 0.003);
  EXPECT_NEAR(std::sqrt(sum_lateral_sq / straight), 0.01, 0.001);
  EXPECT_NEAR(std::sqrt(sum_turn_sq / turns), 0.02, 0.002);
  // Seeded: the same seed gives the same trajectory, another seed another.
  EXPECT_EQ(corruptOdometry(truth, o, 7).back().x_m, corruptOdometry(truth, o, 7).back().x_m);
  EXPECT_NE(corruptOdometry(truth, o, 7).back().x_m, corruptOdometry(truth, o, 8).back().x_m);
}

TEST(TrajectoryErrorTest, RigidMotionHasNoGaugeFreeError) {
  const std::vector<Pose2> truth = squareLoop();
  const Pose2 motion{3.0, -1.0, 0.4};
  std::vector<Pose2> moved;
  for (const Pose2& p : truth) moved.push_back(motion.compose(p));
  const TrajectoryError e = trajectoryError(moved, truth);
  EXPECT_EQ(e.count, static_cast<int>(truth.size()));
  EXPECT_GT(e.rms_position_m, 1.0);
  EXPECT_LT(e.aligned_rms_position_m, 1e-9);
  EXPECT_LT(e.mean_relative_translation_m, 1e-9);
  EXPECT_LT(e.mean_relative_rotation_rad, 1e-9);
  EXPECT_GE(e.max_position_m, e.rms_position_m);
  EXPECT_GE(e.rms_position_m, e.mean_position_m);

  // A displaced point: RMS of one 1 m error among n.
  std::vector<Pose2> one = truth;
  one[10].x_m += 1.0;
  const TrajectoryError f = trajectoryError(one, truth);
  EXPECT_NEAR(f.rms_position_m, std::sqrt(1.0 / truth.size()), 1e-12);
  EXPECT_NEAR(f.max_position_m, 1.0, 1e-12);
  EXPECT_EQ(trajectoryError({}, truth).count, 0);
}

TEST(RelationErrorTest, RelationsFromTheReferenceScoreZeroOnItAndSeeABend) {
  const std::vector<Pose2> truth = squareLoop();
  const std::vector<PoseRelation> relations = relationsFromReference(truth, 3.0, 1.0, 1, 1);
  ASSERT_FALSE(relations.empty());
  for (const PoseRelation& r : relations) {
    EXPECT_LT(r.from, r.to);
    EXPECT_LE(std::hypot(truth[r.to].x_m - truth[r.from].x_m, truth[r.to].y_m - truth[r.from].y_m),
              3.0);
  }
  // The loop closes where it began: pairs of the first and last side are relations too.
  bool loop_pair = false;
  for (const PoseRelation& r : relations) loop_pair |= r.to - r.from > 60;
  EXPECT_TRUE(loop_pair);
  EXPECT_NEAR(relationError(truth, relations).mean_translation_m, 0.0, 1e-12);
  // Bend the second half by 0.05 rad at its start: relations across the bend see it.
  std::vector<Pose2> bent = truth;
  const Pose2 pivot = truth[42];
  for (std::size_t i = 42; i < bent.size(); ++i) {
    bent[i] = pivot.compose(Pose2{0, 0, 0.05}).compose(pivot.between(truth[i]));
  }
  const RelationError e = relationError(bent, relations);
  EXPECT_EQ(e.count, static_cast<int>(relations.size()));
  // Exactly the relations across the bend are off, each by the bend's 0.05 rad.
  int across = 0;
  for (const PoseRelation& r : relations) across += r.from < 42 && r.to >= 42;
  ASSERT_GT(across, 0);
  EXPECT_NEAR(e.mean_rotation_rad, 0.05 * across / relations.size(), 1e-9);
  EXPECT_GT(e.mean_translation_m, 0.0);
  EXPECT_GE(e.max_translation_m, e.rms_translation_m);
  // Out-of-range indices are skipped.
  EXPECT_EQ(relationError(bent, {PoseRelation{0, 100000, Pose2{}}}).count, 0);
}

}  // namespace
}  // namespace deltamap::core
