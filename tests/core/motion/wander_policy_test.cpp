#include "core/motion/wander_policy.h"

#include <gtest/gtest.h>

#include <cmath>

namespace deltamap::core {
namespace {

Scan uniformScan(double range_m) {
  Scan s;
  s.beam_count = 181;
  s.angle_min_rad = -1.5707963267948966;
  s.angle_increment_rad = 3.141592653589793 / 180.0;
  s.range_max_m = 8.0;
  for (int i = 0; i < s.beam_count; ++i) s.ranges_m[i] = static_cast<float>(range_m);
  return s;
}

// Scans a stall escape lasts: commands keep reversing while the way ahead is blocked.
int stallEscapeScans(double scan_period_s) {
  WanderOptions o;
  o.scan_period_s = scan_period_s;
  WanderPolicy p(o, 7);
  p.onStall();
  int scans = 0;
  double v = 0, w = 0;
  for (int i = 0; i < 1000; ++i) {
    p.onScan(uniformScan(0.3));
    p.command(&v, &w);
    if (v >= 0.0) break;
    ++scans;
  }
  return scans;
}

TEST(WanderPolicyTest, TurnsAwayFromObstaclesTowardsTheSideWithMoreRoom) {
  for (const int crowded_side : {1, -1}) {
    WanderPolicy p(WanderOptions{}, 1);
    Scan clear = uniformScan(6.0);  // nothing ahead; one side (outside the front cone) crowded
    for (int i = 0; i < clear.beam_count; ++i) {
      if (clear.angle(i) * crowded_side > 0.7) clear.ranges_m[i] = 1.5f;
    }
    double v = 0, w = 0;
    p.onScan(clear);
    p.command(&v, &w);
    EXPECT_DOUBLE_EQ(v, WanderOptions{}.cruise_v_mps);
    p.onScan(uniformScan(0.9));  // something ahead: slow down and turn to the roomier side
    p.command(&v, &w);
    EXPECT_GT(v, 0.0);
    EXPECT_LT(v, WanderOptions{}.cruise_v_mps);
    EXPECT_LT(w * crowded_side, 0.0) << "crowded side " << crowded_side;
    p.onScan(uniformScan(0.3));  // very close: turn in place
    p.command(&v, &w);
    EXPECT_EQ(v, 0.0);
    EXPECT_LT(w * crowded_side, 0.0);
  }
}

TEST(WanderPolicyTest, StallEscapeLastsOneSecondAtAnyScanRate) {
  EXPECT_EQ(stallEscapeScans(0.1), 10);
  EXPECT_EQ(stallEscapeScans(1.0 / 75.0), 75);
  EXPECT_EQ(stallEscapeScans(1.0 / 37.5), 38);
}

TEST(WanderPolicyTest, SameSeedSameCommandsAndNudgesBothWays) {
  WanderOptions o;
  o.wander_change_s = 1.0;
  WanderPolicy a(o, 42), b(o, 42), c(o, 43);
  int left = 0, right = 0, differ = 0;
  for (int i = 0; i < 2000; ++i) {
    const Scan s = uniformScan(6.0);
    a.onScan(s);
    b.onScan(s);
    c.onScan(s);
    double va, wa, vb, wb, vc, wc;
    a.command(&va, &wa);
    b.command(&vb, &wb);
    c.command(&vc, &wc);
    ASSERT_EQ(va, vb);
    ASSERT_EQ(wa, wb);
    if (wa > 0.0) ++left;
    if (wa < 0.0) ++right;
    if (wa != wc) ++differ;
  }
  EXPECT_GT(left, 0);
  EXPECT_GT(right, 0);
  EXPECT_GT(differ, 0);  // another seed nudges differently
}

TEST(WanderPolicyTest, NudgeRateFollowsTheScanPeriod) {
  // Over the same simulated time, a 75 Hz policy starts about as many nudges as a 10 Hz one.
  auto nudges = [](double period_s, int scans) {
    WanderOptions o;
    o.scan_period_s = period_s;
    o.wander_change_s = 2.0;
    WanderPolicy p(o, 5);
    int starts = 0;
    double prev_w = 0.0;
    for (int i = 0; i < scans; ++i) {
      p.onScan(uniformScan(6.0));
      double v, w;
      p.command(&v, &w);
      if (w != 0.0 && w != prev_w) ++starts;
      prev_w = w;
    }
    return starts;
  };
  const int at10 = nudges(0.1, 36000);          // one hour
  const int at75 = nudges(1.0 / 75.0, 270000);  // one hour
  ASSERT_GT(at10, 100);
  EXPECT_NEAR(static_cast<double>(at75) / at10, 1.0, 0.25) << at10 << " vs " << at75;
}

TEST(WanderOptionsTest, RefusesNonPositiveAndInconsistentValues) {
  EXPECT_TRUE(WanderOptions{}.validate().isOk());
  WanderOptions o;
  o.scan_period_s = 0.0;
  EXPECT_FALSE(o.validate().isOk());
  o = WanderOptions{};
  o.cruise_v_mps = std::nan("");
  EXPECT_FALSE(o.validate().isOk());
  o = WanderOptions{};
  o.avoid_distance_m = o.stop_distance_m;
  EXPECT_FALSE(o.validate().isOk());
}

}  // namespace
}  // namespace deltamap::core
