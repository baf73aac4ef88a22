// The real LMS200 driver against the byte-for-byte emulator over a pty.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "hal/interfaces/clock.h"
#include "hal/lms200/lms200_codec.h"
#include "hal/lms200/lms200_driver.h"
#include "hal/serial/termios_port.h"
#include "simulator/devices/lms200_emulator.h"

namespace deltamap {
namespace {

namespace lms = hal::lms200;

// A source whose every scan is recognisable: beam 0 carries a sequence number, other beams a
// pattern of it, a few beams special values. Every produced scan is logged.
class RecordingSource final : public sim::Lms200RangeSource {
 public:
  void ranges(core::TimestampUs /*t*/, double /*angle_min_rad*/, double /*increment*/, int count,
              float* ranges_m) override {
    std::lock_guard<std::mutex> lock(mutex_);
    const int seq = next_seq_++;
    for (int i = 0; i < count; ++i) {
      ranges_m[i] = 0.01f * static_cast<float>(50 + (seq * 13 + i * 7) % 700);
    }
    ranges_m[0] = 0.01f * static_cast<float>(10 + seq % 700);
    if (count > 30) {
      ranges_m[10] = NAN;       // not valid
      ranges_m[20] = -1.0f;     // dazzle
      ranges_m[30] = INFINITY;  // above maximum
    }
    log_[seq % 700].push_back(std::vector<float>(ranges_m, ranges_m + count));
  }

  // True when scan equals (after quantisation in unit) a scan this source produced.
  bool produced(const core::Scan& scan, lms::Unit unit, std::string* why) const {
    std::lock_guard<std::mutex> lock(mutex_);
    if (scan.beam_count <= 0) {
      *why = "empty scan";
      return false;
    }
    const int key = static_cast<int>(std::lround(scan.ranges_m[0] / 0.01)) - 10;
    auto it = log_.find(key);
    if (it == log_.end()) {
      *why = "beam 0 range " + std::to_string(scan.ranges_m[0]) + " matches no produced scan";
      return false;
    }
    for (const std::vector<float>& candidate : it->second) {
      if (static_cast<int>(candidate.size()) != scan.beam_count) continue;
      bool same = true;
      for (int i = 0; i < scan.beam_count && same; ++i) {
        const std::uint16_t raw = lms::encodeRangeValue(candidate[i], unit);
        const std::uint8_t flag = lms::specialValueFlag(raw, 0x1FFF);
        if (scan.flags[i] != flag) same = false;
        if (flag == core::kBeamOk &&
            scan.ranges_m[i] != static_cast<float>(raw * lms::unitMetres(unit))) {
          same = false;
        }
      }
      if (same) return true;
    }
    *why = "scan differs from every produced scan with key " + std::to_string(key);
    return false;
  }

  int produced() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return next_seq_;
  }

 private:
  mutable std::mutex mutex_;
  int next_seq_ = 0;
  std::map<int, std::vector<std::vector<float>>> log_;
};

hal::Lms200Options fastOptions(int baud) {
  hal::Lms200Options o;
  o.baud = baud;
  o.reply_timeout_us = 250000;
  o.mode_timeout_us = 400000;
  o.config_timeout_us = 1000000;
  o.baud_settle_us = 20000;
  o.startup_timeout_us = 8000000;
  o.reinit_backoff_min_us = 50000;
  o.reinit_backoff_max_us = 400000;
  return o;
}

// Emulator + driver over one pty.
class Rig {
 public:
  explicit Rig(const hal::Lms200Options& options,
               const sim::Lms200EmulatorOptions& emulator_options = {})
      : options_(options) {
    auto emulator = sim::Lms200Emulator::create(&clock_, &source_, emulator_options);
    EXPECT_TRUE(emulator.isOk()) << emulator.status().toString();
    emulator_ = std::move(emulator).value();
    emulator_->start();
    auto port = hal::TermiosSerialPort::open(emulator_->slavePath(), 9600);
    EXPECT_TRUE(port.isOk()) << port.status().toString();
    port_ = std::move(port).value();
    auto driver = hal::Lms200Driver::create(port_.get(), &clock_, options);
    EXPECT_TRUE(driver.isOk()) << driver.status().toString();
    driver_ = std::move(driver).value();
  }
  ~Rig() {
    driver_.reset();
    emulator_->stop();
  }

  // Takes n scans; every one must equal a produced scan and have the configured geometry.
  void expectVerifiedScans(int n, std::int64_t timeout_us = 3000000) {
    int got = 0;
    int attempts = 0;
    while (got < n && attempts < n * 40) {
      ++attempts;
      core::Scan scan;
      core::Status status = driver_->next(&scan, timeout_us / 10);
      if (!status.isOk()) continue;
      ++got;
      ASSERT_EQ(scan.beam_count, options_.beamCount());
      EXPECT_NEAR(scan.angle_min_rad, -0.5 * options_.angle_deg * M_PI / 180.0, 1e-12);
      EXPECT_NEAR(scan.angle_increment_rad, options_.resolution_cdeg * 0.01 * M_PI / 180.0, 1e-12);
      std::string why;
      ASSERT_TRUE(source_.produced(scan, options_.unit, &why)) << why;
      if (scan.beam_count > 30) {
        EXPECT_EQ(scan.flags[10], core::kBeamInvalid);
        EXPECT_EQ(scan.flags[20], core::kBeamDazzle);
        EXPECT_EQ(scan.flags[30], core::kBeamOverflow);
        EXPECT_FALSE(scan.hasReturn(30));
      }
    }
    EXPECT_EQ(got, n);
  }

  hal::SteadyClock clock_;
  RecordingSource source_;
  hal::Lms200Options options_;
  std::unique_ptr<sim::Lms200Emulator> emulator_;
  std::unique_ptr<hal::TermiosSerialPort> port_;
  std::unique_ptr<hal::Lms200Driver> driver_;
};

TEST(Lms200HilTest, StartsFromPowerOnAndSwitches9600To38400) {
  sim::Lms200EmulatorOptions eo;
  eo.power_on_delay_us = 300000;  // deaf at first, then 0x90
  hal::Lms200Options o = fastOptions(38400);
  o.resolution_cdeg = 100;
  Rig rig(o, eo);
  ASSERT_TRUE(rig.driver_->start().isOk());
  EXPECT_EQ(rig.emulator_->deviceBaud(), 38400);
  EXPECT_EQ(rig.emulator_->mode(), lms::kModeContinuous);
  EXPECT_EQ(rig.driver_->detailedStats().detected_baud, 9600);
  EXPECT_EQ(rig.port_->baud(), 38400);
  rig.expectVerifiedScans(8);
  // At 38400 a 181-value telegram takes 97 ms: the emulator must drop most 75 Hz scans.
  EXPECT_GT(rig.emulator_->stats().scans_dropped, 0u);
  rig.driver_->stop();
  // Shutdown returns the LMS to 9600 and stops the stream (§A11.9); the device switches once
  // the last byte of its reply has left at the old rate.
  for (int i = 0; i < 100 && rig.emulator_->deviceBaud() != 9600; ++i) usleep(1000);
  EXPECT_EQ(rig.emulator_->deviceBaud(), 9600);
  EXPECT_EQ(rig.emulator_->mode(), lms::kModeOnRequest);
  EXPECT_EQ(rig.port_->baud(), 9600);
}

TEST(Lms200HilTest, SwitchesTo500000AndFindsAnLmsLeftAtHighRate) {
  Rig rig(fastOptions(500000));
  ASSERT_TRUE(rig.driver_->start().isOk());
  EXPECT_EQ(rig.emulator_->deviceBaud(), 500000);
  rig.expectVerifiedScans(20);
  // A driver restarting while the LMS still runs at 500 k finds it at the configured rate first.
  hal::Lms200Options o = fastOptions(500000);
  o.return_to_9600_on_shutdown = false;
  rig.driver_.reset();
  rig.port_->setBaud(9600);
  // The previous driver went back to 9600; put the device at 500 k without the driver.
  auto first = hal::Lms200Driver::create(rig.port_.get(), &rig.clock_, o);
  ASSERT_TRUE(first.isOk());
  ASSERT_TRUE((*first)->start().isOk());
  (*first)->stop();
  ASSERT_EQ(rig.emulator_->deviceBaud(), 500000);
  rig.port_->setBaud(9600);
  auto second = hal::Lms200Driver::create(rig.port_.get(), &rig.clock_, o);
  ASSERT_TRUE(second.isOk());
  ASSERT_TRUE((*second)->start().isOk());
  EXPECT_EQ((*second)->detailedStats().detected_baud, 500000);
}

TEST(Lms200HilTest, EveryResolutionDeliversItsGeometry) {
  const std::pair<int, int> variants[] = {{180, 100}, {180, 50}, {100, 100}, {100, 50}, {100, 25}};
  for (const auto& [angle, resolution] : variants) {
    SCOPED_TRACE(std::to_string(angle) + "/" + std::to_string(resolution));
    hal::Lms200Options o = fastOptions(500000);
    o.angle_deg = angle;
    o.resolution_cdeg = resolution;
    Rig rig(o);
    ASSERT_TRUE(rig.driver_->start().isOk());
    rig.expectVerifiedScans(6);
  }
}

TEST(Lms200HilTest, UnitsAreWrittenOnlyWhenDifferent) {
  sim::Lms200EmulatorOptions eo;  // factory block: cm
  hal::Lms200Options o = fastOptions(500000);
  o.unit = lms::Unit::kMm;
  Rig rig(o, eo);
  ASSERT_TRUE(rig.driver_->start().isOk());
  EXPECT_EQ(rig.emulator_->stats().config_writes, 1u);
  EXPECT_EQ(rig.emulator_->config().unit(), lms::Unit::kMm);
  rig.expectVerifiedScans(5);
  rig.driver_->stop();
  ASSERT_TRUE(rig.driver_->start().isOk());
  EXPECT_EQ(rig.emulator_->stats().config_writes, 1u);  // already mm: no EEPROM write
  rig.driver_->stop();
  // Back to cm.
  o.unit = lms::Unit::kCm;
  auto cm = hal::Lms200Driver::create(rig.port_.get(), &rig.clock_, o);
  ASSERT_TRUE(cm.isOk());
  ASSERT_TRUE((*cm)->start().isOk());
  EXPECT_EQ(rig.emulator_->stats().config_writes, 2u);
  EXPECT_EQ(rig.emulator_->config().unit(), lms::Unit::kCm);
}

TEST(Lms200HilTest, FlippedBytesAreCountedAndNeverDelivered) {
  Rig rig(fastOptions(500000));
  ASSERT_TRUE(rig.driver_->start().isOk());
  sim::Lms200Faults faults;
  faults.flip_probability = 0.3;
  rig.emulator_->setFaults(faults);
  rig.expectVerifiedScans(40);
  EXPECT_GT(rig.emulator_->stats().flips, 0u);
  EXPECT_GT(rig.driver_->stats().crc_errors, 0u);
}

TEST(Lms200HilTest, DroppedBytesAreCountedAndNeverDelivered) {
  Rig rig(fastOptions(500000));
  ASSERT_TRUE(rig.driver_->start().isOk());
  sim::Lms200Faults faults;
  faults.drop_probability = 0.3;
  rig.emulator_->setFaults(faults);
  rig.expectVerifiedScans(40);
  EXPECT_GT(rig.emulator_->stats().drops, 0u);
  const hal::LaserStats s = rig.driver_->stats();
  EXPECT_GT(s.crc_errors + s.framing_errors, 0u);
}

TEST(Lms200HilTest, StallMidTelegramIsDroppedByTheInterByteTimeout) {
  // At 38400 the line is always busy, so a stall cuts a telegram in two.
  Rig rig(fastOptions(38400));
  ASSERT_TRUE(rig.driver_->start().isOk());
  rig.expectVerifiedScans(2);
  for (int i = 0; i < 3; ++i) {
    // A scan was just delivered; 40 ms later the next 97 ms telegram is on the line.
    usleep(40000);
    rig.emulator_->stallFor(80000);
    rig.expectVerifiedScans(2);
  }
  EXPECT_GE(rig.emulator_->stats().stalls, 3u);
  const auto d = rig.driver_->detailedStats();
  const auto e = rig.emulator_->stats();
  EXPECT_GE(d.interbyte_timeouts, 1u)
      << "crc " << d.crc_errors << " garbage " << d.garbage_bytes << " bad " << d.bad_scans
      << " scans " << d.scans << " sent " << e.scans_sent << " stalls " << e.stalls;
}

TEST(Lms200HilTest, RandomStallsAndLongSilenceRecover) {
  Rig rig(fastOptions(500000));
  ASSERT_TRUE(rig.driver_->start().isOk());
  sim::Lms200Faults faults;
  faults.stall_probability = 0.1;
  faults.stall_us = 50000;
  rig.emulator_->setFaults(faults);
  rig.expectVerifiedScans(20);
  rig.emulator_->setFaults(sim::Lms200Faults());
  // Silence longer than the stream timeout: the driver re-initialises by itself.
  rig.emulator_->stallFor(rig.driver_->streamTimeoutUs() + 300000);
  rig.expectVerifiedScans(5, 10000000);
  EXPECT_GE(rig.driver_->detailedStats().stream_timeouts, 1u);
  EXPECT_GE(rig.driver_->stats().reinitialisations, 1u);
}

TEST(Lms200HilTest, DeviceResetMidStreamAtHighRateRecovers) {
  sim::Lms200EmulatorOptions eo;
  eo.power_on_delay_us = 100000;
  Rig rig(fastOptions(500000), eo);
  ASSERT_TRUE(rig.driver_->start().isOk());
  rig.expectVerifiedScans(5);
  rig.emulator_->triggerReset();  // back to 9600: the driver hears only garbage, then silence
  rig.expectVerifiedScans(5, 10000000);
  EXPECT_EQ(rig.emulator_->stats().resets, 1u);
  EXPECT_GE(rig.driver_->stats().reinitialisations, 1u);
  EXPECT_EQ(rig.emulator_->deviceBaud(), 500000);
}

TEST(Lms200HilTest, DeviceResetSeenAsPowerOnTelegramAt9600) {
  sim::Lms200EmulatorOptions eo;
  eo.power_on_delay_us = 50000;
  hal::Lms200Options o = fastOptions(9600);
  o.angle_deg = 100;  // 101 values: 0.22 s per telegram at 9600
  Rig rig(o, eo);
  ASSERT_TRUE(rig.driver_->start().isOk());
  rig.expectVerifiedScans(2);
  rig.emulator_->triggerReset();
  rig.expectVerifiedScans(3, 10000000);
  EXPECT_GE(rig.driver_->detailedStats().power_on_telegrams, 1u);
  EXPECT_GE(rig.driver_->stats().reinitialisations, 1u);
}

TEST(Lms200HilTest, VanishedDeviceIsReopened) {
  const std::string link =
      std::string(DELTAMAP_BINARY_DIR) + "/lms200_hil_link_" + std::to_string(getpid());
  hal::SteadyClock clock;
  RecordingSource source;
  auto emulator = sim::Lms200Emulator::create(&clock, &source, {});
  ASSERT_TRUE(emulator.isOk());
  ASSERT_TRUE((*emulator)->linkSlave(link).isOk());
  (*emulator)->start();
  auto port = hal::TermiosSerialPort::open(link, 9600);
  ASSERT_TRUE(port.isOk());
  hal::Lms200Options o = fastOptions(500000);
  auto driver = hal::Lms200Driver::create(port->get(), &clock, o);
  ASSERT_TRUE(driver.isOk());
  ASSERT_TRUE((*driver)->start().isOk());
  core::Scan scan;
  ASSERT_TRUE((*driver)->next(&scan, 2000000).isOk());
  emulator = core::Status(core::StatusCode::kUnavailable, "unplugged");  // destroys the pty
  usleep(300000);
  auto replacement = sim::Lms200Emulator::create(&clock, &source, {});
  ASSERT_TRUE(replacement.isOk());
  ASSERT_TRUE((*replacement)->linkSlave(link).isOk());
  (*replacement)->start();
  bool recovered = false;
  for (int i = 0; i < 100 && !recovered; ++i) {
    if ((*driver)->next(&scan, 100000).isOk() && (*driver)->stats().reinitialisations >= 1) {
      recovered = true;
    }
  }
  EXPECT_TRUE(recovered);
  EXPECT_GE((*driver)->detailedStats().device_gone, 1u);
  std::string why;
  EXPECT_TRUE(source.produced(scan, o.unit, &why)) << why;
  driver->reset();
}

TEST(Lms200HilTest, NothingAnsweringFailsStartWithAClearMessage) {
  hal::SteadyClock clock;
  RecordingSource source;
  auto emulator = sim::Lms200Emulator::create(&clock, &source, {});  // never started
  ASSERT_TRUE(emulator.isOk());
  auto port = hal::TermiosSerialPort::open((*emulator)->slavePath(), 9600);
  ASSERT_TRUE(port.isOk());
  hal::Lms200Options o = fastOptions(38400);
  o.reply_timeout_us = 50000;
  o.startup_timeout_us = 300000;
  auto driver = hal::Lms200Driver::create(port->get(), &clock, o);
  ASSERT_TRUE(driver.isOk());
  const core::Status status = (*driver)->start();
  ASSERT_FALSE(status.isOk());
  EXPECT_EQ(status.code(), core::StatusCode::kUnavailable);
  EXPECT_NE(status.message().find("nothing answers"), std::string::npos) << status.message();
  core::Scan scan;
  EXPECT_FALSE((*driver)->next(&scan, 1000).isOk());
}

TEST(Lms200HilTest, EmulatorNaksBadCrcAndIgnoresWrongBaud) {
  hal::SteadyClock clock;
  RecordingSource source;
  auto emulator = sim::Lms200Emulator::create(&clock, &source, {});
  ASSERT_TRUE(emulator.isOk());
  // Open (and so flush) the host side before the device powers on, or its power-on telegram
  // can be sent before the port exists and be flushed away.
  auto port = hal::TermiosSerialPort::open((*emulator)->slavePath(), 9600);
  ASSERT_TRUE(port.isOk());
  (*emulator)->start();
  // Power-on telegram 0x90 first (29 bytes on the wire, spec C2).
  std::vector<std::uint8_t> hello;
  std::uint8_t reply[64];
  while (hello.size() < 29) {
    const long r = (*port)->read(reply, sizeof(reply), 1000000);
    ASSERT_GT(r, 0);
    hello.insert(hello.end(), reply, reply + r);
  }
  lms::Telegram power_on;
  ASSERT_EQ(lms::parseTelegram(hello.data(), hello.size(), lms::Direction::kFromDevice, &power_on),
            lms::CodecResult::kOk);
  EXPECT_EQ(power_on.command, lms::kReplyPowerOn);
  std::uint8_t request[16];
  std::size_t n = lms::buildRequest(lms::kCmdRequestStatus, request, sizeof(request));
  request[n - 1] ^= 0x01;
  ASSERT_TRUE((*port)->write(request, n).isOk());
  ASSERT_EQ((*port)->read(reply, sizeof(reply), 1000000), 1);
  EXPECT_EQ(reply[0], lms::kNak);
  // At the wrong host rate the device hears nothing.
  ASSERT_TRUE((*port)->setBaud(38400).isOk());
  n = lms::buildRequest(lms::kCmdRequestType, request, sizeof(request));
  ASSERT_TRUE((*port)->write(request, n).isOk());
  EXPECT_EQ((*port)->read(reply, sizeof(reply), 200000), 0);
  EXPECT_GT((*emulator)->stats().mismatched_bytes, 0u);
  // At the right rate: ACK then 0xBA with the type string.
  ASSERT_TRUE((*port)->setBaud(9600).isOk());
  ASSERT_TRUE((*port)->write(request, n).isOk());
  std::vector<std::uint8_t> got;
  while (got.size() < 1 + 4 + 1 + 12 + 1 + 2) {
    const long r = (*port)->read(reply, sizeof(reply), 1000000);
    ASSERT_GT(r, 0);
    got.insert(got.end(), reply, reply + r);
  }
  EXPECT_EQ(got[0], lms::kAck);
  lms::Telegram t;
  ASSERT_EQ(lms::parseTelegram(got.data() + 1, got.size() - 1, lms::Direction::kFromDevice, &t),
            lms::CodecResult::kOk);
  EXPECT_EQ(t.command, lms::kReplyType);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(t.data), t.data_size), "LMS200;30106");
}

// Sends one host telegram and returns the reply telegram's bytes (after the ACK).
std::vector<std::uint8_t> askEmulator(hal::TermiosSerialPort* port, const std::uint8_t* request,
                                      std::size_t size) {
  EXPECT_TRUE(port->flush().isOk());
  EXPECT_TRUE(port->write(request, size).isOk());
  std::vector<std::uint8_t> got;
  std::uint8_t buffer[256];
  for (;;) {
    const long n = port->read(buffer, sizeof(buffer), 300000);
    if (n <= 0) break;
    got.insert(got.end(), buffer, buffer + n);
    if (got.size() >= 5 && got[0] == lms::kAck &&
        got.size() >= 1 + 4 + static_cast<std::size_t>(got[3] | (got[4] << 8)) + 2) {
      break;
    }
  }
  if (got.empty() || got[0] != lms::kAck) return {};
  return std::vector<std::uint8_t>(got.begin() + 1, got.end());
}

TEST(Lms200HilTest, EmulatorConfigurationNeedsInstallModeAndAccepts32To34Bytes) {
  hal::SteadyClock clock;
  RecordingSource source;
  sim::Lms200EmulatorOptions eo;
  eo.send_power_on_telegram = false;
  auto emulator = sim::Lms200Emulator::create(&clock, &source, eo);
  ASSERT_TRUE(emulator.isOk());
  (*emulator)->start();
  auto port = hal::TermiosSerialPort::open((*emulator)->slavePath(), 9600);
  ASSERT_TRUE(port.isOk());
  std::uint8_t request[64];
  lms::Telegram t;
  // 0x77 outside installation mode is refused and echoes the block in force.
  lms::ConfigBlock mm = lms::ConfigBlock::factoryDefault();
  mm.setUnit(lms::Unit::kMm);
  std::size_t n = lms::buildConfigure(mm, request, sizeof(request));
  std::vector<std::uint8_t> reply = askEmulator(port->get(), request, n);
  ASSERT_EQ(lms::parseTelegram(reply.data(), reply.size(), lms::Direction::kFromDevice, &t),
            lms::CodecResult::kOk);
  bool accepted = true;
  lms::ConfigBlock echo;
  ASSERT_EQ(lms::decodeConfigureReply(t, &accepted, &echo), lms::CodecResult::kOk);
  EXPECT_FALSE(accepted);
  EXPECT_EQ(echo.unit(), lms::Unit::kCm);
  // Wrong password: result 0x01.
  n = lms::buildInstallMode("SICK_PLS", request, sizeof(request));
  reply = askEmulator(port->get(), request, n);
  ASSERT_EQ(lms::parseTelegram(reply.data(), reply.size(), lms::Direction::kFromDevice, &t),
            lms::CodecResult::kOk);
  std::uint8_t result = 0;
  ASSERT_EQ(lms::decodeSwitchModeReply(t, &result), lms::CodecResult::kOk);
  EXPECT_EQ(result, 0x01);
  n = lms::buildInstallMode("SICK_LMS", request, sizeof(request));
  reply = askEmulator(port->get(), request, n);
  ASSERT_EQ(lms::parseTelegram(reply.data(), reply.size(), lms::Direction::kFromDevice, &t),
            lms::CodecResult::kOk);
  ASSERT_EQ(lms::decodeSwitchModeReply(t, &result), lms::CodecResult::kOk);
  EXPECT_EQ(result, 0x00);
  // 32 data bytes (ARIA/ORO length) are accepted; the reply carries all 34.
  n = lms::buildTelegram(0x00, lms::kCmdConfigure, mm.bytes.data(), 32, request, sizeof(request));
  reply = askEmulator(port->get(), request, n);
  ASSERT_EQ(lms::parseTelegram(reply.data(), reply.size(), lms::Direction::kFromDevice, &t),
            lms::CodecResult::kOk);
  EXPECT_EQ(t.data_size, 1 + lms::kConfigBlockBytes);
  ASSERT_EQ(lms::decodeConfigureReply(t, &accepted, &echo), lms::CodecResult::kOk);
  EXPECT_TRUE(accepted);
  EXPECT_EQ(echo.unit(), lms::Unit::kMm);
  // 0x74 reads it back; 0x31 reports unit and variant.
  n = lms::buildRequest(lms::kCmdRequestConfig, request, sizeof(request));
  reply = askEmulator(port->get(), request, n);
  ASSERT_EQ(lms::parseTelegram(reply.data(), reply.size(), lms::Direction::kFromDevice, &t),
            lms::CodecResult::kOk);
  ASSERT_EQ(lms::decodeConfigReply(t, &echo), lms::CodecResult::kOk);
  EXPECT_EQ(echo, mm);
  n = lms::buildRequest(lms::kCmdRequestStatus, request, sizeof(request));
  reply = askEmulator(port->get(), request, n);
  ASSERT_EQ(lms::parseTelegram(reply.data(), reply.size(), lms::Direction::kFromDevice, &t),
            lms::CodecResult::kOk);
  lms::StatusBlock status;
  ASSERT_EQ(lms::decodeStatusReply(t, &status), lms::CodecResult::kOk);
  EXPECT_EQ(status.unit, lms::Unit::kMm);
  EXPECT_EQ(status.angle_deg, 180);
  EXPECT_EQ(status.resolution_cdeg, 100);
  EXPECT_EQ(status.operating_mode, lms::kModeInstallation);
  // An unknown command gets 0x92.
  n = lms::buildRequest(0x7E, request, sizeof(request));
  reply = askEmulator(port->get(), request, n);
  ASSERT_EQ(lms::parseTelegram(reply.data(), reply.size(), lms::Direction::kFromDevice, &t),
            lms::CodecResult::kOk);
  EXPECT_EQ(t.command, lms::kReplyIncorrectCommand);
  EXPECT_EQ((*emulator)->stats().config_writes, 1u);
}

}  // namespace
}  // namespace deltamap
