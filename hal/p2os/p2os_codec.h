#pragma once

// Pure codec for the Pioneer P2OS / AROS / ARCOS serial protocol (specs/hal-protocols.md,
// Part B): packet framing and checksum, command argument encoding, VEL2 packing, and decoders
// for the robot's SIP, SYNC2 reply, CONFIGpac and ENCODERpac. No I/O, clocks or allocation.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace deltamap::hal::p2os {

// Framing constants (§B2).
constexpr std::uint8_t kHeader1 = 0xFA;
constexpr std::uint8_t kHeader2 = 0xFB;
constexpr std::size_t kHeaderBytes = 3;           // FA FB COUNT
constexpr std::size_t kMinCount = 3;              // type/command byte + 2 checksum bytes
constexpr std::size_t kMaxAcceptedCount = 255;    // "accept <= 255"
constexpr std::size_t kMaxSentPacketBytes = 200;  // "send <= 200" (whole packet)
constexpr std::size_t kMaxPacketBytes = kHeaderBytes + kMaxAcceptedCount;  // 258

// Argument type bytes (§B3).
constexpr std::uint8_t kArgPositive = 0x3B;
constexpr std::uint8_t kArgNegative = 0x1B;
constexpr std::uint8_t kArgString = 0x2B;

// Command numbers (§B5).
enum Command : std::uint8_t {
  kSync0 = 0,
  kPulse = 0,
  kSync1 = 1,
  kOpen = 1,
  kSync2 = 2,
  kClose = 2,
  kPolling = 3,
  kEnable = 4,
  kSetA = 5,
  kSetV = 6,
  kSetO = 7,
  kMove = 8,
  kRotate = 9,
  kSetRv = 10,
  kVel = 11,
  kHead = 12,
  kDHead = 13,
  kSay = 15,
  kConfig = 18,
  kEncoder = 19,
  kRVel = 21,
  kSetRa = 23,
  kSonar = 28,
  kStop = 29,
  kDigOut = 30,
  kVel2 = 32,
  kHostBaud = 50,
  kEStop = 55,
  kBatTest = 250,
  kReset = 253,
};

// Packet types sent by the robot.
constexpr std::uint8_t kTypeSipStopped = 0x32;
constexpr std::uint8_t kTypeSipMoving = 0x33;
constexpr std::uint8_t kTypeConfig = 0x20;
constexpr std::uint8_t kTypeEncoder = 0x90;

// True for the standard-SIP type bytes 0x30..0x34 (ARIA accepts 0x32/0x33, P2OS-ros also the
// older 0x30, 0x31, 0x34 status codes).
constexpr bool isSipType(std::uint8_t type) { return type >= 0x30 && type <= 0x34; }

// Outcome of a codec call (plain enum: the real-time path never builds message strings).
enum class CodecStatus {
  kOk = 0,
  kBufferTooSmall,  // the caller's output buffer cannot hold the packet
  kTooLong,         // the packet would exceed the sending limit (200 bytes)
  kBadHeader,       // not FA FB
  kBadCount,        // COUNT < 3, > 255, or different from the bytes given
  kBadChecksum,
  kTruncated,  // a field runs past the end of the packet
  kBadType,    // the packet type byte is not the one the decoder handles
  kBadValue,   // an argument or field is out of its documented range
};

// Short stable name of a codec status ("bad_checksum", ...).
const char* codecStatusName(CodecStatus status);

// Checksum over the bytes between COUNT and the checksum (§B2): big-endian pairs summed in
// 16 bits, an odd last byte XORed into the low byte.
std::uint16_t checksum(const std::uint8_t* data, std::size_t size);

// Frames body (command/type byte followed by its data) as FA FB COUNT body CHK_hi CHK_lo into
// out; *written receives the packet length. Refuses packets over max_packet_bytes.
CodecStatus buildPacket(const std::uint8_t* body, std::size_t body_size, std::uint8_t* out,
                        std::size_t capacity, std::size_t* written,
                        std::size_t max_packet_bytes = kMaxSentPacketBytes);

// Checks header, COUNT against size (COUNT == size - 3, 3 <= COUNT <= 255) and the checksum of
// a complete packet.
CodecStatus validatePacket(const std::uint8_t* packet, std::size_t size);

// A command without argument (SYNCx, PULSE, STOP ...): FA FB 03 cmd chk.
CodecStatus encodeCommand(std::uint8_t command, std::uint8_t* out, std::size_t capacity,
                          std::size_t* written);

// A command with an integer argument, -65535..65535: 0x3B + value LE when >= 0, else 0x1B +
// magnitude LE (§B3).
CodecStatus encodeIntCommand(std::uint8_t command, int value, std::uint8_t* out,
                             std::size_t capacity, std::size_t* written);

// Longest string argument that keeps a command packet within 200 bytes.
constexpr std::size_t kMaxCommandStringBytes = kMaxSentPacketBytes - 8;

// A command with a string argument: 0x2B, one length byte, the bytes (ARCOS form).
CodecStatus encodeStringCommand(std::uint8_t command, std::string_view text, std::uint8_t* out,
                                std::size_t capacity, std::size_t* written);

// How a VEL2 word goes on the wire: ARIA sends it through the signed-int path (0x1B + magnitude
// when the word is negative as a short), Player always sends 0x3B with the raw bytes (§B3).
enum class Vel2Style { kAria, kPlayer };

// Packs wheel speeds (mm/s) into the VEL2 16-bit word: high byte left, low byte right, each
// round(speed / divisor) clamped to -127..127. Returns the word as a signed short value.
int packVel2(double left_mmps, double right_mmps, double vel2_divisor);

// Builds a complete VEL2 command for wheel speeds in mm/s.
CodecStatus encodeVel2Command(double left_mmps, double right_mmps, double vel2_divisor,
                              Vel2Style style, std::uint8_t* out, std::size_t capacity,
                              std::size_t* written);

// Decodes a signed VEL2 argument value (already sign-applied) into wheel units: the 16-bit
// two's-complement word is split into right = low byte, left = high byte, as signed chars.
void decodeVel2(int value, int* left_units, int* right_units);

// A client command as seen by the robot (emulator side). Views point into the packet.
struct CommandView {
  std::uint8_t command = 0;
  std::uint8_t arg_type = 0;  // 0 when the packet carries no argument-type byte
  bool has_int = false;       // 0x3B/0x1B followed by two bytes
  int int_value = 0;          // sign applied
  bool has_string = false;
  std::string_view text;  // string argument (length-prefixed or NUL-terminated form)
};

// Decodes a validated client packet into a CommandView. Tolerates a dangling arg-type byte (as
// P2OS-ros sends SETO) and both string forms.
CodecStatus decodeCommand(const std::uint8_t* packet, std::size_t size, CommandView* out);

// Fixed-capacity NUL-free string (no allocation) used by the decoders.
template <std::size_t N>
struct FixedString {
  std::array<char, N> chars{};
  std::size_t size = 0;
  std::string_view view() const { return std::string_view(chars.data(), size); }
  // Copies text in; false (and truncates) when it is longer than N.
  bool assign(std::string_view text) {
    size = text.size() < N ? text.size() : N;
    for (std::size_t i = 0; i < size; ++i) chars[i] = text[i];
    return text.size() <= N;
  }
};

// Longest name / class / subclass accepted from a SYNC2 reply.
constexpr std::size_t kMaxIdentityChars = 64;
// Reply to SYNC2: type 2 then three NUL-terminated strings (§B4).
struct RobotIdentity {
  FixedString<kMaxIdentityChars> name;
  FixedString<kMaxIdentityChars> robot_class;
  FixedString<kMaxIdentityChars> subclass;
};

// Parses a validated SYNC2 reply packet; a missing final NUL at the end of data is tolerated,
// strings longer than kMaxIdentityChars are rejected.
CodecStatus parseSync2Reply(const std::uint8_t* packet, std::size_t size, RobotIdentity* out);

// Builds a SYNC2 reply (emulator side).
CodecStatus buildSync2Reply(const RobotIdentity& identity, std::uint8_t* out, std::size_t capacity,
                            std::size_t* written);

// One sonar reading of a SIP.
struct SonarReading {
  std::uint8_t number = 0;  // 0..31
  std::uint16_t range = 0;  // robot units (x RangeConvFactor -> mm)
};

// Most sonar readings one SIP may carry (sonar numbers are 0..31).
constexpr std::size_t kMaxSonarReadings = 32;

// A decoded standard SIP in raw robot units (§B6). Optional tail fields are marked present
// only if their bytes were in the packet.
struct Sip {
  std::uint8_t type = 0;
  std::uint16_t x_pos = 0;      // 15 significant bits
  std::uint16_t y_pos = 0;      // 15 significant bits
  std::int16_t th_pos = 0;      // 4096 per revolution
  std::int16_t left_vel = 0;    // x VelConvFactor -> mm/s
  std::int16_t right_vel = 0;   // x VelConvFactor -> mm/s
  std::uint8_t battery_dv = 0;  // decivolts
  std::uint16_t stall_bumpers = 0;
  std::int16_t control = 0;
  std::uint16_t flags = 0;
  std::uint8_t compass = 0;
  std::uint8_t sonar_count = 0;
  std::array<SonarReading, kMaxSonarReadings> sonar{};
  bool has_io = false;  // GRIP_STATE .. DIGOUT
  std::uint8_t grip_state = 0;
  std::uint8_t an_port = 0;
  std::uint8_t analog = 0;
  std::uint8_t dig_in = 0;
  std::uint8_t dig_out = 0;
  bool has_battery_x10 = false;
  std::uint16_t battery_x10 = 0;  // decivolts with 16-bit range
  bool has_charge_state = false;
  std::int8_t charge_state = 0;
  bool has_rot_vel = false;
  std::int16_t rot_vel = 0;  // 0.1 deg/s
  bool has_fault_flags = false;
  std::uint16_t fault_flags = 0;

  bool motorsEnabled() const { return (flags & 0x0001) != 0; }
  bool leftStall() const { return (stall_bumpers & 0x0001) != 0; }
  bool rightStall() const { return (stall_bumpers & 0x0100) != 0; }
  // Rear bumper segments from bits 1..7, front from bits 9..15, repacked as front<<8 | rear.
  std::uint16_t bumpers() const {
    return static_cast<std::uint16_t>((((stall_bumpers >> 9) & 0x7F) << 8) |
                                      ((stall_bumpers >> 1) & 0x7F));
  }
  // Battery voltage in volts, from BATTERYX10 when present.
  double batteryVolts() const { return has_battery_x10 ? battery_x10 * 0.1 : battery_dv * 0.1; }
};

// FLAGS bits (§B6).
constexpr std::uint16_t kFlagMotorsEnabled = 0x0001;
constexpr std::uint16_t kFlagEStop = 0x0020;
constexpr std::uint16_t kFlagEStall = 0x0040;

// Parses a validated standard-SIP packet (type 0x30..0x34). Checks the sonar count against
// the packet length; tail fields are read only if bytes remain.
CodecStatus parseSip(const std::uint8_t* packet, std::size_t size, Sip* out);

// Builds a standard SIP packet (emulator side) with all tail fields through ROTVEL (and
// FAULTFLAGS when has_fault_flags).
CodecStatus buildSip(const Sip& sip, std::uint8_t* out, std::size_t capacity, std::size_t* written);

// ENCODERpac (type 0x90, §B7): raw left/right encoder counts.
struct EncoderPac {
  std::int32_t left = 0;
  std::int32_t right = 0;
};
// Parses a validated ENCODERpac.
CodecStatus parseEncoderPac(const std::uint8_t* packet, std::size_t size, EncoderPac* out);
// Builds an ENCODERpac (emulator side).
CodecStatus buildEncoderPac(const EncoderPac& encoder, std::uint8_t* out, std::size_t capacity,
                            std::size_t* written);

// Leading fields of the CONFIGpac (type 0x20, §B8) up to ResetBaud; later fields (GyroType
// .. firmware version) only when present.
constexpr std::size_t kMaxConfigChars = 32;  // longest CONFIGpac string accepted
struct ConfigPac {
  FixedString<kMaxConfigChars> robot_type;
  FixedString<kMaxConfigChars> subtype;
  FixedString<kMaxConfigChars> serial_number;
  std::uint8_t four_mots = 0;
  std::uint16_t rot_vel_top = 0;    // deg/s
  std::uint16_t trans_vel_top = 0;  // mm/s
  std::uint16_t rot_acc_top = 0;
  std::uint16_t trans_acc_top = 0;
  std::uint16_t pwm_max = 0;
  FixedString<kMaxConfigChars> name;
  std::uint8_t sip_cycle_ms = 0;
  std::uint8_t host_baud = 0;  // HOSTBAUD code 0..4
  std::uint8_t aux1_baud = 0;
  std::uint16_t has_gripper = 0;
  std::uint16_t front_sonar = 0;
  std::uint8_t rear_sonar = 0;
  std::uint16_t low_battery = 0;  // decivolts
  std::uint16_t rev_count = 0;
  std::uint16_t watchdog_ms = 0;
  std::uint8_t normal_mpacs = 0;
  std::array<std::uint16_t, 16> gains{};  // StallVal .. TransKI, in packet order
  std::uint8_t front_bumps = 0;
  std::uint8_t rear_bumps = 0;
  std::uint8_t has_charger = 0;
  std::uint8_t sonar_cycle = 0;
  std::uint8_t reset_baud = 0;  // 2 = the robot supports HOSTBAUD switching
  bool has_tail = false;        // the fields below were present
  std::uint8_t gyro_type = 0;
  std::int16_t drift_factor = 0;
  std::uint8_t aux2_baud = 0;
  std::uint8_t aux3_baud = 0;
  std::uint16_t ticks_mm = 0;
  std::uint16_t shutdown_voltage = 0;
  FixedString<kMaxConfigChars> firmware_version;
};
// Parses a validated CONFIGpac; kTruncated when a leading field is missing.
CodecStatus parseConfigPac(const std::uint8_t* packet, std::size_t size, ConfigPac* out);
// Builds a CONFIGpac with every field above (emulator side).
CodecStatus buildConfigPac(const ConfigPac& config, std::uint8_t* out, std::size_t capacity,
                           std::size_t* written);

// HOSTBAUD code (0..4) <-> line rate; -1 / 0 when unknown.
int hostBaudCodeToRate(int code);
int hostBaudRateToCode(int baud);

}  // namespace deltamap::hal::p2os
