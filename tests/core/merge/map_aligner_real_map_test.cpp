// MapAligner on crops of a real map (willow-full-0.05, read at run time from the shared data
// folder; the PGM is parsed here because core tests cannot use hal/files).

#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "core/merge/map_aligner.h"
#include "tests/core/merge/merge_test_maps.h"

namespace deltamap::core {
namespace {

using testing::corrupt;
using testing::kOcc;
using testing::kUnk;
using testing::resample;

constexpr double kPi = 3.14159265358979323846;
constexpr double kRes = 0.05;

// Minimal binary PGM (P5, maxval 255) reader with map_server's trinary thresholds
// (occupied_thresh 0.65, free_thresh 0.196, negate 0); image row 0 is the top of the map.
bool loadWillow(TriStateGrid* out) {
  // $DELTAMAP_SHARED_DIR when set (a worktree away from the shared folder), else beside the tree.
  const char* env = std::getenv("DELTAMAP_SHARED_DIR");
  std::ifstream in(std::string(env != nullptr ? env : DELTAMAP_SHARED_DIR) +
                       "/data/maps/willow-full-0.05/willow-full-0.05.pgm",
                   std::ios::binary);
  if (!in) return false;
  const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::size_t pos = 0;
  std::vector<std::string> tokens;
  while (tokens.size() < 4 && pos < data.size()) {
    if (std::isspace(static_cast<unsigned char>(data[pos]))) {
      ++pos;
    } else if (data[pos] == '#') {
      while (pos < data.size() && data[pos] != '\n') ++pos;
    } else {
      const std::size_t start = pos;
      while (pos < data.size() && !std::isspace(static_cast<unsigned char>(data[pos]))) ++pos;
      tokens.push_back(data.substr(start, pos - start));
    }
  }
  if (tokens.size() != 4 || tokens[0] != "P5" || tokens[3] != "255") return false;
  const int w = std::stoi(tokens[1]), h = std::stoi(tokens[2]);
  ++pos;  // the single whitespace after maxval
  if (w <= 0 || h <= 0 || data.size() < pos + static_cast<std::size_t>(w) * h) return false;
  *out = testing::makeGrid({}, kRes, w, h, kUnk);
  for (int row = 0; row < h; ++row) {
    for (int x = 0; x < w; ++x) {
      const double p = (255.0 - static_cast<unsigned char>(data[pos + row * w + x])) / 255.0;
      const std::uint8_t v = p > 0.65 ? kOcc : p < 0.196 ? testing::kFree : kUnk;
      testing::setCell(out, x, h - 1 - row, v);
    }
  }
  return true;
}

TEST(MapAlignerRealMapTest, NoisyCropsOfWillowGarage) {
  TriStateGrid willow;
  ASSERT_TRUE(loadWillow(&willow)) << "cannot read willow-full-0.05.pgm from " DELTAMAP_SHARED_DIR;
  constexpr int kTrials = 30;
  constexpr int kMapSide = 300, kDeltaSide = 160;
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  MapAligner aligner(MapAlignerOptions{});
  int done = 0, within = 0, accepted_wrong = 0, attempts = 0;
  while (done < kTrials && attempts < 20 * kTrials) {
    ++attempts;
    // The map: a 300 x 300 window of the real map with enough walls in its middle.
    const double mx0 = unit(rng) * (willow.geometry.widthMeters() - kMapSide * kRes);
    const double my0 = unit(rng) * (willow.geometry.heightMeters() - kMapSide * kRes);
    const GridGeometry mg = GridGeometry::create({mx0, my0, 0.0}, kRes, kMapSide, kMapSide).value();
    const TriStateGrid map = resample(willow, mg, Pose2{});
    // The Δ-map: 160 x 160 around the window centre (+ up to ±2 m), rotated up to ±30°.
    const GridGeometry dg = GridGeometry::create({}, kRes, kDeltaSide, kDeltaSide).value();
    const double half = 0.5 * kDeltaSide * kRes;
    const double phi = (unit(rng) - 0.5) * 60.0 * kPi / 180.0;
    const double cx = mx0 + 0.5 * kMapSide * kRes + (unit(rng) - 0.5) * 4.0;
    const double cy = my0 + 0.5 * kMapSide * kRes + (unit(rng) - 0.5) * 4.0;
    const Pose2 truth = Pose2{cx, cy, phi}.compose(Pose2{-half, -half, 0.0});
    TriStateGrid delta = resample(map, dg, truth);
    std::int64_t occupied = 0, known = 0;
    for (std::uint8_t v : delta.cells) {
      occupied += v == kOcc;
      known += v != kUnk;
    }
    if (occupied < 400 || known < kDeltaSide * kDeltaSide / 2) continue;  // empty corridor
    ++done;
    corrupt(&delta, &rng, 0.01);
    const Result<AlignmentResult> r = aligner.align(map, delta);
    ASSERT_TRUE(r.isOk()) << r.status().toString();
    double ex, ey, tx, ty;
    r->transform().transformPoint(half, half, &ex, &ey);
    truth.transformPoint(half, half, &tx, &ty);
    const double err_cells = std::hypot(ex - tx, ey - ty) / kRes;
    const double err_deg = std::abs(normalizeAngle(r->theta_rad - phi)) * 180.0 / kPi;
    const bool ok = err_cells <= 1.0 && err_deg <= 1.0;
    if (ok && r->accepted) ++within;
    if (!ok && r->accepted) ++accepted_wrong;
    if (!ok || !r->accepted) {
      std::printf("crop at (%.1f, %.1f) phi %.1f°: err %.2f cells %.2f°, %s\n", mx0, my0,
                  phi * 180.0 / kPi, err_cells, err_deg, r->reason.c_str());
    }
  }
  std::printf("willow crops: %d/%d aligned and accepted, %d accepted wrongly\n", within, done,
              accepted_wrong);
  ASSERT_EQ(done, kTrials);
  EXPECT_EQ(accepted_wrong, 0);
  EXPECT_GE(within, kTrials * 9 / 10);
}

}  // namespace
}  // namespace deltamap::core
