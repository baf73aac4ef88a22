#include "core/merge/hough_spectrum.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "tests/core/merge/merge_test_maps.h"

namespace deltamap::core {
namespace {

using testing::kOcc;
using testing::kUnk;
using testing::makeGrid;
using testing::setCell;

constexpr double kPi = 3.14159265358979323846;

// A few line segments and dots, drawn into a grid at an offset and rotated about its centre.
TriStateGrid drawScene(int side, double rotation_rad, int shift_x, int shift_y) {
  TriStateGrid g = makeGrid({}, 0.05, side, side, kUnk);
  const double c = std::cos(rotation_rad), s = std::sin(rotation_rad);
  auto plot = [&](double x, double y) {
    const double rx = c * x - s * y, ry = s * x + c * y;
    setCell(&g, static_cast<int>(std::floor(rx + 0.5 * side)) + shift_x,
            static_cast<int>(std::floor(ry + 0.5 * side)) + shift_y, kOcc);
  };
  for (double t = -40.0; t <= 40.0; t += 0.25) {
    plot(t, -30.0);                        // long wall
    plot(-40.0, t * 0.5);                  // short wall
    plot(10.0 + t * 0.3, 15.0 + t * 0.2);  // oblique segment
  }
  for (double t = 0.0; t <= 12.0; t += 0.25) plot(25.0, 5.0 + t);
  return g;
}

int argmax(const std::vector<double>& v) {
  return static_cast<int>(std::max_element(v.begin(), v.end()) - v.begin());
}

TEST(HoughSpectrumTest, NormalisedToOne) {
  const TriStateGrid g = drawScene(160, 0.0, 0, 0);
  const Result<HoughSpectrum> hs = HoughSpectrum::compute(g, 180);
  ASSERT_TRUE(hs.isOk()) << hs.status().toString();
  EXPECT_EQ(hs->bins(), 180);
  EXPECT_DOUBLE_EQ(*std::max_element(hs->values().begin(), hs->values().end()), 1.0);
  EXPECT_GT(hs->occupiedCells(), 100);
  for (double v : hs->values()) EXPECT_GE(v, 0.0);
}

TEST(HoughSpectrumTest, InvariantToTranslation) {
  const TriStateGrid a = drawScene(200, 0.0, 0, 0);
  const TriStateGrid b = drawScene(200, 0.0, 17, -23);
  const Result<HoughSpectrum> ha = HoughSpectrum::compute(a, 180);
  const Result<HoughSpectrum> hb = HoughSpectrum::compute(b, 180);
  ASSERT_TRUE(ha.isOk() && hb.isOk());
  EXPECT_EQ(ha->occupiedCells(), hb->occupiedCells());
  // At 0° and 90° an integer shift moves ρ by whole bins: the values are identical.
  EXPECT_DOUBLE_EQ(ha->values()[0], hb->values()[0]);
  EXPECT_DOUBLE_EQ(ha->values()[90], hb->values()[90]);
  // Elsewhere only the ρ quantisation phase changes: the spectra stay almost collinear.
  const std::vector<double> cc = circularCrossCorrelation(ha->values(), hb->values());
  double na = 0.0, nb = 0.0;
  for (int k = 0; k < 180; ++k) {
    na += ha->values()[k] * ha->values()[k];
    nb += hb->values()[k] * hb->values()[k];
  }
  EXPECT_GT(cc[0] / std::sqrt(na * nb), 0.98);
  EXPECT_EQ(argmax(cc), 0);
  EXPECT_EQ(argmax(ha->values()), argmax(hb->values()));
}

TEST(HoughSpectrumTest, ShiftsCircularlyUnderRotation) {
  const TriStateGrid a = drawScene(200, 0.0, 0, 0);
  for (const int degrees : {20, 57, 90, 133, 170}) {
    const TriStateGrid b = drawScene(200, degrees * kPi / 180.0, 3, -2);
    const Result<HoughSpectrum> ha = HoughSpectrum::compute(a, 180);
    const Result<HoughSpectrum> hb = HoughSpectrum::compute(b, 180);
    ASSERT_TRUE(ha.isOk() && hb.isOk());
    // HS_b(θ) = HS_a(θ − ψ): the correlation CC(k) = Σ HS_a(i) HS_b(i + k) peaks at ψ.
    const std::vector<double> cc = circularCrossCorrelation(ha->values(), hb->values());
    const int k = argmax(cc);
    EXPECT_LE(std::abs(k - degrees), 1) << "rotation " << degrees << "° found at " << k;
    // The dominant line direction moves by the rotation too.
    const int shift = (argmax(hb->values()) - argmax(ha->values()) + 180) % 180;
    EXPECT_LE(std::min(std::abs(shift - degrees), 180 - std::abs(shift - degrees)), 1);
  }
}

TEST(HoughSpectrumTest, RefusesEmptyAndMalformedInput) {
  const TriStateGrid empty = makeGrid({}, 0.05, 50, 50, kUnk);
  const Result<HoughSpectrum> none = HoughSpectrum::compute(empty, 180);
  ASSERT_FALSE(none.isOk());
  EXPECT_EQ(none.status().code(), StatusCode::kFailedPrecondition);
  TriStateGrid broken = drawScene(100, 0.0, 0, 0);
  broken.cells.resize(10);
  EXPECT_FALSE(HoughSpectrum::compute(broken, 180).isOk());
  const TriStateGrid g = drawScene(100, 0.0, 0, 0);
  EXPECT_FALSE(HoughSpectrum::compute(g, 2).isOk());
  EXPECT_FALSE(HoughSpectrum::compute(g, 100000).isOk());
  EXPECT_FALSE(HoughSpectrum::compute(g, CellWindow{200, 200, 300, 300}, 180).isOk());
}

TEST(HoughSpectrumTest, PointsGiveTheGridsSpectrumAndMirroringReflectsIt) {
  const TriStateGrid g = drawScene(160, 0.3, 0, 0);
  const Result<HoughSpectrum> from_grid = HoughSpectrum::compute(g, 180);
  ASSERT_TRUE(from_grid.isOk());
  std::vector<float> xs, ys, mirrored_xs;
  for (int y = 0; y < 160; ++y) {
    for (int x = 0; x < 160; ++x) {
      if (g.cells[static_cast<std::size_t>(y) * 160 + x] != kOcc) continue;
      xs.push_back(static_cast<float>(x + 0.5 - 80.0));
      ys.push_back(static_cast<float>(y + 0.5 - 80.0));
      mirrored_xs.push_back(-xs.back());
    }
  }
  const double half_diagonal = 0.5 * std::hypot(160.0, 160.0);
  const Result<HoughSpectrum> from_points = HoughSpectrum::fromPoints(xs, ys, half_diagonal, 180);
  ASSERT_TRUE(from_points.isOk()) << from_points.status().toString();
  ASSERT_EQ(from_points->bins(), 180);
  for (int k = 0; k < 180; ++k) {
    EXPECT_NEAR(from_points->values()[k], from_grid->values()[k], 1e-12) << k;
  }
  // x -> -x reflects directions, θ -> π − θ: bin k goes to bin (180 − k) mod 180 (up to the
  // ρ binning, which is not mirror-symmetric by half a cell).
  const Result<HoughSpectrum> mirrored =
      HoughSpectrum::fromPoints(mirrored_xs, ys, half_diagonal, 180);
  ASSERT_TRUE(mirrored.isOk());
  const int peak = argmax(from_grid->values());
  EXPECT_EQ(argmax(mirrored->values()), (180 - peak) % 180);
  EXPECT_FALSE(HoughSpectrum::fromPoints({}, {}, 10.0, 180).isOk());
  EXPECT_FALSE(HoughSpectrum::fromPoints(xs, {}, half_diagonal, 180).isOk());
  EXPECT_FALSE(HoughSpectrum::fromPoints(xs, ys, half_diagonal, 2).isOk());
}

TEST(CircularCrossCorrelationTest, PeaksAtShift) {
  std::vector<double> a(36, 0.0);
  a[3] = 1.0;
  a[4] = 0.5;
  a[20] = 0.7;
  std::vector<double> b(36, 0.0);
  for (int i = 0; i < 36; ++i) b[(i + 11) % 36] = a[i];
  const std::vector<double> cc = circularCrossCorrelation(a, b);
  EXPECT_EQ(argmax(cc), 11);
}

TEST(CircularLocalMaximaTest, FindsWrappedPeaksInOrder) {
  std::vector<double> v = {0.9, 0.1, 0.2, 0.5, 0.2, 0.1, 0.3, 1.0};
  const std::vector<CircularPeak> peaks = circularLocalMaxima(v, 0);
  ASSERT_EQ(peaks.size(), 2u);
  EXPECT_EQ(peaks[0].index, 7);  // 1.0, its right neighbour wraps to 0.9
  EXPECT_EQ(peaks[1].index, 3);
  EXPECT_NEAR(peaks[1].position, 3.0, 1e-12);  // symmetric neighbours
  EXPECT_GT(peaks[0].position, 7.0);           // leans towards the 0.9 neighbour
  EXPECT_EQ(circularLocalMaxima(v, 1).size(), 1u);
  EXPECT_TRUE(circularLocalMaxima(std::vector<double>(10, 0.5), 0).empty());
}

}  // namespace
}  // namespace deltamap::core
