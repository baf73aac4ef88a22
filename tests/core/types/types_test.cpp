#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <thread>

#include "core/common/spsc_ring.h"
#include "core/types/grid_geometry.h"
#include "core/types/pose2.h"

namespace deltamap::core {
namespace {

TEST(Pose2Test, ComposeWithInverseIsIdentity) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  for (int i = 0; i < 1000; ++i) {
    const Pose2 a{u(rng), u(rng), u(rng)};
    const Pose2 id = a.compose(a.inverse());
    EXPECT_NEAR(id.x_m, 0.0, 1e-9);
    EXPECT_NEAR(id.y_m, 0.0, 1e-9);
    EXPECT_NEAR(id.theta_rad, 0.0, 1e-9);
    const Pose2 b{u(rng), u(rng), u(rng)};
    const Pose2 back = a.compose(a.between(b));
    EXPECT_NEAR(back.x_m, b.x_m, 1e-9);
    EXPECT_NEAR(back.y_m, b.y_m, 1e-9);
    EXPECT_NEAR(normalizeAngle(back.theta_rad - b.theta_rad), 0.0, 1e-9);
  }
}

TEST(Pose2Test, NormalizeAngleRange) {
  EXPECT_NEAR(normalizeAngle(3 * M_PI), M_PI, 1e-12);
  EXPECT_NEAR(normalizeAngle(-M_PI), M_PI, 1e-12);
  EXPECT_NEAR(normalizeAngle(0.5), 0.5, 1e-12);
  EXPECT_NEAR(normalizeAngle(-7.0), -7.0 + 2 * M_PI, 1e-12);
}

TEST(GridGeometryTest, RefusesBadParameters) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(GridGeometry::create({0, 0, 0}, 0.0, 10, 10).isOk());
  EXPECT_FALSE(GridGeometry::create({0, 0, 0}, -0.05, 10, 10).isOk());
  EXPECT_FALSE(GridGeometry::create({0, 0, 0}, nan, 10, 10).isOk());
  EXPECT_FALSE(GridGeometry::create({nan, 0, 0}, 0.05, 10, 10).isOk());
  EXPECT_FALSE(GridGeometry::create({0, 0, 0}, 0.05, 0, 10).isOk());
  const auto big = GridGeometry::create({0, 0, 0}, 0.05, 1000, 1000, 999999);
  ASSERT_FALSE(big.isOk());
  EXPECT_EQ(big.status().code(), StatusCode::kOutOfRange);
  EXPECT_TRUE(GridGeometry::create({0, 0, 0}, 0.05, 1000, 1000, 1000000).isOk());
}

TEST(GridGeometryTest, WorldCellRoundTripWithYaw) {
  const auto g = GridGeometry::create({-10.0, 3.0, 0.3}, 0.05, 700, 700);
  ASSERT_TRUE(g.isOk());
  std::mt19937 rng(2);
  std::uniform_int_distribution<int> c(0, 699);
  for (int i = 0; i < 1000; ++i) {
    const CellIndex cell{c(rng), c(rng)};
    double wx, wy;
    g->cellCenter(cell, &wx, &wy);
    EXPECT_EQ(g->worldToCell(wx, wy), cell);
    EXPECT_EQ(g->fromLinear(g->linear(cell)), cell);
  }
  // The origin is the outer corner of cell (0,0).
  EXPECT_EQ(g->worldToCell(-10.0 + 1e-6 * std::cos(0.3 + 0.7), 3.0 + 1e-6 * std::sin(1.0)),
            (CellIndex{0, 0}));
}

TEST(SpscRingTest, DropsWhenFullAndKeepsOrder) {
  SpscRing<int, 4> ring;
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(ring.push(i));
  EXPECT_FALSE(ring.push(99));
  EXPECT_EQ(ring.dropped(), 1u);
  int v = -1;
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(ring.pop(&v));
    EXPECT_EQ(v, i);
  }
  EXPECT_FALSE(ring.pop(&v));
}

TEST(SpscRingTest, TwoThreadsDeliverEverythingOnceInOrder) {
  SpscRing<int, 64> ring;
  constexpr int kCount = 200000;
  std::thread producer([&] {
    for (int i = 0; i < kCount; ++i) {
      while (!ring.push(i)) std::this_thread::yield();
    }
  });
  int expected = 0;
  while (expected < kCount) {
    int v;
    if (ring.pop(&v)) {
      ASSERT_EQ(v, expected);
      ++expected;
    }
  }
  producer.join();
}

}  // namespace
}  // namespace deltamap::core
