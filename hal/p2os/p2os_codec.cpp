#include "hal/p2os/p2os_codec.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace deltamap::hal::p2os {
namespace {

// Bounds-checked little-endian reader over the data part of a packet.
class Reader {
 public:
  Reader(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  std::size_t remaining() const { return size_ - pos_; }
  bool u8(std::uint8_t* v) {
    if (remaining() < 1) return false;
    *v = data_[pos_++];
    return true;
  }
  bool u16(std::uint16_t* v) {
    if (remaining() < 2) return false;
    *v = static_cast<std::uint16_t>(data_[pos_] | (data_[pos_ + 1] << 8));
    pos_ += 2;
    return true;
  }
  bool i16(std::int16_t* v) {
    std::uint16_t u = 0;
    if (!u16(&u)) return false;
    *v = static_cast<std::int16_t>(u);
    return true;
  }
  bool i32(std::int32_t* v) {
    if (remaining() < 4) return false;
    const std::uint32_t u = static_cast<std::uint32_t>(data_[pos_]) |
                            (static_cast<std::uint32_t>(data_[pos_ + 1]) << 8) |
                            (static_cast<std::uint32_t>(data_[pos_ + 2]) << 16) |
                            (static_cast<std::uint32_t>(data_[pos_ + 3]) << 24);
    *v = static_cast<std::int32_t>(u);
    pos_ += 4;
    return true;
  }
  // NUL-terminated string; fails when longer than N or unterminated.
  template <std::size_t N>
  bool cstring(FixedString<N>* out, bool allow_unterminated_at_end = false) {
    std::size_t n = 0;
    while (pos_ + n < size_ && data_[pos_ + n] != 0) ++n;
    const bool terminated = pos_ + n < size_;
    if (!terminated && !allow_unterminated_at_end) return false;
    if (n > N) return false;
    std::memcpy(out->chars.data(), data_ + pos_, n);
    out->size = n;
    pos_ += n + (terminated ? 1 : 0);
    return true;
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

// Bounded writer of a packet body (type/command byte and data) before framing.
class Writer {
 public:
  bool u8(std::uint8_t v) {
    if (size_ >= body_.size()) return false;
    body_[size_++] = v;
    return true;
  }
  bool u16(std::uint16_t v) {
    return u8(static_cast<std::uint8_t>(v & 0xFF)) && u8(static_cast<std::uint8_t>(v >> 8));
  }
  bool i16(std::int16_t v) { return u16(static_cast<std::uint16_t>(v)); }
  bool i32(std::int32_t v) {
    const auto u = static_cast<std::uint32_t>(v);
    return u16(static_cast<std::uint16_t>(u & 0xFFFF)) && u16(static_cast<std::uint16_t>(u >> 16));
  }
  bool cstring(std::string_view s) {
    for (char c : s) {
      if (!u8(static_cast<std::uint8_t>(c))) return false;
    }
    return u8(0);
  }
  CodecStatus finish(std::uint8_t* out, std::size_t capacity, std::size_t* written,
                     std::size_t max_packet) const {
    return buildPacket(body_.data(), size_, out, capacity, written, max_packet);
  }

 private:
  std::array<std::uint8_t, kMaxAcceptedCount - 2> body_{};
  std::size_t size_ = 0;
};

// The data bytes of a validated packet: after the type byte, before the checksum.
CodecStatus dataOf(const std::uint8_t* packet, std::size_t size, std::uint8_t expected_type,
                   bool any_sip_type, const std::uint8_t** data, std::size_t* data_size) {
  const CodecStatus valid = validatePacket(packet, size);
  if (valid != CodecStatus::kOk) return valid;
  const std::uint8_t type = packet[3];
  if (any_sip_type ? !isSipType(type) : type != expected_type) return CodecStatus::kBadType;
  *data = packet + 4;
  *data_size = size - kHeaderBytes - 1 - 2;
  return CodecStatus::kOk;
}

}  // namespace

const char* codecStatusName(CodecStatus status) {
  switch (status) {
    case CodecStatus::kOk:
      return "ok";
    case CodecStatus::kBufferTooSmall:
      return "buffer_too_small";
    case CodecStatus::kTooLong:
      return "too_long";
    case CodecStatus::kBadHeader:
      return "bad_header";
    case CodecStatus::kBadCount:
      return "bad_count";
    case CodecStatus::kBadChecksum:
      return "bad_checksum";
    case CodecStatus::kTruncated:
      return "truncated";
    case CodecStatus::kBadType:
      return "bad_type";
    case CodecStatus::kBadValue:
      return "bad_value";
  }
  return "unknown";
}

std::uint16_t checksum(const std::uint8_t* data, std::size_t size) {
  std::uint16_t sum = 0;
  std::size_t i = 0;
  for (; i + 1 < size; i += 2) {
    sum = static_cast<std::uint16_t>(sum + ((data[i] << 8) | data[i + 1]));
  }
  if (i < size) sum = static_cast<std::uint16_t>(sum ^ data[i]);
  return sum;
}

CodecStatus buildPacket(const std::uint8_t* body, std::size_t body_size, std::uint8_t* out,
                        std::size_t capacity, std::size_t* written, std::size_t max_packet_bytes) {
  if (body_size < 1) return CodecStatus::kBadValue;
  const std::size_t total = kHeaderBytes + body_size + 2;
  if (body_size + 2 > kMaxAcceptedCount || total > max_packet_bytes) return CodecStatus::kTooLong;
  if (total > capacity) return CodecStatus::kBufferTooSmall;
  out[0] = kHeader1;
  out[1] = kHeader2;
  out[2] = static_cast<std::uint8_t>(body_size + 2);
  std::memmove(out + kHeaderBytes, body, body_size);
  const std::uint16_t sum = checksum(out + kHeaderBytes, body_size);
  out[kHeaderBytes + body_size] = static_cast<std::uint8_t>(sum >> 8);
  out[kHeaderBytes + body_size + 1] = static_cast<std::uint8_t>(sum & 0xFF);
  *written = total;
  return CodecStatus::kOk;
}

CodecStatus validatePacket(const std::uint8_t* packet, std::size_t size) {
  if (size < kHeaderBytes + kMinCount) return CodecStatus::kTruncated;
  if (packet[0] != kHeader1 || packet[1] != kHeader2) return CodecStatus::kBadHeader;
  const std::size_t count = packet[2];
  if (count < kMinCount || count + kHeaderBytes != size) return CodecStatus::kBadCount;
  const std::uint16_t sum = checksum(packet + kHeaderBytes, count - 2);
  const std::uint16_t sent = static_cast<std::uint16_t>((packet[size - 2] << 8) | packet[size - 1]);
  return sum == sent ? CodecStatus::kOk : CodecStatus::kBadChecksum;
}

CodecStatus encodeCommand(std::uint8_t command, std::uint8_t* out, std::size_t capacity,
                          std::size_t* written) {
  return buildPacket(&command, 1, out, capacity, written);
}

CodecStatus encodeIntCommand(std::uint8_t command, int value, std::uint8_t* out,
                             std::size_t capacity, std::size_t* written) {
  if (value > 0xFFFF || value < -0xFFFF) return CodecStatus::kBadValue;
  const unsigned magnitude = static_cast<unsigned>(value < 0 ? -value : value);
  const std::uint8_t body[4] = {command, value < 0 ? kArgNegative : kArgPositive,
                                static_cast<std::uint8_t>(magnitude & 0xFF),
                                static_cast<std::uint8_t>(magnitude >> 8)};
  return buildPacket(body, sizeof(body), out, capacity, written);
}

CodecStatus encodeStringCommand(std::uint8_t command, std::string_view text, std::uint8_t* out,
                                std::size_t capacity, std::size_t* written) {
  if (text.size() > kMaxCommandStringBytes) return CodecStatus::kTooLong;
  std::array<std::uint8_t, kMaxSentPacketBytes> body{};
  body[0] = command;
  body[1] = kArgString;
  body[2] = static_cast<std::uint8_t>(text.size());
  std::memcpy(body.data() + 3, text.data(), text.size());
  return buildPacket(body.data(), 3 + text.size(), out, capacity, written);
}

int packVel2(double left_mmps, double right_mmps, double vel2_divisor) {
  auto units = [vel2_divisor](double mmps) {
    const double u = std::round(mmps / vel2_divisor);
    if (!std::isfinite(u)) return 0;
    return static_cast<int>(std::clamp(u, -127.0, 127.0));
  };
  const int left = units(left_mmps);
  const int right = units(right_mmps);
  const auto word =
      static_cast<std::uint16_t>(((left & 0xFF) << 8) | (static_cast<unsigned>(right) & 0xFF));
  return static_cast<std::int16_t>(word);
}

CodecStatus encodeVel2Command(double left_mmps, double right_mmps, double vel2_divisor,
                              Vel2Style style, std::uint8_t* out, std::size_t capacity,
                              std::size_t* written) {
  if (!(vel2_divisor > 0.0)) return CodecStatus::kBadValue;
  const int word = packVel2(left_mmps, right_mmps, vel2_divisor);
  if (style == Vel2Style::kAria) return encodeIntCommand(kVel2, word, out, capacity, written);
  const auto raw = static_cast<std::uint16_t>(word);
  const std::uint8_t body[4] = {kVel2, kArgPositive, static_cast<std::uint8_t>(raw & 0xFF),
                                static_cast<std::uint8_t>(raw >> 8)};
  return buildPacket(body, sizeof(body), out, capacity, written);
}

void decodeVel2(int value, int* left_units, int* right_units) {
  const auto word = static_cast<std::uint16_t>(value);
  *right_units = static_cast<std::int8_t>(word & 0xFF);
  *left_units = static_cast<std::int8_t>(word >> 8);
}

CodecStatus decodeCommand(const std::uint8_t* packet, std::size_t size, CommandView* out) {
  const CodecStatus valid = validatePacket(packet, size);
  if (valid != CodecStatus::kOk) return valid;
  *out = CommandView{};
  out->command = packet[3];
  const std::uint8_t* data = packet + 4;
  const std::size_t data_size = size - kHeaderBytes - 1 - 2;
  if (data_size == 0) return CodecStatus::kOk;
  out->arg_type = data[0];
  if (data[0] == kArgPositive || data[0] == kArgNegative) {
    if (data_size >= 3) {
      const int magnitude = data[1] | (data[2] << 8);
      out->has_int = true;
      out->int_value = data[0] == kArgNegative ? -magnitude : magnitude;
    }
    return CodecStatus::kOk;  // a dangling arg-type byte (P2OS-ros SETO) is tolerated
  }
  if (data[0] == kArgString) {
    const std::uint8_t* s = data + 1;
    const std::size_t avail = data_size - 1;
    if (avail >= 1 && s[0] <= avail - 1) {
      // Length-prefixed (ARCOS/ARIA) form; a trailing NUL is tolerated.
      out->text = std::string_view(reinterpret_cast<const char*>(s + 1), s[0]);
    } else {
      // NUL-terminated (P2OS manual / Soar) form.
      std::size_t n = 0;
      while (n < avail && s[n] != 0) ++n;
      out->text = std::string_view(reinterpret_cast<const char*>(s), n);
    }
    out->has_string = true;
    return CodecStatus::kOk;
  }
  return CodecStatus::kBadValue;
}

CodecStatus parseSync2Reply(const std::uint8_t* packet, std::size_t size, RobotIdentity* out) {
  const std::uint8_t* data = nullptr;
  std::size_t data_size = 0;
  const CodecStatus s = dataOf(packet, size, kSync2, false, &data, &data_size);
  if (s != CodecStatus::kOk) return s;
  Reader r(data, data_size);
  RobotIdentity id;
  if (!r.cstring(&id.name) || !r.cstring(&id.robot_class) || !r.cstring(&id.subclass, true)) {
    return CodecStatus::kTruncated;
  }
  *out = id;
  return CodecStatus::kOk;
}

CodecStatus buildSync2Reply(const RobotIdentity& identity, std::uint8_t* out, std::size_t capacity,
                            std::size_t* written) {
  Writer w;
  if (!w.u8(kSync2) || !w.cstring(identity.name.view()) ||
      !w.cstring(identity.robot_class.view()) || !w.cstring(identity.subclass.view())) {
    return CodecStatus::kTooLong;
  }
  return w.finish(out, capacity, written, kMaxSentPacketBytes);
}

CodecStatus parseSip(const std::uint8_t* packet, std::size_t size, Sip* out) {
  const std::uint8_t* data = nullptr;
  std::size_t data_size = 0;
  const CodecStatus s = dataOf(packet, size, 0, true, &data, &data_size);
  if (s != CodecStatus::kOk) return s;
  Reader r(data, data_size);
  Sip sip;
  sip.type = packet[3];
  if (!r.u16(&sip.x_pos) || !r.u16(&sip.y_pos) || !r.i16(&sip.th_pos) || !r.i16(&sip.left_vel) ||
      !r.i16(&sip.right_vel) || !r.u8(&sip.battery_dv) || !r.u16(&sip.stall_bumpers) ||
      !r.i16(&sip.control) || !r.u16(&sip.flags) || !r.u8(&sip.compass) ||
      !r.u8(&sip.sonar_count)) {
    return CodecStatus::kTruncated;
  }
  sip.x_pos &= 0x7FFF;
  sip.y_pos &= 0x7FFF;
  if (sip.sonar_count > kMaxSonarReadings) return CodecStatus::kBadValue;
  if (r.remaining() < 3u * sip.sonar_count) return CodecStatus::kTruncated;
  for (std::size_t i = 0; i < sip.sonar_count; ++i) {
    r.u8(&sip.sonar[i].number);
    r.u16(&sip.sonar[i].range);
  }
  if (r.remaining() >= 5) {
    sip.has_io = true;
    r.u8(&sip.grip_state);
    r.u8(&sip.an_port);
    r.u8(&sip.analog);
    r.u8(&sip.dig_in);
    r.u8(&sip.dig_out);
    if (r.remaining() >= 2) {
      sip.has_battery_x10 = true;
      r.u16(&sip.battery_x10);
      std::uint8_t charge = 0;
      if (r.u8(&charge)) {
        sip.has_charge_state = true;
        sip.charge_state = static_cast<std::int8_t>(charge);
        if (r.remaining() >= 2) {
          sip.has_rot_vel = true;
          r.i16(&sip.rot_vel);
          if (r.remaining() >= 2) {
            sip.has_fault_flags = true;
            r.u16(&sip.fault_flags);
          }
        }
      }
    }
  }
  *out = sip;
  return CodecStatus::kOk;
}

CodecStatus buildSip(const Sip& sip, std::uint8_t* out, std::size_t capacity,
                     std::size_t* written) {
  if (!isSipType(sip.type) || sip.sonar_count > kMaxSonarReadings) return CodecStatus::kBadValue;
  Writer w;
  bool ok = w.u8(sip.type) && w.u16(sip.x_pos & 0x7FFF) && w.u16(sip.y_pos & 0x7FFF) &&
            w.i16(sip.th_pos) && w.i16(sip.left_vel) && w.i16(sip.right_vel) &&
            w.u8(sip.battery_dv) && w.u16(sip.stall_bumpers) && w.i16(sip.control) &&
            w.u16(sip.flags) && w.u8(sip.compass) && w.u8(sip.sonar_count);
  for (std::size_t i = 0; ok && i < sip.sonar_count; ++i) {
    ok = w.u8(sip.sonar[i].number) && w.u16(sip.sonar[i].range);
  }
  ok = ok && w.u8(sip.grip_state) && w.u8(sip.an_port) && w.u8(sip.analog) && w.u8(sip.dig_in) &&
       w.u8(sip.dig_out) && w.u16(sip.battery_x10) &&
       w.u8(static_cast<std::uint8_t>(sip.charge_state)) && w.i16(sip.rot_vel);
  if (ok && sip.has_fault_flags) ok = w.u16(sip.fault_flags);
  if (!ok) return CodecStatus::kTooLong;
  return w.finish(out, capacity, written, kMaxSentPacketBytes);
}

CodecStatus parseEncoderPac(const std::uint8_t* packet, std::size_t size, EncoderPac* out) {
  const std::uint8_t* data = nullptr;
  std::size_t data_size = 0;
  const CodecStatus s = dataOf(packet, size, kTypeEncoder, false, &data, &data_size);
  if (s != CodecStatus::kOk) return s;
  Reader r(data, data_size);
  EncoderPac e;
  if (!r.i32(&e.left) || !r.i32(&e.right)) return CodecStatus::kTruncated;
  *out = e;
  return CodecStatus::kOk;
}

CodecStatus buildEncoderPac(const EncoderPac& encoder, std::uint8_t* out, std::size_t capacity,
                            std::size_t* written) {
  Writer w;
  if (!w.u8(kTypeEncoder) || !w.i32(encoder.left) || !w.i32(encoder.right)) {
    return CodecStatus::kTooLong;
  }
  return w.finish(out, capacity, written, kMaxSentPacketBytes);
}

CodecStatus parseConfigPac(const std::uint8_t* packet, std::size_t size, ConfigPac* out) {
  const std::uint8_t* data = nullptr;
  std::size_t data_size = 0;
  const CodecStatus s = dataOf(packet, size, kTypeConfig, false, &data, &data_size);
  if (s != CodecStatus::kOk) return s;
  Reader r(data, data_size);
  ConfigPac c;
  bool ok = r.cstring(&c.robot_type) && r.cstring(&c.subtype) && r.cstring(&c.serial_number) &&
            r.u8(&c.four_mots) && r.u16(&c.rot_vel_top) && r.u16(&c.trans_vel_top) &&
            r.u16(&c.rot_acc_top) && r.u16(&c.trans_acc_top) && r.u16(&c.pwm_max) &&
            r.cstring(&c.name) && r.u8(&c.sip_cycle_ms) && r.u8(&c.host_baud) &&
            r.u8(&c.aux1_baud) && r.u16(&c.has_gripper) && r.u16(&c.front_sonar) &&
            r.u8(&c.rear_sonar) && r.u16(&c.low_battery) && r.u16(&c.rev_count) &&
            r.u16(&c.watchdog_ms) && r.u8(&c.normal_mpacs);
  for (std::size_t i = 0; ok && i < c.gains.size(); ++i) ok = r.u16(&c.gains[i]);
  ok = ok && r.u8(&c.front_bumps) && r.u8(&c.rear_bumps) && r.u8(&c.has_charger) &&
       r.u8(&c.sonar_cycle) && r.u8(&c.reset_baud);
  if (!ok) return CodecStatus::kTruncated;
  // Later firmware fields: all or nothing, so a short tail is never half-read.
  ConfigPac tail = c;
  if (r.u8(&tail.gyro_type) && r.i16(&tail.drift_factor) && r.u8(&tail.aux2_baud) &&
      r.u8(&tail.aux3_baud) && r.u16(&tail.ticks_mm) && r.u16(&tail.shutdown_voltage) &&
      r.cstring(&tail.firmware_version, true)) {
    tail.has_tail = true;
    c = tail;
  }
  *out = c;
  return CodecStatus::kOk;
}

CodecStatus buildConfigPac(const ConfigPac& c, std::uint8_t* out, std::size_t capacity,
                           std::size_t* written) {
  Writer w;
  bool ok = w.u8(kTypeConfig) && w.cstring(c.robot_type.view()) && w.cstring(c.subtype.view()) &&
            w.cstring(c.serial_number.view()) && w.u8(c.four_mots) && w.u16(c.rot_vel_top) &&
            w.u16(c.trans_vel_top) && w.u16(c.rot_acc_top) && w.u16(c.trans_acc_top) &&
            w.u16(c.pwm_max) && w.cstring(c.name.view()) && w.u8(c.sip_cycle_ms) &&
            w.u8(c.host_baud) && w.u8(c.aux1_baud) && w.u16(c.has_gripper) &&
            w.u16(c.front_sonar) && w.u8(c.rear_sonar) && w.u16(c.low_battery) &&
            w.u16(c.rev_count) && w.u16(c.watchdog_ms) && w.u8(c.normal_mpacs);
  for (std::size_t i = 0; ok && i < c.gains.size(); ++i) ok = w.u16(c.gains[i]);
  ok = ok && w.u8(c.front_bumps) && w.u8(c.rear_bumps) && w.u8(c.has_charger) &&
       w.u8(c.sonar_cycle) && w.u8(c.reset_baud) && w.u8(c.gyro_type) && w.i16(c.drift_factor) &&
       w.u8(c.aux2_baud) && w.u8(c.aux3_baud) && w.u16(c.ticks_mm) && w.u16(c.shutdown_voltage) &&
       w.cstring(c.firmware_version.view());
  if (!ok) return CodecStatus::kTooLong;
  return w.finish(out, capacity, written, kMaxSentPacketBytes);
}

int hostBaudCodeToRate(int code) {
  static constexpr int kRates[] = {9600, 19200, 38400, 57600, 115200};
  if (code < 0 || code > 4) return -1;
  return kRates[code];
}

int hostBaudRateToCode(int baud) {
  for (int code = 0; code <= 4; ++code) {
    if (hostBaudCodeToRate(code) == baud) return code;
  }
  return -1;
}

}  // namespace deltamap::hal::p2os
