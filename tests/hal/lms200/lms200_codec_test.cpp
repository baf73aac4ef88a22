#include "hal/lms200/lms200_codec.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

namespace deltamap::hal::lms200 {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes hex(const std::string& text) {
  Bytes out;
  std::istringstream in(text);
  std::string token;
  while (in >> token) out.push_back(static_cast<std::uint8_t>(std::stoul(token, nullptr, 16)));
  return out;
}

template <typename Builder>
Bytes build(Builder builder) {
  std::uint8_t buffer[kMaxTelegramBytes];
  const std::size_t n = builder(buffer, sizeof(buffer));
  return Bytes(buffer, buffer + n);
}

// Host -> LMS telegrams of spec §A3, byte for byte.
TEST(Lms200CodecTest, HostTelegramsMatchSpecVectors) {
  auto mode = [](std::uint8_t m) {
    return build([m](std::uint8_t* b, std::size_t c) { return buildSwitchMode(m, b, c); });
  };
  EXPECT_EQ(mode(kModeContinuous), hex("02 00 02 00 20 24 34 08"));
  EXPECT_EQ(mode(kModeOnRequest), hex("02 00 02 00 20 25 35 08"));
  EXPECT_EQ(mode(kModeBaud38400), hex("02 00 02 00 20 40 50 08"));
  EXPECT_EQ(mode(kModeBaud19200), hex("02 00 02 00 20 41 51 08"));
  EXPECT_EQ(mode(kModeBaud9600), hex("02 00 02 00 20 42 52 08"));
  EXPECT_EQ(mode(kModeBaud500000), hex("02 00 02 00 20 48 58 08"));
  EXPECT_EQ(
      build([](std::uint8_t* b, std::size_t c) { return buildInstallMode("SICK_LMS", b, c); }),
      hex("02 00 0A 00 20 00 53 49 43 4B 5F 4C 4D 53 BE C5"));
  auto request = [](std::uint8_t cmd) {
    return build([cmd](std::uint8_t* b, std::size_t c) { return buildRequest(cmd, b, c); });
  };
  EXPECT_EQ(request(kCmdRequestStatus), hex("02 00 01 00 31 15 12"));
  EXPECT_EQ(build([](std::uint8_t* b, std::size_t c) { return buildRequestValues(b, c); }),
            hex("02 00 02 00 30 01 31 18"));
  EXPECT_EQ(build([](std::uint8_t* b, std::size_t c) { return buildPermanentBaud(b, c); }),
            hex("02 00 02 00 66 01 9D 4E"));
  auto variant = [](int a, int r) {
    return build([a, r](std::uint8_t* b, std::size_t c) { return buildVariant(a, r, b, c); });
  };
  EXPECT_EQ(variant(100, 100), hex("02 00 05 00 3B 64 00 64 00 1D 0F"));
  EXPECT_EQ(variant(100, 50), hex("02 00 05 00 3B 64 00 32 00 B1 59"));
  EXPECT_EQ(variant(100, 25), hex("02 00 05 00 3B 64 00 19 00 E7 72"));
  EXPECT_EQ(variant(180, 100), hex("02 00 05 00 3B B4 00 64 00 97 49"));
  EXPECT_EQ(variant(180, 50), hex("02 00 05 00 3B B4 00 32 00 3B 1F"));
  // Computed-only vectors of §A3.
  EXPECT_EQ(request(kCmdRequestType), hex("02 00 01 00 3A 1E 12"));
  EXPECT_EQ(request(kCmdRequestErrors), hex("02 00 01 00 32 16 12"));
  EXPECT_EQ(request(kCmdRequestConfig), hex("02 00 01 00 74 50 12"));
  EXPECT_EQ(request(kCmdReset), hex("02 00 01 00 10 34 12"));
}

TEST(Lms200CodecTest, CrcOfSpecTelegramsEqualsTheirTrailer) {
  for (const char* text :
       {"02 00 0A 00 20 00 53 49 43 4B 5F 4C 4D 53 BE C5", "02 80 03 00 A0 00 10 16 0A",
        "02 80 07 00 BB 01 64 00 64 00 10 4F BD", "02 00 02 00 66 01 9D 4E"}) {
    const Bytes t = hex(text);
    const std::uint16_t crc = crc16(t.data(), t.size() - 2);
    EXPECT_EQ(crc & 0xFF, t[t.size() - 2]) << text;
    EXPECT_EQ(crc >> 8, t[t.size() - 1]) << text;
  }
  EXPECT_EQ(crc16(nullptr, 0), 0);
}

TEST(Lms200CodecTest, ModeSwitchAckReplyParses) {
  const Bytes wire = hex("06  02 80 03 00 A0 00 10 16 0A");
  ASSERT_EQ(wire[0], kAck);
  Telegram t;
  ASSERT_EQ(parseTelegram(wire.data() + 1, wire.size() - 1, Direction::kFromDevice, &t),
            CodecResult::kOk);
  EXPECT_EQ(t.address, 0x80);
  EXPECT_EQ(t.command, kReplySwitchMode);
  EXPECT_EQ(t.status, 0x10);
  EXPECT_EQ(t.frame_size, 9u);
  std::uint8_t result = 0xFF;
  ASSERT_EQ(decodeSwitchModeReply(t, &result), CodecResult::kOk);
  EXPECT_EQ(result, 0x00);
  VariantReply v;
  EXPECT_EQ(decodeVariantReply(t, &v), CodecResult::kWrongReply);
  // The emulator's builder produces exactly the same reply.
  const std::uint8_t ok = 0x00;
  EXPECT_EQ(build([&](std::uint8_t* b, std::size_t c) {
              return buildReply(kReplySwitchMode, &ok, 1, 0x10, b, c);
            }),
            Bytes(wire.begin() + 1, wire.end()));
}

TEST(Lms200CodecTest, VariantAckReplyParses) {
  const Bytes wire = hex("06  02 80 07 00 BB 01 64 00 64 00 10 4F BD");
  Telegram t;
  ASSERT_EQ(parseTelegram(wire.data() + 1, wire.size() - 1, Direction::kFromDevice, &t),
            CodecResult::kOk);
  VariantReply v;
  ASSERT_EQ(decodeVariantReply(t, &v), CodecResult::kOk);
  EXPECT_TRUE(v.accepted);
  EXPECT_EQ(v.angle_deg, 100);
  EXPECT_EQ(v.resolution_cdeg, 100);
  EXPECT_EQ(t.status, 0x10);
}

TEST(Lms200CodecTest, ParseRejectsEveryFramingFault) {
  Bytes good = hex("02 80 03 00 A0 00 10 16 0A");
  Telegram t;
  EXPECT_EQ(parseTelegram(good.data(), 3, Direction::kFromDevice, &t), CodecResult::kTooShort);
  EXPECT_EQ(parseTelegram(good.data(), good.size() - 1, Direction::kFromDevice, &t),
            CodecResult::kTooShort);
  EXPECT_EQ(parseTelegram(good.data(), good.size(), Direction::kToDevice, &t),
            CodecResult::kBadAddress);
  Bytes bad = good;
  bad[0] = 0x03;
  EXPECT_EQ(parseTelegram(bad.data(), bad.size(), Direction::kFromDevice, &t),
            CodecResult::kBadStx);
  bad = good;
  bad[6] ^= 0x01;
  EXPECT_EQ(parseTelegram(bad.data(), bad.size(), Direction::kFromDevice, &t),
            CodecResult::kBadCrc);
  bad = good;
  bad[2] = 0x2D;  // LEN 0x032D = 813
  bad[3] = 0x03;
  EXPECT_EQ(parseTelegram(bad.data(), bad.size(), Direction::kFromDevice, &t),
            CodecResult::kBadLength);
  bad = good;
  bad.push_back(0x00);
  EXPECT_EQ(parseTelegram(bad.data(), bad.size(), Direction::kFromDevice, &t),
            CodecResult::kBadLength);
  // Replies from LMS addresses 1..4 (0x81..0x84) are accepted, 0x85 is not.
  for (int adr = 0x81; adr <= 0x85; ++adr) {
    const std::uint8_t ok = 0;
    std::uint8_t buffer[32];
    const std::size_t n =
        buildReply(kReplySwitchMode, &ok, 1, 0x10, buffer, sizeof(buffer), adr - 0x80);
    ASSERT_GT(n, 0u);
    EXPECT_EQ(parseTelegram(buffer, n, Direction::kFromDevice, &t) == CodecResult::kOk,
              adr <= 0x84);
  }
}

TEST(Lms200CodecTest, HostTelegramParsesOnDeviceSide) {
  const Bytes wire = hex("02 00 0A 00 20 00 53 49 43 4B 5F 4C 4D 53 BE C5");
  Telegram t;
  ASSERT_EQ(parseTelegram(wire.data(), wire.size(), Direction::kToDevice, &t), CodecResult::kOk);
  EXPECT_EQ(t.command, kCmdSwitchMode);
  ASSERT_EQ(t.data_size, 9u);
  EXPECT_EQ(t.data[0], kModeInstallation);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(t.data + 1), 8), "SICK_LMS");
}

TEST(Lms200CodecTest, BuildersRefuseBadArguments) {
  std::uint8_t buffer[kMaxTelegramBytes];
  EXPECT_EQ(buildVariant(180, 25, buffer, sizeof(buffer)), 0u);
  EXPECT_EQ(buildVariant(90, 100, buffer, sizeof(buffer)), 0u);
  EXPECT_EQ(buildInstallMode("short", buffer, sizeof(buffer)), 0u);
  EXPECT_EQ(buildSwitchMode(kModeContinuous, buffer, 7), 0u);  // needs 8
  EXPECT_EQ(buildSwitchMode(kModeContinuous, buffer, 8), 8u);
  std::uint8_t data[kMaxLen] = {};
  EXPECT_EQ(buildTelegram(0, 0x77, data, kMaxLen, buffer, sizeof(buffer)), 0u);  // LEN 813
  EXPECT_EQ(buildTelegram(0, 0x77, data, kMaxLen - 1, buffer, sizeof(buffer)), kMaxTelegramBytes);
}

TEST(Lms200CodecTest, BaudCodesAndVariants) {
  EXPECT_EQ(baudModeCode(9600), 0x42);
  EXPECT_EQ(baudModeCode(19200), 0x41);
  EXPECT_EQ(baudModeCode(38400), 0x40);
  EXPECT_EQ(baudModeCode(500000), 0x48);
  EXPECT_EQ(baudModeCode(115200), 0);
  for (int baud : {9600, 19200, 38400, 500000})
    EXPECT_EQ(baudFromModeCode(baudModeCode(baud)), baud);
  EXPECT_EQ(valueCount(180, 100), 181);
  EXPECT_EQ(valueCount(180, 50), 361);
  EXPECT_EQ(valueCount(100, 100), 101);
  EXPECT_EQ(valueCount(100, 50), 201);
  EXPECT_EQ(valueCount(100, 25), 401);
  EXPECT_TRUE(isValidVariant(100, 25));
  EXPECT_FALSE(isValidVariant(180, 25));
}

// Builds a 0xB0 telegram by hand (not with the emulator's builder) from the spec layout.
Bytes handMadeScan(std::uint16_t count_word, const std::vector<std::uint16_t>& values,
                   std::uint8_t status, bool index_byte = false) {
  Bytes payload = {0xB0, static_cast<std::uint8_t>(count_word & 0xFF),
                   static_cast<std::uint8_t>(count_word >> 8)};
  for (std::uint16_t v : values) {
    payload.push_back(static_cast<std::uint8_t>(v & 0xFF));
    payload.push_back(static_cast<std::uint8_t>(v >> 8));
  }
  if (index_byte) payload.push_back(0x5A);
  payload.push_back(status);
  Bytes t(4 + payload.size() + 2, 0);
  t[0] = 0x02;
  t[1] = 0x80;
  t[2] = static_cast<std::uint8_t>(payload.size() & 0xFF);
  t[3] = static_cast<std::uint8_t>(payload.size() >> 8);
  std::copy(payload.begin(), payload.end(), t.begin() + 4);
  t.resize(4 + payload.size());
  const std::uint16_t crc = crc16(t.data(), t.size());
  t.push_back(static_cast<std::uint8_t>(crc & 0xFF));
  t.push_back(static_cast<std::uint8_t>(crc >> 8));
  return t;
}

TEST(Lms200CodecTest, MeasuredValuesHeaderOfSpecExample) {
  // §A3: 361 values in cm start with 02 80 D6 02 B0 69 01; total 732 bytes.
  std::vector<std::uint16_t> values(361, 250);
  const Bytes t = handMadeScan(0x0169, values, 0x10);
  ASSERT_EQ(t.size(), 732u);
  EXPECT_EQ(Bytes(t.begin(), t.begin() + 7), hex("02 80 D6 02 B0 69 01"));
  Telegram view;
  ASSERT_EQ(parseTelegram(t.data(), t.size(), Direction::kFromDevice, &view), CodecResult::kOk);
  MeasuredValues mv;
  ASSERT_EQ(decodeMeasuredValues(view, 0x00, false, &mv), CodecResult::kOk);
  EXPECT_EQ(mv.count, 361);
  EXPECT_FALSE(mv.partial);
  EXPECT_EQ(mv.unit, Unit::kCm);
  EXPECT_FLOAT_EQ(mv.range_m[0], 2.5f);
  EXPECT_EQ(mv.status, 0x10);
  // The emulator's builder produces the same bytes.
  std::uint8_t buffer[kMaxTelegramBytes];
  const std::size_t n =
      buildMeasuredValues(values.data(), 361, Unit::kCm, false, 0, 0x10, buffer, sizeof(buffer));
  EXPECT_EQ(Bytes(buffer, buffer + n), t);
}

TEST(Lms200CodecTest, TelegramLengthsPerVariantMatchSpecTable) {
  std::uint8_t buffer[kMaxTelegramBytes];
  std::uint16_t values[kMaxValues] = {};
  const std::pair<int, std::size_t> table[] = {
      {181, 372}, {361, 732}, {101, 212}, {201, 412}, {401, 812}};
  for (const auto& [count, length] : table) {
    EXPECT_EQ(buildMeasuredValues(values, count, Unit::kMm, false, 0, 0x10, buffer, sizeof(buffer)),
              length);
  }
}

TEST(Lms200CodecTest, CountWordBitsAndUnits) {
  const std::vector<std::uint16_t> values = {1000, 2000};
  Telegram view;
  MeasuredValues mv;
  // mm unit (bit 14), partial flag (bit 13), partial index 3 (bits 11-12).
  Bytes t = handMadeScan(0x4000 | 0x2000 | 0x1800 | 2, values, 0x10);
  ASSERT_EQ(parseTelegram(t.data(), t.size(), Direction::kFromDevice, &view), CodecResult::kOk);
  ASSERT_EQ(decodeMeasuredValues(view, 0x00, false, &mv), CodecResult::kOk);
  EXPECT_EQ(mv.count, 2);
  EXPECT_TRUE(mv.partial);
  EXPECT_EQ(mv.partial_index, 3);
  EXPECT_EQ(mv.unit, Unit::kMm);
  EXPECT_FLOAT_EQ(mv.range_m[0], 1.0f);
  EXPECT_FLOAT_EQ(mv.range_m[1], 2.0f);
  // 10 cm unit (bits 14-15 = 10, ARIA).
  t = handMadeScan(0x8000 | 2, values, 0x10);
  ASSERT_EQ(parseTelegram(t.data(), t.size(), Direction::kFromDevice, &view), CodecResult::kOk);
  ASSERT_EQ(decodeMeasuredValues(view, 0x00, false, &mv), CodecResult::kOk);
  EXPECT_EQ(mv.unit, Unit::kTenCm);
  EXPECT_FLOAT_EQ(mv.range_m[0], 100.0f);
  // Unit bits 11 do not exist.
  t = handMadeScan(0xC000 | 2, values, 0x10);
  ASSERT_EQ(parseTelegram(t.data(), t.size(), Direction::kFromDevice, &view), CodecResult::kOk);
  EXPECT_EQ(decodeMeasuredValues(view, 0x00, false, &mv), CodecResult::kBadPayload);
  // A count that disagrees with LEN, and a count above 401.
  t = handMadeScan(3, values, 0x10);
  ASSERT_EQ(parseTelegram(t.data(), t.size(), Direction::kFromDevice, &view), CodecResult::kOk);
  EXPECT_EQ(decodeMeasuredValues(view, 0x00, false, &mv), CodecResult::kBadPayload);
  t = handMadeScan(402, std::vector<std::uint16_t>(402, 5), 0x10);
  ASSERT_EQ(parseTelegram(t.data(), t.size(), Direction::kFromDevice, &view), CodecResult::kOk);
  EXPECT_EQ(decodeMeasuredValues(view, 0x00, false, &mv), CodecResult::kBadPayload);
  // Real-time index byte only when the availability flag says so.
  t = handMadeScan(2, values, 0x10, true);
  ASSERT_EQ(parseTelegram(t.data(), t.size(), Direction::kFromDevice, &view), CodecResult::kOk);
  EXPECT_EQ(decodeMeasuredValues(view, 0x00, false, &mv), CodecResult::kBadPayload);
  ASSERT_EQ(decodeMeasuredValues(view, 0x00, true, &mv), CodecResult::kOk);
  EXPECT_TRUE(mv.has_real_time_index);
  EXPECT_EQ(mv.real_time_index, 0x5A);
}

TEST(Lms200CodecTest, SpecialValuesBecomeFlagsNeverRanges) {
  // Field bits set on top of every value must be masked off in mode 0x00.
  const std::vector<std::uint16_t> values = {
      8191, 8190, 8189, 8187, 8186, 8183, 8184, 8182 | 0xE000, 0x1FFF | 0x2000, 0};
  const Bytes t = handMadeScan(static_cast<std::uint16_t>(values.size()), values, 0x10);
  Telegram view;
  ASSERT_EQ(parseTelegram(t.data(), t.size(), Direction::kFromDevice, &view), CodecResult::kOk);
  MeasuredValues mv;
  ASSERT_EQ(decodeMeasuredValues(view, 0x00, false, &mv), CodecResult::kOk);
  const std::uint8_t expected[] = {core::kBeamInvalid, core::kBeamDazzle,  core::kBeamOverflow,
                                   core::kBeamInvalid, core::kBeamInvalid, core::kBeamOverflow,
                                   core::kBeamInvalid, core::kBeamOk,      core::kBeamInvalid,
                                   core::kBeamOk};
  for (std::size_t i = 0; i < values.size(); ++i) {
    EXPECT_EQ(mv.flags[i], expected[i]) << i;
    if (mv.flags[i] != core::kBeamOk) {
      EXPECT_EQ(mv.range_m[i], 0.0f) << i;
    }
  }
  EXPECT_FLOAT_EQ(mv.range_m[7], 81.82f);
  EXPECT_EQ(mv.field_bits[7], 0x07);
  EXPECT_EQ(mv.field_bits[8], 0x01);
}

TEST(Lms200CodecTest, ValueMasksPerMeasuringMode) {
  const std::vector<std::uint16_t> values = {0xA123};
  const Bytes t = handMadeScan(0x4001, values, 0x10);  // mm
  Telegram view;
  ASSERT_EQ(parseTelegram(t.data(), t.size(), Direction::kFromDevice, &view), CodecResult::kOk);
  MeasuredValues mv;
  const std::pair<std::uint8_t, std::uint16_t> modes[] = {
      {0x00, 0x0123}, {0x01, 0x0123}, {0x02, 0x0123}, {0x03, 0x2123},
      {0x04, 0x2123}, {0x05, 0x2123}, {0x06, 0x2123}, {0x0F, 0xA123}};
  for (const auto& [mode, raw] : modes) {
    ASSERT_EQ(decodeMeasuredValues(view, mode, false, &mv), CodecResult::kOk) << int(mode);
    EXPECT_FLOAT_EQ(mv.range_m[0], raw * 0.001f) << int(mode);
  }
  EXPECT_EQ(decodeMeasuredValues(view, 0x3F, false, &mv), CodecResult::kUnsupportedMode);
  EXPECT_EQ(rangeMask(0x07), 0);
  // 16 m mode: the all-ones 14-bit value is "not valid".
  const Bytes top = handMadeScan(0x4001, {0x3FFF}, 0x10);
  ASSERT_EQ(parseTelegram(top.data(), top.size(), Direction::kFromDevice, &view), CodecResult::kOk);
  ASSERT_EQ(decodeMeasuredValues(view, 0x03, false, &mv), CodecResult::kOk);
  EXPECT_EQ(mv.flags[0], core::kBeamInvalid);
}

TEST(Lms200CodecTest, EncodeRangeValue) {
  EXPECT_EQ(encodeRangeValue(1.234f, Unit::kMm), 1234);
  EXPECT_EQ(encodeRangeValue(1.234f, Unit::kCm), 123);
  EXPECT_EQ(encodeRangeValue(8.182f, Unit::kMm), 8182);
  EXPECT_EQ(encodeRangeValue(8.183f, Unit::kMm), 8183);
  EXPECT_EQ(encodeRangeValue(100.0f, Unit::kCm), 8183);
  EXPECT_EQ(encodeRangeValue(INFINITY, Unit::kCm), 8183);
  EXPECT_EQ(encodeRangeValue(NAN, Unit::kCm), 8191);
  EXPECT_EQ(encodeRangeValue(-1.0f, Unit::kCm), 8190);
}

TEST(Lms200CodecTest, ConfigRepliesAccept32To34Bytes) {
  ConfigBlock block = ConfigBlock::factoryDefault();
  block.setUnit(Unit::kMm);
  for (std::size_t size : {31u, 32u, 33u, 34u, 35u}) {
    std::uint8_t data[40] = {};
    std::memcpy(data, block.bytes.data(), std::min<std::size_t>(size, 34));
    std::uint8_t buffer[64];
    std::size_t n = buildReply(kReplyConfig, data, size, 0x10, buffer, sizeof(buffer));
    Telegram t;
    ASSERT_EQ(parseTelegram(buffer, n, Direction::kFromDevice, &t), CodecResult::kOk);
    ConfigBlock got;
    const bool fits = size >= 32 && size <= 34;
    EXPECT_EQ(decodeConfigReply(t, &got) == CodecResult::kOk, fits) << size;
    if (fits) {
      EXPECT_EQ(got.unit(), Unit::kMm);
    }
    // 0xF7: result byte then the block.
    std::uint8_t f7[41] = {0x01};
    std::memcpy(f7 + 1, data, size);
    n = buildReply(kReplyConfigure, f7, size + 1, 0x10, buffer, sizeof(buffer));
    ASSERT_EQ(parseTelegram(buffer, n, Direction::kFromDevice, &t), CodecResult::kOk);
    bool accepted = false;
    EXPECT_EQ(decodeConfigureReply(t, &accepted, &got) == CodecResult::kOk, fits) << size;
    if (fits) {
      EXPECT_TRUE(accepted);
    }
  }
  // 0x77 carries all 34 bytes: LEN 35.
  std::uint8_t buffer[64];
  const std::size_t n = buildConfigure(block, buffer, sizeof(buffer));
  EXPECT_EQ(n, 41u);
  EXPECT_EQ(buffer[2], 35);
  EXPECT_EQ(buffer[4], 0x77);
  EXPECT_EQ(buffer[5 + 6], 0x01);
}

TEST(Lms200CodecTest, StatusBlockOffsets) {
  StatusBlock status;
  const char version[] = "V02.30 ";
  std::memcpy(status.software_version.data(), version, 7);
  status.operating_mode = kModeContinuous;
  status.measuring_mode = 0x00;
  status.angle_deg = 100;
  status.resolution_cdeg = 25;
  status.unit = Unit::kMm;
  status.lms_address = 0;
  status.laser_on = true;
  std::uint8_t data[kStatusDataBytes];
  encodeStatusData(status, data);
  // §A7 offsets include the 0xB1 byte: offset 107 = data[106].
  EXPECT_EQ(data[106], 100);
  EXPECT_EQ(data[108], 25);
  EXPECT_EQ(data[121], 0x01);
  EXPECT_EQ(data[7], kModeContinuous);
  std::uint8_t buffer[200];
  const std::size_t n = buildReply(kReplyStatus, data, sizeof(data), 0x10, buffer, sizeof(buffer));
  EXPECT_EQ(n, 160u);  // OLIN reads ACK + 160 bytes
  Telegram t;
  ASSERT_EQ(parseTelegram(buffer, n, Direction::kFromDevice, &t), CodecResult::kOk);
  StatusBlock got;
  ASSERT_EQ(decodeStatusReply(t, &got), CodecResult::kOk);
  EXPECT_STREQ(got.software_version.data(), "V02.30 ");
  EXPECT_EQ(got.operating_mode, kModeContinuous);
  EXPECT_EQ(got.angle_deg, 100);
  EXPECT_EQ(got.resolution_cdeg, 25);
  EXPECT_EQ(got.unit, Unit::kMm);
  EXPECT_TRUE(got.laser_on);
  t.data_size = 129;
  EXPECT_EQ(decodeStatusReply(t, &got), CodecResult::kBadPayload);
}

TEST(Lms200CodecTest, PowerOnResetAndIncorrectCommandReplies) {
  std::uint8_t buffer[64];
  Telegram t;
  for (std::uint8_t code : {kReplyPowerOn, kReplyResetConfirm, kReplyIncorrectCommand}) {
    const std::size_t n = buildReply(code, nullptr, 0, 0x10, buffer, sizeof(buffer));
    ASSERT_EQ(n, 8u);
    ASSERT_EQ(parseTelegram(buffer, n, Direction::kFromDevice, &t), CodecResult::kOk);
    EXPECT_EQ(t.command, code);
    EXPECT_EQ(t.data_size, 0u);
    std::uint8_t result;
    EXPECT_EQ(decodeSwitchModeReply(t, &result), CodecResult::kWrongReply);
  }
}

}  // namespace
}  // namespace deltamap::hal::lms200
