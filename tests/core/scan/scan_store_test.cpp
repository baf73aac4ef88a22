#include <gtest/gtest.h>

#include "core/scan/scan_store.h"

namespace deltamap::core {
namespace {

Scan makeScan(int id) {
  Scan s;
  s.beam_count = 3;
  s.stamp_us = id;
  s.ranges_m[0] = static_cast<float>(id);
  return s;
}

TEST(ScanStoreTest, ValidatesOptions) {
  ScanStoreOptions o;
  EXPECT_TRUE(o.validate().isOk());
  o.capacity = 3;
  EXPECT_FALSE(o.validate().isOk());
  o = ScanStoreOptions();
  o.min_travel_m = -1.0;
  EXPECT_FALSE(o.validate().isOk());
}

TEST(ScanStoreTest, MotionGateRejectsScansWhileStandingStill) {
  ScanStoreOptions o;
  o.capacity = 10;
  ScanStore store(o);
  EXPECT_TRUE(store.offer({0, 0, 0}, {0, 0, 0}, makeScan(0)));
  EXPECT_FALSE(store.offer({0, 0, 0}, {0.05, 0, 0}, makeScan(1)));
  EXPECT_TRUE(store.offer({0, 0, 0}, {0.11, 0, 0}, makeScan(2)));
  EXPECT_TRUE(store.offer({0, 0, 0}, {0.11, 0, 0.1}, makeScan(3)));  // rotation alone suffices
  EXPECT_EQ(store.size(), 3);
  EXPECT_EQ(store.at(2).scan.stamp_us, 3);
}

TEST(ScanStoreTest, RefusesNonFinitePoses) {
  ScanStore store(ScanStoreOptions{});
  EXPECT_FALSE(store.offer({NAN, 0, 0}, {0, 0, 0}, makeScan(0)));
  EXPECT_TRUE(store.empty());
}

TEST(ScanStoreTest, FullStoreThinsAndKeepsFirstAndNewest) {
  ScanStoreOptions o;
  o.capacity = 8;
  o.min_travel_m = 0.1;
  ScanStore store(o);
  double x = 0.0;
  for (int i = 0; i < 8; ++i, x += 0.5) ASSERT_TRUE(store.offer({x, 0, 0}, {x, 0, 0}, makeScan(i)));
  EXPECT_EQ(store.size(), 8);
  ASSERT_TRUE(store.offer({x, 0, 0}, {x, 0, 0}, makeScan(8)));
  EXPECT_EQ(store.thinnings(), 1u);
  // Kept 0, 2, 4, 6, 7 and then appended 8.
  ASSERT_EQ(store.size(), 6);
  const int expected[] = {0, 2, 4, 6, 7, 8};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(store.at(i).scan.stamp_us, expected[i]);
  // The gate doubled: 0.15 m is no longer enough, 0.25 m is.
  EXPECT_FALSE(store.offer({x + 0.15, 0, 0}, {x + 0.15, 0, 0}, makeScan(9)));
  EXPECT_TRUE(store.offer({x + 0.25, 0, 0}, {x + 0.25, 0, 0}, makeScan(10)));
  store.clear();
  EXPECT_TRUE(store.empty());
  // Thousands of offers never overflow the capacity.
  for (int i = 0; i < 5000; ++i, x += 10.0) store.offer({x, 0, 0}, {x, 0, 0}, makeScan(i));
  EXPECT_LE(store.size(), 8);
  EXPECT_GT(store.size(), 0);
}

}  // namespace
}  // namespace deltamap::core
