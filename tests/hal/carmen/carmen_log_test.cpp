#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "hal/carmen/carmen_log.h"

namespace deltamap::hal {
namespace {

std::string flaserLine(int n, double range, double ts) {
  std::string s = "FLASER " + std::to_string(n);
  for (int i = 0; i < n; ++i) s += " " + std::to_string(range);
  s += " 1.5 -2 0.5 1.4 -2.1 0.4 " + std::to_string(ts) + " host " + std::to_string(ts);
  return s;
}

TEST(CarmenLogTest, ParsesFlaserOdomAndRobotlaser) {
  CarmenOptions o;
  CarmenRecord r;
  ASSERT_TRUE(parseCarmenLine(flaserLine(180, 2.5, 12.25), o, &r).isOk());
  EXPECT_EQ(r.kind, CarmenRecord::Kind::kLaser);
  EXPECT_EQ(r.scan.beam_count, 180);
  EXPECT_NEAR(r.scan.angle_min_rad, -M_PI / 2, 1e-12);
  EXPECT_NEAR(r.scan.angle_increment_rad, M_PI / 180, 1e-12);
  EXPECT_FLOAT_EQ(r.scan.ranges_m[7], 2.5f);
  EXPECT_TRUE(r.scan.hasReturn(7));
  EXPECT_DOUBLE_EQ(r.laser_pose.x_m, 1.5);
  EXPECT_DOUBLE_EQ(r.robot_pose.theta_rad, 0.4);
  EXPECT_EQ(r.scan.stamp_us, 12250000);

  ASSERT_TRUE(parseCarmenLine(flaserLine(181, 2.5, 1.0), o, &r).isOk());
  EXPECT_NEAR(r.scan.angle_increment_rad, M_PI / 180, 1e-12);

  ASSERT_TRUE(parseCarmenLine("ODOM 1 2 0.3 0.5 0.1 0 33.5 pippo 33.5", o, &r).isOk());
  EXPECT_EQ(r.kind, CarmenRecord::Kind::kOdometry);
  EXPECT_DOUBLE_EQ(r.robot_pose.y_m, 2.0);
  EXPECT_DOUBLE_EQ(r.tv_mps, 0.5);
  EXPECT_DOUBLE_EQ(r.timestamp_s, 33.5);

  const std::string rl =
      "ROBOTLASER1 0 -1.5708 3.14159 0.0174533 8.0 0.01 0 3 1.0 9.0 2.0 0 "
      "1 2 0.1 1.1 2.1 0.2 0.3 0.01 0 0 0 5.5 host 5.5";
  ASSERT_TRUE(parseCarmenLine(rl, o, &r).isOk());
  EXPECT_EQ(r.scan.beam_count, 3);
  EXPECT_NEAR(r.scan.range_max_m, 8.0, 1e-12);
  EXPECT_TRUE(r.scan.hasReturn(0));
  EXPECT_FALSE(r.scan.hasReturn(1));  // 9 m >= max range: no return
  EXPECT_EQ(r.scan.flags[1], core::kBeamOverflow);
  EXPECT_DOUBLE_EQ(r.laser_pose.x_m, 1.0);
  EXPECT_DOUBLE_EQ(r.robot_pose.x_m, 1.1);
  EXPECT_DOUBLE_EQ(r.timestamp_s, 5.5);
}

TEST(CarmenLogTest, MaxRangeReadingsHaveNoReturn) {
  CarmenOptions o;
  o.range_max_m = 50.0;
  CarmenRecord r;
  ASSERT_TRUE(parseCarmenLine(flaserLine(180, 81.83, 1.0), o, &r).isOk());
  for (int i = 0; i < 180; ++i) EXPECT_FALSE(r.scan.hasReturn(i));
}

TEST(CarmenLogTest, RefusesMalformedLines) {
  CarmenOptions o;
  CarmenRecord r;
  EXPECT_EQ(parseCarmenLine("PARAM a b c", o, &r).code(), core::StatusCode::kNotFound);
  EXPECT_EQ(parseCarmenLine("# comment", o, &r).code(), core::StatusCode::kNotFound);
  EXPECT_EQ(parseCarmenLine("", o, &r).code(), core::StatusCode::kNotFound);
  EXPECT_EQ(parseCarmenLine("FLASER 999 1 2", o, &r).code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(parseCarmenLine("FLASER -3", o, &r).code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(parseCarmenLine("FLASER x", o, &r).code(), core::StatusCode::kInvalidArgument);
  std::string truncated = flaserLine(180, 1.0, 1.0);
  truncated.resize(truncated.size() / 2);
  EXPECT_EQ(parseCarmenLine(truncated, o, &r).code(), core::StatusCode::kInvalidArgument);
  std::string with_nan = flaserLine(5, 1.0, 1.0);
  with_nan.replace(with_nan.find("1.000000"), 8, "nan");
  EXPECT_EQ(parseCarmenLine(with_nan, o, &r).code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(parseCarmenLine("ODOM 1 2 3", o, &r).code(), core::StatusCode::kInvalidArgument);
  EXPECT_EQ(parseCarmenLine("ODOM 1 2 inf 0 0 0 1 h 1", o, &r).code(),
            core::StatusCode::kInvalidArgument);
  EXPECT_EQ(parseCarmenLine("ROBOTLASER1 0 0 0 0 0 0 0 99999 1", o, &r).code(),
            core::StatusCode::kInvalidArgument);
}

TEST(CarmenLogTest, ReaderHandlesGzipBackwardsTimeAndErrorsWithLineNumbers) {
  const std::string path =
      testing::TempDir() + "/carmen_test." + std::to_string(::getpid()) + ".log.gz";
  {
    gzFile f = gzopen(path.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    const std::string text = "# header\nPARAM x 1 nohost 0\nODOM 0 0 0 0 0 0 10.0 h 10.0\n" +
                             flaserLine(180, 3.0, 10.5) + "\nODOM 0 0 0 0 0 0 10.2 h 10.2\n" +
                             "ODOM 0 0 bad 0 0 0 11 h 11\nODOM 0 0 0 0 0 0 12 h 12\n";
    gzwrite(f, text.data(), static_cast<unsigned>(text.size()));
    gzclose(f);
  }
  auto reader = CarmenLogReader::open(path, CarmenOptions{});
  ASSERT_TRUE(reader.isOk()) << reader.status().toString();
  CarmenRecord r;
  ASSERT_TRUE((*reader)->next(&r).isOk());
  EXPECT_EQ(r.kind, CarmenRecord::Kind::kOdometry);
  ASSERT_TRUE((*reader)->next(&r).isOk());
  EXPECT_EQ(r.kind, CarmenRecord::Kind::kLaser);
  ASSERT_TRUE((*reader)->next(&r).isOk());
  EXPECT_DOUBLE_EQ(r.timestamp_s, 10.5);  // 10.2 stepped back: clamped
  EXPECT_EQ((*reader)->clampedTimestamps(), 1);
  const core::Status bad = (*reader)->next(&r);
  EXPECT_EQ(bad.code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.message().find(":6:"), std::string::npos) << bad.message();
  ASSERT_TRUE((*reader)->next(&r).isOk());  // reading continues after a bad line
  EXPECT_DOUBLE_EQ(r.timestamp_s, 12.0);
  EXPECT_EQ((*reader)->next(&r).code(), core::StatusCode::kNotFound);
  std::remove(path.c_str());
}

TEST(CarmenLogTest, MissingFileIsAClearError) {
  auto reader = CarmenLogReader::open("/nonexistent/x.log", CarmenOptions{});
  ASSERT_FALSE(reader.isOk());
  EXPECT_NE(reader.status().message().find("/nonexistent/x.log"), std::string::npos);
}

TEST(CarmenLogTest, ReadsTheRealIntelLog) {
  const std::string path = std::string(DELTAMAP_SHARED_DIR) + "/data/carmen/intel.gfs.log";
  auto reader = CarmenLogReader::open(path, CarmenOptions{});
  ASSERT_TRUE(reader.isOk()) << reader.status().toString();
  CarmenRecord r;
  int lasers = 0, odoms = 0;
  core::Status s;
  while ((s = (*reader)->next(&r)).isOk()) {
    if (r.kind == CarmenRecord::Kind::kLaser) {
      ++lasers;
      EXPECT_EQ(r.scan.beam_count, 180);
    } else {
      ++odoms;
    }
  }
  EXPECT_EQ(s.code(), core::StatusCode::kNotFound) << s.toString();
  EXPECT_EQ(lasers, 910);
  EXPECT_EQ(odoms, 14541);
  EXPECT_GE((*reader)->clampedTimestamps(), 4);
  EXPECT_GT((*reader)->discontinuities(), 0);  // the ODOM lines stamped 0
}

}  // namespace
}  // namespace deltamap::hal

namespace deltamap::hal {
namespace {

TEST(CarmenLogTest, FormattedLinesParseBack) {
  core::Scan scan;
  scan.beam_count = 181;
  scan.angle_min_rad = -M_PI / 2;
  scan.angle_increment_rad = M_PI / 180;
  scan.range_max_m = 8.0;
  for (int i = 0; i < 181; ++i) {
    scan.ranges_m[i] = 1.0f + 0.01f * i;
    scan.flags[i] = (i % 17 == 0) ? core::kBeamOverflow : core::kBeamOk;
    if (i % 23 == 0) scan.flags[i] = core::kBeamInvalid;
  }
  CarmenOptions o;
  o.range_max_m = 8.0;
  CarmenRecord r;
  const std::string line = formatFlaserLine(scan, {1, 2, 0.5}, {1.1, 2.1, 0.4}, 7.25);
  ASSERT_TRUE(parseCarmenLine(line, o, &r).isOk()) << line.substr(0, 80);
  ASSERT_EQ(r.scan.beam_count, 181);
  for (int i = 0; i < 181; ++i) {
    EXPECT_EQ(r.scan.hasReturn(i), scan.hasReturn(i)) << i;
    EXPECT_EQ(r.scan.flags[i] == core::kBeamInvalid, scan.flags[i] == core::kBeamInvalid) << i;
    if (scan.hasReturn(i)) {
      EXPECT_NEAR(r.scan.ranges_m[i], scan.ranges_m[i], 1e-5);
    }
  }
  EXPECT_NEAR(r.laser_pose.theta_rad, 0.5, 1e-6);
  EXPECT_NEAR(r.timestamp_s, 7.25, 1e-6);
  ASSERT_TRUE(parseCarmenLine(formatCarmenOdomLine({3, 4, -0.5}, 0.3, 0.1, 9.5), o, &r).isOk());
  EXPECT_NEAR(r.robot_pose.x_m, 3.0, 1e-6);
  EXPECT_NEAR(r.tv_mps, 0.3, 1e-6);
}

}  // namespace
}  // namespace deltamap::hal
