#include "hal/lms200/lms200_driver.h"

#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <vector>

namespace deltamap::hal {
namespace {

// A SerialPort that records writes and never answers.
class FakeSerialPort final : public SerialPort {
 public:
  core::Status setBaud(int baud) override {
    baud_ = baud;
    bauds.push_back(baud);
    return core::Status::ok();
  }
  int baud() const override { return baud_; }
  core::Status write(const std::uint8_t* data, std::size_t size) override {
    written.emplace_back(data, data + size);
    return core::Status::ok();
  }
  long read(std::uint8_t*, std::size_t, std::int64_t) override { return 0; }
  core::Status flush() override { return core::Status::ok(); }
  core::Status reopen() override { return core::Status::ok(); }
  bool isOpen() const override { return true; }

  std::vector<std::vector<std::uint8_t>> written;
  std::vector<int> bauds;

 private:
  int baud_ = 9600;
};

// A clock that jumps forward on every read so timeouts pass without waiting.
class FakeClock final : public Clock {
 public:
  core::TimestampUs now() const override { return now_us += 1000; }
  void sleepUntil(core::TimestampUs t) override {
    if (t > now_us) now_us = t;
  }
  mutable core::TimestampUs now_us = 0;
};

TEST(Lms200OptionsTest, DefaultsAreValid) {
  Lms200Options options;
  EXPECT_TRUE(options.validate().isOk());
  EXPECT_EQ(options.beamCount(), 181);
  EXPECT_EQ(options.interlace(), 1);
}

TEST(Lms200OptionsTest, RejectsBadFields) {
  auto bad = [](auto mutate) {
    Lms200Options o;
    mutate(&o);
    return o.validate();
  };
  EXPECT_FALSE(bad([](Lms200Options* o) { o->baud = 115200; }).isOk());
  EXPECT_FALSE(bad([](Lms200Options* o) { o->resolution_cdeg = 25; }).isOk());  // 180/0.25
  EXPECT_FALSE(bad([](Lms200Options* o) { o->angle_deg = 90; }).isOk());
  EXPECT_FALSE(bad([](Lms200Options* o) { o->unit = lms200::Unit::kTenCm; }).isOk());
  EXPECT_FALSE(bad([](Lms200Options* o) { o->password = "short"; }).isOk());
  EXPECT_FALSE(bad([](Lms200Options* o) { o->tries = 0; }).isOk());
  EXPECT_FALSE(bad([](Lms200Options* o) { o->reply_timeout_us = 0; }).isOk());
  EXPECT_FALSE(bad([](Lms200Options* o) { o->lms_address = 5; }).isOk());
  EXPECT_FALSE(bad([](Lms200Options* o) { o->range_max_m = 0.0; }).isOk());
  EXPECT_FALSE(bad([](Lms200Options* o) { o->reinit_backoff_max_us = 1; }).isOk());
  EXPECT_FALSE(bad([](Lms200Options* o) { o->probe_bauds = {9600, 57600}; }).isOk());
  const core::Status status = bad([](Lms200Options* o) { o->baud = 115200; });
  EXPECT_EQ(status.code(), core::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("115200"), std::string::npos);
  Lms200Options fine;
  fine.angle_deg = 100;
  fine.resolution_cdeg = 25;
  EXPECT_TRUE(fine.validate().isOk());
  EXPECT_EQ(fine.beamCount(), 401);
  EXPECT_EQ(fine.interlace(), 4);
}

TEST(Lms200DriverTest, CreateValidatesOptions) {
  FakeSerialPort port;
  FakeClock clock;
  Lms200Options options;
  options.baud = 1234;
  EXPECT_FALSE(Lms200Driver::create(&port, &clock, options).isOk());
  EXPECT_FALSE(Lms200Driver::create(nullptr, &clock, Lms200Options()).isOk());
}

TEST(Lms200DriverTest, SilentDeviceFailsStartAfterProbingEveryRate) {
  FakeSerialPort port;
  FakeClock clock;
  Lms200Options options;
  options.baud = 38400;
  options.startup_timeout_us = 1;  // one round
  auto driver = Lms200Driver::create(&port, &clock, options);
  ASSERT_TRUE(driver.isOk());
  const core::Status status = (*driver)->start();
  EXPECT_EQ(status.code(), core::StatusCode::kUnavailable);
  // Configured rate first, then 9600, 19200, 500000 (38400 is not probed twice).
  ASSERT_GE(port.bauds.size(), 4u);
  EXPECT_EQ(std::vector<int>(port.bauds.begin(), port.bauds.begin() + 4),
            (std::vector<int>{38400, 9600, 19200, 500000}));
  // Every probe is the harmless 0x20 0x25.
  ASSERT_FALSE(port.written.empty());
  for (const auto& w : port.written) {
    EXPECT_EQ(w, (std::vector<std::uint8_t>{0x02, 0x00, 0x02, 0x00, 0x20, 0x25, 0x35, 0x08}));
  }
  // Two tries at 38400 and 9600, one at the others.
  EXPECT_EQ(port.written.size(), 6u);
  core::Scan scan;
  EXPECT_EQ((*driver)->next(&scan, 0).code(), core::StatusCode::kUnavailable);
  EXPECT_GE((*driver)->stats().timeouts, 6u);
}

TEST(Lms200DriverTest, ConvertsValuesToScanGeometry) {
  lms200::MeasuredValues values;
  values.count = 401;
  values.unit = lms200::Unit::kMm;
  for (int i = 0; i < 401; ++i) {
    values.range_m[i] = 0.001f * static_cast<float>(i + 100);
    values.flags[i] = i == 7 ? core::kBeamDazzle : core::kBeamOk;
  }
  Lms200Options options;
  options.angle_deg = 100;
  options.resolution_cdeg = 25;
  core::Scan scan;
  measuredValuesToScan(values, options, 12345, &scan);
  EXPECT_EQ(scan.stamp_us, 12345);
  EXPECT_EQ(scan.beam_count, 401);
  // First value at the right end, counter-clockwise; 100 degrees centred on x.
  EXPECT_NEAR(scan.angle(0), -50.0 * M_PI / 180.0, 1e-12);
  EXPECT_NEAR(scan.angle(200), 0.0, 1e-12);
  EXPECT_NEAR(scan.angle(400), 50.0 * M_PI / 180.0, 1e-12);
  EXPECT_NEAR(scan.range_max_m, 8.183, 1e-9);  // mm encoding limit below the 80 m option
  EXPECT_FLOAT_EQ(scan.ranges_m[3], 0.103f);
  EXPECT_TRUE(scan.hasReturn(3));
  EXPECT_FALSE(scan.hasReturn(7));
  values.unit = lms200::Unit::kCm;
  measuredValuesToScan(values, Lms200Options(), 0, &scan);
  EXPECT_NEAR(scan.angle(0), -M_PI / 2, 1e-12);
  EXPECT_NEAR(scan.angle_increment_rad, M_PI / 180.0, 1e-12);
  EXPECT_DOUBLE_EQ(scan.range_max_m, 80.0);
}

TEST(Lms200DriverTest, StreamTimeoutFollowsLineRate) {
  FakeSerialPort port;
  FakeClock clock;
  Lms200Options options;
  options.resolution_cdeg = 50;  // 361 values: 733 bytes with ACK
  auto driver = Lms200Driver::create(&port, &clock, options);
  ASSERT_TRUE(driver.isOk());
  const std::int64_t slow = (*driver)->streamTimeoutForBaud(9600);
  const std::int64_t fast = (*driver)->streamTimeoutForBaud(500000);
  EXPECT_EQ((*driver)->streamTimeoutUs(), (*driver)->streamTimeoutForBaud(options.baud));
  EXPECT_GT(slow, 3 * 730 * 10 * 1000000LL / 9600);  // > three telegram times at 9600
  EXPECT_LT(fast, slow);
  EXPECT_GE(fast, 3 * 26666);  // never below three interlaced scan periods
}

}  // namespace
}  // namespace deltamap::hal
