#include "core/grid/time_map.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "core/grid/ray_tracer.h"

namespace deltamap::core {
namespace {

GridGeometry smallGeometry(int w = 40, int h = 30) {
  auto g = GridGeometry::create({0.0, 0.0, 0.0}, 0.1, w, h);
  EXPECT_TRUE(g.isOk());
  return *g;
}

TEST(TimeMapTest, OptionsValidateRefusesBadValues) {
  EXPECT_TRUE(TimeMapOptions{}.validate().isOk());
  TimeMapOptions o;
  o.forgetting_time_s = 0.0;
  EXPECT_FALSE(o.validate().isOk());
  o = TimeMapOptions{};
  o.forgetting_time_s = std::nan("");
  EXPECT_FALSE(o.validate().isOk());
  o = TimeMapOptions{};
  o.initial_value = 1.5;
  EXPECT_FALSE(o.validate().isOk());
  o = TimeMapOptions{};
  o.max_step_fraction = 1.0;
  EXPECT_FALSE(o.validate().isOk());
  o = TimeMapOptions{};
  o.renormalize_below = 1e-4;
  EXPECT_FALSE(o.validate().isOk());
  EXPECT_NE(o.validate().message().find("renormalize_below"), std::string::npos);
}

TEST(TimeMapTest, StartsAtInitialValueAndDecaysByEquationThree) {
  TimeMapOptions o;
  o.forgetting_time_s = 100.0;
  o.initial_value = 0.8;
  TimeMap t(smallGeometry(), o);
  EXPECT_NEAR(t.value(5), 0.8, 1e-15);
  t.step(1.0);
  EXPECT_NEAR(t.value(5), 0.8 * 0.99, 1e-15);
  t.step(10.0);
  EXPECT_NEAR(t.value(5), 0.8 * 0.99 * 0.9, 1e-15);
  t.touch(5);
  EXPECT_DOUBLE_EQ(t.value(5), 1.0);
  EXPECT_NEAR(t.value(6), 0.8 * 0.99 * 0.9, 1e-15);
  t.step(2.0);
  EXPECT_NEAR(t.value(5), 0.98, 1e-15);
}

TEST(TimeMapTest, LongStepsAreClampedAndBadStepsRejected) {
  TimeMapOptions o;
  o.forgetting_time_s = 10.0;
  o.max_step_fraction = 0.5;
  TimeMap t(smallGeometry(), o);
  t.step(100.0);  // clamped to 5 s: factor 0.5
  EXPECT_NEAR(t.value(0), 0.5, 1e-15);
  EXPECT_EQ(t.clampedSteps(), 1u);
  t.step(-1.0);
  t.step(std::nan(""));
  t.step(INFINITY);
  EXPECT_EQ(t.rejectedSteps(), 3u);
  EXPECT_NEAR(t.value(0), 0.5, 1e-15);
  t.step(0.0);
  EXPECT_NEAR(t.value(0), 0.5, 1e-15);
}

TEST(TimeMapTest, SetValueRoundTripsAndZeroStaysZero) {
  TimeMapOptions o;
  o.renormalize_below = 1.0;
  TimeMap t(smallGeometry(), o);
  t.setValue(3, 0.25);
  t.setValue(4, 0.0);
  t.setValue(7, 2.0);
  EXPECT_NEAR(t.value(3), 0.25, 1e-15);
  EXPECT_EQ(t.value(4), 0.0);
  EXPECT_EQ(t.value(7), 1.0);
  for (int i = 0; i < 100; ++i) t.step(60.0);  // forces renormalisations
  EXPECT_GT(t.renormalizations(), 0u);
  EXPECT_EQ(t.value(4), 0.0);
  EXPECT_NEAR(t.value(3), 0.25 * std::pow(0.9, 100), 1e-15);
}

// Lazy time-map against the naive full-grid product form, over thousands of random steps and
// random ray sets, with and without forced renormalisation.
void compareWithNaive(double renormalize_below, unsigned seed, std::uint64_t* renorms) {
  const GridGeometry g = smallGeometry(40, 30);
  TimeMapOptions o;
  o.forgetting_time_s = 30.0;
  o.initial_value = 0.7;
  o.max_step_fraction = 0.5;
  o.renormalize_below = renormalize_below;
  TimeMap lazy(g, o);
  std::vector<double> naive(static_cast<std::size_t>(g.cellCount()), o.initial_value);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double max_diff = 0.0;
  for (int step = 0; step < 4000; ++step) {
    // Random Δt, sometimes beyond max_step_fraction * C_t (clamped in both).
    double dt = u(rng) < 0.02 ? 40.0 * u(rng) : 0.5 * u(rng);
    lazy.step(dt);
    dt = std::min(dt, o.max_step_fraction * o.forgetting_time_s);
    for (double& v : naive) v *= (1.0 - dt / o.forgetting_time_s);
    // A few random rays set their cells to 1.
    const int rays = static_cast<int>(u(rng) * 4);
    for (int r = 0; r < rays; ++r) {
      const double x0 = u(rng) * 4.0, y0 = u(rng) * 3.0;
      const double x1 = u(rng) * 4.0, y1 = u(rng) * 3.0;
      traverseRay(g, x0, y0, x1, y1, [&](int cx, int cy) {
        const std::int64_t i = g.linear({cx, cy});
        lazy.touch(i);
        naive[i] = 1.0;
      });
    }
    if (step % 50 == 0) {
      for (std::int64_t i = 0; i < g.cellCount(); ++i) {
        max_diff = std::max(max_diff, std::abs(lazy.value(i) - naive[i]));
      }
    }
  }
  for (std::int64_t i = 0; i < g.cellCount(); ++i) {
    max_diff = std::max(max_diff, std::abs(lazy.value(i) - naive[i]));
  }
  EXPECT_LT(max_diff, 1e-6);
  *renorms = lazy.renormalizations();
}

TEST(TimeMapTest, MatchesNaiveFullGridUpdate) {
  std::uint64_t renorms = 0;
  compareWithNaive(256.0, 1, &renorms);
  EXPECT_EQ(renorms, 0u);
}

TEST(TimeMapTest, MatchesNaiveFullGridUpdateAcrossForcedRenormalisations) {
  std::uint64_t renorms = 0;
  compareWithNaive(1.0, 2, &renorms);
  EXPECT_GT(renorms, 20u);
  // Renormalising at almost every step: any error in the shift accumulates over thousands.
  compareWithNaive(0.01, 3, &renorms);
  EXPECT_GT(renorms, 2000u);
}

TEST(TimeMapTest, AccumulatorStaysBounded) {
  TimeMapOptions o;
  o.forgetting_time_s = 1.0;
  o.renormalize_below = 8.0;
  TimeMap t(smallGeometry(), o);
  for (int i = 0; i < 10000; ++i) {
    t.step(0.5);
    ASSERT_GE(t.accumulator(), -8.0);
  }
  EXPECT_GT(t.renormalizations(), 100u);
}

TEST(TimeMapTest, QuantizedExportImportRoundTrip) {
  const GridGeometry g = smallGeometry(40, 30);
  TimeMap t(g, TimeMapOptions{});
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (std::int64_t i = 0; i < g.cellCount(); ++i) t.setValue(i, u(rng));
  t.setValue(0, 0.0);
  t.setValue(1, 1.0);
  const CellWindow win{3, 2, 37, 29};
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(win.width() * win.height()));
  t.exportQuantized(win, bytes.data());
  TimeMap back(g, TimeMapOptions{});
  back.importQuantized(win, bytes.data());
  double max_err = 0.0;
  for (int y = win.y0; y < win.y1; ++y) {
    for (int x = win.x0; x < win.x1; ++x) {
      const std::int64_t i = g.linear({x, y});
      max_err = std::max(max_err, std::abs(back.value(i) - t.value(i)));
      ASSERT_LE(std::abs(back.value(i) - t.value(i)), 1.0 / 510.0 + 1e-12);
    }
  }
  EXPECT_GT(max_err, 1e-3);  // quantisation really happened
  // Outside the window, the importing map is untouched (initial value 1).
  EXPECT_EQ(back.value(g.linear({0, 0})), 1.0);
  const CellWindow corner{0, 0, 2, 1};
  std::uint8_t two[2];
  t.exportQuantized(corner, two);
  EXPECT_EQ(two[0], 0);
  EXPECT_EQ(two[1], 255);
  EXPECT_TRUE(t.windowInside(win));
  EXPECT_FALSE(t.windowInside(CellWindow{0, 0, 41, 1}));
  EXPECT_FALSE(t.windowInside(CellWindow{-1, 0, 4, 1}));
}

}  // namespace
}  // namespace deltamap::core
