#include "hal/p2os/p2os_codec.h"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <sstream>
#include <string>
#include <vector>

namespace deltamap::hal::p2os {
namespace {

std::vector<std::uint8_t> hex(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::uint8_t> out;
  std::string byte;
  while (in >> byte) out.push_back(static_cast<std::uint8_t>(std::stoul(byte, nullptr, 16)));
  return out;
}

using Bytes = std::vector<std::uint8_t>;

Bytes command(std::uint8_t cmd) {
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  EXPECT_EQ(encodeCommand(cmd, buf.data(), buf.size(), &n), CodecStatus::kOk);
  return Bytes(buf.begin(), buf.begin() + n);
}

Bytes intCommand(std::uint8_t cmd, int value) {
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  EXPECT_EQ(encodeIntCommand(cmd, value, buf.data(), buf.size(), &n), CodecStatus::kOk);
  return Bytes(buf.begin(), buf.begin() + n);
}

Bytes vel2(double left, double right, Vel2Style style) {
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  EXPECT_EQ(encodeVel2Command(left, right, 20.0, style, buf.data(), buf.size(), &n),
            CodecStatus::kOk);
  return Bytes(buf.begin(), buf.begin() + n);
}

// Every row of the spec's §B2 worked-example table.
TEST(P2osCodecTest, CommandsMatchSpecTable) {
  EXPECT_EQ(command(kSync0), hex("FA FB 03 00 00 00"));
  EXPECT_EQ(command(kPulse), hex("FA FB 03 00 00 00"));
  EXPECT_EQ(command(kSync1), hex("FA FB 03 01 00 01"));
  EXPECT_EQ(command(kOpen), hex("FA FB 03 01 00 01"));
  EXPECT_EQ(command(kSync2), hex("FA FB 03 02 00 02"));
  EXPECT_EQ(command(kClose), hex("FA FB 03 02 00 02"));
  EXPECT_EQ(intCommand(kEnable, 1), hex("FA FB 06 04 3B 01 00 05 3B"));
  EXPECT_EQ(intCommand(kEnable, 0), hex("FA FB 06 04 3B 00 00 04 3B"));
  EXPECT_EQ(intCommand(kVel, 300), hex("FA FB 06 0B 3B 2C 01 37 3C"));
  EXPECT_EQ(intCommand(kVel, -300), hex("FA FB 06 0B 1B 2C 01 37 1C"));
  EXPECT_EQ(intCommand(kRVel, 20), hex("FA FB 06 15 3B 14 00 29 3B"));
  EXPECT_EQ(intCommand(kRVel, -20), hex("FA FB 06 15 1B 14 00 29 1B"));
  EXPECT_EQ(intCommand(kSonar, 0), hex("FA FB 06 1C 3B 00 00 1C 3B"));
  EXPECT_EQ(intCommand(kEncoder, 2), hex("FA FB 06 13 3B 02 00 15 3B"));
  EXPECT_EQ(intCommand(kConfig, 1), hex("FA FB 06 12 3B 01 00 13 3B"));
  EXPECT_EQ(intCommand(kHostBaud, 2), hex("FA FB 06 32 3B 02 00 34 3B"));
  EXPECT_EQ(command(kStop), hex("FA FB 03 1D 00 1D"));
  EXPECT_EQ(vel2(200, 100, Vel2Style::kAria), hex("FA FB 06 20 3B 05 0A 25 45"));
  EXPECT_EQ(vel2(200, 100, Vel2Style::kPlayer), hex("FA FB 06 20 3B 05 0A 25 45"));
}

TEST(P2osCodecTest, SetoWithDanglingArgTypeChecksumAndDecode) {
  const Bytes seto = hex("FA FB 04 07 3B 07 3B");
  ASSERT_EQ(validatePacket(seto.data(), seto.size()), CodecStatus::kOk);
  CommandView view;
  ASSERT_EQ(decodeCommand(seto.data(), seto.size(), &view), CodecStatus::kOk);
  EXPECT_EQ(view.command, kSetO);
  EXPECT_FALSE(view.has_int);
  const std::uint8_t body[2] = {kSetO, kArgPositive};
  std::array<std::uint8_t, 16> buf{};
  std::size_t n = 0;
  ASSERT_EQ(buildPacket(body, 2, buf.data(), buf.size(), &n), CodecStatus::kOk);
  EXPECT_EQ(Bytes(buf.begin(), buf.begin() + n), seto);
}

// VEL2 examples of §B3: ARIA's signed path and Player's raw bytes both decode to (-10, +10).
TEST(P2osCodecTest, Vel2AriaAndPlayerExamples) {
  const Bytes aria = vel2(-200, 200, Vel2Style::kAria);
  const Bytes player = vel2(-200, 200, Vel2Style::kPlayer);
  EXPECT_EQ(aria, hex("FA FB 06 20 1B F6 09 16 24"));
  EXPECT_EQ(player, hex("FA FB 06 20 3B 0A F6 2B 31"));
  for (const Bytes& packet : {aria, player}) {
    CommandView view;
    ASSERT_EQ(decodeCommand(packet.data(), packet.size(), &view), CodecStatus::kOk);
    ASSERT_TRUE(view.has_int);
    int left = 0, right = 0;
    decodeVel2(view.int_value, &left, &right);
    EXPECT_EQ(left, -10);
    EXPECT_EQ(right, 10);
  }
}

TEST(P2osCodecTest, Vel2ClampsAndRoundTrips) {
  for (int left = -127; left <= 127; left += 7) {
    for (int right = -127; right <= 127; right += 11) {
      for (Vel2Style style : {Vel2Style::kAria, Vel2Style::kPlayer}) {
        const Bytes p = vel2(left * 20.0, right * 20.0, style);
        CommandView view;
        ASSERT_EQ(decodeCommand(p.data(), p.size(), &view), CodecStatus::kOk);
        int l = 0, r = 0;
        decodeVel2(view.int_value, &l, &r);
        EXPECT_EQ(l, left);
        EXPECT_EQ(r, right);
      }
    }
  }
  int l = 0, r = 0;
  decodeVel2(packVel2(1e6, -1e6, 20.0), &l, &r);
  EXPECT_EQ(l, 127);
  EXPECT_EQ(r, -127);
}

TEST(P2osCodecTest, ChecksumOddByteXorsIntoLowByte) {
  const std::uint8_t three[3] = {0x12, 0x34, 0x56};
  EXPECT_EQ(checksum(three, 3), 0x1234 ^ 0x56);
  const std::uint8_t wrap[4] = {0xFF, 0xFF, 0x00, 0x02};
  EXPECT_EQ(checksum(wrap, 4), 0x0001);
  EXPECT_EQ(checksum(nullptr, 0), 0);
}

TEST(P2osCodecTest, IntArgumentRange) {
  std::array<std::uint8_t, 16> buf{};
  std::size_t n = 0;
  EXPECT_EQ(encodeIntCommand(kVel, 65536, buf.data(), buf.size(), &n), CodecStatus::kBadValue);
  EXPECT_EQ(encodeIntCommand(kVel, -65536, buf.data(), buf.size(), &n), CodecStatus::kBadValue);
  EXPECT_EQ(encodeIntCommand(kVel, 1, buf.data(), 8, &n), CodecStatus::kBufferTooSmall);
  const Bytes p = intCommand(kVel, -65535);
  CommandView view;
  ASSERT_EQ(decodeCommand(p.data(), p.size(), &view), CodecStatus::kOk);
  EXPECT_EQ(view.int_value, -65535);
}

TEST(P2osCodecTest, StringCommandBothForms) {
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  ASSERT_EQ(encodeStringCommand(kSay, "hello", buf.data(), buf.size(), &n), CodecStatus::kOk);
  EXPECT_EQ(Bytes(buf.begin(), buf.begin() + 4), hex("FA FB 0A 0F"));
  CommandView view;
  ASSERT_EQ(decodeCommand(buf.data(), n, &view), CodecStatus::kOk);
  EXPECT_TRUE(view.has_string);
  EXPECT_EQ(view.text, "hello");
  // NUL-terminated form (P2OS manual, Soar).
  const std::uint8_t body[] = {kSay, kArgString, 'h', 'i', 0};
  ASSERT_EQ(buildPacket(body, sizeof(body), buf.data(), buf.size(), &n), CodecStatus::kOk);
  ASSERT_EQ(decodeCommand(buf.data(), n, &view), CodecStatus::kOk);
  EXPECT_EQ(view.text, "hi");
  const std::string too_long(kMaxCommandStringBytes + 1, 'x');
  EXPECT_EQ(encodeStringCommand(kSay, too_long, buf.data(), buf.size(), &n), CodecStatus::kTooLong);
  const std::string longest(kMaxCommandStringBytes, 'x');
  ASSERT_EQ(encodeStringCommand(kSay, longest, buf.data(), buf.size(), &n), CodecStatus::kOk);
  EXPECT_LE(n, kMaxSentPacketBytes);
}

TEST(P2osCodecTest, SendLimitIs200Bytes) {
  std::array<std::uint8_t, kMaxPacketBytes> body{};
  std::array<std::uint8_t, kMaxPacketBytes> out{};
  std::size_t n = 0;
  EXPECT_EQ(buildPacket(body.data(), 195, out.data(), out.size(), &n), CodecStatus::kOk);
  EXPECT_EQ(n, 200u);
  EXPECT_EQ(buildPacket(body.data(), 196, out.data(), out.size(), &n), CodecStatus::kTooLong);
  EXPECT_EQ(buildPacket(body.data(), 253, out.data(), out.size(), &n, kMaxPacketBytes),
            CodecStatus::kOk);
  EXPECT_EQ(n, kMaxPacketBytes);
  EXPECT_EQ(validatePacket(out.data(), n), CodecStatus::kOk);
}

TEST(P2osCodecTest, ValidateRejectsBadPackets) {
  Bytes p = hex("FA FB 06 04 3B 01 00 05 3B");
  EXPECT_EQ(validatePacket(p.data(), p.size()), CodecStatus::kOk);
  EXPECT_EQ(validatePacket(p.data(), p.size() - 1), CodecStatus::kBadCount);
  EXPECT_EQ(validatePacket(p.data(), 4), CodecStatus::kTruncated);
  p[5] ^= 0x01;
  EXPECT_EQ(validatePacket(p.data(), p.size()), CodecStatus::kBadChecksum);
  p = hex("FA FA 03 00 00 00");
  EXPECT_EQ(validatePacket(p.data(), p.size()), CodecStatus::kBadHeader);
  p = hex("FA FB 02 00 00 00");
  EXPECT_EQ(validatePacket(p.data(), p.size()), CodecStatus::kBadCount);
}

TEST(P2osCodecTest, Sync2ReplyVector) {
  const Bytes reply =
      hex("FA FB 1B 02 41 4D 52 49 53 69 6D 00 50 69 6F 6E 65 65 72 00 70 33 64 78 2D 73 68 00 5F "
          "52");
  RobotIdentity id;
  ASSERT_EQ(parseSync2Reply(reply.data(), reply.size(), &id), CodecStatus::kOk);
  EXPECT_EQ(id.name.view(), "AMRISim");
  EXPECT_EQ(id.robot_class.view(), "Pioneer");
  EXPECT_EQ(id.subclass.view(), "p3dx-sh");
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  ASSERT_EQ(buildSync2Reply(id, buf.data(), buf.size(), &n), CodecStatus::kOk);
  EXPECT_EQ(Bytes(buf.begin(), buf.begin() + n), reply);
}

TEST(P2osCodecTest, Sync2ReplyRejectsMissingStrings) {
  const std::uint8_t body[] = {kSync2, 'a', 0, 'b'};
  std::array<std::uint8_t, 32> buf{};
  std::size_t n = 0;
  ASSERT_EQ(buildPacket(body, sizeof(body), buf.data(), buf.size(), &n), CodecStatus::kOk);
  RobotIdentity id;
  EXPECT_EQ(parseSync2Reply(buf.data(), n, &id), CodecStatus::kTruncated);
  std::array<std::uint8_t, 80> long_body{};
  long_body[0] = kSync2;
  for (std::size_t i = 1; i < long_body.size(); ++i) long_body[i] = 'x';
  std::array<std::uint8_t, 128> out{};
  ASSERT_EQ(buildPacket(long_body.data(), long_body.size(), out.data(), out.size(), &n),
            CodecStatus::kOk);
  EXPECT_NE(parseSync2Reply(out.data(), n, &id), CodecStatus::kOk);
}

TEST(P2osCodecTest, MinimalArcosSipVector) {
  const Bytes sip_bytes =
      hex("FA FB 20 32 00 00 00 00 00 00 00 00 00 00 7D 00 00 00 00 01 00 00 00 00 00 00 FF FF 7D "
          "00 00 00 00 33 F9");
  Sip sip;
  ASSERT_EQ(parseSip(sip_bytes.data(), sip_bytes.size(), &sip), CodecStatus::kOk);
  EXPECT_EQ(sip.type, kTypeSipStopped);
  EXPECT_EQ(sip.x_pos, 0);
  EXPECT_EQ(sip.th_pos, 0);
  EXPECT_EQ(sip.battery_dv, 125);
  EXPECT_DOUBLE_EQ(sip.batteryVolts(), 12.5);
  EXPECT_TRUE(sip.motorsEnabled());
  EXPECT_EQ(sip.sonar_count, 0);
  EXPECT_TRUE(sip.has_io);
  EXPECT_EQ(sip.dig_in, 0xFF);
  EXPECT_EQ(sip.dig_out, 0xFF);
  EXPECT_TRUE(sip.has_battery_x10);
  EXPECT_EQ(sip.battery_x10, 125);
  EXPECT_TRUE(sip.has_charge_state);
  EXPECT_TRUE(sip.has_rot_vel);
  EXPECT_EQ(sip.rot_vel, 0);
  EXPECT_FALSE(sip.has_fault_flags);
  // Rebuilding gives the same bytes.
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  ASSERT_EQ(buildSip(sip, buf.data(), buf.size(), &n), CodecStatus::kOk);
  EXPECT_EQ(Bytes(buf.begin(), buf.begin() + n), sip_bytes);
}

Bytes packetOf(const Bytes& body) {
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  EXPECT_EQ(buildPacket(body.data(), body.size(), buf.data(), buf.size(), &n, kMaxPacketBytes),
            CodecStatus::kOk);
  return Bytes(buf.begin(), buf.begin() + n);
}

TEST(P2osCodecTest, SipFieldsAndSonarBounds) {
  Sip in;
  in.type = kTypeSipMoving;
  in.x_pos = 0x7ABC;
  in.y_pos = 0x0123;
  in.th_pos = -1024;
  in.left_vel = -250;
  in.right_vel = 300;
  in.battery_dv = 118;
  in.stall_bumpers = 0x0101 | (0x05 << 9) | (0x03 << 1);
  in.flags = kFlagMotorsEnabled;
  in.sonar_count = 2;
  in.sonar[0] = {3, 1500};
  in.sonar[1] = {7, 4000};
  in.battery_x10 = 119;
  in.rot_vel = -123;
  in.has_fault_flags = true;
  in.fault_flags = 0x8001;
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  ASSERT_EQ(buildSip(in, buf.data(), buf.size(), &n), CodecStatus::kOk);
  Sip out;
  ASSERT_EQ(parseSip(buf.data(), n, &out), CodecStatus::kOk);
  EXPECT_EQ(out.x_pos, 0x7ABC);
  EXPECT_EQ(out.y_pos, 0x0123);
  EXPECT_EQ(out.th_pos, -1024);
  EXPECT_EQ(out.left_vel, -250);
  EXPECT_EQ(out.right_vel, 300);
  EXPECT_TRUE(out.leftStall());
  EXPECT_TRUE(out.rightStall());
  EXPECT_EQ(out.bumpers(), (0x05 << 8) | 0x03);
  EXPECT_EQ(out.sonar_count, 2);
  EXPECT_EQ(out.sonar[1].number, 7);
  EXPECT_EQ(out.sonar[1].range, 4000);
  EXPECT_EQ(out.rot_vel, -123);
  EXPECT_TRUE(out.has_fault_flags);
  EXPECT_EQ(out.fault_flags, 0x8001);
  EXPECT_DOUBLE_EQ(out.batteryVolts(), 11.9);

  // The 16th bit of XPOS is masked off.
  Bytes body = {kTypeSipStopped, 0xFF, 0xFF, 0, 0, 0, 0, 0, 0, 0, 0, 100, 0, 0, 0, 0, 0, 0, 0, 0};
  Bytes p = packetOf(body);
  ASSERT_EQ(parseSip(p.data(), p.size(), &out), CodecStatus::kOk);
  EXPECT_EQ(out.x_pos, 0x7FFF);
  EXPECT_FALSE(out.has_io);
  EXPECT_DOUBLE_EQ(out.batteryVolts(), 10.0);
  // Sonar count claiming more readings than bytes remain.
  body.back() = 3;
  body.push_back(1);
  body.push_back(2);
  p = packetOf(body);
  EXPECT_EQ(parseSip(p.data(), p.size(), &out), CodecStatus::kTruncated);
  body[19] = 200;
  p = packetOf(body);
  EXPECT_EQ(parseSip(p.data(), p.size(), &out), CodecStatus::kBadValue);
  // Too short for the fixed fields.
  p = packetOf(Bytes{kTypeSipStopped, 1, 2, 3});
  EXPECT_EQ(parseSip(p.data(), p.size(), &out), CodecStatus::kTruncated);
  // Wrong type.
  p = packetOf(Bytes{kTypeConfig, 1, 2, 3});
  EXPECT_EQ(parseSip(p.data(), p.size(), &out), CodecStatus::kBadType);
}

TEST(P2osCodecTest, SipOptionalTailOnlyWhenBytesRemain) {
  Sip in;
  in.type = kTypeSipStopped;
  in.battery_x10 = 131;
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  ASSERT_EQ(buildSip(in, buf.data(), buf.size(), &n), CodecStatus::kOk);
  // Drop ROTVEL and CHARGESTATE (3 bytes) from the body: BATTERYX10 stays present.
  Bytes body(buf.begin() + 3, buf.begin() + n - 2 - 3);
  Bytes p = packetOf(body);
  Sip out;
  ASSERT_EQ(parseSip(p.data(), p.size(), &out), CodecStatus::kOk);
  EXPECT_TRUE(out.has_battery_x10);
  EXPECT_FALSE(out.has_charge_state);
  EXPECT_FALSE(out.has_rot_vel);
  EXPECT_DOUBLE_EQ(out.batteryVolts(), 13.1);
  // One byte of BATTERYX10 only: ignored, falls back to BATTERY.
  body.pop_back();
  p = packetOf(body);
  ASSERT_EQ(parseSip(p.data(), p.size(), &out), CodecStatus::kOk);
  EXPECT_TRUE(out.has_io);
  EXPECT_FALSE(out.has_battery_x10);
}

ConfigPac sampleConfig() {
  ConfigPac c;
  c.robot_type.assign("Pioneer");
  c.subtype.assign("p3dx-sh");
  c.serial_number.assign("SIM");
  c.rot_vel_top = 300;
  c.trans_vel_top = 2200;
  c.name.assign("deltamap");
  c.sip_cycle_ms = 100;
  c.host_baud = 0;
  c.low_battery = 110;
  c.rev_count = 16570;
  c.watchdog_ms = 2000;
  c.gains[15] = 77;
  c.reset_baud = 2;
  c.drift_factor = -5;
  c.ticks_mm = 128;
  c.firmware_version.assign("S.0");
  return c;
}

TEST(P2osCodecTest, ConfigPacRoundTripAndShortTail) {
  const ConfigPac in = sampleConfig();
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  ASSERT_EQ(buildConfigPac(in, buf.data(), buf.size(), &n), CodecStatus::kOk);
  ConfigPac out;
  ASSERT_EQ(parseConfigPac(buf.data(), n, &out), CodecStatus::kOk);
  EXPECT_EQ(out.robot_type.view(), "Pioneer");
  EXPECT_EQ(out.subtype.view(), "p3dx-sh");
  EXPECT_EQ(out.serial_number.view(), "SIM");
  EXPECT_EQ(out.name.view(), "deltamap");
  EXPECT_EQ(out.trans_vel_top, 2200);
  EXPECT_EQ(out.sip_cycle_ms, 100);
  EXPECT_EQ(out.rev_count, 16570);
  EXPECT_EQ(out.watchdog_ms, 2000);
  EXPECT_EQ(out.gains[15], 77);
  EXPECT_EQ(out.reset_baud, 2);
  EXPECT_TRUE(out.has_tail);
  EXPECT_EQ(out.drift_factor, -5);
  EXPECT_EQ(out.ticks_mm, 128);
  EXPECT_EQ(out.firmware_version.view(), "S.0");
  // Cut inside the tail (GyroType and half of DriftFactor kept): leading fields still parse.
  const std::size_t tail_bytes = 1 + 2 + 1 + 1 + 2 + 2 + 4;
  const std::size_t lead_end = n - 2 - tail_bytes + 2;
  Bytes body(buf.begin() + 3, buf.begin() + lead_end);
  Bytes p = packetOf(body);
  ASSERT_EQ(parseConfigPac(p.data(), p.size(), &out), CodecStatus::kOk);
  EXPECT_EQ(out.reset_baud, 2);
  EXPECT_EQ(out.watchdog_ms, 2000);
  EXPECT_FALSE(out.has_tail);
  // Cut before ResetBaud: truncated.
  body.resize(body.size() - 3);
  p = packetOf(body);
  EXPECT_EQ(parseConfigPac(p.data(), p.size(), &out), CodecStatus::kTruncated);
}

TEST(P2osCodecTest, EncoderPac) {
  EncoderPac in{-123456, 0x7FFFFFFF};
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  ASSERT_EQ(buildEncoderPac(in, buf.data(), buf.size(), &n), CodecStatus::kOk);
  EXPECT_EQ(buf[2], 11);
  EXPECT_EQ(buf[3], kTypeEncoder);
  EncoderPac out;
  ASSERT_EQ(parseEncoderPac(buf.data(), n, &out), CodecStatus::kOk);
  EXPECT_EQ(out.left, -123456);
  EXPECT_EQ(out.right, 0x7FFFFFFF);
  const Bytes shortp = packetOf(Bytes{kTypeEncoder, 1, 2, 3});
  EXPECT_EQ(parseEncoderPac(shortp.data(), shortp.size(), &out), CodecStatus::kTruncated);
}

TEST(P2osCodecTest, HostBaudCodes) {
  EXPECT_EQ(hostBaudCodeToRate(0), 9600);
  EXPECT_EQ(hostBaudCodeToRate(2), 38400);
  EXPECT_EQ(hostBaudCodeToRate(4), 115200);
  EXPECT_EQ(hostBaudCodeToRate(5), -1);
  EXPECT_EQ(hostBaudRateToCode(57600), 3);
  EXPECT_EQ(hostBaudRateToCode(500000), -1);
}

}  // namespace
}  // namespace deltamap::hal::p2os
