#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include "core/alignment/correlative_matcher.h"
#include "core/alignment/delta_map_renderer.h"
#include "core/alignment/point_to_line_icp.h"
#include "core/alignment/scan_graph_aligner.h"
#include "core/grid/acceptance_index.h"
#include "tests/core/matching/alloc_counter.h"
#include "tests/core/matching/synthetic_warehouse.h"

namespace deltamap::core {
namespace {

using testing::Box;

Scan scanAt(const std::vector<Box>& boxes, const Pose2& T_world_laser, std::mt19937* rng) {
  Scan scan;
  testing::simulateScan(boxes, T_world_laser, testing::LaserModel(), rng, &scan);
  return scan;
}

double translationError(const Pose2& a, const Pose2& b) {
  return std::hypot(a.x_m - b.x_m, a.y_m - b.y_m);
}

// The warehouse after goods were moved: pallets along the south wall of the south corridor.
std::vector<Box> changedWarehouse() {
  std::vector<Box> boxes = testing::warehouseBoxes();
  boxes.push_back({8.0, 0.2, 9.2, 1.2});
  boxes.push_back({10.5, 0.2, 11.7, 1.0});
  boxes.push_back({13.0, 3.9, 14.2, 5.0});  // against the block's south face
  return boxes;
}

// A store of `count` scans along the south corridor and round the corner northwards, every
// third pose of a 5 cm trajectory, with noisy odometry accumulated over the fine steps.
struct Episode {
  std::vector<Pose2> truth, odometry;
  std::vector<Scan> scans;
};

Episode makeEpisode(const std::vector<Box>& world, int count, unsigned seed,
                    const Pose2& T_robot_laser = Pose2{}) {
  std::vector<Pose2> fine;
  for (double x = 3.0; x < 17.5 - 1e-9; x += 0.05) fine.push_back({x, 2.5, 0.0});
  for (int k = 0; k <= 9; ++k) fine.push_back({17.5, 2.5, k * M_PI / 18.0});
  for (double y = 2.55; y < 12.0; y += 0.05) fine.push_back({17.5, y, M_PI / 2});
  std::mt19937 rng(seed);
  Episode e;
  Pose2 odom{100.0, -50.0, 2.0};
  for (std::size_t k = 0; k < fine.size() && static_cast<int>(e.truth.size()) < count; ++k) {
    if (k > 0) {
      odom = odom.compose(
          testing::noisyDelta(fine[k - 1].between(fine[k]), testing::OdometryNoise(), &rng));
    }
    if (k % 3 != 0) continue;
    e.truth.push_back(fine[k]);
    e.odometry.push_back(odom);
    e.scans.push_back(scanAt(world, fine[k].compose(T_robot_laser), &rng));
  }
  return e;
}

// RMS position error after removing the gauge: the best rigid 2-D transform (Procrustes)
// from the estimate onto the truth is applied first.
double gaugeFreeRmsError(const std::vector<Pose2>& estimate, const std::vector<Pose2>& truth) {
  const std::size_t n = estimate.size();
  double mex = 0, mey = 0, mtx = 0, mty = 0;
  for (std::size_t i = 0; i < n; ++i) {
    mex += estimate[i].x_m;
    mey += estimate[i].y_m;
    mtx += truth[i].x_m;
    mty += truth[i].y_m;
  }
  mex /= n;
  mey /= n;
  mtx /= n;
  mty /= n;
  double sc = 0, ss = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double ex = estimate[i].x_m - mex, ey = estimate[i].y_m - mey;
    const double tx = truth[i].x_m - mtx, ty = truth[i].y_m - mty;
    sc += ex * tx + ey * ty;
    ss += ex * ty - ey * tx;
  }
  const double th = std::atan2(ss, sc), c = std::cos(th), s = std::sin(th);
  double sum = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double ex = estimate[i].x_m - mex, ey = estimate[i].y_m - mey;
    const double x = c * ex - s * ey + mtx, y = s * ex + c * ey + mty;
    sum += (x - truth[i].x_m) * (x - truth[i].x_m) + (y - truth[i].y_m) * (y - truth[i].y_m);
  }
  return std::sqrt(sum / n);
}

// ---------------------------------------------------------------------------------------------

TEST(PointToLineIcpTest, OptionsValidate) {
  IcpOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.final_correspondence_distance_m = 1.0;  // above the initial gate
  EXPECT_FALSE(o.validate().isOk());
  o = IcpOptions();
  o.min_overlap = 1.5;
  EXPECT_FALSE(o.validate().isOk());
}

TEST(PointToLineIcpTest, NormalsAreWallNormals) {
  std::mt19937 rng(1);
  const Scan scan = scanAt(testing::warehouseBoxes(), Pose2{2.5, 10.0, M_PI / 2}, &rng);
  OrientedPoints p;
  p.fromScan(scan, Pose2{}, 1, 0.25);
  int checked = 0, good = 0;
  for (int i = 0; i < p.count; ++i) {
    // Endpoints on the west wall (x = 0.2) or the block's west face (x = 5): normal ±x.
    const double wx = 2.5 - p.y_m[static_cast<std::size_t>(i)];  // robot faces +y
    if (!p.has_normal[static_cast<std::size_t>(i)]) continue;
    if (std::abs(wx - 0.2) < 0.05 || std::abs(wx - 5.0) < 0.05) {
      ++checked;
      if (std::abs(p.ny[static_cast<std::size_t>(i)]) > 0.98) ++good;  // robot y = world -x
    }
  }
  EXPECT_GT(checked, 100);
  EXPECT_GT(good, checked * 95 / 100);  // only points next to a corner may be off
}

TEST(PointToLineIcpTest, RecoversRelativePoseAndGatesNonOverlappingScans) {
  std::mt19937 rng(2);
  const std::vector<Box> world = testing::warehouseBoxes();
  // Near the corridor junction, where walls of both orientations are in view.
  const Pose2 a{17.0, 3.0, 0.3}, b{17.4, 3.3, 0.4};
  OrientedPoints pa, pb;
  pa.fromScan(scanAt(world, a, &rng), Pose2{}, 2, 0.25);
  pb.fromScan(scanAt(world, b, &rng), Pose2{}, 2, 0.25);
  PointToLineIcp icp{IcpOptions()};
  icp.setReference(pa);
  const Pose2 truth = a.between(b);
  const Pose2 guess{truth.x_m + 0.10, truth.y_m - 0.08, truth.theta_rad + 0.02};
  const IcpResult r = icp.match(pb, guess);
  EXPECT_TRUE(r.accepted);
  EXPECT_LT(translationError(r.T_reference_query, truth), 0.01);
  EXPECT_LT(std::abs(normalizeAngle(r.T_reference_query.theta_rad - truth.theta_rad)), 0.002);
  EXPECT_GT(r.overlap, 0.5);  // far endpoints lie beyond the final correspondence gate
  EXPECT_LT(r.rms_m, 0.02);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(r.information);
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);

  // A scan taken elsewhere (north-east corridor) does not pass the gate.
  OrientedPoints far;
  far.fromScan(scanAt(world, Pose2{27.0, 32.0, 2.0}, &rng), Pose2{}, 2, 0.25);
  const IcpResult bad = icp.match(far, guess);
  EXPECT_FALSE(bad.accepted);
}

TEST(PointToLineIcpTest, InformationShowsCorridorDegeneracy) {
  // Looking along a corridor, walls parallel to it fix the lateral offset and the heading far
  // better than the position along it; the information matrix must say so, so that the pose
  // graph leans on odometry along the corridor.
  std::mt19937 rng(4);
  const std::vector<Box> world = testing::warehouseBoxes();
  const Pose2 a{6.0, 2.5, 0.0}, b{6.5, 2.5, 0.0};
  OrientedPoints pa, pb;
  pa.fromScan(scanAt(world, a, &rng), Pose2{}, 2, 0.25);
  pb.fromScan(scanAt(world, b, &rng), Pose2{}, 2, 0.25);
  PointToLineIcp icp{IcpOptions()};
  icp.setReference(pa);
  const IcpResult r = icp.match(pb, a.between(b));
  EXPECT_TRUE(r.accepted);
  EXPECT_LT(r.information(0, 0), 0.2 * r.information(1, 1));
  EXPECT_LT(std::abs(r.T_reference_query.y_m), 0.005);  // the well-constrained direction
}

TEST(ScanGraphAlignerTest, RelativePoseJacobianMatchesNumericDifferentiation) {
  Eigen::Matrix3d L;
  L << 10.0, 1.0, 0.5, 0.0, 8.0, -0.3, 0.0, 0.0, 20.0;
  std::unique_ptr<ceres::CostFunction> cost(
      createRelativePoseCostFunction(Pose2{0.4, -0.1, 3.0}, L));
  ASSERT_EQ(cost->num_residuals(), 3);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  for (int trial = 0; trial < 20; ++trial) {
    double a[3] = {u(rng), u(rng), u(rng)};
    double b[3] = {u(rng), u(rng), a[2] + 3.0 + 0.2 * u(rng)};  // near the ±π seam
    double ja[9], jb[9], r[3];
    double* jac[] = {ja, jb};
    const double* params[] = {a, b};
    ASSERT_TRUE(cost->Evaluate(params, r, jac));
    for (int block = 0; block < 2; ++block) {
      for (int k = 0; k < 3; ++k) {
        double* x = block == 0 ? a : b;
        const double h = 1e-6, saved = x[k];
        double rp[3], rm[3];
        x[k] = saved + h;
        cost->Evaluate(params, rp, nullptr);
        x[k] = saved - h;
        cost->Evaluate(params, rm, nullptr);
        x[k] = saved;
        for (int row = 0; row < 3; ++row) {
          const double numeric = (rp[row] - rm[row]) / (2 * h);
          const double analytic = (block == 0 ? ja : jb)[row * 3 + k];
          EXPECT_NEAR(analytic, numeric, 1e-5 * (1.0 + std::abs(numeric)));
        }
      }
    }
    // The angle residual stays wrapped.
    EXPECT_LE(std::abs(r[2]), 20.0 * M_PI + 1e-9);
  }
  // At the measurement the residual is zero, also across the seam.
  const Pose2 pa{1.0, 2.0, 2.9};
  const Pose2 pb = pa.compose(Pose2{0.4, -0.1, 3.0});
  const double a[3] = {pa.x_m, pa.y_m, pa.theta_rad}, b[3] = {pb.x_m, pb.y_m, pb.theta_rad};
  const double* params[] = {a, b};
  double r[3];
  cost->Evaluate(params, r, nullptr);
  EXPECT_LT(std::hypot(r[0], std::hypot(r[1], r[2])), 1e-9);
}

TEST(ScanGraphAlignerTest, OptionsValidateAndCapacity) {
  ScanGraphAlignerOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.capacity = 1;
  EXPECT_FALSE(o.validate().isOk());
  o = ScanGraphAlignerOptions();
  o.icp.max_iterations = 0;
  EXPECT_FALSE(o.validate().isOk());

  o = ScanGraphAlignerOptions();
  o.capacity = 3;
  ScanGraphAligner aligner(o);
  Scan scan;
  EXPECT_EQ(aligner.align().code(), StatusCode::kFailedPrecondition);
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(aligner.addScan(Pose2{}, Pose2{}, scan).isOk());
  EXPECT_EQ(aligner.addScan(Pose2{}, Pose2{}, scan).code(), StatusCode::kOutOfRange);
  EXPECT_EQ(aligner.addScan(Pose2{std::nan(""), 0, 0}, Pose2{}, scan).code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(aligner.size(), 3);
  aligner.clear();
  EXPECT_EQ(aligner.size(), 0);
}

TEST(ScanGraphAlignerTest, AlignedPosesAtLeastThreeTimesBetterThanOdometryOver100Scans) {
  const std::vector<Box> world = changedWarehouse();
  ScanGraphAlignerOptions o;
  o.T_robot_laser = Pose2{0.15, 0.0, 0.0};
  int runs = 0;
  for (const unsigned seed : {31u, 32u, 33u}) {
    const Episode e = makeEpisode(world, 100, seed, o.T_robot_laser);
    ASSERT_EQ(e.truth.size(), 100u);
    ScanGraphAligner aligner(o);
    for (int i = 0; i < 100; ++i) {
      // Localisation estimates: good at the start (the change comes later), then odometry.
      const Pose2 T_map_robot =
          i == 0 ? e.truth[0] : e.truth[0].compose(e.odometry[0].between(e.odometry[i]));
      ASSERT_TRUE(aligner.addScan(T_map_robot, e.odometry[i], e.scans[i]).isOk());
    }
    ASSERT_TRUE(aligner.align().isOk());
    std::vector<Pose2> aligned, odometry;
    for (int i = 0; i < 100; ++i) {
      aligned.push_back(aligner.alignedPose(i));
      odometry.push_back(aligner.odometryPose(i));
    }
    const double odometry_error = gaugeFreeRmsError(odometry, e.truth);
    const double aligned_error = gaugeFreeRmsError(aligned, e.truth);
    std::printf(
        "seed %u: gauge-free RMS error odometry %.4f m, aligned %.4f m (%.1fx), "
        "ICP %d/%d accepted\n",
        seed, odometry_error, aligned_error, odometry_error / aligned_error,
        aligner.stats().icp_accepted, aligner.stats().icp_attempts);
    EXPECT_GT(odometry_error, 0.05);  // the noise is not negligible
    EXPECT_LT(aligned_error * 3.0, odometry_error);
    EXPECT_LT(aligned_error, 0.05);
    // The first node is the anchor: it stays at its localisation estimate.
    EXPECT_LT(translationError(aligner.alignedPose(0), e.truth[0]), 1e-9);
    ++runs;
  }
  EXPECT_EQ(runs, 3);
}

TEST(CorrelativeMatcherTest, FindsTheBasinWhereIcpAloneFails) {
  const std::vector<Box> world = testing::warehouseBoxes();
  std::mt19937 rng(41);
  // Reference at a corridor junction, query 0.6 m / 0.1 rad away; the guess is off by
  // 1.1 m and 0.25 rad, far outside ICP's 0.3 m correspondence gate.
  const Pose2 reference{17.5, 17.0, 0.3}, query{17.9, 17.45, 0.4};
  OrientedPoints ref_points, query_points;
  ref_points.fromScan(scanAt(world, reference, &rng), Pose2{}, 1, 0.25);
  query_points.fromScan(scanAt(world, query, &rng), Pose2{}, 1, 0.25);
  const Pose2 truth = reference.between(query);
  const Pose2 guess{truth.x_m + 0.8, truth.y_m - 0.8, truth.theta_rad - 0.25};
  PointToLineIcp icp{IcpOptions()};
  icp.setReference(ref_points);
  const IcpResult direct = icp.match(query_points, guess);
  EXPECT_GT(translationError(direct.T_reference_query, truth), 0.1);

  CorrelativeMatcherOptions o;
  ASSERT_TRUE(o.validate().isOk());
  CorrelativeMatcher matcher(o);
  const OrientedPoints* sets[] = {&ref_points};
  const Pose2 frames[] = {Pose2{}};
  matcher.setReference(sets, frames, 1);
  long allocations = 0;
  CorrelativeResult c;
  {
    testing::AllocationCounter counter;
    c = matcher.match(query_points, guess, 2);
    allocations = counter.allocations();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_LT(translationError(c.T_reference_query, truth), 0.1);
  EXPECT_LT(std::abs(normalizeAngle(c.T_reference_query.theta_rad - truth.theta_rad)), 0.02);
  EXPECT_GT(c.score, 0.6);
  const IcpResult refined = icp.match(query_points, c.T_reference_query);
  EXPECT_TRUE(refined.accepted);
  EXPECT_LT(translationError(refined.T_reference_query, truth), 0.02);
  // A query from elsewhere scores low at its best pose.
  OrientedPoints elsewhere;
  elsewhere.fromScan(scanAt(world, Pose2{2.5, 30.0, -1.2}, &rng), Pose2{}, 1, 0.25);
  EXPECT_LT(matcher.match(elsewhere, guess, 2).score, c.score - 0.3);

  o.window_m = -1.0;
  EXPECT_FALSE(o.validate().isOk());
}

// Nodes every 0.2 m around the loop of the warehouse, with drifting odometry; the robot returns
// to its start and drives the first 6 m again, where the only thing that can correct the drift
// is a loop closure.
struct LoopRun {
  double end_error_m = 0.0;  // position error of the last node (back at the start)
  double rms_error_m = 0.0;  // gauge-free RMS over all nodes
  double odometry_end_error_m = 0.0;
  int loop_closures = 0;
};

LoopRun runSyntheticLoop(const ScanGraphAlignerOptions& options, unsigned seed) {
  const std::vector<Box> world = testing::warehouseBoxes();
  std::vector<Pose2> fine = testing::loopTrajectory(0.05);
  const double from = fine.back().theta_rad;
  for (int i = 1; i <= 9; ++i) fine.push_back({2.5, 2.5, normalizeAngle(from - from * i / 9.0)});
  for (double x = 2.55; x < 8.5; x += 0.05) fine.push_back({x, 2.5, 0.0});
  testing::OdometryNoise noise;
  noise.rotation_bias_per_m = 0.0015;  // drifts ~0.1 rad and ~1 m over the 60 m loop
  noise.rotation_sigma_per_sqrt_m = 0.005;
  noise.translation_sigma_per_sqrt_m = 0.01;
  noise.lateral_sigma_per_sqrt_m = 0.005;
  std::mt19937 rng(seed);
  std::vector<Pose2> truth;
  ScanGraphAligner aligner(options);
  Pose2 odom = fine[0];
  for (std::size_t k = 0; k < fine.size(); ++k) {
    if (k > 0) odom = odom.compose(testing::noisyDelta(fine[k - 1].between(fine[k]), noise, &rng));
    if (k % 4 != 0 && k + 1 != fine.size()) continue;
    truth.push_back(fine[k]);
    const Scan scan = scanAt(world, fine[k].compose(options.T_robot_laser), &rng);
    EXPECT_TRUE(aligner.addScan(odom, odom, scan).isOk());
  }
  EXPECT_TRUE(aligner.align().isOk());
  LoopRun run;
  std::vector<Pose2> aligned;
  for (int i = 0; i < aligner.size(); ++i) aligned.push_back(aligner.alignedPose(i));
  const int last = aligner.size() - 1;
  run.end_error_m = translationError(aligned.back(), truth.back());
  run.odometry_end_error_m = translationError(aligner.odometryPose(last), truth.back());
  run.rms_error_m = gaugeFreeRmsError(aligned, truth);
  run.loop_closures = aligner.stats().loop_closures;
  return run;
}

TEST(ScanGraphAlignerTest, IncrementalLoopClosureCorrectsDriftOnASyntheticLoop) {
  ScanGraphAlignerOptions o;
  o.capacity = 500;
  o.T_robot_laser = Pose2{0.15, 0.0, 0.0};
  o.incremental = true;
  o.sequential_neighbours = 0;  // odometry only between consecutive nodes: drift stays
  o.loop_final_passes = 1;
  o.loop_query_stride = 2;
  o.correlative.window_m = 1.5;
  o.correlative.window_rad = 0.2;
  ASSERT_TRUE(o.validate().isOk());
  ScanGraphAlignerOptions without = o;
  without.loop_candidates_per_node = 0;
  o.loop_search_radius_m = 3.0;
  for (const unsigned seed : {51u}) {
    const LoopRun closed = runSyntheticLoop(o, seed);
    const LoopRun open = runSyntheticLoop(without, seed);
    std::printf(
        "seed %u: end of loop error odometry %.3f m, no closure %.3f m, with %d closures "
        "%.3f m; gauge-free RMS %.3f -> %.3f m\n",
        seed, closed.odometry_end_error_m, open.end_error_m, closed.loop_closures,
        closed.end_error_m, open.rms_error_m, closed.rms_error_m);
    EXPECT_GT(open.end_error_m, 0.5);  // the drift is real
    EXPECT_EQ(open.loop_closures, 0);
    EXPECT_GT(closed.loop_closures, 10);
    EXPECT_LT(closed.end_error_m, 0.1);
    EXPECT_LT(closed.end_error_m, open.end_error_m / 4.0);
    // Between the closures only odometry links the nodes: the middle of the loop improves less.
    EXPECT_LT(closed.rms_error_m, open.rms_error_m * 0.5);
  }
}

TEST(ScanGraphAlignerTest, LoadsAScanStore) {
  const Episode e = makeEpisode(testing::warehouseBoxes(), 40, 9);
  ScanStoreOptions so;
  so.capacity = 50;
  so.min_travel_m = 0.0;
  so.min_rotation_rad = 0.0;
  ScanStore store(so);
  for (int i = 0; i < 40; ++i) store.offer(e.truth[i], e.odometry[i], e.scans[i]);
  ASSERT_EQ(store.size(), 40);
  ScanGraphAlignerOptions o;
  o.capacity = 40;
  ScanGraphAligner aligner(o);
  ASSERT_TRUE(aligner.load(store).isOk());
  EXPECT_EQ(aligner.size(), 40);
  EXPECT_EQ(aligner.scan(7).ranges_m[100], e.scans[7].ranges_m[100]);
  EXPECT_LT(translationError(aligner.localisationPose(39), e.truth[39]), 1e-12);
  ASSERT_TRUE(aligner.align().isOk());
  EXPECT_GT(aligner.stats().icp_accepted, 60);
  // A store larger than the capacity is refused whole.
  store.offer(e.truth[0], e.odometry[0], e.scans[0]);
  EXPECT_EQ(aligner.load(store).code(), StatusCode::kOutOfRange);
  EXPECT_EQ(aligner.size(), 0);
}

TEST(ScanGraphAlignerTest, SoftAnchorsKeepTheGraphInTheMapFrame) {
  const std::vector<Box> world = changedWarehouse();
  ScanGraphAlignerOptions o;
  o.fix_first_node = false;
  o.anchor_sigma_m = 0.05;
  o.anchor_sigma_rad = 0.02;
  const Episode e = makeEpisode(world, 60, 7);
  ScanGraphAligner aligner(o);
  std::mt19937 rng(8);
  std::normal_distribution<double> g(0.0, 0.03);
  for (int i = 0; i < 60; ++i) {
    const Pose2 noisy{e.truth[i].x_m + g(rng), e.truth[i].y_m + g(rng), e.truth[i].theta_rad};
    ASSERT_TRUE(aligner.addScan(noisy, e.odometry[i], e.scans[i]).isOk());
  }
  ASSERT_TRUE(aligner.align().isOk());
  double worst = 0.0;
  for (int i = 0; i < 60; ++i) {
    worst = std::max(worst, translationError(aligner.alignedPose(i), e.truth[i]));
  }
  EXPECT_LT(worst, 0.05);  // absolute, no gauge removal
}

// ---------------------------------------------------------------------------------------------

TEST(DeltaMapRendererTest, RendersChangedRegionFromAlignedScans) {
  const GridGeometry geometry = testing::warehouseGeometry();
  const std::vector<Box> world = changedWarehouse();
  const OccupancyGrid map = testing::rasterize(testing::warehouseBoxes(), geometry);
  const OccupancyGrid changed_truth = testing::rasterize(world, geometry);
  const Episode e = makeEpisode(world, 100, 41);
  ScanGraphAligner aligner{ScanGraphAlignerOptions()};
  for (int i = 0; i < 100; ++i) {
    const Pose2 T_map_robot =
        i == 0 ? e.truth[0] : e.truth[0].compose(e.odometry[0].between(e.odometry[i]));
    ASSERT_TRUE(aligner.addScan(T_map_robot, e.odometry[i], e.scans[i]).isOk());
  }
  ASSERT_TRUE(aligner.align().isOk());
  DeltaMapRenderer renderer(geometry, DeltaMapRendererOptions());
  renderer.render(aligner);
  ASSERT_FALSE(renderer.window().empty());
  EXPECT_GT(renderer.observedCellCount(), 20000);
  TriStateGrid delta, truth_tri, map_tri;
  renderer.toTriState(&delta);
  changed_truth.toTriState(&truth_tri);
  map.toTriState(&map_tri);
  // The Δ-map agrees with the changed world...
  const AcceptanceResult with_truth = acceptanceIndex(delta, truth_tri).value();
  // ...and disagrees with the old map where the pallets are.
  const AcceptanceResult with_map = acceptanceIndex(delta, map_tri).value();
  std::printf("Δ-map acceptance: vs changed world %.4f (%lld cells), vs old map %.4f\n",
              with_truth.index(), static_cast<long long>(with_truth.agree + with_truth.disagree),
              with_map.index());
  EXPECT_GT(with_truth.index(), 0.97);
  EXPECT_GT(with_map.disagree, with_truth.disagree + 30);
  // The pallet at (8..9.2, 0.2..1.2) is seen: its north face cells are occupied in the Δ-map.
  int seen = 0, total = 0;
  for (double x = 8.1; x < 9.1; x += 0.05) {
    const CellIndex c = geometry.worldToCell(x, 1.2);
    ++total;
    if (delta.cells[static_cast<std::size_t>(geometry.linear(c))] ==
        static_cast<std::uint8_t>(CellState::kOccupied)) {
      ++seen;
    }
  }
  EXPECT_GT(seen, total * 8 / 10);

  // Rendering the odometry poses instead gives a worse Δ-map.
  std::vector<Pose2> odometry_poses;
  std::vector<Scan> scans;
  for (int i = 0; i < 100; ++i) {
    odometry_poses.push_back(aligner.odometryPose(i));
    scans.push_back(aligner.scan(i));
  }
  renderer.render(odometry_poses.data(), scans.data(), 100, Pose2{});
  renderer.toTriState(&delta);
  const AcceptanceResult odometry_truth = acceptanceIndex(delta, truth_tri).value();
  EXPECT_LT(odometry_truth.index(), with_truth.index());
}

TEST(DeltaMapRendererTest, RenderClearsThePreviousDeltaMap) {
  const GridGeometry geometry = testing::warehouseGeometry();
  DeltaMapRenderer renderer(geometry, DeltaMapRendererOptions());
  std::mt19937 rng(5);
  const Pose2 a{2.5, 10.0, M_PI / 2}, b{27.5, 32.5, 0.0};
  const Scan sa = scanAt(testing::warehouseBoxes(), a, &rng);
  const Scan sb = scanAt(testing::warehouseBoxes(), b, &rng);
  renderer.render(&a, &sa, 1, Pose2{});
  const CellIndex near_a = geometry.worldToCell(2.5, 11.0);
  EXPECT_TRUE(renderer.observed(geometry.linear(near_a)));
  renderer.render(&b, &sb, 1, Pose2{});
  EXPECT_FALSE(renderer.observed(geometry.linear(near_a)));
  EXPECT_EQ(renderer.deltaMap().logOdds(geometry.linear(near_a)), 0);
  EXPECT_TRUE(renderer.observed(geometry.linear(geometry.worldToCell(28.5, 32.5))));
}

// With recency the renderer remembers how long before the last scan each cell was seen: eq. 3
// stepped by the scans' stamps. Without it every observed cell has recency 1.
TEST(DeltaMapRendererTest, RecencyFollowsTheStampsOfTheScansThatSawACell) {
  const GridGeometry geometry = testing::warehouseGeometry();
  std::mt19937 rng(5);
  const Pose2 poses[2] = {{2.5, 10.0, M_PI / 2}, {27.5, 32.5, 0.0}};  // views far apart
  Scan scans[2] = {scanAt(testing::warehouseBoxes(), poses[0], &rng),
                   scanAt(testing::warehouseBoxes(), poses[1], &rng)};
  scans[0].stamp_us = 5000000;
  scans[1].stamp_us = 15000000;  // 10 s later
  const std::int64_t seen_first = geometry.linear(geometry.worldToCell(2.5, 11.0));
  const std::int64_t seen_last = geometry.linear(geometry.worldToCell(28.5, 32.5));
  DeltaMapRendererOptions o;
  o.recency_forgetting_time_s = 100.0;
  DeltaMapRenderer with(geometry, o);
  with.render(poses, scans, 2, Pose2{});
  EXPECT_TRUE(with.observed(seen_first));
  EXPECT_NEAR(with.recency(seen_first), 1.0 - 10.0 / 100.0, 1e-9);  // one eq. 3 step
  EXPECT_NEAR(with.recency(seen_last), 1.0, 1e-12);
  EXPECT_EQ(with.recency(geometry.linear(geometry.worldToCell(15.0, 0.1))), 0.0);  // unseen
  DeltaMapRenderer without(geometry, DeltaMapRendererOptions());
  without.render(poses, scans, 2, Pose2{});
  EXPECT_NEAR(without.recency(seen_first), 1.0, 1e-12);
  // Re-rendering starts the clock afresh: the first scan alone is as recent as it gets.
  with.render(poses, scans, 1, Pose2{});
  EXPECT_NEAR(with.recency(seen_first), 1.0, 1e-12);
  o.recency_forgetting_time_s = -1.0;
  EXPECT_FALSE(o.validate().isOk());
}

TEST(DeltaMapRendererTest, AddScanAndRenderDoNotAllocate) {
  const GridGeometry geometry = testing::warehouseGeometry();
  const Episode e = makeEpisode(testing::warehouseBoxes(), 30, 3);
  ScanGraphAlignerOptions o;
  o.capacity = 30;
  ScanGraphAligner aligner(o);
  DeltaMapRenderer renderer(geometry, DeltaMapRendererOptions());
  PointToLineIcp icp{IcpOptions()};
  OrientedPoints pa, pb;
  long allocations = 0;
  {
    testing::AllocationCounter counter;
    for (int i = 0; i < 30; ++i) {
      if (!aligner.addScan(e.truth[i], e.odometry[i], e.scans[i]).isOk()) ++allocations;
    }
    renderer.render(aligner);
    pa.fromScan(e.scans[0], Pose2{}, 1, 0.25);
    pb.fromScan(e.scans[1], Pose2{}, 2, 0.25);
    icp.setReference(pa);
    const IcpResult r = icp.match(pb, e.truth[0].between(e.truth[1]));
    if (!r.accepted) ++allocations;  // counted as a failure too
    allocations += counter.allocations();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_GT(renderer.observedCellCount(), 1000);
}

}  // namespace
}  // namespace deltamap::core
