#include "core/merge/map_aligner.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "tests/core/merge/merge_test_maps.h"

namespace deltamap::core {
namespace {

using testing::corrupt;
using testing::kFree;
using testing::kUnk;
using testing::makeGrid;
using testing::makeWarehouse;
using testing::resample;

constexpr double kPi = 3.14159265358979323846;
constexpr double kRes = 0.05;

// Pose error of an estimated T_first_second at a point of the second frame (metres) and in
// rotation (rad).
void poseError(const Pose2& estimate, const Pose2& truth, double px, double py, double* trans_m,
               double* rot_rad) {
  double ex, ey, tx, ty;
  estimate.transformPoint(px, py, &ex, &ey);
  truth.transformPoint(px, py, &tx, &ty);
  *trans_m = std::hypot(ex - tx, ey - ty);
  *rot_rad = std::abs(normalizeAngle(estimate.theta_rad - truth.theta_rad));
}

// The second grid's centre in its own world frame.
void centreOf(const TriStateGrid& g, double* x, double* y) {
  g.geometry.gridToWorld(0.5 * g.geometry.width(), 0.5 * g.geometry.height(), x, y);
}

struct Case {
  TriStateGrid map, second;
  Pose2 truth;  // T_map_second
};

// A crop of a warehouse seen from another frame: `second` has its own origin (with yaw) and
// size; truth maps its world frame into the map's.
Case makeCase(std::uint32_t seed, const Pose2& second_origin, int w, int h, const Pose2& truth,
              double flip = 0.0) {
  Case c;
  c.map = makeWarehouse(260, 220, kRes, seed, Pose2{-3.0, 2.0, 0.0});
  const GridGeometry g = GridGeometry::create(second_origin, kRes, w, h).value();
  c.second = resample(c.map, g, truth);
  c.truth = truth;
  if (flip > 0.0) {
    std::mt19937 rng(seed);
    corrupt(&c.second, &rng, flip);
  }
  return c;
}

void expectAligned(const Case& c, const AlignmentResult& r) {
  double cx, cy, trans_m, rot_rad;
  centreOf(c.second, &cx, &cy);
  poseError(r.transform(), c.truth, cx, cy, &trans_m, &rot_rad);
  EXPECT_TRUE(r.accepted) << r.reason;
  EXPECT_LE(trans_m, kRes) << r.reason;
  EXPECT_LE(rot_rad, kPi / 180.0) << r.reason;
  EXPECT_GE(r.acceptance, 0.9);
  EXPECT_FALSE(r.hypotheses.empty());
  EXPECT_EQ(r.hypotheses.front().x_m, r.x_m);
}

// T_map_second that puts the second grid's centre at map point (mx, my) rotated by phi.
Pose2 placeCentre(const GridGeometry& second, double mx, double my, double phi) {
  double cx, cy;
  second.gridToWorld(0.5 * second.width(), 0.5 * second.height(), &cx, &cy);
  return Pose2{mx, my, phi}.compose(Pose2{-cx, -cy, 0.0});
}

TEST(MapAlignerTest, AlignsCropOfDifferentSizeAndOrigin) {
  const Pose2 origin{12.0, -7.0, 0.0};
  const GridGeometry g = GridGeometry::create(origin, kRes, 150, 120).value();
  const Pose2 truth = placeCentre(g, 3.5, 7.0, 0.35);
  const Case c = makeCase(7, origin, 150, 120, truth, 0.005);
  MapAligner aligner(MapAlignerOptions{});
  const Result<AlignmentResult> r = aligner.align(c.map, c.second);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  expectAligned(c, *r);
}

TEST(MapAlignerTest, HandlesOriginYawOfTheSecondGrid) {
  const Pose2 origin{-2.0, 4.0, 0.6};
  const GridGeometry g = GridGeometry::create(origin, kRes, 140, 140).value();
  const Pose2 truth = placeCentre(g, 5.0, 8.0, -0.2);
  const Case c = makeCase(11, origin, 140, 140, truth);
  MapAligner aligner(MapAlignerOptions{});
  const Result<AlignmentResult> r = aligner.align(c.map, c.second);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  expectAligned(c, *r);
}

TEST(MapAlignerTest, ResolvesHalfTurnAmbiguity) {
  // Spectra over [0, π) see 160° and −20° alike; only the translation search tells them apart.
  for (const double degrees : {160.0, -145.0, 180.0}) {
    const GridGeometry g = GridGeometry::create({}, kRes, 150, 150).value();
    const Pose2 truth = placeCentre(g, 6.0, 5.0, degrees * kPi / 180.0);
    const Case c = makeCase(23, {}, 150, 150, truth);
    MapAligner aligner(MapAlignerOptions{});
    const Result<AlignmentResult> r = aligner.align(c.map, c.second);
    ASSERT_TRUE(r.isOk()) << r.status().toString();
    expectAligned(c, *r);
  }
}

TEST(MapAlignerTest, AlignsAMapWithItself) {
  const TriStateGrid map = makeWarehouse(200, 200, kRes, 5);
  MapAligner aligner(MapAlignerOptions{});
  const Result<AlignmentResult> r = aligner.align(map, map);
  ASSERT_TRUE(r.isOk());
  EXPECT_TRUE(r->accepted) << r->reason;
  EXPECT_NEAR(r->x_m, 0.0, 0.5 * kRes);
  EXPECT_NEAR(r->y_m, 0.0, 0.5 * kRes);
  EXPECT_NEAR(r->theta_rad, 0.0, 0.005);
  EXPECT_DOUBLE_EQ(r->acceptance, 1.0);
}

TEST(MapAlignerTest, RefusesMapWithoutOccupiedCells) {
  const TriStateGrid map = makeWarehouse(120, 120, kRes, 3);
  const TriStateGrid free_only = makeGrid({}, kRes, 60, 60, kFree);
  const TriStateGrid unknown_only = makeGrid({}, kRes, 60, 60, kUnk);
  MapAligner aligner(MapAlignerOptions{});
  for (const TriStateGrid* g : {&free_only, &unknown_only}) {
    const Result<AlignmentResult> r1 = aligner.align(map, *g);
    ASSERT_FALSE(r1.isOk());
    EXPECT_EQ(r1.status().code(), StatusCode::kFailedPrecondition);
    const Result<AlignmentResult> r2 = aligner.align(*g, map);
    ASSERT_FALSE(r2.isOk());
    EXPECT_EQ(r2.status().code(), StatusCode::kFailedPrecondition);
  }
}

TEST(MapAlignerTest, RefusesWithAReasonWhenTheSpectrumIsFlat) {
  // A single occupied cell has the same Hough spectrum at every angle: no rotation hypothesis.
  const TriStateGrid map = makeWarehouse(120, 120, kRes, 3);
  TriStateGrid dot = makeGrid({}, kRes, 40, 40, kFree);
  testing::setCell(&dot, 20, 20, testing::kOcc);
  const Result<AlignmentResult> r = MapAligner(MapAlignerOptions{}).align(map, dot);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  EXPECT_FALSE(r->accepted);
  EXPECT_NE(r->reason.find("rotation hypothesis"), std::string::npos) << r->reason;
  // A short wall fixes no pose either: refused for lack of wall support.
  TriStateGrid empty_map = makeGrid({}, kRes, 40, 40, kFree);
  for (int x = 10; x < 22; ++x) testing::setCell(&empty_map, x, 20, testing::kOcc);
  for (int y = 20; y < 26; ++y) testing::setCell(&empty_map, 10, y, testing::kOcc);
  const Result<AlignmentResult> r2 = MapAligner(MapAlignerOptions{}).align(map, empty_map);
  ASSERT_TRUE(r2.isOk()) << r2.status().toString();
  EXPECT_FALSE(r2->accepted) << r2->reason;
}

TEST(MapAlignerTest, ResolutionMismatchIsAnError) {
  const TriStateGrid a = makeWarehouse(120, 120, 0.05, 3);
  const TriStateGrid b = makeWarehouse(120, 120, 0.10, 3);
  MapAligner aligner(MapAlignerOptions{});
  const Result<AlignmentResult> r = aligner.align(a, b);
  ASSERT_FALSE(r.isOk());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("resolution"), std::string::npos);
}

TEST(MapAlignerTest, MalformedGridAndOptionsAreErrors) {
  TriStateGrid a = makeWarehouse(120, 120, kRes, 3);
  TriStateGrid b = a;
  b.cells.pop_back();
  MapAligner aligner(MapAlignerOptions{});
  EXPECT_FALSE(aligner.align(a, b).isOk());
  MapAlignerOptions bad;
  bad.min_acceptance = 1.5;
  EXPECT_FALSE(bad.validate().isOk());
  EXPECT_FALSE(MapAligner(bad).align(a, a).isOk());
  MapAlignerOptions small_fft;
  small_fft.max_correlation_cells = 4096;  // far below the 120 x 120 map's padded correlation
  const Result<AlignmentResult> too_big = MapAligner(small_fft).align(a, a);
  ASSERT_FALSE(too_big.isOk());
  EXPECT_EQ(too_big.status().code(), StatusCode::kOutOfRange);
}

TEST(MapAlignerTest, RefusesUnrelatedMaps) {
  int accepted = 0;
  for (std::uint32_t seed = 0; seed < 5; ++seed) {
    const TriStateGrid a = makeWarehouse(200, 200, kRes, 100 + seed);
    // A different building: other size, other racks and goods.
    const TriStateGrid other = makeWarehouse(170 + 10 * seed, 230, kRes, 900 + seed);
    const GridGeometry g = GridGeometry::create({}, kRes, 120, 120).value();
    const TriStateGrid b = resample(other, g, Pose2{2.0, 2.5, 0.3});
    MapAligner aligner(MapAlignerOptions{});
    const Result<AlignmentResult> r = aligner.align(a, b);
    ASSERT_TRUE(r.isOk());
    if (r->accepted) ++accepted;
    EXPECT_FALSE(r->reason.empty());
    std::printf("unrelated %u: acceptance %.4f, occupied agreement %.3f, %s\n", seed, r->acceptance,
                r->occupied_agreement, r->reason.c_str());
  }
  EXPECT_EQ(accepted, 0);
}

TEST(MapAlignerTest, RefusesBelowTheAcceptanceThreshold) {
  const GridGeometry g = GridGeometry::create({}, kRes, 150, 150).value();
  const Case c = makeCase(31, {}, 150, 150, placeCentre(g, 6.0, 5.0, 0.1), 0.08);
  MapAlignerOptions options;
  options.min_acceptance = 0.99;
  const Result<AlignmentResult> r = MapAligner(options).align(c.map, c.second);
  ASSERT_TRUE(r.isOk());
  EXPECT_FALSE(r->accepted);
  EXPECT_LT(r->acceptance, 0.99);
  EXPECT_NE(r->reason.find("acceptance"), std::string::npos) << r->reason;
  options.min_acceptance = 0.5;
  options.min_overlap_cells = 10 * 150 * 150;
  const Result<AlignmentResult> r2 = MapAligner(options).align(c.map, c.second);
  ASSERT_TRUE(r2.isOk());
  EXPECT_FALSE(r2->accepted);
  EXPECT_NE(r2->reason.find("overlap"), std::string::npos) << r2->reason;
}

TEST(MapAlignerTest, LocalAlignmentFromAPrior) {
  const GridGeometry g = GridGeometry::create({}, kRes, 120, 120).value();
  const Pose2 truth = placeCentre(g, 5.0, 6.0, 0.05);
  const Case c = makeCase(41, {}, 120, 120, truth, 0.005);
  AlignmentPrior prior;
  prior.T_first_second = truth.compose(Pose2{0.3, -0.25, 0.04});
  prior.search_radius_m = 0.8;
  prior.search_angle_rad = 0.15;
  MapAligner aligner(MapAlignerOptions{});
  const Result<AlignmentResult> r = aligner.alignLocal(c.map, c.second, prior);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  expectAligned(c, *r);
}

TEST(MapAlignerTest, LocalAlignmentStaysInsideTheSearchRegion) {
  const GridGeometry g = GridGeometry::create({}, kRes, 120, 120).value();
  const Pose2 truth = placeCentre(g, 5.0, 6.0, 0.0);
  const Case c = makeCase(43, {}, 120, 120, truth);
  AlignmentPrior prior;
  prior.T_first_second = truth.compose(Pose2{1.5, 0.0, 0.0});  // 1.5 m off
  prior.search_radius_m = 0.5;
  prior.search_angle_rad = 0.05;
  const Result<AlignmentResult> r =
      MapAligner(MapAlignerOptions{}).alignLocal(c.map, c.second, prior);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  double cx, cy, px, py;
  centreOf(c.second, &cx, &cy);
  r->transform().transformPoint(cx, cy, &px, &py);
  double qx, qy;
  prior.T_first_second.transformPoint(cx, cy, &qx, &qy);
  EXPECT_LE(std::hypot(px - qx, py - qy), 0.5 + 1e-6);
  EXPECT_LE(std::abs(normalizeAngle(r->theta_rad - prior.T_first_second.theta_rad)), 0.05 + 1e-9);
  EXPECT_FALSE(r->accepted) << r->reason << " walls " << r->occupied_agreement;
  AlignmentPrior bad = prior;
  bad.search_radius_m = -1.0;
  EXPECT_FALSE(MapAligner(MapAlignerOptions{}).alignLocal(c.map, c.second, bad).isOk());
}

// A corridor along x (walls 2 cells thick, unknown behind them) with 2 × 2 posts every 5
// cells along the south wall, over the whole map: a crop of it looks the same shifted by one
// period (0.25 m) along the corridor.
TriStateGrid postCorridor() {
  TriStateGrid g = makeGrid({}, kRes, 240, 80, kUnk);
  testing::fillRect(&g, 0, 18, 240, 20, testing::kOcc);
  testing::fillRect(&g, 0, 20, 240, 60, kFree);
  testing::fillRect(&g, 0, 60, 240, 62, testing::kOcc);
  for (int x = 0; x + 2 <= 240; x += 5) testing::fillRect(&g, x, 20, x + 2, 22, testing::kOcc);
  return g;
}

// A crop of `map` (same world frame: the truth is the identity), as a local Δ-map comes.
TriStateGrid cropOf(const TriStateGrid& map, double x0_m, double y0_m, int w, int h) {
  const GridGeometry g = GridGeometry::create(Pose2{x0_m, y0_m, 0.0}, kRes, w, h).value();
  return resample(map, g, Pose2{});
}

TEST(MapAlignerTest, PriorMarginKeepsThePriorInARepetitiveScene) {
  const TriStateGrid map = postCorridor();
  const TriStateGrid delta = cropOf(map, 3.0, 0.5, 100, 60);
  AlignmentPrior prior;  // at the truth (identity)
  prior.search_radius_m = 0.6;
  prior.search_angle_rad = 0.05;
  MapAligner aligner(MapAlignerOptions{});
  // The scene really is repetitive: without a preference a shift by whole periods scores
  // about as well as the truth.
  const Result<AlignmentResult> free_search = aligner.alignLocal(map, delta, prior);
  ASSERT_TRUE(free_search.isOk()) << free_search.status().toString();
  ASSERT_FALSE(free_search->hypotheses.empty());
  const double best_score = free_search->hypotheses.front().score;
  ASSERT_GT(best_score, 0.0);
  bool shifted_rival = false;
  for (const Hypothesis& h : free_search->hypotheses) {
    const double shift_cells = std::abs(h.x_m) / kRes;
    if (shift_cells > 4.0 && std::abs(h.y_m) < kRes && h.score >= 0.9 * best_score) {
      shifted_rival = true;
    }
  }
  EXPECT_TRUE(shifted_rival) << free_search->reason;
  std::printf("repetitive corridor, no prior margin: %s at (%.3f, %.3f, %.4f)\n",
              free_search->reason.c_str(), free_search->x_m, free_search->y_m,
              free_search->theta_rad);
  // With the margin the prior is kept, exactly, and accepted (the ambiguity gate stands aside).
  for (const double offset_m : {0.0, 0.01}) {  // the truth, and a fifth of a cell beside it
    AlignmentPrior with_margin = prior;
    with_margin.T_first_second = Pose2{offset_m, 0.0, 0.0};
    with_margin.prior_margin = 0.15;
    const Result<AlignmentResult> r = aligner.alignLocal(map, delta, with_margin);
    ASSERT_TRUE(r.isOk()) << r.status().toString();
    EXPECT_TRUE(r->accepted) << r->reason;
    EXPECT_NE(r->reason.find("at the prior"), std::string::npos) << r->reason;
    EXPECT_NEAR(r->x_m, offset_m, 1e-6) << r->reason;
    EXPECT_NEAR(r->y_m, 0.0, 1e-6) << r->reason;
    EXPECT_NEAR(r->theta_rad, 0.0, 1e-6) << r->reason;
    EXPECT_GT(r->acceptance, 0.95);
  }
}

TEST(MapAlignerTest, PriorMarginIsBeatenByAClearlyBetterShift) {
  // A non-repetitive warehouse crop; the prior 3 cells off the truth along x.
  const TriStateGrid map = makeWarehouse(260, 220, kRes, 51);
  const TriStateGrid delta = cropOf(map, 3.0, 2.5, 120, 110);
  AlignmentPrior prior;
  prior.T_first_second = Pose2{3 * kRes, 0.0, 0.0};
  prior.search_radius_m = 0.5;
  prior.search_angle_rad = 0.05;
  prior.prior_margin = 0.15;
  // At the prior the overlay still agrees fairly well, yet not well enough to be kept.
  const Result<TransformedAgreement> at_prior =
      transformedAgreement(map, delta, prior.T_first_second);
  ASSERT_TRUE(at_prior.isOk());
  const Result<AlignmentResult> r = MapAligner(MapAlignerOptions{}).alignLocal(map, delta, prior);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  std::printf("prior 3 cells off: acceptance at the prior %.4f; %s at (%.4f, %.4f, %.5f)\n",
              at_prior->index(), r->reason.c_str(), r->x_m, r->y_m, r->theta_rad);
  EXPECT_TRUE(r->accepted) << r->reason;
  EXPECT_EQ(r->reason.find("at the prior"), std::string::npos) << r->reason;
  EXPECT_LE(std::hypot(r->x_m, r->y_m), 0.5 * kRes) << r->reason;
  EXPECT_LE(std::abs(r->theta_rad), 0.5 * kPi / 180.0) << r->reason;
}

TEST(MapAlignerTest, PriorMarginMustBeFiniteAndNonNegative) {
  const TriStateGrid map = postCorridor();
  const TriStateGrid delta = cropOf(map, 3.0, 0.5, 100, 60);
  MapAligner aligner(MapAlignerOptions{});
  for (const double margin : {-0.01, std::nan(""), std::numeric_limits<double>::infinity()}) {
    AlignmentPrior prior;
    prior.prior_margin = margin;
    const Result<AlignmentResult> r = aligner.alignLocal(map, delta, prior);
    ASSERT_FALSE(r.isOk()) << margin;
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << margin;
    EXPECT_NE(r.status().message().find("prior_margin"), std::string::npos) << r.status().message();
  }
  AlignmentPrior zero;  // 0: no preference, valid
  zero.prior_margin = 0.0;
  EXPECT_TRUE(aligner.alignLocal(map, delta, zero).isOk());
}

TEST(MapAlignerTest, DecisionReportsSignificanceAndRunnerUp) {
  const GridGeometry g = GridGeometry::create({}, kRes, 150, 150).value();
  const Pose2 truth = placeCentre(g, 6.0, 5.0, 0.4);
  const Case c = makeCase(61, {}, 150, 150, truth, 0.01);
  const Result<AlignmentResult> r = MapAligner(MapAlignerOptions{}).align(c.map, c.second);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  expectAligned(c, *r);
  // The evidence behind the acceptance is reported, and it is what the decision needed.
  EXPECT_GE(r->significance, r->required_significance);
  EXPECT_NEAR(r->required_significance, normalUpperQuantile(1e-3), 1e-9);
  ASSERT_TRUE(r->separation_tested);
  ASSERT_TRUE(r->has_runner_up);
  EXPECT_GE(r->separation, r->required_separation);
  EXPECT_GT(r->rivals_tested, 10);  // the other candidates plus 10 local rivals
  EXPECT_LE(r->contradicted_regions, r->allowed_contradictions);
  EXPECT_GT(r->regions, 0);
  // The runner-up is a distinct transform, and scores below the best.
  double cx, cy, trans_m, rot_rad;
  centreOf(c.second, &cx, &cy);
  poseError(r->runner_up.transform(), r->transform(), cx, cy, &trans_m, &rot_rad);
  EXPECT_TRUE(trans_m >= 2.9 * kRes || rot_rad > 0.0) << trans_m;
  EXPECT_LT(r->runner_up.score, r->hypotheses.front().score);
}

TEST(MapAlignerTest, StricterFalseAcceptProbabilityNeedsMoreEvidence) {
  MapAlignerOptions loose, strict;
  loose.false_accept_probability = 1e-2;
  strict.false_accept_probability = 1e-6;
  const GridGeometry g = GridGeometry::create({}, kRes, 120, 120).value();
  const Case c = makeCase(67, {}, 120, 120, placeCentre(g, 5.0, 6.0, -0.3), 0.01);
  const Result<AlignmentResult> a = MapAligner(loose).align(c.map, c.second);
  const Result<AlignmentResult> b = MapAligner(strict).align(c.map, c.second);
  ASSERT_TRUE(a.isOk() && b.isOk());
  EXPECT_LT(a->required_significance, b->required_significance);
  EXPECT_LT(a->required_separation, b->required_separation);
  EXPECT_NEAR(b->required_separation, normalUpperQuantile(0.5e-6), 1e-9);
  MapAlignerOptions bad;
  bad.false_accept_probability = 0.0;
  EXPECT_FALSE(bad.validate().isOk());
}

TEST(MapAlignerTest, NormalUpperQuantileMatchesTables) {
  EXPECT_NEAR(normalUpperQuantile(0.5), 0.0, 1e-9);
  EXPECT_NEAR(normalUpperQuantile(0.025), 1.959964, 1e-5);
  EXPECT_NEAR(normalUpperQuantile(1e-3), 3.090232, 1e-5);
  EXPECT_NEAR(normalUpperQuantile(1e-9), 5.997807, 1e-5);
  EXPECT_GT(normalUpperQuantile(1e-12), normalUpperQuantile(1e-9));
}

TEST(MapAlignerTest, RefusesAMirroredMap) {
  // The same warehouse seen by a map whose x axis is flipped: parts of it fit a rigid overlay,
  // but it fits best mirrored, and that is never a merge.
  const TriStateGrid map = makeWarehouse(220, 200, kRes, 71);
  TriStateGrid mirrored = map;
  const int w = map.geometry.width();
  for (int y = 0; y < map.geometry.height(); ++y) {
    for (int x = 0; x < w; ++x) {
      mirrored.cells[static_cast<std::size_t>(y) * w + x] =
          map.cells[static_cast<std::size_t>(y) * w + (w - 1 - x)];
    }
  }
  const GridGeometry g = GridGeometry::create({}, kRes, 200, 190).value();
  const TriStateGrid second = resample(mirrored, g, placeCentre(g, 5.5, 5.0, 0.3));
  const Result<AlignmentResult> r = MapAligner(MapAlignerOptions{}).align(map, second);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  EXPECT_FALSE(r->accepted) << r->reason;
  ASSERT_FALSE(r->hypotheses.empty());
  EXPECT_FALSE(r->hypotheses.front().mirrored);  // the answer is always a rigid transform
  bool mirrored_listed = false;
  for (const Hypothesis& h : r->hypotheses) mirrored_listed |= h.mirrored;
  EXPECT_TRUE(mirrored_listed);
  EXPECT_NE(r->reason.find("mirrored"), std::string::npos) << r->reason;
  // The unmirrored map is accepted (the test above is not refusing everything).
  const TriStateGrid plain = resample(map, g, placeCentre(g, 5.5, 5.0, 0.3));
  const Result<AlignmentResult> ok = MapAligner(MapAlignerOptions{}).align(map, plain);
  ASSERT_TRUE(ok.isOk());
  EXPECT_TRUE(ok->accepted) << ok->reason;
  EXPECT_FALSE(ok->hypotheses.front().mirrored);
}

TEST(MapAlignerTest, CorridorWithoutFeaturesIsRefusedAsAmbiguous) {
  // A plain corridor (no posts): a crop fits anywhere along it. Searched globally, the
  // separation test finds a rival shifted along the corridor that explains as much.
  TriStateGrid corridor = makeGrid({}, kRes, 400, 80, kUnk);
  testing::fillRect(&corridor, 0, 18, 400, 20, testing::kOcc);
  testing::fillRect(&corridor, 0, 20, 400, 60, kFree);
  testing::fillRect(&corridor, 0, 60, 400, 62, testing::kOcc);
  const TriStateGrid crop = cropOf(corridor, 6.0, 0.5, 120, 60);
  const Result<AlignmentResult> r = MapAligner(MapAlignerOptions{}).align(corridor, crop);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  EXPECT_FALSE(r->accepted) << r->reason;
  EXPECT_NE(r->reason.find("ambiguous"), std::string::npos) << r->reason;
  EXPECT_TRUE(r->separation_tested);
  EXPECT_LT(r->separation, r->required_separation);
}

TEST(TransformedAgreementTest, CountsKnownOverlapOnly) {
  const TriStateGrid map = makeWarehouse(100, 100, kRes, 9);
  const Result<TransformedAgreement> same = transformedAgreement(map, map, Pose2{});
  ASSERT_TRUE(same.isOk());
  std::int64_t known = 0;
  for (std::uint8_t v : map.cells) known += v != kUnk;
  EXPECT_EQ(same->agree, known);
  EXPECT_EQ(same->disagree, 0);
  const Result<TransformedAgreement> away = transformedAgreement(map, map, Pose2{100.0, 0.0, 0.0});
  ASSERT_TRUE(away.isOk());
  EXPECT_EQ(away->agree + away->disagree, 0);
  EXPECT_EQ(away->index(), 0.0);
}

}  // namespace
}  // namespace deltamap::core
