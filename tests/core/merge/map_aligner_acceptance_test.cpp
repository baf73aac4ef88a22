// Acceptance test of issue #5: 200 random trials of aligning a noisy partial Δ-map (rotated up
// to ±30°, translated up to ±2 m) against a warehouse-like map with no prior.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "core/merge/map_aligner.h"
#include "tests/core/merge/merge_test_maps.h"

namespace deltamap::core {
namespace {

using testing::corrupt;
using testing::makeWarehouse;
using testing::resample;

constexpr double kPi = 3.14159265358979323846;
constexpr double kRes = 0.05;

struct TrialStats {
  int trials = 0, within = 0, accepted = 0, accepted_wrong = 0, refused = 0;
};

// Runs random trials: a 240 x 240 warehouse, a side x side Δ-map around its centre rotated up
// to ±30° and shifted up to ±2 m, corrupted with flip_fraction flips (and blobs, a possibly
// unobserved half-plane, new goods). Tolerance: 1 cell at the Δ-map centre and 1°.
TrialStats runTrials(int trials, int side, double flip_fraction, std::uint32_t seed,
                     const MapAlignerOptions& options) {
  MapAligner aligner(options);
  TrialStats stats;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> angle(-30.0 * kPi / 180.0, 30.0 * kPi / 180.0);
  std::uniform_real_distribution<double> shift(-2.0, 2.0);
  int& within = stats.within;
  int& accepted = stats.accepted;
  int& accepted_wrong = stats.accepted_wrong;
  int& refused = stats.refused;
  stats.trials = trials;
  double min_correct_walls = 1.0, min_correct_acceptance = 1.0;
  std::vector<double> walls, ratios;
  for (int trial = 0; trial < trials; ++trial) {
    const int map_side = 240;
    const TriStateGrid map = makeWarehouse(map_side, map_side, kRes, seed + trial);
    // The Δ-map: 160 x 160 cells centred on the map centre before the true transform.
    const double off = 0.5 * (map_side - side) * kRes;
    const GridGeometry delta_geometry =
        GridGeometry::create({off + 3.0, off - 1.5, 0.0}, kRes, side, side).value();
    // Centre of the Δ-map in its own world frame.
    const double cbx = off + 3.0 + 0.5 * side * kRes, cby = off - 1.5 + 0.5 * side * kRes;
    const double phi = angle(rng);
    const double tx = shift(rng), ty = shift(rng);
    // T_map_delta: the Δ-map centre lands on the map centre + (tx, ty), rotated by phi.
    const double mcx = 0.5 * map_side * kRes + tx, mcy = 0.5 * map_side * kRes + ty;
    const Pose2 rot_about_centre = Pose2{mcx, mcy, phi}.compose(Pose2{-cbx, -cby, 0.0});
    TriStateGrid delta = resample(map, delta_geometry, rot_about_centre);
    corrupt(&delta, &rng, flip_fraction);

    Result<AlignmentResult> r = aligner.align(map, delta);
    EXPECT_TRUE(r.isOk()) << r.status().toString();
    if (!r.isOk()) continue;
    double ex, ey, gx, gy;
    r->transform().transformPoint(cbx, cby, &ex, &ey);
    rot_about_centre.transformPoint(cbx, cby, &gx, &gy);
    const double trans_err_cells = std::hypot(ex - gx, ey - gy) / kRes;
    const double rot_err_deg = std::abs(normalizeAngle(r->theta_rad - phi)) * 180.0 / kPi;
    const bool ok = trans_err_cells <= 1.0 && rot_err_deg <= 1.0;
    if (ok && r->accepted) ++within;
    if (ok) {
      walls.push_back(r->occupied_agreement);
      if (r->hypotheses.size() > 1) {
        ratios.push_back(r->hypotheses[1].score / r->hypotheses[0].score);
      }
      min_correct_walls = std::min(min_correct_walls, r->occupied_agreement);
      min_correct_acceptance = std::min(min_correct_acceptance, r->acceptance);
    }
    if (r->accepted) {
      ++accepted;
      if (!ok) ++accepted_wrong;
    } else {
      ++refused;
    }
    if (!ok || !r->accepted) {
      std::printf("trial %d: phi %.2f° t (%.2f, %.2f) -> err %.2f cells %.2f°, acc %.3f, %s\n",
                  trial, phi * 180 / kPi, tx, ty, trans_err_cells, rot_err_deg, r->acceptance,
                  r->reason.c_str());
    }
    EXPECT_FALSE(r->accepted && !ok)
        << "trial " << trial << " accepted outside tolerance: " << trans_err_cells << " cells, "
        << rot_err_deg << "°";
  }
  std::printf("within tolerance and accepted: %d/%d, accepted %d (wrong %d), refused %d\n", within,
              trials, accepted, accepted_wrong, refused);
  std::printf("lowest acceptance / occupied agreement of a correct alignment: %.4f / %.3f\n",
              min_correct_acceptance, min_correct_walls);
  std::sort(walls.begin(), walls.end());
  std::sort(ratios.begin(), ratios.end());
  for (double q : {0.0, 0.05, 0.5}) {
    if (walls.empty()) break;
    std::printf("walls q%.2f %.3f\n", q, walls[static_cast<int>(q * (walls.size() - 1))]);
  }
  for (double q : {0.5, 0.95, 1.0}) {
    if (ratios.empty()) break;
    std::printf("ratio q%.2f %.3f\n", q, ratios[static_cast<int>(q * (ratios.size() - 1))]);
  }
  return stats;
}

TEST(MapAlignerAcceptanceTest, TwoHundredRandomTrials) {
  const TrialStats stats = runTrials(200, 160, 0.01, 1000, MapAlignerOptions{});
  EXPECT_GE(stats.within, stats.trials * 95 / 100);
  EXPECT_EQ(stats.accepted_wrong, 0);
}

// Small, very noisy Δ-maps (6% flipped cells, so the acceptance gate is lowered to 0.9): many
// alignments fail; every failure must be refused by the gates.
TEST(MapAlignerAcceptanceTest, HardTrialsFailOnlyByRefusal) {
  MapAlignerOptions options;
  options.min_acceptance = 0.9;
  const TrialStats stats = runTrials(60, 64, 0.06, 5000, options);
  EXPECT_EQ(stats.accepted_wrong, 0);
  EXPECT_GT(stats.refused, 0);  // the gate is exercised
  EXPECT_GT(stats.within, 0);
}

}  // namespace
}  // namespace deltamap::core
