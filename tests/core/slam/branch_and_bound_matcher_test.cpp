#include "core/slam/branch_and_bound_matcher.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "tests/core/matching/synthetic_warehouse.h"

namespace deltamap::core {
namespace {

using testing::Box;

struct Points {
  std::vector<double> x, y;
};

// Endpoints of a simulated scan (robot frame, laser at the robot's origin).
Points scanPoints(const std::vector<Box>& world, const Pose2& pose, unsigned seed) {
  std::mt19937 rng(seed);
  Scan scan;
  testing::simulateScan(world, pose, testing::LaserModel(), &rng, &scan);
  Points p;
  for (int i = 0; i < scan.beam_count; ++i) {
    if (!scan.hasReturn(i)) continue;
    const double r = scan.ranges_m[static_cast<std::size_t>(i)];
    if (r > 20.0) continue;
    p.x.push_back(r * std::cos(scan.angle(i)));
    p.y.push_back(r * std::sin(scan.angle(i)));
  }
  return p;
}

double translationError(const Pose2& a, const Pose2& b) {
  return std::hypot(a.x_m - b.x_m, a.y_m - b.y_m);
}

TEST(BranchAndBoundMatcherTest, OptionsValidate) {
  BranchAndBoundMatcherOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.levels = 0;
  EXPECT_FALSE(o.validate().isOk());
  o = BranchAndBoundMatcherOptions();
  o.kernel_sigma_m = 1.0;  // 20 cells
  EXPECT_FALSE(o.validate().isOk());
  o = BranchAndBoundMatcherOptions();
  o.runner_up_floor = 0.0;
  EXPECT_FALSE(o.validate().isOk());
}

TEST(BranchAndBoundMatcherTest, RefusesBadInput) {
  BranchAndBoundMatcher matcher{BranchAndBoundMatcherOptions()};
  const double x[] = {0.0, 1.0}, y[] = {0.0, 1.0};
  EXPECT_EQ(matcher.match(x, y, 2, SearchWindow(), 0.0).status().code(),
            StatusCode::kFailedPrecondition);
  EXPECT_FALSE(matcher.setReference(x, y, 0).isOk());
  const double far_x[] = {0.0, 500.0}, far_y[] = {0.0, 0.0};
  EXPECT_FALSE(matcher.setReference(far_x, far_y, 2).isOk());  // wider than max_grid_size_m
  const double nan_x[] = {0.0, std::nan("")};
  EXPECT_FALSE(matcher.setReference(nan_x, y, 2).isOk());
  ASSERT_TRUE(matcher.setReference(x, y, 2).isOk());
  EXPECT_FALSE(matcher.match(x, y, 0, SearchWindow(), 0.0).isOk());
  SearchWindow bad;
  bad.half_width_m = -1.0;
  EXPECT_FALSE(matcher.match(x, y, 2, bad, 0.0).isOk());
}

// From 4 m and 0.5 rad away the search finds the scan's pose within a cell and a heading step,
// and the answer is exactly the best pose of the lattice it searches (brute force agrees).
TEST(BranchAndBoundMatcherTest, FindsThePoseFarAwayAndAgreesWithBruteForce) {
  const std::vector<Box> world = testing::warehouseBoxes();
  const Pose2 reference_pose{17.0, 3.0, 0.2};
  const Pose2 query_pose{18.2, 2.4, 0.6};  // truth, relative to the reference below
  const Points reference = scanPoints(world, reference_pose, 1);
  const Points query = scanPoints(world, query_pose, 2);
  const Pose2 truth = reference_pose.between(query_pose);
  BranchAndBoundMatcherOptions o;
  o.resolution_m = 0.05;
  o.levels = 7;
  BranchAndBoundMatcher matcher(o);
  ASSERT_TRUE(matcher
                  .setReference(reference.x.data(), reference.y.data(),
                                static_cast<int>(reference.x.size()))
                  .isOk());
  SearchWindow w;
  w.center = truth.compose(Pose2{-3.0, 2.5, -0.45});
  w.half_width_m = 4.0;
  w.half_angle_rad = 0.5;
  auto r = matcher.match(query.x.data(), query.y.data(), static_cast<int>(query.x.size()), w, 0.3);
  ASSERT_TRUE(r.isOk());
  ASSERT_TRUE(r->found);
  EXPECT_LT(translationError(r->T_reference_query, truth), 0.08);
  EXPECT_LT(std::abs(normalizeAngle(r->T_reference_query.theta_rad - truth.theta_rad)), 0.01);
  EXPECT_GT(r->score, 0.6);
  EXPECT_FALSE(r->on_border);
  EXPECT_GT(r->significance(), 5.0);  // chance does not explain it
  EXPECT_LT(r->runner_up_score, 0.9 * r->score);

  // Brute force over a smaller window of the same lattice: same best score.
  SearchWindow small = w;
  small.center = r->T_reference_query.compose(Pose2{0.13, -0.08, 0.02});
  small.half_width_m = 0.4;
  small.half_angle_rad = 0.03;
  auto b =
      matcher.match(query.x.data(), query.y.data(), static_cast<int>(query.x.size()), small, 0.0);
  ASSERT_TRUE(b.isOk() && b->found);
  double max_range = o.resolution_m;
  for (std::size_t i = 0; i < query.x.size(); ++i) {
    max_range = std::max(max_range, std::hypot(query.x[i], query.y[i]));
  }
  const double step =
      std::max(o.min_angle_step_rad,
               std::acos(1.0 - o.resolution_m * o.resolution_m / (2.0 * max_range * max_range)));
  const int na = static_cast<int>(std::ceil(small.half_angle_rad / step - 1e-9));
  const int wt = static_cast<int>(std::ceil(small.half_width_m / o.resolution_m - 1e-9));
  double brute = -1.0;
  for (int a = -na; a <= na; ++a) {
    for (int ty = -wt; ty <= wt; ++ty) {
      for (int tx = -wt; tx <= wt; ++tx) {
        const Pose2 p{small.center.x_m + tx * o.resolution_m,
                      small.center.y_m + ty * o.resolution_m, small.center.theta_rad + a * step};
        brute = std::max(brute, matcher.score(query.x.data(), query.y.data(),
                                              static_cast<int>(query.x.size()), p));
      }
    }
  }
  EXPECT_NEAR(b->score, brute, 1e-4);
  // The search scored far fewer blocks than the lattice has poses.
  EXPECT_LT(r->nodes_scored, (2 * 80 + 1) * (2 * 80 + 1) * 100 / 10);
}

// Along a corridor with no feature along it, every shift along it scores the same: the
// runner-up stands as high as the best, which is what a caller must refuse.
TEST(BranchAndBoundMatcherTest, RunnerUpMatchesTheBestAlongAFeaturelessCorridor) {
  const std::vector<Box> corridor = {{-50.0, -2.2, 50.0, -2.0}, {-50.0, 2.0, 50.0, 2.2}};
  // A submap of three scans along the corridor, so it reaches beyond the query's ends.
  Points reference;
  for (const double x : {-8.0, 0.0, 8.0}) {
    const Points p = scanPoints(corridor, Pose2{x, 0.0, 0.0}, 3);
    for (std::size_t i = 0; i < p.x.size(); ++i) {
      reference.x.push_back(p.x[i] + x);
      reference.y.push_back(p.y[i]);
    }
  }
  const Points query = scanPoints(corridor, Pose2{0.0, 0.0, 0.0}, 4);
  BranchAndBoundMatcher matcher{BranchAndBoundMatcherOptions()};
  ASSERT_TRUE(matcher
                  .setReference(reference.x.data(), reference.y.data(),
                                static_cast<int>(reference.x.size()))
                  .isOk());
  SearchWindow w;
  w.half_width_m = 2.0;
  w.half_angle_rad = 0.1;
  auto r = matcher.match(query.x.data(), query.y.data(), static_cast<int>(query.x.size()), w, 0.3);
  ASSERT_TRUE(r.isOk() && r->found);
  EXPECT_GT(r->runner_up_score, 0.9 * r->score);
  EXPECT_GT(translationError(r->runner_up_pose, r->T_reference_query), 0.5);
  EXPECT_LT(std::abs(r->runner_up_pose.y_m), 0.1);  // the alternative lies along the corridor
}

// A query from another place scores low against chance; the matcher reports what it found.
TEST(BranchAndBoundMatcherTest, AQueryFromElsewhereIsNotSignificant) {
  const std::vector<Box> world = testing::warehouseBoxes();
  const Points reference = scanPoints(world, Pose2{17.0, 3.0, 0.2}, 5);
  const Points right = scanPoints(world, Pose2{17.2, 3.1, 0.25}, 6);
  // Inside a block's corridor far away, facing a different layout.
  std::vector<Box> other = world;
  other.push_back({1.0, 25.0, 3.0, 26.0});
  const Points elsewhere = scanPoints(other, Pose2{2.5, 27.0, -1.2}, 7);
  BranchAndBoundMatcher matcher{BranchAndBoundMatcherOptions()};
  ASSERT_TRUE(matcher
                  .setReference(reference.x.data(), reference.y.data(),
                                static_cast<int>(reference.x.size()))
                  .isOk());
  SearchWindow w;
  w.half_width_m = 1.0;
  w.half_angle_rad = 0.3;
  auto good =
      matcher.match(right.x.data(), right.y.data(), static_cast<int>(right.x.size()), w, 0.0);
  auto bad = matcher.match(elsewhere.x.data(), elsewhere.y.data(),
                           static_cast<int>(elsewhere.x.size()), w, 0.0);
  ASSERT_TRUE(good.isOk() && bad.isOk());
  EXPECT_GT(good->score, bad->score + 0.3);
  EXPECT_GT(good->significance(), bad->significance() + 3.0);
  // A floor above what a pose reaches: nothing found, chance still reported.
  auto none = matcher.match(elsewhere.x.data(), elsewhere.y.data(),
                            static_cast<int>(elsewhere.x.size()), w, 0.99);
  ASSERT_TRUE(none.isOk());
  EXPECT_FALSE(none->found);
  EXPECT_GT(none->chance_mean, 0.0);
}

}  // namespace
}  // namespace deltamap::core
