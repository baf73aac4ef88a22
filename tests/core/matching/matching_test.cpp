#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include "core/grid/ray_tracer.h"
#include "core/matching/ceres_scan_matcher.h"
#include "core/matching/likelihood_field.h"
#include "core/matching/pose_tracker.h"
#include "tests/core/matching/alloc_counter.h"
#include "tests/core/matching/synthetic_warehouse.h"

namespace deltamap::core {
namespace {

using testing::Box;

// Shared (expensive to build) warehouse map and field.
struct Warehouse {
  explicit Warehouse(bool solid = false) : map(testing::rasterize(boxes, geometry, solid)) {
    EXPECT_TRUE(field.rebuild(map).isOk());
  }
  GridGeometry geometry = testing::warehouseGeometry();
  std::vector<Box> boxes = testing::warehouseBoxes();
  OccupancyGrid map;
  LikelihoodField field{geometry, LikelihoodFieldOptions()};
};

const Warehouse& warehouse() {
  static const Warehouse* w = new Warehouse();
  return *w;
}

// The same warehouse as ground truth / M0 maps have it: blocks occupied through and through.
const Warehouse& solidWarehouse() {
  static const Warehouse* w = new Warehouse(true);
  return *w;
}

// Surface cells (occupied with a non-occupied 8-neighbour, or on the border), by brute force.
std::vector<CellIndex> surfaceCells(const OccupancyGrid& map) {
  const GridGeometry& g = map.geometry();
  std::vector<CellIndex> out;
  for (int cy = 0; cy < g.height(); ++cy) {
    for (int cx = 0; cx < g.width(); ++cx) {
      if (map.state(g.linear({cx, cy})) != CellState::kOccupied) continue;
      bool surface = false;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const CellIndex n{cx + dx, cy + dy};
          if (!g.contains(n) || map.state(g.linear(n)) != CellState::kOccupied) surface = true;
        }
      }
      if (surface) out.push_back({cx, cy});
    }
  }
  return out;
}

Scan scanAt(const std::vector<Box>& boxes, const Pose2& T_world_laser, std::mt19937* rng) {
  Scan scan;
  testing::simulateScan(boxes, T_world_laser, testing::LaserModel(), rng, &scan);
  return scan;
}

double translationError(const Pose2& a, const Pose2& b) {
  return std::hypot(a.x_m - b.x_m, a.y_m - b.y_m);
}

// ---------------------------------------------------------------------------------------------

TEST(LikelihoodFieldTest, OptionsValidate) {
  LikelihoodFieldOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.sigma_m = 0.0;
  EXPECT_FALSE(o.validate().isOk());
  o = LikelihoodFieldOptions();
  o.max_distance_m = std::nan("");
  EXPECT_FALSE(o.validate().isOk());
  o.max_distance_m = 20.0;
  EXPECT_FALSE(o.validate().isOk());
}

TEST(LikelihoodFieldTest, MatchesBruteForceTruncatedDistance) {
  const GridGeometry g = GridGeometry::create(Pose2{-1.0, 2.0, 0.0}, 0.1, 37, 29).value();
  OccupancyGrid map(g, OccupancyGridOptions());
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> coin(0, 40);
  for (int cy = 0; cy < g.height(); ++cy) {
    for (int cx = 0; cx < g.width(); ++cx) {
      // Scattered cells, a solid 12 × 9 block and a solid block touching the border.
      const bool block = (cx >= 8 && cx < 20 && cy >= 6 && cy < 15) || (cx >= 30 && cy >= 20);
      const bool occ = block || coin(rng) == 0;
      map.setLogOdds(g.linear({cx, cy}), occ ? 500 : -500);
    }
  }
  const std::vector<CellIndex> surface = surfaceCells(map);
  LikelihoodFieldOptions o;
  o.max_distance_m = 0.8;
  LikelihoodField field(g, o);
  ASSERT_TRUE(field.rebuild(map).isOk());
  // Inside the solid block the distance grows again: cell (14, 10) is 4 cells from the nearest
  // surface row (cy = 6), minus half a cell.
  EXPECT_NEAR(field.cellDistance(14, 10), 0.35, 1e-12);
  for (int cy = 0; cy < g.height(); ++cy) {
    for (int cx = 0; cx < g.width(); ++cx) {
      double best = 1e9;
      for (const CellIndex& c : surface) {
        best = std::min(best, std::hypot(c.cx - cx, c.cy - cy) * g.resolution());
      }
      const double expected = std::min(std::max(best - 0.05, 0.0), 0.8);
      ASSERT_NEAR(field.cellDistance(cx, cy), expected, 1e-12) << "cell " << cx << "," << cy;
    }
  }
}

// Applies two changes to a warehouse map incrementally and compares with a full rebuild.
void checkIncrementalUpdate(const Warehouse& w) {
  OccupancyGrid map = w.map;
  LikelihoodField incremental(w.geometry, LikelihoodFieldOptions());
  ASSERT_TRUE(incremental.rebuild(map).isOk());
  // A pallet appears in a corridor, and part of a block's wall disappears.
  const CellWindow changed{60, 40, 90, 64};
  for (int cy = changed.y0; cy < changed.y1; ++cy) {
    for (int cx = changed.x0; cx < changed.x1; ++cx) {
      const bool pallet = cx >= 64 && cx < 84 && cy >= 44 && cy < 60;
      map.setLogOdds(w.geometry.linear({cx, cy}), pallet ? 500 : -500);
    }
  }
  const CellWindow wall{100, 95, 140, 110};
  for (int cy = wall.y0; cy < wall.y1; ++cy) {
    for (int cx = wall.x0; cx < wall.x1; ++cx) map.setLogOdds(w.geometry.linear({cx, cy}), -500);
  }
  ASSERT_TRUE(incremental.update(map, changed).isOk());
  ASSERT_TRUE(incremental.update(map, wall).isOk());
  // The recomputed window is the changed one grown by one cell (surface status of the
  // neighbours) and the truncation distance.
  const int reach = static_cast<int>(std::ceil(0.40 / 0.05 + 0.5)) + 1;
  EXPECT_EQ(incremental.lastUpdatedWindow().x0, wall.x0 - reach);
  EXPECT_EQ(incremental.lastUpdatedWindow().y1, wall.y1 + reach);

  LikelihoodField full(w.geometry, LikelihoodFieldOptions());
  ASSERT_TRUE(full.rebuild(map).isOk());
  ASSERT_EQ(incremental.distances().size(), full.distances().size());
  std::size_t differing = 0;
  for (std::size_t i = 0; i < full.distances().size(); ++i) {
    if (incremental.distances()[i] != full.distances()[i]) ++differing;
  }
  EXPECT_EQ(differing, 0u);
  // And the change did reach the field (the test is not vacuous).
  std::size_t changed_cells = 0;
  for (std::size_t i = 0; i < full.distances().size(); ++i) {
    if (w.field.distances()[i] != full.distances()[i]) ++changed_cells;
  }
  EXPECT_GT(changed_cells, 1000u);
}

TEST(LikelihoodFieldTest, IncrementalUpdateEqualsFullRebuild) {
  checkIncrementalUpdate(warehouse());
}

TEST(LikelihoodFieldTest, IncrementalUpdateEqualsFullRebuildWithSolidBlocks) {
  // The wall change carves into a solid block: cells deep inside it become surface cells.
  checkIncrementalUpdate(solidWarehouse());
  // Single-cell changes next to and inside a solid block change the surface of neighbours.
  const Warehouse& w = solidWarehouse();
  OccupancyGrid map = w.map;
  LikelihoodField incremental(w.geometry, LikelihoodFieldOptions());
  ASSERT_TRUE(incremental.rebuild(map).isOk());
  for (const CellIndex c : {CellIndex{150, 150}, CellIndex{99, 120}, CellIndex{100, 130}}) {
    const std::int64_t i = w.geometry.linear(c);
    map.setLogOdds(i, map.state(i) == CellState::kOccupied ? -500 : 500);
    ASSERT_TRUE(incremental.update(map, CellWindow{c.cx, c.cy, c.cx + 1, c.cy + 1}).isOk());
  }
  LikelihoodField full(w.geometry, LikelihoodFieldOptions());
  ASSERT_TRUE(full.rebuild(map).isOk());
  EXPECT_TRUE(incremental.distances() == full.distances());
  EXPECT_GT(full.cellDistance(150, 150), 0.0);
  EXPECT_EQ(full.cellDistance(151, 150), 0.0);  // next to the hole: a surface cell now
}

TEST(LikelihoodFieldTest, SolidBlockInteriorIsFarFromTheSurface) {
  const Warehouse& w = solidWarehouse();
  // Block (5..15)²: cell 100 holds the face x = 5; cells further in are 1, 2, ... cells away.
  EXPECT_EQ(w.field.cellDistance(100, 150), 0.0);
  EXPECT_NEAR(w.field.cellDistance(101, 150), 0.025, 1e-12);
  EXPECT_NEAR(w.field.cellDistance(103, 150), 0.125, 1e-12);
  EXPECT_EQ(w.field.cellDistance(200, 200), 0.40);
  // Symmetric about the face: in front of it as behind it.
  EXPECT_NEAR(w.field.cellDistance(97, 150), w.field.cellDistance(103, 150), 1e-12);
}

TEST(LikelihoodFieldTest, UpdateDoesNotAllocateAndIgnoresEmptyWindows) {
  const Warehouse& w = warehouse();
  LikelihoodField field(w.geometry, LikelihoodFieldOptions());
  long allocations = 0;
  {
    testing::AllocationCounter counter;
    if (!field.rebuild(w.map).isOk()) ++allocations;
    if (!field.update(w.map, CellWindow{300, 300, 340, 330}).isOk()) ++allocations;
    allocations += counter.allocations();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_TRUE(field.update(w.map, CellWindow{10, 10, 10, 20}).isOk());
  EXPECT_TRUE(field.lastUpdatedWindow().empty());
}

TEST(LikelihoodFieldTest, RefusesOtherGeometry) {
  const Warehouse& w = warehouse();
  const GridGeometry other = GridGeometry::create(Pose2{}, 0.05, 100, 100).value();
  OccupancyGrid small(other, OccupancyGridOptions());
  LikelihoodField field(w.geometry, LikelihoodFieldOptions());
  const Status s = field.update(small, {0, 0, 10, 10});
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_FALSE(s.message().empty());
}

TEST(LikelihoodFieldTest, InterpolationIsExactAtCellCentresAndTruncatedOutside) {
  const Warehouse& w = warehouse();
  for (const CellIndex c : {CellIndex{100, 100}, CellIndex{95, 103}, CellIndex{50, 300}}) {
    double wx, wy;
    w.geometry.cellCenter(c, &wx, &wy);
    EXPECT_NEAR(w.field.distance(wx, wy), w.field.cellDistance(c.cx, c.cy), 1e-12);
  }
  EXPECT_EQ(w.field.distance(-1.0, 3.0), 0.40);
  EXPECT_NEAR(w.field.likelihood(-1.0, 3.0), std::exp(-0.16 / 0.02), 1e-12);
  // Distance 0 on the block's corner cell (5.0..5.05)², truncated 1 m away, and a free cell
  // three cells west of the block's west face is 2.5 cells from that face.
  EXPECT_EQ(w.field.cellDistance(100, 100), 0.0);
  EXPECT_EQ(w.field.cellDistance(60, 60), 0.40);
  EXPECT_NEAR(w.field.cellDistance(97, 150), 0.125, 1e-12);
  // Between cell centres the interpolated distance crosses zero near the wall surface x = 5.
  EXPECT_NEAR(w.field.distance(4.99, 10.0), 0.01, 0.01);
  EXPECT_NEAR(w.field.likelihood(4.5, 10.0), std::exp(-0.16 / 0.02), 1e-9);
}

// ---------------------------------------------------------------------------------------------

// Central-difference Jacobian of a 3-parameter cost function.
void checkOccupiedSpaceJacobian(const Warehouse& w);

Eigen::MatrixXd numericJacobian(const ceres::CostFunction& cost, const double* x, double h) {
  const int m = cost.num_residuals();
  Eigen::MatrixXd j(m, 3);
  for (int k = 0; k < 3; ++k) {
    double xp[3] = {x[0], x[1], x[2]}, xm[3] = {x[0], x[1], x[2]};
    xp[k] += h;
    xm[k] -= h;
    std::vector<double> rp(static_cast<std::size_t>(m)), rm(static_cast<std::size_t>(m));
    const double* pp[] = {xp};
    const double* pm[] = {xm};
    cost.Evaluate(pp, rp.data(), nullptr);
    cost.Evaluate(pm, rm.data(), nullptr);
    for (int r = 0; r < m; ++r)
      j(r, k) = (rp[static_cast<std::size_t>(r)] - rm[static_cast<std::size_t>(r)]) / (2.0 * h);
  }
  return j;
}

Eigen::MatrixXd autoJacobian(const ceres::CostFunction& cost, const double* x) {
  const int m = cost.num_residuals();
  std::vector<double> r(static_cast<std::size_t>(m));
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> j(m, 3);
  double* jacobians[] = {j.data()};
  const double* params[] = {x};
  EXPECT_TRUE(cost.Evaluate(params, r.data(), jacobians));
  return j;
}

TEST(CeresScanMatcherTest, OccupiedSpaceJacobianMatchesNumericDifferentiation) {
  for (const Warehouse* w : {&warehouse(), &solidWarehouse()}) {
    checkOccupiedSpaceJacobian(*w);
  }
}

TEST(CeresScanMatcherTest, OccupiedSpaceJacobianMatchesInsideSolidBlocks) {
  const Warehouse& w = solidWarehouse();
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int informative = 0;
  for (int trial = 0; trial < 40; ++trial) {
    // Endpoints just inside the block's west face x = 5 (up to 30 cm deep).
    const double pose[3] = {4.0 + 0.05 * u(rng), 10.0 + 0.1 * u(rng), 0.1 * u(rng)};
    const double px = 1.15 + 0.15 * u(rng), py = 0.3 * u(rng);
    std::unique_ptr<ceres::CostFunction> cost(
        createOccupiedSpaceCostFunction(w.field, 0.7, px, py));
    const Eigen::MatrixXd a = autoJacobian(*cost, pose);
    const Eigen::MatrixXd n = numericJacobian(*cost, pose, 1e-6);
    EXPECT_LT((a - n).norm(), 1e-5 * (1.0 + n.norm())) << "auto " << a << " numeric " << n;
    if (n.norm() > 1e-2) ++informative;
  }
  EXPECT_GT(informative, 20);  // inside the block the field has a gradient now
}

void checkOccupiedSpaceJacobian(const Warehouse& w) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int informative = 0;
  for (int trial = 0; trial < 40; ++trial) {
    // Points near the block corner at (5, 5), where the field has structure.
    const double pose[3] = {4.5 + 0.1 * u(rng), 4.5 + 0.1 * u(rng), M_PI / 4 + 0.3 * u(rng)};
    const double px = 0.6 + 0.2 * u(rng), py = 0.2 * u(rng);
    std::unique_ptr<ceres::CostFunction> cost(
        createOccupiedSpaceCostFunction(w.field, 0.7, px, py));
    ASSERT_EQ(cost->num_residuals(), 1);
    ASSERT_EQ(cost->parameter_block_sizes().size(), 1u);
    const Eigen::MatrixXd a = autoJacobian(*cost, pose);
    const Eigen::MatrixXd n = numericJacobian(*cost, pose, 1e-6);
    EXPECT_LT((a - n).norm(), 1e-5 * (1.0 + n.norm())) << "auto " << a << " numeric " << n;
    if (n.norm() > 1e-2) ++informative;
  }
  EXPECT_GT(informative, 10);  // the comparison ran where the gradient is not zero
}

TEST(CeresScanMatcherTest, PriorJacobianMatchesNumericDifferentiation) {
  std::unique_ptr<ceres::CostFunction> cost(
      createPosePriorCostFunction(Pose2{1.0, -2.0, 3.1}, 2.0, 5.0));
  ASSERT_EQ(cost->num_residuals(), 3);
  // Across the ±π seam the wrapped angle residual stays small and its derivative is 5.
  const double pose[3] = {1.3, -2.2, -3.1};
  const Eigen::MatrixXd a = autoJacobian(*cost, pose);
  const Eigen::MatrixXd n = numericJacobian(*cost, pose, 1e-6);
  EXPECT_LT((a - n).norm(), 1e-6);
  EXPECT_NEAR(a(2, 2), 5.0, 1e-12);
  double r[3];
  const double* params[] = {pose};
  cost->Evaluate(params, r, nullptr);
  EXPECT_NEAR(r[2], 5.0 * (2.0 * M_PI - 6.2), 1e-9);
}

TEST(CeresScanMatcherTest, OptionsValidate) {
  CeresScanMatcherOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.max_iterations = 0;
  EXPECT_FALSE(o.validate().isOk());
  o = CeresScanMatcherOptions();
  o.translation_weight = -1.0;
  EXPECT_FALSE(o.validate().isOk());
}

TEST(CeresScanMatcherTest, CorrectsPerturbedPriorBothSolvers) {
  const Warehouse& w = warehouse();
  std::mt19937 rng(11);
  const Pose2 truth{17.3, 16.8, 1.7};  // at a corridor junction
  const Scan scan = scanAt(w.boxes, truth, &rng);
  ScanPoints points;
  points.fromScan(scan, Pose2{}, 1);
  ASSERT_GT(points.count, 200);
  const Pose2 prior{truth.x_m + 0.08, truth.y_m - 0.06, truth.theta_rad + 0.03};
  CeresScanMatcherOptions o;
  o.max_iterations = 20;
  o.translation_weight = 0.1;
  o.rotation_weight = 0.1;
  CeresScanMatcher tiny(o);
  o.use_ceres_problem = true;
  CeresScanMatcher reference(o);
  ScanMatchResult a, b;
  ASSERT_TRUE(tiny.match(w.field, prior, points, &a));
  ASSERT_TRUE(reference.match(w.field, prior, points, &b));
  EXPECT_LT(translationError(a.T_map_robot, truth), 0.01);
  EXPECT_LT(std::abs(normalizeAngle(a.T_map_robot.theta_rad - truth.theta_rad)), 0.003);
  EXPECT_LT(translationError(a.T_map_robot, b.T_map_robot), 0.002);
  EXPECT_LT(a.final_cost, a.initial_cost);
  EXPECT_GT(a.near_fraction, 0.9);
  EXPECT_GT(a.mean_likelihood, 0.9);
  // Covariance: symmetric positive definite, sub-centimetre standard deviations.
  EXPECT_LT((a.covariance - a.covariance.transpose()).norm(), 1e-12);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(a.covariance);
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
  EXPECT_LT(std::sqrt(a.covariance(0, 0)), 0.01);
}

TEST(CeresScanMatcherTest, QualityDropsAwayFromTruth) {
  const Warehouse& w = warehouse();
  std::mt19937 rng(5);
  const Pose2 truth{2.5, 10.0, M_PI / 2};
  const Scan scan = scanAt(w.boxes, truth, &rng);
  ScanPoints points;
  points.fromScan(scan, Pose2{}, 2);
  CeresScanMatcher matcher{CeresScanMatcherOptions()};
  double mean_at, near_at, mean_off, near_off;
  matcher.score(w.field, truth, points, &mean_at, &near_at);
  matcher.score(w.field, Pose2{truth.x_m + 0.5, truth.y_m, truth.theta_rad + 0.2}, points,
                &mean_off, &near_off);
  EXPECT_GT(near_at, 0.95);
  EXPECT_LT(near_off, 0.5);
  EXPECT_GT(mean_at, mean_off + 0.3);
}

TEST(CeresScanMatcherTest, RefusesEmptyScanAndNonFinitePrior) {
  const Warehouse& w = warehouse();
  CeresScanMatcher matcher{CeresScanMatcherOptions()};
  ScanPoints empty;
  ScanMatchResult r;
  r.point_count = -7;
  EXPECT_FALSE(matcher.match(w.field, Pose2{2.5, 2.5, 0.0}, empty, &r));
  ScanPoints one;
  one.count = 1;
  EXPECT_FALSE(matcher.match(w.field, Pose2{std::nan(""), 2.5, 0.0}, one, &r));
  EXPECT_EQ(r.point_count, -7);
}

// ---------------------------------------------------------------------------------------------

struct TrackRun {
  double max_error_m = 0.0;
  double mean_error_m = 0.0;
  double max_odometry_error_m = 0.0;
  double mean_quality = 0.0;
  int lost_scans = 0;
};

// Drives the tracker along the loop with noisy odometry; scans come from `world`.
TrackRun runLoop(const LikelihoodField& field, const std::vector<Box>& world,
                 const PoseTrackerOptions& options, unsigned seed, int max_steps = 1 << 30) {
  std::mt19937 rng(seed);
  const std::vector<Pose2> truth = testing::loopTrajectory(0.05);
  PoseTracker tracker(options);
  Pose2 odom{10.0, -3.0, 0.4};  // odometry frame is arbitrary
  tracker.initialize(truth[0], odom);
  TrackRun run;
  Pose2 odom_only = truth[0];
  const int steps = std::min<int>(static_cast<int>(truth.size()), max_steps);
  for (int k = 1; k < steps; ++k) {
    const Pose2 delta =
        testing::noisyDelta(truth[k - 1].between(truth[k]), testing::OdometryNoise(), &rng);
    odom = odom.compose(delta);
    odom_only = odom_only.compose(delta);
    const Scan scan = scanAt(world, truth[k].compose(options.T_robot_laser), &rng);
    const TrackingEstimate& e = tracker.onScan(&field, scan, odom);
    run.max_error_m = std::max(run.max_error_m, translationError(e.T_map_robot, truth[k]));
    run.mean_error_m += translationError(e.T_map_robot, truth[k]);
    run.max_odometry_error_m =
        std::max(run.max_odometry_error_m, translationError(odom_only, truth[k]));
    run.mean_quality += e.quality;
    if (e.state == TrackingState::kLost) ++run.lost_scans;
  }
  run.mean_quality /= std::max(1, steps - 1);
  run.mean_error_m /= std::max(1, steps - 1);
  return run;
}

TEST(PoseTrackerTest, OptionsValidate) {
  PoseTrackerOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.recover_quality = 0.1;  // below bad_quality: no hysteresis
  EXPECT_FALSE(o.validate().isOk());
  o = PoseTrackerOptions();
  o.beam_stride = 0;
  EXPECT_FALSE(o.validate().isOk());
  o = PoseTrackerOptions();
  o.matcher.max_iterations = -1;
  EXPECT_FALSE(o.validate().isOk());
}

TEST(PoseTrackerTest, TracksWarehouseLoopWithNoisyOdometryWithinFiveCentimetres) {
  const Warehouse& w = warehouse();
  PoseTrackerOptions o;
  o.T_robot_laser = Pose2{0.15, 0.0, 0.0};  // the laser sits ahead of the wheel axle
  const TrackRun run = runLoop(w.field, w.boxes, o, 21);
  std::printf(
      "loop of %zu scans: max tracking error %.4f m, odometry alone %.4f m, "
      "mean quality %.3f\n",
      testing::loopTrajectory(0.05).size(), run.max_error_m, run.max_odometry_error_m,
      run.mean_quality);
  EXPECT_LT(run.max_error_m, 0.05);
  EXPECT_GT(run.max_odometry_error_m, 0.3);  // odometry alone drifts far more
  EXPECT_GT(run.mean_quality, 0.9);
  EXPECT_EQ(run.lost_scans, 0);
}

TEST(PoseTrackerTest, SolidBlocksDoNotBiasTracking) {
  // Ground-truth-like map: the blocks are solid, and solid racks stand along the corridors.
  std::vector<Box> world = testing::warehouseBoxes();
  for (int i = 0; i < 5; ++i) {
    world.push_back({6.0 + 1.8 * i, 0.2, 7.0 + 1.8 * i, 1.2});    // south wall racks
    world.push_back({0.2, 6.0 + 1.8 * i, 1.2, 7.0 + 1.8 * i});    // west wall racks
    world.push_back({16.2, 6.0 + 1.8 * i, 17.0, 7.0 + 1.8 * i});  // middle corridor racks
  }
  const GridGeometry geometry = testing::warehouseGeometry();
  const OccupancyGrid map = testing::rasterize(world, geometry, true);
  LikelihoodField field(geometry, LikelihoodFieldOptions());
  ASSERT_TRUE(field.rebuild(map).isOk());
  PoseTrackerOptions o;
  o.T_robot_laser = Pose2{0.15, 0.0, 0.0};
  const TrackRun run = runLoop(field, world, o, 21);
  std::printf("solid blocks and racks: mean tracking error %.4f m, max %.4f m\n", run.mean_error_m,
              run.max_error_m);
  EXPECT_LT(run.mean_error_m, 0.015);
  EXPECT_LT(run.max_error_m, 0.05);
  EXPECT_EQ(run.lost_scans, 0);
}

TEST(PoseTrackerTest, WrongMapRegionDegradesQuality) {
  const Warehouse& w = warehouse();
  // The world changed: goods stacked along the south corridor, a block shifted by a metre.
  std::vector<Box> changed = w.boxes;
  changed[4] = {5.0, 6.0, 15.0, 16.0};
  for (int i = 0; i < 6; ++i) changed.push_back({6.0 + 1.5 * i, 3.6, 7.0 + 1.5 * i, 4.6});
  const int steps = 250;  // the first side of the loop
  const TrackRun good = runLoop(w.field, w.boxes, PoseTrackerOptions(), 4, steps);
  const TrackRun bad = runLoop(w.field, changed, PoseTrackerOptions(), 4, steps);
  std::printf("mean quality: right map %.3f, changed region %.3f\n", good.mean_quality,
              bad.mean_quality);
  EXPECT_GT(good.mean_quality, 0.9);
  EXPECT_LT(bad.mean_quality, good.mean_quality - 0.1);
}

TEST(PoseTrackerTest, GoesLostWhenScansDoNotFitAndRecoversWithHysteresis) {
  const Warehouse& w = warehouse();
  PoseTrackerOptions o;
  o.lost_after_bad_scans = 4;
  o.recover_after_good_scans = 3;
  PoseTracker tracker(o);
  EXPECT_EQ(tracker.state(), TrackingState::kUninitialized);
  std::mt19937 rng(9);
  const Pose2 truth{2.5, 12.0, M_PI / 2};
  tracker.initialize(truth, Pose2{});
  const Scan fits = scanAt(w.boxes, truth, &rng);
  // A world that has nothing in common with the map (an open hall with scattered posts).
  std::vector<Box> hall;
  for (int i = 0; i < 12; ++i) {
    hall.push_back({-10.0 + 1.7 * i, 13.5 + 0.4 * (i % 3), -9.8 + 1.7 * i, 13.7 + 0.4 * (i % 3)});
  }
  const Scan alien = scanAt(hall, Pose2{-2.0, 10.0, M_PI / 2}, &rng);

  EXPECT_EQ(tracker.onScan(&w.field, fits, Pose2{}).state, TrackingState::kTracking);
  for (int i = 0; i < 3; ++i) {
    const TrackingEstimate& e = tracker.onScan(&w.field, alien, Pose2{});
    EXPECT_EQ(e.state, TrackingState::kTracking) << i;  // not yet: hysteresis
    EXPECT_FALSE(e.corrected);
    EXPECT_LT(e.quality, o.bad_quality);
  }
  EXPECT_EQ(tracker.onScan(&w.field, alien, Pose2{}).state, TrackingState::kLost);
  EXPECT_EQ(tracker.consecutiveBadScans(), 4);
  // One good scan is not enough to recover, the third in a row is.
  EXPECT_EQ(tracker.onScan(&w.field, fits, Pose2{}).state, TrackingState::kLost);
  EXPECT_EQ(tracker.onScan(&w.field, alien, Pose2{}).state, TrackingState::kLost);
  EXPECT_EQ(tracker.onScan(&w.field, fits, Pose2{}).state, TrackingState::kLost);
  EXPECT_EQ(tracker.onScan(&w.field, fits, Pose2{}).state, TrackingState::kLost);
  const TrackingEstimate& back = tracker.onScan(&w.field, fits, Pose2{});
  EXPECT_EQ(back.state, TrackingState::kTracking);
  EXPECT_TRUE(back.corrected);
  EXPECT_LT(translationError(back.T_map_robot, truth), 0.02);
  EXPECT_STREQ(trackingStateName(back.state), "tracking");
}

TEST(PoseTrackerTest, CorruptScanFallsBackToOdometry) {
  const Warehouse& w = warehouse();
  std::mt19937 rng(17);
  const Pose2 truth{2.5, 12.0, M_PI / 2};
  Scan scan = scanAt(w.boxes, truth, &rng);
  scan.angle_increment_rad = std::nan("");
  scan.beam_count = 100000;  // beyond capacity: clamped, never read past the arrays
  PoseTracker tracker{PoseTrackerOptions()};
  tracker.initialize(truth, Pose2{});
  const TrackingEstimate& e = tracker.onScan(&w.field, scan, Pose2{0.1, 0.0, 0.0});
  EXPECT_FALSE(e.corrected);
  EXPECT_TRUE(e.T_map_robot.isFinite());
  EXPECT_NEAR(e.T_map_robot.y_m, 12.1, 1e-9);  // odometry moved the robot 0.1 m forward
  const TrackingEstimate& f = tracker.onScan(&w.field, scan, Pose2{std::nan(""), 0.0, 0.0});
  EXPECT_TRUE(f.T_map_robot.isFinite());
}

TEST(PoseTrackerTest, WithoutFieldFollowsOdometry) {
  PoseTracker tracker{PoseTrackerOptions()};
  tracker.initialize(Pose2{1.0, 1.0, 0.0}, Pose2{5.0, 5.0, M_PI / 2});
  Scan scan;
  const TrackingEstimate& e = tracker.onScan(nullptr, scan, Pose2{5.0, 6.0, M_PI / 2});
  EXPECT_NEAR(e.T_map_robot.x_m, 2.0, 1e-12);
  EXPECT_NEAR(e.T_map_robot.y_m, 1.0, 1e-12);
  EXPECT_FALSE(e.corrected);
}

TEST(PoseTrackerTest, AllocationCounterSeesAllocations) {
  testing::AllocationCounter counter;
  auto v = std::make_unique<std::vector<int>>(1000, 1);
  EXPECT_GE(counter.allocations(), 2);
}

TEST(PoseTrackerTest, PerScanPathDoesNotAllocate) {
  const Warehouse& w = warehouse();
  std::mt19937 rng(13);
  const std::vector<Pose2> truth = testing::loopTrajectory(0.05);
  std::vector<Scan> scans;
  for (int k = 0; k < 40; ++k)
    scans.push_back(scanAt(w.boxes, truth[static_cast<std::size_t>(k)], &rng));
  PoseTracker tracker{PoseTrackerOptions()};
  tracker.initialize(truth[0], truth[0]);
  tracker.onScan(&w.field, scans[1], truth[1]);  // warm-up (nothing should be lazy anyway)
  long allocations = 0;
  double max_error = 0.0;
  {
    testing::AllocationCounter counter;
    for (int k = 2; k < 40; ++k) {
      const TrackingEstimate& e = tracker.onScan(&w.field, scans[static_cast<std::size_t>(k)],
                                                 truth[static_cast<std::size_t>(k)]);
      max_error =
          std::max(max_error, translationError(e.T_map_robot, truth[static_cast<std::size_t>(k)]));
    }
    allocations = counter.allocations();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_LT(max_error, 0.03);
}

// ---------------------------------------------------------------------------------------------
// Consistency gate: a corridor (two long walls along x, no end walls in reach) whose only
// perpendicular feature is a short spur on the south wall; in the world a box stands in front
// of the spur, hiding it, with faces 0.5 m from the spur's: within the field's reach, so
// matched they pull the pose along the corridor, where the walls leave x to odometry.

struct Corridor {
  Corridor()
      : geometry(GridGeometry::create(Pose2{-0.525, -0.225}, 0.05, 640, 100).value()),
        map(testing::rasterize(mapBoxes(), geometry)),
        world(testing::rasterize(worldBoxes(), geometry)),
        field(geometry, fieldOptions()) {
    EXPECT_TRUE(field.rebuild(map).isOk());
  }
  static std::vector<Box> mapBoxes() {
    return {{0.0, 0.0, 30.0, 0.2}, {0.0, 4.0, 30.0, 4.2}, {20.0, 0.2, 20.2, 1.2}};
  }
  static Box box() { return {19.5, 0.2, 20.0, 1.4}; }
  static std::vector<Box> worldBoxes() {
    std::vector<Box> b = mapBoxes();
    b.push_back(box());
    return b;
  }
  static LikelihoodFieldOptions fieldOptions() {
    LikelihoodFieldOptions o;
    o.max_distance_m = 0.8;  // the box faces are within reach of the spur's
    return o;
  }
  GridGeometry geometry;
  OccupancyGrid map;    // what the robot has
  OccupancyGrid world;  // what the laser sees: the map plus the box
  LikelihoodField field;
};

const Corridor& corridor() {
  static const Corridor* c = new Corridor();
  return *c;
}

// 361 beams over 180° cast in `grid` (core's castRay) from T_world_laser, out to range_max_m;
// no hit: overflow.
Scan castScan(const OccupancyGrid& grid, const Pose2& T_world_laser,
              double range_max_m = testing::LaserModel().range_max_m) {
  const testing::LaserModel laser;
  Scan scan;
  scan.beam_count = laser.beam_count;
  scan.angle_min_rad = laser.angle_min_rad;
  scan.angle_increment_rad = laser.angle_increment_rad;
  scan.range_min_m = laser.range_min_m;
  scan.range_max_m = range_max_m;
  for (int i = 0; i < laser.beam_count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const RayCastResult ray = castRay(grid, T_world_laser.x_m, T_world_laser.y_m,
                                      T_world_laser.theta_rad + scan.angle(i), range_max_m);
    if (ray.hit && ray.range_m < range_max_m && ray.range_m >= laser.range_min_m) {
      scan.ranges_m[k] = static_cast<float>(ray.range_m);
      scan.flags[k] = kBeamOk;
    } else {
      scan.ranges_m[k] = static_cast<float>(range_max_m);
      scan.flags[k] = kBeamOverflow;
    }
  }
  return scan;
}

// Matched beams (every stride-th with a return) whose end point lies on the box.
int beamsOnTheBox(const Scan& scan, const Pose2& T_world_laser, int stride) {
  const Box b = Corridor::box();
  int n = 0;
  for (int i = 0; i < scan.beam_count; i += stride) {
    if (!scan.hasReturn(i)) continue;
    const double r = scan.ranges_m[static_cast<std::size_t>(i)], a = scan.angle(i);
    double x, y;
    T_world_laser.transformPoint(r * std::cos(a), r * std::sin(a), &x, &y);
    if (x > b.x0 - 0.06 && x < b.x1 && y > b.y0 && y < b.y1 + 0.06) ++n;
  }
  return n;
}

int beamsWithReturn(const Scan& scan, int stride) {
  int n = 0;
  for (int i = 0; i < scan.beam_count; i += stride) n += scan.hasReturn(i) ? 1 : 0;
  return n;
}

struct CorridorRun {
  double final_error_m = 0.0;
  double max_error_m = 0.0;
  int scans_seeing_box = 0;
  int gated_scans_seeing_box = 0;  // ... of which the gate left beams out
  int lost_scans = 0;
};

// 50 scans along the corridor centre line (x 13 → 17 m) with exact odometry, the map given to
// the tracker or not.
CorridorRun runCorridor(const PoseTrackerOptions& options, bool pass_map) {
  const Corridor& c = corridor();
  PoseTracker tracker(options);
  const Pose2 T_odom_map{3.0, -1.0, 0.3};  // the odometry frame is arbitrary
  Pose2 truth{13.0, 2.1, 0.0};
  tracker.initialize(truth, T_odom_map.compose(truth));
  CorridorRun run;
  for (int k = 1; k <= 50; ++k) {
    truth = Pose2{13.0 + 0.08 * k, 2.1, 0.0};
    const Pose2 laser = truth.compose(options.T_robot_laser);
    const Scan scan = castScan(c.world, laser);
    const TrackingEstimate& e =
        tracker.onScan(&c.field, scan, T_odom_map.compose(truth), pass_map ? &c.map : nullptr);
    const double err = translationError(e.T_map_robot, truth);
    run.max_error_m = std::max(run.max_error_m, err);
    run.final_error_m = err;
    if (e.state != TrackingState::kTracking) ++run.lost_scans;
    if (beamsOnTheBox(scan, laser, options.beam_stride) > 0) {
      ++run.scans_seeing_box;
      if (tracker.inconsistentBeams() > 0) ++run.gated_scans_seeing_box;
    }
    if (!pass_map || options.consistency_abs_m <= 0.0) {
      EXPECT_EQ(tracker.inconsistentBeams(), 0);
    }
  }
  return run;
}

TEST(PoseTrackerTest, ConsistencyGateKeepsAnUnmappedBoxFromDraggingThePoseAlongACorridor) {
  PoseTrackerOptions o;
  o.T_robot_laser = Pose2{0.15, 0.0, 0.0};
  const CorridorRun gated = runCorridor(o, true);
  const CorridorRun no_map = runCorridor(o, false);
  PoseTrackerOptions off = o;
  off.consistency_abs_m = 0.0;
  const CorridorRun disabled = runCorridor(off, true);
  std::printf(
      "corridor with an unmapped box: final error gated %.4f m (max %.4f), without the map "
      "%.4f m (max %.4f), gate disabled %.4f m; %d scans see the box\n",
      gated.final_error_m, gated.max_error_m, no_map.final_error_m, no_map.max_error_m,
      disabled.final_error_m, gated.scans_seeing_box);
  EXPECT_GE(gated.scans_seeing_box, 40);  // the box is in view nearly all the way
  EXPECT_EQ(gated.gated_scans_seeing_box, gated.scans_seeing_box);
  EXPECT_LT(gated.final_error_m, 0.03);
  EXPECT_LT(gated.max_error_m, 0.03);
  EXPECT_EQ(gated.lost_scans, 0);
  // Without the map nothing is left out, and the same scans are matched either way.
  EXPECT_EQ(no_map.scans_seeing_box, gated.scans_seeing_box);
  EXPECT_EQ(disabled.final_error_m, no_map.final_error_m);
}

TEST(PoseTrackerTest, ConsistencyGateStandsAsideWhenThePredictionIsFarOff) {
  const Corridor& c = corridor();
  const Pose2 truth{15.0, 2.1, 0.0};
  const Scan scan = castScan(c.map, truth);  // the map explains every beam at the truth
  const int candidates = beamsWithReturn(scan, PoseTrackerOptions().beam_stride);
  ASSERT_GT(candidates, 60);
  // The prediction 0.25 m off sideways and turned by 0.05 rad: the ranges to both walls change
  // by more than the tolerance for most beams.
  const Pose2 predicted{15.0, 2.35, 0.05};
  PoseTrackerOptions measure;
  measure.min_consistent_fraction = 0.0;  // gate whatever is left
  measure.min_points = 3;
  PoseTracker probe(measure);
  probe.initialize(predicted, Pose2{});
  probe.onScan(&c.field, scan, Pose2{}, &c.map);
  const int consistent = candidates - probe.inconsistentBeams();
  std::printf("far-off prediction: %d of %d beams consistent\n", consistent, candidates);
  ASSERT_GT(probe.inconsistentBeams(), 0);
  ASSERT_EQ(probe.matchedBeams(), consistent);
  ASSERT_GE(consistent, 20);  // enough for min_points: it is the fraction that decides below
  ASSERT_LT(consistent, PoseTrackerOptions().min_consistent_fraction * candidates);
  // Default fraction: the gate stands aside and every beam is matched.
  PoseTracker tracker{PoseTrackerOptions()};
  tracker.initialize(predicted, Pose2{});
  tracker.onScan(&c.field, scan, Pose2{}, &c.map);
  EXPECT_EQ(tracker.inconsistentBeams(), 0);
  EXPECT_EQ(tracker.matchedBeams(), candidates);
  // At the truth every beam is consistent: nothing is left out either.
  PoseTracker at_truth(measure);
  at_truth.initialize(truth, Pose2{});
  at_truth.onScan(&c.field, scan, Pose2{}, &c.map);
  EXPECT_EQ(at_truth.inconsistentBeams(), 0);
  EXPECT_EQ(at_truth.matchedBeams(), candidates);
}

TEST(PoseTrackerTest, ConsistencyGateOptionsValidate) {
  const double nan = std::nan("");
  const double inf = std::numeric_limits<double>::infinity();
  for (const double v : {-0.01, nan, inf}) {
    PoseTrackerOptions o;
    o.consistency_abs_m = v;
    EXPECT_FALSE(o.validate().isOk()) << "consistency_abs_m " << v;
    o = PoseTrackerOptions();
    o.consistency_rel = v;
    EXPECT_FALSE(o.validate().isOk()) << "consistency_rel " << v;
  }
  for (const double v : {-0.01, 1.01, nan}) {
    PoseTrackerOptions o;
    o.min_consistent_fraction = v;
    const Status s = o.validate();
    EXPECT_FALSE(s.isOk()) << "min_consistent_fraction " << v;
    EXPECT_NE(s.message().find("consisten"), std::string::npos) << s.message();
  }
  PoseTrackerOptions edges;
  edges.consistency_abs_m = 0.0;  // disables the gate
  edges.consistency_rel = 0.0;
  edges.min_consistent_fraction = 1.0;
  EXPECT_TRUE(edges.validate().isOk());
  edges.min_consistent_fraction = 0.0;
  EXPECT_TRUE(edges.validate().isOk());
}

TEST(PoseTrackerTest, LostTrackerRelocalizesWithinItsWindow) {
  const Corridor& c = corridor();
  PoseTrackerOptions o;  // laser at the robot's origin
  const Pose2 truth{19.0, 2.1, 0.0};
  const Scan scan = castScan(c.map, truth);  // the spur ahead fixes x, the walls y and θ
  PoseTracker tracker(o);
  // Started 1.2 m sideways and 0.3 rad off, beyond the field's reach: no ordinary match there.
  tracker.initialize(Pose2{19.0, 3.3, 0.3}, Pose2{});
  bool was_lost = false;
  for (int i = 0; i < 40; ++i) {
    tracker.onScan(&c.field, scan, Pose2{}, &c.map);
    was_lost = was_lost || tracker.state() == TrackingState::kLost;
  }
  const Pose2 e = truth.between(tracker.estimate().T_map_robot);
  std::printf("relocalisation: %d searches, %d taken, error %.4f m / %.4f rad\n",
              tracker.relocalizationSearches(), tracker.relocalizations(), std::hypot(e.x_m, e.y_m),
              e.theta_rad);
  EXPECT_TRUE(was_lost);
  EXPECT_GE(tracker.relocalizations(), 1);
  EXPECT_EQ(tracker.state(), TrackingState::kTracking);
  EXPECT_LT(std::hypot(e.x_m, e.y_m), 0.05);
  EXPECT_LT(std::abs(e.theta_rad), 0.01);
  // Disabled: the tracker stays lost where it was.
  PoseTrackerOptions off = o;
  off.relocalize_every_scans = 0;
  PoseTracker stuck(off);
  stuck.initialize(Pose2{19.0, 3.3, 0.3}, Pose2{});
  for (int i = 0; i < 40; ++i) stuck.onScan(&c.field, scan, Pose2{}, &c.map);
  EXPECT_EQ(stuck.relocalizations(), 0);
  EXPECT_EQ(stuck.state(), TrackingState::kLost);
}

TEST(PoseTrackerTest, OdometryWatchdogDropsCorrectionsThatHoldThePoseWhileOdometryMoves) {
  const Corridor& c = corridor();
  PoseTrackerOptions o;
  const Pose2 truth{19.0, 2.1, 0.0};
  const Scan scan = castScan(c.map, truth);
  PoseTracker tracker(o);
  tracker.initialize(truth, Pose2{});
  // Odometry reports a turn of 0.01 rad per scan while every scan says the robot stands still:
  // the walls hold the heading, which the watchdog refuses once the window's heading differs
  // from odometry's by more than 0.1 rad.
  int tripped_at = -1;
  for (int i = 1; i <= 40 && tripped_at < 0; ++i) {
    tracker.onScan(&c.field, scan, Pose2{0.0, 0.0, 0.01 * i}, &c.map);
    if (tracker.watchdogTrips() > 0) tripped_at = i;
  }
  std::printf("watchdog tripped at scan %d, heading %.4f rad\n", tripped_at,
              tracker.estimate().T_map_robot.theta_rad);
  ASSERT_GT(tripped_at, 0);
  EXPECT_LE(tripped_at, 2 * o.odometry_window_scans);
  EXPECT_EQ(tracker.state(), TrackingState::kLost);
  // The estimate continued from the window's start by odometry: it turned with it.
  EXPECT_GT(tracker.estimate().T_map_robot.theta_rad, 0.1);
  // Odometry and scans that agree never trip it.
  PoseTracker calm(o);
  calm.initialize(truth, Pose2{});
  for (int i = 0; i < 60; ++i) calm.onScan(&c.field, scan, Pose2{}, &c.map);
  EXPECT_EQ(calm.watchdogTrips(), 0);
  EXPECT_EQ(calm.state(), TrackingState::kTracking);
  // Options are checked.
  PoseTrackerOptions bad = o;
  bad.odometry_window_scans = 65;
  EXPECT_FALSE(bad.validate().isOk());
  bad = o;
  bad.relocalize_step_m = 0.0;
  EXPECT_FALSE(bad.validate().isOk());
}

// ---------------------------------------------------------------------------------------------
// Degeneracy-aware correction: a 60 m corridor of two parallel walls and nothing else; with
// the laser's range cut to 8 m, a robot at x = 30 sees no end, so its scans say nothing about x.
// A variant has a 0.2 m bump on the south wall at x = 31: a few stray endpoints whose pull on x
// stays below degeneracy_ratio of what the walls say about y.

struct LongCorridor {
  explicit LongCorridor(bool bump)
      : geometry(GridGeometry::create(Pose2{-0.525, -0.225}, 0.05, 1220, 100).value()),
        map(testing::rasterize(boxes(bump), geometry)),
        field(geometry, Corridor::fieldOptions()) {
    EXPECT_TRUE(field.rebuild(map).isOk());
  }
  static std::vector<Box> boxes(bool bump) {
    std::vector<Box> b = {{0.0, 0.0, 60.0, 0.2}, {0.0, 4.0, 60.0, 4.2}};
    if (bump) b.push_back({31.0, 0.2, 31.2, 0.4});
    return b;
  }
  GridGeometry geometry;
  OccupancyGrid map;
  LikelihoodField field;
};

const LongCorridor& longCorridor() {
  static const LongCorridor* c = new LongCorridor(false);
  return *c;
}

const LongCorridor& bumpyCorridor() {
  static const LongCorridor* c = new LongCorridor(true);
  return *c;
}

constexpr double kShortRangeM = 8.0;  // the laser's reach in the long corridor

// Eigen decomposition of the translational (x, y) block of a match's point information.
Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> translationalInformation(
    const LikelihoodField& field, const Scan& scan, const Pose2& prior) {
  CeresScanMatcher matcher{CeresScanMatcherOptions()};
  ScanPoints points;
  points.fromScan(scan, Pose2{}, PoseTrackerOptions().beam_stride);
  ScanMatchResult r;
  EXPECT_TRUE(matcher.match(field, prior, points, &r));
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(r.point_information.topLeftCorner<2, 2>());
}

struct DegeneracyRun {
  double max_step_m = 0.0;    // largest |estimate x - predicted x| of a scan
  double total_step_m = 0.0;  // sum of (estimate x - predicted x) over the scans
  Pose2 final_error;          // truth⁻¹ · estimate after the last scan
  int degenerate_scans = 0;
  int corrected_scans = 0;
  int lost_scans = 0;
};

// Drives `scans` scans along the centre line of the long corridor from x = 30 m, 5 cm per
// scan, with exact odometry and scans cast at the truth; the tracker starts `offset` off.
DegeneracyRun runLongCorridor(const PoseTrackerOptions& options, const Pose2& offset, int scans,
                              const LongCorridor& c = longCorridor()) {
  const Pose2 T_odom_map{-4.0, 7.0, -0.6};  // the odometry frame is arbitrary
  Pose2 truth{30.0, 2.1, 0.0};
  PoseTracker tracker(options);
  tracker.initialize(truth.compose(offset), T_odom_map.compose(truth));
  Pose2 last_odom = T_odom_map.compose(truth);
  DegeneracyRun run;
  for (int k = 1; k <= scans; ++k) {
    truth = Pose2{30.0 + 0.05 * k, 2.1, 0.0};
    const Pose2 odom = T_odom_map.compose(truth);
    const Pose2 predicted = tracker.estimate().T_map_robot.compose(last_odom.between(odom));
    last_odom = odom;
    const TrackingEstimate& e =
        tracker.onScan(&c.field, castScan(c.map, truth, kShortRangeM), odom, &c.map);
    run.max_step_m = std::max(run.max_step_m, std::abs(e.T_map_robot.x_m - predicted.x_m));
    run.total_step_m += e.T_map_robot.x_m - predicted.x_m;
    if (e.corrected) ++run.corrected_scans;
    if (e.state != TrackingState::kTracking) ++run.lost_scans;
  }
  run.final_error = truth.between(tracker.estimate().T_map_robot);
  run.degenerate_scans = tracker.degenerateScans();
  return run;
}

TEST(PoseTrackerTest, CorridorPointInformationIsWeakAlongTheCorridor) {
  const LongCorridor& c = longCorridor();
  const Pose2 truth{30.0, 2.1, 0.0};
  const Scan scan = castScan(c.map, truth, kShortRangeM);
  ASSERT_GT(beamsWithReturn(scan, PoseTrackerOptions().beam_stride), 60);
  // From the truth and from a prediction 0.1 m off along and across the corridor alike.
  for (const Pose2& prior : {truth, Pose2{30.1, 2.1, 0.0}, Pose2{30.0, 2.2, 0.0}}) {
    const auto eig = translationalInformation(c.field, scan, prior);
    ASSERT_EQ(eig.info(), Eigen::Success);
    const double weak = eig.eigenvalues()(0), strong = eig.eigenvalues()(1);
    std::printf("long corridor from (%.2f, %.2f): information %.4g along, %.4g across\n", prior.x_m,
                prior.y_m, weak, strong);
    EXPECT_GT(strong, 0.0);
    EXPECT_LT(weak, 0.01 * strong);
    EXPECT_GT(std::abs(eig.eigenvectors().col(0).x()), 0.99);  // the weak direction is x
  }
  // Near the spur of the short corridor both directions are observed, the weaker at about 15 %
  // of the stronger: a correction the default ratio (0.3) leaves to odometry on most scans,
  // and a ratio of 0.1 keeps (see ScanSeeingTheSpur... below).
  const Corridor& s = corridor();
  const Pose2 at_spur{19.0, 2.1, 0.0};
  const auto eig =
      translationalInformation(s.field, castScan(s.map, at_spur, kShortRangeM), at_spur);
  ASSERT_EQ(eig.info(), Eigen::Success);
  std::printf("at the spur: information %.4g weakest, %.4g strongest\n", eig.eigenvalues()(0),
              eig.eigenvalues()(1));
  EXPECT_GE(eig.eigenvalues()(0), 0.1 * eig.eigenvalues()(1));
  EXPECT_LT(eig.eigenvalues()(0), PoseTrackerOptions().degeneracy_ratio * eig.eigenvalues()(1));
}

TEST(PoseTrackerTest, DegenerateCorridorKeepsTheAlongTrackPredictionAndCorrectsCrossTrack) {
  const PoseTrackerOptions o;
  ASSERT_EQ(o.degeneracy_ratio, 0.3);  // the documented default
  constexpr int kScans = 20;
  const DegeneracyRun along = runLongCorridor(o, Pose2{0.10, 0.0, 0.0}, kScans);
  const DegeneracyRun across = runLongCorridor(o, Pose2{0.0, 0.10, 0.0}, kScans);
  PoseTrackerOptions off = o;
  off.degeneracy_ratio = 0.0;
  const DegeneracyRun along_off = runLongCorridor(off, Pose2{0.10, 0.0, 0.0}, kScans);
  std::printf(
      "long corridor, %d scans: along-track offset kept at %.4f m (largest step %.5f m, %d "
      "degenerate); cross-track offset left %.4f m; without the check along-track %.4f m\n",
      kScans, along.final_error.x_m, along.max_step_m, along.degenerate_scans,
      across.final_error.y_m, along_off.final_error.x_m);
  // Along: every scan is matched and counted degenerate, and x follows the prediction.
  EXPECT_EQ(along.corrected_scans, kScans);
  EXPECT_EQ(along.degenerate_scans, kScans);
  EXPECT_EQ(along.lost_scans, 0);
  EXPECT_LT(along.max_step_m, 0.001);
  EXPECT_NEAR(along.final_error.x_m, 0.10, 0.005);
  EXPECT_LT(std::abs(along.final_error.y_m), 0.02);
  // Across: the walls fix y, the correction is kept.
  EXPECT_EQ(across.corrected_scans, kScans);
  EXPECT_EQ(across.degenerate_scans, kScans);
  EXPECT_EQ(across.lost_scans, 0);
  EXPECT_LT(std::abs(across.final_error.y_m), 0.02);
  EXPECT_LT(std::abs(across.final_error.x_m), 0.005);  // and no along-track drift appears
  // Disabled: the check never fires.
  EXPECT_EQ(along_off.degenerate_scans, 0);
  EXPECT_EQ(along_off.corrected_scans, kScans);
}

TEST(PoseTrackerTest, StrayEndpointsInADegenerateCorridorDoNotCorrectAlongTrack) {
  const LongCorridor& c = bumpyCorridor();
  constexpr int kScans = 20;
  const DegeneracyRun kept =
      runLongCorridor(PoseTrackerOptions(), Pose2{0.10, 0.0, 0.0}, kScans, c);
  PoseTrackerOptions off;
  off.degeneracy_ratio = 0.0;
  const DegeneracyRun pulled = runLongCorridor(off, Pose2{0.10, 0.0, 0.0}, kScans, c);
  std::printf(
      "corridor with a bump: along-track offset %.4f m with the check (largest step %.5f m), "
      "%.4f m without (the bump pulled x by %.4f m)\n",
      kept.final_error.x_m, kept.max_step_m, pulled.final_error.x_m, pulled.total_step_m);
  // Without the check the bump's endpoints do move x: that is what the check has to drop.
  ASSERT_LT(pulled.total_step_m, -0.01);
  EXPECT_EQ(pulled.degenerate_scans, 0);
  EXPECT_EQ(kept.degenerate_scans, kScans);
  EXPECT_EQ(kept.corrected_scans, kScans);
  EXPECT_LT(kept.max_step_m, 0.001);
  EXPECT_NEAR(kept.final_error.x_m, 0.10, 0.002);
  EXPECT_LT(std::abs(kept.final_error.y_m), 0.02);
}

TEST(PoseTrackerTest, ScanSeeingTheSpurIsNotDegenerateAndCorrectsAlongTrack) {
  const Corridor& c = corridor();
  const Pose2 truth{19.0, 2.1, 0.0};
  const Scan scan = castScan(c.map, truth, kShortRangeM);  // the spur at x = 20 ahead
  // A ratio under the spur's share of the information (about 15 %): every scan corrects x.
  PoseTrackerOptions o;
  o.degeneracy_ratio = 0.1;
  PoseTracker tracker{o};
  tracker.initialize(Pose2{18.9, 2.1, 0.0}, Pose2{});  // 0.10 m short along the corridor
  double first_error = 0.0;
  for (int i = 0; i < 30; ++i) {
    const TrackingEstimate& e = tracker.onScan(&c.field, scan, Pose2{}, &c.map);
    EXPECT_TRUE(e.corrected) << "scan " << i;
    if (i == 0) first_error = e.T_map_robot.x_m - truth.x_m;
  }
  const Pose2 error = truth.between(tracker.estimate().T_map_robot);
  std::printf("at the spur: along-track error %.4f m after one scan, %.4f m after 30\n",
              first_error, error.x_m);
  EXPECT_EQ(tracker.degenerateScans(), 0);
  EXPECT_EQ(tracker.state(), TrackingState::kTracking);
  EXPECT_GT(first_error, -0.10 + 0.001);  // the first scan already moves x toward the truth
  EXPECT_LT(std::abs(error.x_m), 0.03);
  EXPECT_LT(std::abs(error.y_m), 0.02);
}

TEST(PoseTrackerTest, DefaultRatioStillCorrectsAlongTrackAtTheSpurButMoreSlowly) {
  // With the default 0.3 the spur's scans are degenerate while the estimate is far off and
  // correct x once the spur's share of the information grows near the truth: the offset
  // shrinks, more slowly than with 0.1. (End to end, the higher ratio keeps a moved
  // container's faces from dragging the pose along corridors: see docs/architecture.md.)
  const Corridor& c = corridor();
  const Pose2 truth{19.0, 2.1, 0.0};
  const Scan scan = castScan(c.map, truth, kShortRangeM);
  PoseTracker tracker{PoseTrackerOptions()};
  tracker.initialize(Pose2{18.9, 2.1, 0.0}, Pose2{});
  for (int i = 0; i < 30; ++i) tracker.onScan(&c.field, scan, Pose2{}, &c.map);
  const Pose2 error = truth.between(tracker.estimate().T_map_robot);
  std::printf(
      "at the spur, default ratio: along-track error %.4f m after 30 scans, %d degenerate\n",
      error.x_m, tracker.degenerateScans());
  EXPECT_GT(tracker.degenerateScans(), 0);
  EXPECT_LT(tracker.degenerateScans(), 30);
  EXPECT_EQ(tracker.state(), TrackingState::kTracking);
  EXPECT_LT(std::abs(error.x_m), 0.05);  // from 0.10
  EXPECT_LT(std::abs(error.y_m), 0.02);
}

TEST(PoseTrackerTest, DegeneracyRatioOptionsValidate) {
  for (const double v : {-0.01, 1.0, 1.5, std::nan(""), std::numeric_limits<double>::infinity()}) {
    PoseTrackerOptions o;
    o.degeneracy_ratio = v;
    const Status s = o.validate();
    EXPECT_FALSE(s.isOk()) << "degeneracy_ratio " << v;
    EXPECT_NE(s.message().find("degeneracy_ratio"), std::string::npos) << s.message();
  }
  for (const double v : {0.0, 0.1, 0.99}) {
    PoseTrackerOptions o;
    o.degeneracy_ratio = v;
    EXPECT_TRUE(o.validate().isOk()) << "degeneracy_ratio " << v;
  }
}

}  // namespace
}  // namespace deltamap::core
