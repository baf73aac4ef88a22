#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "core/types/scan.h"
#include "core/types/time.h"

// Pure SICK LMS200 telegram codec (spec hal-protocols.md Part A): CRC, telegram builders and
// reply decoders over caller-owned byte buffers. No descriptors, clocks or allocation.
namespace deltamap::hal::lms200 {

constexpr std::uint8_t kStx = 0x02;
constexpr std::uint8_t kAck = 0x06;
constexpr std::uint8_t kNak = 0x15;
constexpr std::uint8_t kDefaultLmsAddress = 0x00;
constexpr std::uint8_t kReplyAddressOffset = 0x80;  // LMS->host ADR = 0x80 + LMS address
constexpr int kMaxLmsAddress = 4;                   // replies 0x80..0x84 are accepted (§A2)
constexpr std::size_t kHeaderBytes = 4;             // STX, ADR, LEN lo, LEN hi
constexpr std::size_t kCrcBytes = 2;
constexpr std::size_t kMaxLen = 812;  // largest LEN field (§A2)
constexpr std::size_t kMaxTelegramBytes = kHeaderBytes + kMaxLen + kCrcBytes;
constexpr int kMaxValues = 401;
constexpr std::size_t kConfigBlockBytes = 34;      // §A6
constexpr std::size_t kMinConfigBlockBytes = 32;   // ARIA/ORO send 32 (spec C4)
constexpr std::size_t kStatusDataBytes = 152;      // 0xB1 data after the code, before status
constexpr std::uint8_t kDefaultStatusByte = 0x10;  // every real reply carries 0x10 (spec C1)

// Command codes (host -> LMS), §A5.
enum Command : std::uint8_t {
  kCmdReset = 0x10,
  kCmdSwitchMode = 0x20,
  kCmdRequestValues = 0x30,
  kCmdRequestStatus = 0x31,
  kCmdRequestErrors = 0x32,
  kCmdRequestType = 0x3A,
  kCmdSwitchVariant = 0x3B,
  kCmdPermanentBaud = 0x66,
  kCmdRequestConfig = 0x74,
  kCmdConfigure = 0x77,
};

// Response codes (LMS -> host), §A4.
enum Reply : std::uint8_t {
  kReplyPowerOn = 0x90,
  kReplyResetConfirm = 0x91,
  kReplyIncorrectCommand = 0x92,
  kReplySwitchMode = 0xA0,
  kReplyValues = 0xB0,
  kReplyStatus = 0xB1,
  kReplyErrors = 0xB2,
  kReplyType = 0xBA,
  kReplyVariant = 0xBB,
  kReplyConfig = 0xF4,
  kReplyConfigure = 0xF7,
};

// Operating-mode bytes for 0x20 (§A5).
enum Mode : std::uint8_t {
  kModeInstallation = 0x00,
  kModeContinuous = 0x24,
  kModeOnRequest = 0x25,
  kModeBaud38400 = 0x40,
  kModeBaud19200 = 0x41,
  kModeBaud9600 = 0x42,
  kModeBaud500000 = 0x48,
};

// Measured-value unit (count word bits 14-15 and config offset 6).
enum class Unit : std::uint8_t { kCm = 0, kMm = 1, kTenCm = 2 };

// Metres per count for a unit.
double unitMetres(Unit unit);
// Largest range the 13-bit encoding can carry in unit (values >= 8183 are special): metres.
double encodingLimitMetres(Unit unit);

// Result of a decoder; kOk or why the bytes were refused.
enum class CodecResult : std::uint8_t {
  kOk = 0,
  kNoRoom,           // output buffer too small
  kTooShort,         // fewer bytes than a telegram needs
  kBadStx,           // first byte is not 0x02
  kBadAddress,       // address outside the accepted range
  kBadLength,        // LEN is 0 or above 812, or disagrees with the bytes given
  kBadCrc,           // CRC mismatch
  kWrongReply,       // the reply code is not the one this decoder reads
  kBadPayload,       // the data length does not match the reply's layout
  kUnsupportedMode,  // measuring mode has no ranges (reflectivity 0x3F) or is unknown
  kInvalidArgument,  // a builder argument is out of range
};

// Short stable name of a codec result ("bad_crc", ...).
const char* codecResultName(CodecResult result);

// SICK's CRC-16 (§A3): register 0, generator 0x8005, one shift per byte, XOR of (prev<<8|b).
std::uint16_t crc16(const std::uint8_t* data, std::size_t size);

// Writes STX, ADR, LEN, CMD, data and CRC into out; returns the telegram size or 0 when
// capacity is too small or data is too long (LEN > 812).
std::size_t buildTelegram(std::uint8_t address, std::uint8_t command, const std::uint8_t* data,
                          std::size_t data_size, std::uint8_t* out, std::size_t capacity);
// A host telegram with no data (0x31 status, 0x74 config, 0x3A type, 0x32 errors, 0x10 reset).
std::size_t buildRequest(std::uint8_t command, std::uint8_t* out, std::size_t capacity,
                         std::uint8_t address = kDefaultLmsAddress);
// 0x20 <mode>: switch operating mode or baud rate.
std::size_t buildSwitchMode(std::uint8_t mode, std::uint8_t* out, std::size_t capacity,
                            std::uint8_t address = kDefaultLmsAddress);
// 0x20 0x00 <8-byte password>: enter installation mode (default password "SICK_LMS").
std::size_t buildInstallMode(const char* password, std::uint8_t* out, std::size_t capacity,
                             std::uint8_t address = kDefaultLmsAddress);
// 0x3B angle resolution: angle 100 or 180 degrees, resolution 25/50/100 (1/100 degree).
std::size_t buildVariant(int angle_deg, int resolution_cdeg, std::uint8_t* out,
                         std::size_t capacity, std::uint8_t address = kDefaultLmsAddress);
// 0x30 0x01: request all measured values once.
std::size_t buildRequestValues(std::uint8_t* out, std::size_t capacity,
                               std::uint8_t address = kDefaultLmsAddress);
// 0x66 0x01: store the current baud rate permanently.
std::size_t buildPermanentBaud(std::uint8_t* out, std::size_t capacity,
                               std::uint8_t address = kDefaultLmsAddress);

// Mode byte for a baud change to baud (0x40/0x41/0x42/0x48), or 0 if the LMS has no such rate.
std::uint8_t baudModeCode(int baud);
// The rate a baud mode byte selects, or 0.
int baudFromModeCode(std::uint8_t mode);
// True for the five valid variants: 180 with 100/50, 100 with 100/50/25 (§A5).
bool isValidVariant(int angle_deg, int resolution_cdeg);
// Number of values a scan of that variant carries (angle*100/resolution + 1).
int valueCount(int angle_deg, int resolution_cdeg);

// The EEPROM configuration block of 0x74/0x77 (§A6), always held as 34 bytes.
struct ConfigBlock {
  std::array<std::uint8_t, kConfigBlockBytes> bytes{};

  std::uint8_t availability() const { return bytes[4]; }
  std::uint8_t measuringMode() const { return bytes[5]; }
  Unit unit() const { return static_cast<Unit>(bytes[6]); }
  void setUnit(Unit unit) { bytes[6] = static_cast<std::uint8_t>(unit); }
  // True when values carry the optional real-time index byte (availability bit 0x02).
  bool realTimeIndices() const { return (bytes[4] & 0x02) != 0; }
  // The factory block the emulator starts with (mode 0x00, cm, GB/ARIA defaults).
  static ConfigBlock factoryDefault();
  bool operator==(const ConfigBlock& other) const { return bytes == other.bytes; }
  bool operator!=(const ConfigBlock& other) const { return bytes != other.bytes; }
};

// 0x77 with the full 34-byte block.
std::size_t buildConfigure(const ConfigBlock& config, std::uint8_t* out, std::size_t capacity,
                           std::uint8_t address = kDefaultLmsAddress);

// A framed telegram inside a byte buffer (views, valid while that buffer is unchanged).
struct Telegram {
  std::uint8_t address = 0;
  std::uint8_t command = 0;
  const std::uint8_t* data = nullptr;  // after the command byte, without the status byte
  std::size_t data_size = 0;
  std::uint8_t status = 0;  // LMS->host only: the last payload byte
  std::size_t frame_size = 0;
  core::TimestampUs first_byte_us = 0;  // set by the stream parser
};

// Direction of a telegram: LMS->host replies end with a status byte and use ADR 0x80+.
enum class Direction : std::uint8_t { kFromDevice, kToDevice };

// True when address is acceptable for direction (0x80..0x84 replies, 0x00..0x04 requests).
bool isValidAddress(std::uint8_t address, Direction direction);

// Checks framing, LEN and CRC of one complete telegram at bytes[0..size) and fills out.
CodecResult parseTelegram(const std::uint8_t* bytes, std::size_t size, Direction direction,
                          Telegram* out);

// 0xA0 reply to a mode switch: result 0 ok, 1 refused (password), 2 refused (fault).
CodecResult decodeSwitchModeReply(const Telegram& telegram, std::uint8_t* result);

// 0xBB reply to a variant switch.
struct VariantReply {
  bool accepted = false;
  int angle_deg = 0;
  int resolution_cdeg = 0;
};
CodecResult decodeVariantReply(const Telegram& telegram, VariantReply* out);

// 0xF4 (config) reply: 32..34 data bytes; 0xF7 (configure) reply: result + 32..34 bytes.
CodecResult decodeConfigReply(const Telegram& telegram, ConfigBlock* out);
CodecResult decodeConfigureReply(const Telegram& telegram, bool* accepted, ConfigBlock* out);

// Selected fields of the 0xB1 status block (§A7; offsets include the 0xB1 byte).
struct StatusBlock {
  std::array<char, 8> software_version{};  // 7 ASCII chars + NUL
  std::uint8_t operating_mode = 0;
  std::uint8_t device_status = 0;
  std::uint8_t variant_type = 0;
  std::uint8_t measuring_mode = 0;
  int angle_deg = 0;
  int resolution_cdeg = 0;
  std::uint16_t baud_code = 0;
  std::uint8_t permanent_baud = 0;
  std::uint8_t lms_address = 0;
  Unit unit = Unit::kCm;
  bool laser_on = false;
};
CodecResult decodeStatusReply(const Telegram& telegram, StatusBlock* out);
// Writes the 152 data bytes of a 0xB1 reply carrying fields of status (for the emulator).
void encodeStatusData(const StatusBlock& status, std::uint8_t* data);

// Range bit mask of a measuring mode (0x1FFF for 8/80 m modes ...), 0 when it has no ranges.
std::uint16_t rangeMask(std::uint8_t measuring_mode);

// One decoded 0xB0 scan: values already in metres with flags for special values.
struct MeasuredValues {
  int count = 0;
  bool partial = false;   // count word bit 13
  int partial_index = 0;  // count word bits 11-12 (spec C8)
  Unit unit = Unit::kCm;  // count word bits 14-15
  std::uint8_t status = 0;
  bool has_real_time_index = false;
  std::uint8_t real_time_index = 0;
  std::array<float, kMaxValues> range_m{};            // 0 for flagged values
  std::array<std::uint8_t, kMaxValues> flags{};       // core::BeamFlag bits
  std::array<std::uint8_t, kMaxValues> field_bits{};  // bits above the range mask
};

// Maps a masked raw value of a measuring mode to a beam flag (kBeamOk for a real range):
// 8191 invalid, 8190 dazzle, 8189 overflow, 8187/8186 invalid, 8183 above maximum (overflow),
// any other value >= 8183 invalid (13-bit modes; wider modes use the same offsets from the top).
std::uint8_t specialValueFlag(std::uint16_t value, std::uint16_t mask);

// Decodes a 0xB0 telegram for a device in measuring_mode; real_time_index says whether the
// availability flag 0x02 adds an index byte after the values.
CodecResult decodeMeasuredValues(const Telegram& telegram, std::uint8_t measuring_mode,
                                 bool real_time_index, MeasuredValues* out);

// Raw value the LMS sends for range_m in unit (8/80 m modes): NaN -> 8191 (not valid),
// negative -> 8190 (dazzle), beyond the encoding limit or infinite -> 8183 (above maximum).
std::uint16_t encodeRangeValue(float range_m, Unit unit);

// Builds a complete 0xB0 LMS->host telegram from raw values (for the emulator).
std::size_t buildMeasuredValues(const std::uint16_t* values, int count, Unit unit, bool partial,
                                int partial_index, std::uint8_t status, std::uint8_t* out,
                                std::size_t capacity, std::uint8_t lms_address = 0);

// Builds an LMS->host reply telegram: ADR 0x80+address, code, data, status byte.
std::size_t buildReply(std::uint8_t code, const std::uint8_t* data, std::size_t data_size,
                       std::uint8_t status, std::uint8_t* out, std::size_t capacity,
                       std::uint8_t lms_address = 0);

// Incremental telegram parser (PX4 style) over a caller-owned buffer of at least
// kMaxTelegramBytes: hunts for a bare ACK/NAK or STX+ADR, checks LEN <= 812, waits for the
// whole telegram, checks the CRC and on failure advances one byte and hunts again inside the
// rejected bytes (GearBox, §A11.1). A partial telegram is dropped when no byte arrived for
// the inter-byte timeout (35 ms, §A9). Time is passed in; nothing is allocated.
class StreamParser {
 public:
  enum class Event : std::uint8_t { kNone, kAck, kNak, kTelegram };

  struct Counters {
    std::uint64_t telegrams = 0;
    std::uint64_t acks = 0;
    std::uint64_t naks = 0;
    std::uint64_t crc_errors = 0;
    std::uint64_t length_errors = 0;
    std::uint64_t garbage_bytes = 0;  // bytes skipped while hunting
    std::uint64_t timeouts = 0;       // partial telegrams dropped by the inter-byte timeout
    std::uint64_t timeout_bytes = 0;  // bytes those partial telegrams held
  };

  static constexpr core::TimestampUs kDefaultInterByteTimeoutUs = 35000;

  // buffer must hold at least kMaxTelegramBytes and outlive the parser.
  StreamParser(std::uint8_t* buffer, std::size_t capacity, Direction direction,
               core::TimestampUs inter_byte_timeout_us = kDefaultInterByteTimeoutUs);

  // Takes as many of data[0..size) as fit (all of them once next() returned kNone) and
  // returns that count; now_us is their arrival time.
  std::size_t feed(const std::uint8_t* data, std::size_t size, core::TimestampUs now_us);
  // Returns the next event from the bytes held; call until kNone after every feed().
  Event next();
  // Drops a partial telegram whose last byte is older than the inter-byte timeout.
  void expire(core::TimestampUs now_us);
  // The telegram of the last kTelegram event (valid until the next feed/next/reset call).
  const Telegram& telegram() const { return telegram_; }
  // Forgets all held bytes (after a baud change or flush); counters are kept.
  void reset();
  const Counters& counters() const { return counters_; }
  // Whether bare 0x06/0x15 bytes are reported (default on; host->device streams never are).
  void setReportAckNak(bool on) { report_ack_nak_ = on; }
  std::size_t pendingBytes() const { return size_ - head_; }

 private:
  void dropBytes(std::size_t n) { head_ += n; }

  std::uint8_t* buffer_;
  std::size_t capacity_;
  Direction direction_;
  core::TimestampUs inter_byte_timeout_us_;
  bool report_ack_nak_;
  std::size_t head_ = 0;
  std::size_t size_ = 0;
  std::size_t consume_on_next_ = 0;  // bytes of the last reported telegram
  core::TimestampUs last_byte_us_ = 0;
  core::TimestampUs frame_start_us_ = 0;
  bool frame_locked_ = false;
  Telegram telegram_;
  Counters counters_;
};

}  // namespace deltamap::hal::lms200
