// libFuzzer target: arbitrary bytes through the LMS200 stream parser and every reply decoder.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "hal/lms200/lms200_codec.h"

namespace lms = deltamap::hal::lms200;

namespace {

void decodeEverything(const lms::Telegram& t) {
  std::uint8_t result = 0;
  lms::decodeSwitchModeReply(t, &result);
  lms::VariantReply variant;
  lms::decodeVariantReply(t, &variant);
  lms::ConfigBlock config;
  lms::decodeConfigReply(t, &config);
  bool accepted = false;
  lms::decodeConfigureReply(t, &accepted, &config);
  lms::StatusBlock status;
  lms::decodeStatusReply(t, &status);
  static lms::MeasuredValues values;
  for (std::uint8_t mode : {0x00, 0x03, 0x05, 0x0F, 0x3F}) {
    for (bool index : {false, true}) {
      if (lms::decodeMeasuredValues(t, mode, index, &values) == lms::CodecResult::kOk &&
          values.count > lms::kMaxValues) {
        std::abort();
      }
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  // First byte: chunk size (bits 0-5), long time steps (bit 6), frame mode (bit 7). In frame
  // mode the rest is a list of [code, size, data...] turned into valid telegrams (good CRC), so
  // the decoders see well-framed but arbitrary payloads; a zero code byte inserts raw bytes.
  const std::size_t chunk = 1 + (data[0] & 0x3F);
  const deltamap::core::TimestampUs step_us = (data[0] & 0x40) != 0 ? 40000 : 1000;
  const bool frame_mode = (data[0] & 0x80) != 0;
  data += 1;
  size -= 1;
  static std::uint8_t framed[1 << 16];
  if (frame_mode) {
    std::size_t out = 0;
    std::size_t in = 0;
    while (in + 2 <= size && out + lms::kMaxTelegramBytes < sizeof(framed)) {
      const std::uint8_t code = data[in];
      std::size_t n = data[in + 1];
      in += 2;
      if (code == 0x30 || code == 0xB0) n = 2 * n + 2;  // room for a count word and values
      if (n > size - in) n = size - in;
      if (code == 0) {
        for (std::size_t i = 0; i < n; ++i) framed[out++] = data[in + i];
      } else {
        out += lms::buildReply(code, data + in, n, 0x10, framed + out, sizeof(framed) - out);
      }
      in += n;
    }
    data = framed;
    size = out;
  }
  for (lms::Direction direction : {lms::Direction::kFromDevice, lms::Direction::kToDevice}) {
    std::uint8_t buffer[lms::kMaxTelegramBytes];
    lms::StreamParser parser(buffer, sizeof(buffer), direction);
    deltamap::core::TimestampUs t = 0;
    std::size_t off = 0;
    while (off < size) {
      const std::size_t n = size - off < chunk ? size - off : chunk;
      std::size_t taken = 0;
      while (taken < n) {
        taken += parser.feed(data + off + taken, n - taken, t);
        for (auto e = parser.next(); e != lms::StreamParser::Event::kNone; e = parser.next()) {
          if (e != lms::StreamParser::Event::kTelegram) continue;
          const lms::Telegram& tg = parser.telegram();
          if (tg.frame_size > lms::kMaxTelegramBytes) std::abort();
          lms::Telegram again;
          if (lms::parseTelegram(tg.data - 5, tg.frame_size, direction, &again) !=
              lms::CodecResult::kOk) {
            std::abort();  // the parser reported a telegram the codec rejects
          }
          decodeEverything(tg);
        }
      }
      off += n;
      t += step_us;
      parser.expire(t);
    }
    if (parser.pendingBytes() > lms::kMaxTelegramBytes) std::abort();
  }
  lms::Telegram whole;
  if (lms::parseTelegram(data, size, lms::Direction::kFromDevice, &whole) ==
      lms::CodecResult::kOk) {
    decodeEverything(whole);
  }
  return 0;
}
