#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>

#include "simulator/dynamics/diff_drive.h"

// Counts every heap allocation of the process (C and C++, CVODE included) by interposing
// malloc and friends over glibc's implementations. Sanitizers own malloc themselves, so under
// them the allocation test is not built.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define DELTAMAP_COUNT_ALLOCATIONS 0
#else
#define DELTAMAP_COUNT_ALLOCATIONS 1
#endif

#if DELTAMAP_COUNT_ALLOCATIONS
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
}
namespace {
std::atomic<long> g_allocations{0};
}
extern "C" {
void* malloc(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, size);
}
}
#endif

namespace deltamap::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Lag-only configuration: acceleration limits far away so the first-order response is exact.
DiffDriveOptions lagOnly() {
  DiffDriveOptions o;
  o.motor_time_constant_s = 0.2;
  o.max_accel_mps2 = 1e6;
  o.max_decel_mps2 = 1e6;
  o.max_wheel_speed_mps = 2.0;
  return o;
}

class WallAtX final : public CollisionChecker {
 public:
  explicit WallAtX(double x) : x_(x) {}
  bool collides(double x_m, double /*y_m*/) const override { return x_m + 0.25 > x_; }

 private:
  double x_;
};

TEST(DiffDriveTest, StraightLineFollowsFirstOrderResponse) {
  const DiffDriveOptions o = lagOnly();
  DiffDrive drive(o, {1.0, 2.0, 0.3});
  drive.command(0.8, 0.0);
  const double tau = o.motor_time_constant_s;
  for (int k = 1; k <= 300; ++k) {
    ASSERT_TRUE(drive.advance(0.01, nullptr));
    const double t = 0.01 * k;
    const double s = 0.8 * (t - tau * (1.0 - std::exp(-t / tau)));
    const double v = 0.8 * (1.0 - std::exp(-t / tau));
    EXPECT_NEAR(drive.state().pose.x_m, 1.0 + s * std::cos(0.3), 1e-4) << t;
    EXPECT_NEAR(drive.state().pose.y_m, 2.0 + s * std::sin(0.3), 1e-4) << t;
    EXPECT_NEAR(drive.state().pose.theta_rad, 0.3, 1e-9);
    EXPECT_NEAR(drive.state().v_left_mps, v, 1e-4);
    EXPECT_NEAR(drive.state().s_right_m, s, 1e-4);
  }
  EXPECT_FALSE(drive.stalled());
}

TEST(DiffDriveTest, CircleAtSteadyStateMatchesAnalyticArc) {
  const DiffDriveOptions o = lagOnly();
  DiffDrive drive(o, {0.0, 0.0, 0.0});
  const double v = 0.5, w = 0.4, b = o.wheel_base_m;
  DiffDriveState s;
  s.v_left_mps = v - 0.5 * w * b;
  s.v_right_mps = v + 0.5 * w * b;
  drive.setState(s);
  drive.command(v, w);
  const double radius = v / w;
  for (int k = 1; k <= 2000; ++k) {
    ASSERT_TRUE(drive.advance(0.01, nullptr));
    const double th = w * 0.01 * k;
    // Centre of the circle at (0, R): x = R sin(th), y = R (1 - cos(th)).
    ASSERT_NEAR(drive.state().pose.x_m, radius * std::sin(th), 1e-4) << k;
    ASSERT_NEAR(drive.state().pose.y_m, radius * (1.0 - std::cos(th)), 1e-4) << k;
    ASSERT_NEAR(std::remainder(drive.state().pose.theta_rad - th, 2.0 * kPi), 0.0, 1e-6);
  }
}

TEST(DiffDriveTest, AccelerationLimitCapsWheelSpeedGrowth) {
  DiffDriveOptions o;
  o.motor_time_constant_s = 0.01;  // fast motors: the limit dominates
  o.max_accel_mps2 = 0.3;
  o.max_decel_mps2 = 0.6;
  DiffDrive drive(o, {});
  drive.command(1.0, 0.0);
  double prev = 0.0;
  for (int k = 1; k <= 200; ++k) {
    ASSERT_TRUE(drive.advance(0.01, nullptr));
    const double v = drive.state().v_left_mps;
    EXPECT_LE(v - prev, 0.3 * 0.01 + 1e-6);
    prev = v;
  }
  // 2 s at 0.3 m/s² from rest: v = 0.6 m/s, x = 0.6 m (while v < command).
  EXPECT_NEAR(drive.state().v_right_mps, 0.6, 2e-3);
  EXPECT_NEAR(drive.state().pose.x_m, 0.5 * 0.3 * 4.0, 5e-3);
  drive.command(0.0, 0.0);
  for (int k = 0; k < 50; ++k) ASSERT_TRUE(drive.advance(0.01, nullptr));
  EXPECT_NEAR(drive.state().v_left_mps, 0.6 - 0.6 * 0.5, 2e-3);  // decel limit 0.6 m/s²
}

TEST(DiffDriveTest, CommandsAreClippedKeepingTheTurnRadius) {
  DiffDriveOptions o;
  o.max_wheel_speed_mps = 1.0;
  DiffDrive drive(o, {});
  drive.command(2.0, 2.0);
  EXPECT_NEAR(std::max(std::abs(drive.commandLeft()), std::abs(drive.commandRight())), 1.0, 1e-12);
  const double v = 0.5 * (drive.commandLeft() + drive.commandRight());
  const double w = (drive.commandRight() - drive.commandLeft()) / o.wheel_base_m;
  EXPECT_NEAR(v / w, 1.0, 1e-12);
  drive.command(std::nan(""), 1.0);
  EXPECT_EQ(drive.commandLeft(), 0.0);
}

TEST(DiffDriveTest, CollisionStopsTheRobotAndRaisesStall) {
  DiffDrive drive(DiffDriveOptions{}, {0.0, 0.0, 0.0});
  WallAtX wall(1.0);
  drive.command(0.5, 0.0);
  bool stalled_once = false;
  for (int k = 0; k < 600; ++k) {
    ASSERT_TRUE(drive.advance(0.01, &wall));
    EXPECT_LE(drive.state().pose.x_m + 0.25, 1.0);
    stalled_once = stalled_once || drive.stalled();
  }
  EXPECT_TRUE(stalled_once);
  EXPECT_TRUE(drive.stalled());
  EXPECT_GT(drive.state().pose.x_m, 0.7);  // it got close to the wall first
  // Backing away clears the stall.
  drive.command(-0.3, 0.0);
  for (int k = 0; k < 100; ++k) ASSERT_TRUE(drive.advance(0.01, &wall));
  EXPECT_FALSE(drive.stalled());
  EXPECT_LT(drive.state().pose.x_m, 0.7);
}

TEST(DiffDriveTest, BlockedRobotCanStillTurnAway) {
  DiffDrive drive(DiffDriveOptions{}, {0.74, 0.0, 0.0});  // 1 cm from the wall at x = 1
  WallAtX wall(1.0);
  drive.command(0.2, 1.0);  // forward into the wall while turning left
  for (int k = 0; k < 50; ++k) ASSERT_TRUE(drive.advance(0.01, &wall));
  EXPECT_TRUE(drive.stalled());
  EXPECT_NEAR(drive.state().pose.x_m, 0.74, 0.011);
  EXPECT_GT(drive.state().pose.theta_rad, 0.05);  // the turn went through
  // The wheels rolled the turn's arc in opposite directions.
  EXPECT_LT(drive.state().s_left_m, drive.state().s_right_m);
}

TEST(DiffDriveTest, ReinitialisesOnlyOnDiscontinuities) {
  DiffDrive drive(DiffDriveOptions{}, {});
  drive.command(0.3, 0.1);
  for (int k = 0; k < 100; ++k) drive.advance(0.01, nullptr);
  EXPECT_EQ(drive.reinitCount(), 1);
  drive.command(0.3, 0.1);  // same command: no restart
  for (int k = 0; k < 10; ++k) drive.advance(0.01, nullptr);
  EXPECT_EQ(drive.reinitCount(), 1);
  drive.command(0.2, 0.1);
  drive.advance(0.01, nullptr);
  EXPECT_EQ(drive.reinitCount(), 2);
  EXPECT_EQ(drive.failureCount(), 0);
}

#if DELTAMAP_COUNT_ALLOCATIONS
TEST(DiffDriveTest, StepsAndRestartsDoNotAllocate) {
  DiffDrive drive(DiffDriveOptions{}, {1.0, 1.0, 0.0});
  WallAtX wall(3.0);
  drive.command(0.5, 0.2);
  drive.advance(0.01, &wall);  // first use outside the measured window
  const long before = g_allocations.load();
  for (int k = 0; k < 2000; ++k) {
    if (k % 10 == 0) drive.command(0.6, (k / 10) % 2 == 0 ? 0.4 : -0.4);  // reinit each time
    ASSERT_TRUE(drive.advance(0.01, &wall));
  }
  const long after = g_allocations.load();
  EXPECT_GT(drive.reinitCount(), 150);
  EXPECT_EQ(after - before, 0);
  void* probe = std::malloc(16);  // the counter itself works
  EXPECT_GT(g_allocations.load(), after);
  std::free(probe);
}
#endif

TEST(DiffDriveOptionsTest, ValidateRejectsBadValues) {
  DiffDriveOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.motor_time_constant_s = 0.0;
  EXPECT_FALSE(o.validate().isOk());
  o = DiffDriveOptions{};
  o.max_accel_mps2 = -1.0;
  EXPECT_FALSE(o.validate().isOk());
  o = DiffDriveOptions{};
  o.wheel_base_m = std::nan("");
  EXPECT_FALSE(o.validate().isOk());
}

}  // namespace
}  // namespace deltamap::sim
