#include "hal/lms200/lms200_codec.h"

#include <cmath>
#include <cstring>

namespace deltamap::hal::lms200 {
namespace {

std::uint16_t readLe16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}

void writeLe16(std::uint16_t value, std::uint8_t* p) {
  p[0] = static_cast<std::uint8_t>(value & 0xFF);
  p[1] = static_cast<std::uint8_t>(value >> 8);
}

}  // namespace

double unitMetres(Unit unit) {
  switch (unit) {
    case Unit::kMm:
      return 0.001;
    case Unit::kTenCm:
      return 0.1;
    case Unit::kCm:
    default:
      return 0.01;
  }
}

double encodingLimitMetres(Unit unit) { return 8183.0 * unitMetres(unit); }

const char* codecResultName(CodecResult result) {
  switch (result) {
    case CodecResult::kOk:
      return "ok";
    case CodecResult::kNoRoom:
      return "no_room";
    case CodecResult::kTooShort:
      return "too_short";
    case CodecResult::kBadStx:
      return "bad_stx";
    case CodecResult::kBadAddress:
      return "bad_address";
    case CodecResult::kBadLength:
      return "bad_length";
    case CodecResult::kBadCrc:
      return "bad_crc";
    case CodecResult::kWrongReply:
      return "wrong_reply";
    case CodecResult::kBadPayload:
      return "bad_payload";
    case CodecResult::kUnsupportedMode:
      return "unsupported_mode";
    case CodecResult::kInvalidArgument:
      return "invalid_argument";
  }
  return "unknown";
}

std::uint16_t crc16(const std::uint8_t* data, std::size_t size) {
  std::uint16_t crc = 0;
  std::uint8_t prev = 0;
  for (std::size_t i = 0; i < size; ++i) {
    const std::uint8_t b = data[i];
    if ((crc & 0x8000) != 0) {
      crc = static_cast<std::uint16_t>(((crc & 0x7FFF) << 1) ^ 0x8005);
    } else {
      crc = static_cast<std::uint16_t>(crc << 1);
    }
    crc ^= static_cast<std::uint16_t>((prev << 8) | b);
    prev = b;
  }
  return crc;
}

std::size_t buildTelegram(std::uint8_t address, std::uint8_t command, const std::uint8_t* data,
                          std::size_t data_size, std::uint8_t* out, std::size_t capacity) {
  const std::size_t len = 1 + data_size;
  if (len > kMaxLen) return 0;
  const std::size_t total = kHeaderBytes + len + kCrcBytes;
  if (total > capacity) return 0;
  out[0] = kStx;
  out[1] = address;
  writeLe16(static_cast<std::uint16_t>(len), out + 2);
  out[4] = command;
  if (data_size > 0) std::memmove(out + 5, data, data_size);
  writeLe16(crc16(out, kHeaderBytes + len), out + kHeaderBytes + len);
  return total;
}

std::size_t buildRequest(std::uint8_t command, std::uint8_t* out, std::size_t capacity,
                         std::uint8_t address) {
  return buildTelegram(address, command, nullptr, 0, out, capacity);
}

std::size_t buildSwitchMode(std::uint8_t mode, std::uint8_t* out, std::size_t capacity,
                            std::uint8_t address) {
  return buildTelegram(address, kCmdSwitchMode, &mode, 1, out, capacity);
}

std::size_t buildInstallMode(const char* password, std::uint8_t* out, std::size_t capacity,
                             std::uint8_t address) {
  std::uint8_t data[9] = {kModeInstallation};
  const std::size_t n = std::strlen(password);
  if (n != 8) return 0;
  std::memcpy(data + 1, password, 8);
  return buildTelegram(address, kCmdSwitchMode, data, sizeof(data), out, capacity);
}

std::size_t buildVariant(int angle_deg, int resolution_cdeg, std::uint8_t* out,
                         std::size_t capacity, std::uint8_t address) {
  if (!isValidVariant(angle_deg, resolution_cdeg)) return 0;
  std::uint8_t data[4];
  writeLe16(static_cast<std::uint16_t>(angle_deg), data);
  writeLe16(static_cast<std::uint16_t>(resolution_cdeg), data + 2);
  return buildTelegram(address, kCmdSwitchVariant, data, sizeof(data), out, capacity);
}

std::size_t buildRequestValues(std::uint8_t* out, std::size_t capacity, std::uint8_t address) {
  const std::uint8_t all = 0x01;
  return buildTelegram(address, kCmdRequestValues, &all, 1, out, capacity);
}

std::size_t buildPermanentBaud(std::uint8_t* out, std::size_t capacity, std::uint8_t address) {
  const std::uint8_t current = 0x01;
  return buildTelegram(address, kCmdPermanentBaud, &current, 1, out, capacity);
}

std::uint8_t baudModeCode(int baud) {
  switch (baud) {
    case 9600:
      return kModeBaud9600;
    case 19200:
      return kModeBaud19200;
    case 38400:
      return kModeBaud38400;
    case 500000:
      return kModeBaud500000;
    default:
      return 0;
  }
}

int baudFromModeCode(std::uint8_t mode) {
  switch (mode) {
    case kModeBaud9600:
      return 9600;
    case kModeBaud19200:
      return 19200;
    case kModeBaud38400:
      return 38400;
    case kModeBaud500000:
      return 500000;
    default:
      return 0;
  }
}

bool isValidVariant(int angle_deg, int resolution_cdeg) {
  if (angle_deg == 180) return resolution_cdeg == 100 || resolution_cdeg == 50;
  if (angle_deg == 100) {
    return resolution_cdeg == 100 || resolution_cdeg == 50 || resolution_cdeg == 25;
  }
  return false;
}

int valueCount(int angle_deg, int resolution_cdeg) {
  return resolution_cdeg > 0 ? angle_deg * 100 / resolution_cdeg + 1 : 0;
}

ConfigBlock ConfigBlock::factoryDefault() {
  ConfigBlock block;
  block.bytes[5] = 0x00;  // measuring mode 8/80 m, fields A,B + dazzle
  block.bytes[6] = static_cast<std::uint8_t>(Unit::kCm);
  block.bytes[9] = 0x02;   // multiple evaluation
  block.bytes[10] = 0x02;  // restart
  block.bytes[31] = 0x02;  // multiple evaluation for dazzle (LE word 0x0002)
  return block;
}

std::size_t buildConfigure(const ConfigBlock& config, std::uint8_t* out, std::size_t capacity,
                           std::uint8_t address) {
  return buildTelegram(address, kCmdConfigure, config.bytes.data(), config.bytes.size(), out,
                       capacity);
}

bool isValidAddress(std::uint8_t address, Direction direction) {
  if (direction == Direction::kFromDevice) {
    return address >= kReplyAddressOffset && address <= kReplyAddressOffset + kMaxLmsAddress;
  }
  return address <= kMaxLmsAddress;
}

CodecResult parseTelegram(const std::uint8_t* bytes, std::size_t size, Direction direction,
                          Telegram* out) {
  if (size < kHeaderBytes + 1 + kCrcBytes) return CodecResult::kTooShort;
  if (bytes[0] != kStx) return CodecResult::kBadStx;
  if (!isValidAddress(bytes[1], direction)) return CodecResult::kBadAddress;
  const std::size_t len = readLe16(bytes + 2);
  const std::size_t min_len = direction == Direction::kFromDevice ? 2 : 1;
  if (len < min_len || len > kMaxLen) return CodecResult::kBadLength;
  const std::size_t total = kHeaderBytes + len + kCrcBytes;
  if (size < total) return CodecResult::kTooShort;
  if (size > total) return CodecResult::kBadLength;
  if (crc16(bytes, kHeaderBytes + len) != readLe16(bytes + kHeaderBytes + len)) {
    return CodecResult::kBadCrc;
  }
  out->address = bytes[1];
  out->command = bytes[4];
  out->data = bytes + 5;
  if (direction == Direction::kFromDevice) {
    out->data_size = len - 2;
    out->status = bytes[kHeaderBytes + len - 1];
  } else {
    out->data_size = len - 1;
    out->status = 0;
  }
  out->frame_size = total;
  return CodecResult::kOk;
}

CodecResult decodeSwitchModeReply(const Telegram& telegram, std::uint8_t* result) {
  if (telegram.command != kReplySwitchMode) return CodecResult::kWrongReply;
  if (telegram.data_size != 1) return CodecResult::kBadPayload;
  *result = telegram.data[0];
  return CodecResult::kOk;
}

CodecResult decodeVariantReply(const Telegram& telegram, VariantReply* out) {
  if (telegram.command != kReplyVariant) return CodecResult::kWrongReply;
  if (telegram.data_size != 5) return CodecResult::kBadPayload;
  out->accepted = telegram.data[0] == 0x01;
  out->angle_deg = readLe16(telegram.data + 1);
  out->resolution_cdeg = readLe16(telegram.data + 3);
  return CodecResult::kOk;
}

namespace {

CodecResult copyConfig(const std::uint8_t* data, std::size_t size, ConfigBlock* out) {
  if (size < kMinConfigBlockBytes || size > kConfigBlockBytes) return CodecResult::kBadPayload;
  out->bytes.fill(0);
  std::memcpy(out->bytes.data(), data, size);
  return CodecResult::kOk;
}

}  // namespace

CodecResult decodeConfigReply(const Telegram& telegram, ConfigBlock* out) {
  if (telegram.command != kReplyConfig) return CodecResult::kWrongReply;
  return copyConfig(telegram.data, telegram.data_size, out);
}

CodecResult decodeConfigureReply(const Telegram& telegram, bool* accepted, ConfigBlock* out) {
  if (telegram.command != kReplyConfigure) return CodecResult::kWrongReply;
  if (telegram.data_size < 1) return CodecResult::kBadPayload;
  const CodecResult result = copyConfig(telegram.data + 1, telegram.data_size - 1, out);
  if (result != CodecResult::kOk) return result;
  *accepted = telegram.data[0] == 0x01;
  return CodecResult::kOk;
}

// Status block offsets of §A7 count the 0xB1 byte as offset 0; data[k - 1] holds offset k.
CodecResult decodeStatusReply(const Telegram& telegram, StatusBlock* out) {
  if (telegram.command != kReplyStatus) return CodecResult::kWrongReply;
  if (telegram.data_size < 130) return CodecResult::kBadPayload;
  const std::uint8_t* d = telegram.data - 1;  // d[k] = offset k; k >= 1 only
  for (int i = 0; i < 7; ++i) out->software_version[i] = static_cast<char>(d[1 + i]);
  out->software_version[7] = '\0';
  out->operating_mode = d[8];
  out->device_status = d[9];
  out->variant_type = d[18];
  out->measuring_mode = d[102];
  out->angle_deg = readLe16(d + 107);
  out->resolution_cdeg = readLe16(d + 109);
  out->baud_code = readLe16(d + 116);
  out->permanent_baud = d[119];
  out->lms_address = d[120];
  out->unit = static_cast<Unit>(d[122]);
  out->laser_on = d[123] != 0;
  return CodecResult::kOk;
}

void encodeStatusData(const StatusBlock& status, std::uint8_t* data) {
  std::memset(data, 0, kStatusDataBytes);
  std::uint8_t* d = data - 1;  // d[k] = offset k
  for (int i = 0; i < 7; ++i) d[1 + i] = static_cast<std::uint8_t>(status.software_version[i]);
  d[8] = status.operating_mode;
  d[9] = status.device_status;
  d[18] = status.variant_type;
  d[102] = status.measuring_mode;
  writeLe16(static_cast<std::uint16_t>(status.angle_deg), d + 107);
  writeLe16(static_cast<std::uint16_t>(status.resolution_cdeg), d + 109);
  writeLe16(status.baud_code, d + 116);
  d[119] = status.permanent_baud;
  d[120] = status.lms_address;
  d[122] = static_cast<std::uint8_t>(status.unit);
  d[123] = status.laser_on ? 1 : 0;
}

std::uint16_t rangeMask(std::uint8_t measuring_mode) {
  switch (measuring_mode) {
    case 0x00:
    case 0x01:
    case 0x02:
      return 0x1FFF;
    case 0x03:
    case 0x04:
      return 0x3FFF;
    case 0x05:
    case 0x06:
      return 0x7FFF;
    case 0x0F:
      return 0xFFFF;
    default:
      return 0;  // 0x3F reflectivity and unknown modes carry no ranges
  }
}

std::uint8_t specialValueFlag(std::uint16_t value, std::uint16_t mask) {
  // The special codes sit just below the all-ones value (8191 in 13-bit modes).
  const int from_top = static_cast<int>(mask) - static_cast<int>(value);
  if (from_top > 8 || from_top < 0) return core::kBeamOk;
  switch (from_top) {
    case 0:  // 8191 measurement not valid
      return core::kBeamInvalid;
    case 1:  // 8190 dazzling
      return core::kBeamDazzle;
    case 2:  // 8189 operation overflow
      return core::kBeamOverflow;
    case 8:  // 8183 measured value > maximum
      return core::kBeamOverflow;
    default:  // 8187 signal-to-noise too small, 8186 channel error, others reserved
      return core::kBeamInvalid;
  }
}

CodecResult decodeMeasuredValues(const Telegram& telegram, std::uint8_t measuring_mode,
                                 bool real_time_index, MeasuredValues* out) {
  if (telegram.command != kReplyValues) return CodecResult::kWrongReply;
  const std::uint16_t mask = rangeMask(measuring_mode);
  if (mask == 0) return CodecResult::kUnsupportedMode;
  if (telegram.data_size < 2) return CodecResult::kBadPayload;
  const std::uint16_t count_word = readLe16(telegram.data);
  const int count = count_word & 0x03FF;
  const int unit_bits = (count_word >> 14) & 0x03;
  if (count > kMaxValues || unit_bits == 3) return CodecResult::kBadPayload;
  const std::size_t expected =
      2 + 2 * static_cast<std::size_t>(count) + (real_time_index ? 1u : 0u);
  if (telegram.data_size != expected) return CodecResult::kBadPayload;
  out->count = count;
  out->partial = (count_word & 0x2000) != 0;
  out->partial_index = (count_word >> 11) & 0x03;
  out->unit = static_cast<Unit>(unit_bits);
  out->status = telegram.status;
  out->has_real_time_index = real_time_index;
  out->real_time_index = real_time_index ? telegram.data[expected - 1] : 0;
  const double scale = unitMetres(out->unit);
  const std::uint8_t* values = telegram.data + 2;
  for (int i = 0; i < count; ++i) {
    const std::uint16_t word = readLe16(values + 2 * i);
    const std::uint16_t raw = word & mask;
    const std::uint8_t flag = specialValueFlag(raw, mask);
    out->flags[i] = flag;
    out->range_m[i] = flag == core::kBeamOk ? static_cast<float>(raw * scale) : 0.0f;
    out->field_bits[i] =
        mask == 0xFFFF ? 0 : static_cast<std::uint8_t>(word >> __builtin_popcount(mask));
  }
  return CodecResult::kOk;
}

std::uint16_t encodeRangeValue(float range_m, Unit unit) {
  if (std::isnan(range_m)) return 8191;
  if (range_m < 0.0f) return 8190;
  const double counts = std::round(static_cast<double>(range_m) / unitMetres(unit));
  if (!std::isfinite(counts) || counts >= 8183.0) return 8183;
  return static_cast<std::uint16_t>(counts);
}

std::size_t buildMeasuredValues(const std::uint16_t* values, int count, Unit unit, bool partial,
                                int partial_index, std::uint8_t status, std::uint8_t* out,
                                std::size_t capacity, std::uint8_t lms_address) {
  if (count < 0 || count > kMaxValues || partial_index < 0 || partial_index > 3) return 0;
  std::uint8_t data[2 + 2 * kMaxValues + 1];
  std::uint16_t count_word = static_cast<std::uint16_t>(count);
  count_word |= static_cast<std::uint16_t>(partial_index << 11);
  if (partial) count_word |= 0x2000;
  count_word |= static_cast<std::uint16_t>(static_cast<unsigned>(unit) << 14);
  writeLe16(count_word, data);
  for (int i = 0; i < count; ++i) writeLe16(values[i], data + 2 + 2 * i);
  data[2 + 2 * count] = status;
  return buildTelegram(static_cast<std::uint8_t>(kReplyAddressOffset + lms_address), kReplyValues,
                       data, 3 + 2 * static_cast<std::size_t>(count), out, capacity);
}

std::size_t buildReply(std::uint8_t code, const std::uint8_t* data, std::size_t data_size,
                       std::uint8_t status, std::uint8_t* out, std::size_t capacity,
                       std::uint8_t lms_address) {
  if (data_size + 2 > kMaxLen) return 0;
  std::uint8_t payload[kMaxLen];
  if (data_size > 0) std::memcpy(payload, data, data_size);
  payload[data_size] = status;
  return buildTelegram(static_cast<std::uint8_t>(kReplyAddressOffset + lms_address), code, payload,
                       data_size + 1, out, capacity);
}

// ---------------------------------------------------------------------------------------------
// StreamParser

StreamParser::StreamParser(std::uint8_t* buffer, std::size_t capacity, Direction direction,
                           core::TimestampUs inter_byte_timeout_us)
    : buffer_(buffer),
      capacity_(capacity),
      direction_(direction),
      inter_byte_timeout_us_(inter_byte_timeout_us),
      report_ack_nak_(direction == Direction::kFromDevice) {}

void StreamParser::reset() {
  head_ = 0;
  size_ = 0;
  consume_on_next_ = 0;
  frame_locked_ = false;
}

void StreamParser::expire(core::TimestampUs now_us) {
  if (consume_on_next_ > 0) {
    head_ += consume_on_next_;
    consume_on_next_ = 0;
  }
  if (size_ > head_ && now_us - last_byte_us_ > inter_byte_timeout_us_) {
    counters_.timeouts += 1;
    counters_.timeout_bytes += size_ - head_;
    head_ = 0;
    size_ = 0;
    frame_locked_ = false;
  }
}

std::size_t StreamParser::feed(const std::uint8_t* data, std::size_t size,
                               core::TimestampUs now_us) {
  expire(now_us);
  if (head_ > 0) {
    std::memmove(buffer_, buffer_ + head_, size_ - head_);
    size_ -= head_;
    head_ = 0;
  }
  const std::size_t room = capacity_ - size_;
  const std::size_t n = size < room ? size : room;
  if (n == 0) return 0;
  std::memcpy(buffer_ + size_, data, n);
  size_ += n;
  last_byte_us_ = now_us;
  return n;
}

StreamParser::Event StreamParser::next() {
  if (consume_on_next_ > 0) {
    head_ += consume_on_next_;
    consume_on_next_ = 0;
  }
  while (size_ > head_) {
    const std::uint8_t* p = buffer_ + head_;
    const std::size_t avail = size_ - head_;
    if (p[0] != kStx) {
      frame_locked_ = false;
      if (report_ack_nak_ && (p[0] == kAck || p[0] == kNak)) {
        dropBytes(1);
        if (p[0] == kAck) {
          counters_.acks += 1;
          return Event::kAck;
        }
        counters_.naks += 1;
        return Event::kNak;
      }
      counters_.garbage_bytes += 1;
      dropBytes(1);
      continue;
    }
    if (avail < 2) return Event::kNone;
    if (!isValidAddress(p[1], direction_)) {
      counters_.garbage_bytes += 1;
      dropBytes(1);
      frame_locked_ = false;
      continue;
    }
    if (!frame_locked_) {
      frame_locked_ = true;
      frame_start_us_ = last_byte_us_;
    }
    if (avail < kHeaderBytes) return Event::kNone;
    const std::size_t len = readLe16(p + 2);
    const std::size_t min_len = direction_ == Direction::kFromDevice ? 2 : 1;
    if (len < min_len || len > kMaxLen) {
      counters_.length_errors += 1;
      counters_.garbage_bytes += 1;
      dropBytes(1);
      frame_locked_ = false;
      continue;
    }
    const std::size_t total = kHeaderBytes + len + kCrcBytes;
    if (avail < total) return Event::kNone;
    if (parseTelegram(p, total, direction_, &telegram_) != CodecResult::kOk) {
      // Bad CRC: this STX was probably data; hunt again from the next byte (GearBox).
      counters_.crc_errors += 1;
      counters_.garbage_bytes += 1;
      dropBytes(1);
      frame_locked_ = false;
      continue;
    }
    telegram_.first_byte_us = frame_start_us_;
    frame_locked_ = false;
    consume_on_next_ = total;
    counters_.telegrams += 1;
    return Event::kTelegram;
  }
  return Event::kNone;
}

}  // namespace deltamap::hal::lms200
