#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

#include "hal/lms200/lms200_codec.h"

namespace deltamap::hal::lms200 {
namespace {

using Bytes = std::vector<std::uint8_t>;
using Event = StreamParser::Event;

struct Seen {
  Event event;
  std::uint8_t command = 0;
  Bytes data;
  core::TimestampUs first_byte_us = 0;
};

// A parser plus its buffer, collecting every event.
class Harness {
 public:
  explicit Harness(Direction direction = Direction::kFromDevice)
      : parser_(buffer_, sizeof(buffer_), direction) {}

  void feed(const Bytes& bytes, core::TimestampUs t) { feed(bytes.data(), bytes.size(), t); }
  void feed(const std::uint8_t* data, std::size_t size, core::TimestampUs t) {
    std::size_t off = 0;
    while (off < size) {
      off += parser_.feed(data + off, size - off, t);
      drain();
    }
    drain();
  }
  void drain() {
    for (Event e = parser_.next(); e != Event::kNone; e = parser_.next()) {
      Seen s{e, 0, {}, 0};
      if (e == Event::kTelegram) {
        const Telegram& t = parser_.telegram();
        s.command = t.command;
        s.data.assign(t.data, t.data + t.data_size);
        s.first_byte_us = t.first_byte_us;
      }
      seen.push_back(s);
    }
  }
  StreamParser& parser() { return parser_; }
  std::vector<Seen> seen;

 private:
  std::uint8_t buffer_[kMaxTelegramBytes];
  StreamParser parser_;
};

Bytes scanTelegram(int count, std::uint16_t first) {
  std::vector<std::uint16_t> values(count);
  for (int i = 0; i < count; ++i) values[i] = static_cast<std::uint16_t>((first + 37 * i) & 0x1FFF);
  std::uint8_t out[kMaxTelegramBytes];
  const std::size_t n =
      buildMeasuredValues(values.data(), count, Unit::kMm, false, 0, 0x10, out, sizeof(out));
  return Bytes(out, out + n);
}

Bytes modeReply(std::uint8_t result) {
  std::uint8_t out[16];
  const std::size_t n = buildReply(kReplySwitchMode, &result, 1, 0x10, out, sizeof(out));
  return Bytes(out, out + n);
}

Bytes concat(std::initializer_list<Bytes> parts) {
  Bytes out;
  for (const Bytes& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

TEST(StreamParserTest, AckThenReply) {
  Harness h;
  h.feed(concat({{kAck}, modeReply(0)}), 100);
  ASSERT_EQ(h.seen.size(), 2u);
  EXPECT_EQ(h.seen[0].event, Event::kAck);
  EXPECT_EQ(h.seen[1].event, Event::kTelegram);
  EXPECT_EQ(h.seen[1].command, kReplySwitchMode);
  EXPECT_EQ(h.seen[1].first_byte_us, 100);
  EXPECT_EQ(h.parser().counters().acks, 1u);
  EXPECT_EQ(h.parser().counters().telegrams, 1u);
  EXPECT_EQ(h.parser().counters().garbage_bytes, 0u);
}

TEST(StreamParserTest, NakIsReported) {
  Harness h;
  h.feed({kNak}, 0);
  ASSERT_EQ(h.seen.size(), 1u);
  EXPECT_EQ(h.seen[0].event, Event::kNak);
}

TEST(StreamParserTest, GarbageBeforeAndBetweenTelegramsIsSkippedAndCounted) {
  Harness h;
  const Bytes garbage = {0xFF, 0x00, 0x02, 0x7F, 0x80, 0x02, 0x02};  // 02 7F: bad address
  const Bytes scan = scanTelegram(181, 100);
  h.feed(concat({garbage, scan, {0x33, 0x44}, scan}), 0);
  ASSERT_EQ(h.seen.size(), 2u);
  EXPECT_EQ(h.seen[0].command, kReplyValues);
  EXPECT_EQ(h.seen[1].command, kReplyValues);
  EXPECT_EQ(h.parser().counters().garbage_bytes, garbage.size() + 2);
}

TEST(StreamParserTest, SplitAtEveryBoundaryGivesTheSameTelegram) {
  const Bytes stream = concat({{kAck}, modeReply(0), scanTelegram(101, 7)});
  for (std::size_t split = 0; split <= stream.size(); ++split) {
    Harness h;
    h.feed(stream.data(), split, 1000);
    h.feed(stream.data() + split, stream.size() - split, 2000);
    ASSERT_EQ(h.seen.size(), 3u) << split;
    EXPECT_EQ(h.seen[0].event, Event::kAck);
    EXPECT_EQ(h.seen[1].command, kReplySwitchMode);
    EXPECT_EQ(h.seen[2].command, kReplyValues);
    EXPECT_EQ(h.seen[2].data, Bytes(stream.begin() + 15, stream.end() - 3)) << split;
    // The scan's first byte time is when its STX+ADR arrived.
    EXPECT_EQ(h.seen[2].first_byte_us, split >= 12 ? 1000 : 2000) << split;
    EXPECT_EQ(h.parser().counters().garbage_bytes, 0u);
  }
}

TEST(StreamParserTest, ByteByByteFeeding) {
  const Bytes scan = scanTelegram(361, 3);
  Harness h;
  for (std::size_t i = 0; i < scan.size(); ++i) h.feed(&scan[i], 1, static_cast<int>(i));
  ASSERT_EQ(h.seen.size(), 1u);
  EXPECT_EQ(h.seen[0].first_byte_us, 1);
}

TEST(StreamParserTest, StxAndAddressInsideDataDoNotConfuseIt) {
  // Values 0x8002 and 0x0280 put "02 80" and "80 02" inside the data.
  std::vector<std::uint16_t> values = {0x8002, 0x0280, 0x0602, 0x0215, 0x0002};
  std::uint8_t out[64];
  const std::size_t n =
      buildMeasuredValues(values.data(), 5, Unit::kCm, false, 0, 0x10, out, sizeof(out));
  Harness h;
  h.feed(Bytes(out, out + n), 0);
  ASSERT_EQ(h.seen.size(), 1u);
  EXPECT_EQ(h.seen[0].command, kReplyValues);
}

TEST(StreamParserTest, BadCrcAdvancesOneByteAndFindsTheTelegramInside) {
  // A corrupted telegram whose LEN swallows a complete good telegram: the good one must still
  // be found by re-hunting from the byte after the bad STX.
  const Bytes good = modeReply(0);
  Bytes bad = {0x02, 0x80, 0x0C, 0x00, 0xA0};  // claims 12 payload bytes
  bad.insert(bad.end(), good.begin(), good.end());
  bad.push_back(0x11);
  bad.push_back(0x22);
  bad.push_back(0x33);  // wrong CRC
  bad.push_back(0x44);
  Harness h;
  h.feed(bad, 0);
  ASSERT_EQ(h.seen.size(), 1u);
  EXPECT_EQ(h.seen[0].command, kReplySwitchMode);
  EXPECT_EQ(h.parser().counters().crc_errors, 1u);
}

TEST(StreamParserTest, FlippedByteDropsOnlyThatTelegram) {
  const Bytes scan = scanTelegram(181, 11);
  for (std::size_t pos = 0; pos < scan.size(); pos += 7) {
    Bytes corrupt = scan;
    corrupt[pos] ^= 0x5A;
    Harness h;
    h.feed(concat({corrupt, scan, scan}), 0);
    int telegrams = 0;
    for (const Seen& s : h.seen) {
      if (s.event != Event::kTelegram) continue;  // stray 06/15 bytes inside the bad one
      ++telegrams;
      EXPECT_EQ(s.data, Bytes(scan.begin() + 5, scan.end() - 3)) << pos;
    }
    EXPECT_EQ(telegrams, 2) << pos;
  }
}

TEST(StreamParserTest, TruncatedTelegramIsDroppedByTheInterByteTimeout) {
  const Bytes scan = scanTelegram(181, 5);
  Harness h;
  h.feed(scan.data(), 100, 0);
  EXPECT_TRUE(h.seen.empty());
  EXPECT_EQ(h.parser().pendingBytes(), 100u);
  // 35 ms later is still within the timeout.
  h.feed(Bytes(), 35000);
  h.parser().expire(35000);
  EXPECT_EQ(h.parser().pendingBytes(), 100u);
  h.feed(scan, 35001 + 35001);  // after the gap: the old partial is gone, the new one is whole
  ASSERT_EQ(h.seen.size(), 1u);
  EXPECT_EQ(h.seen[0].data, Bytes(scan.begin() + 5, scan.end() - 3));
  EXPECT_EQ(h.parser().counters().timeouts, 1u);
  EXPECT_EQ(h.parser().counters().timeout_bytes, 100u);
  EXPECT_EQ(h.parser().counters().crc_errors, 0u);
}

TEST(StreamParserTest, ExpireWithoutNewBytes) {
  Harness h;
  h.feed({0x02, 0x80, 0x03}, 0);
  h.parser().expire(10000);
  EXPECT_EQ(h.parser().pendingBytes(), 3u);
  h.parser().expire(40000);
  EXPECT_EQ(h.parser().pendingBytes(), 0u);
  EXPECT_EQ(h.parser().counters().timeouts, 1u);
}

TEST(StreamParserTest, MaximumLengthTelegramAndOneBeyond) {
  const Bytes max = scanTelegram(401, 9);  // LEN 806 ... 812 bytes on the wire
  ASSERT_EQ(max.size(), 812u);
  std::uint8_t data[kMaxLen - 1] = {};
  std::uint8_t out[kMaxTelegramBytes];
  const std::size_t n = buildReply(0xB2, data, kMaxLen - 2, 0x10, out, sizeof(out));  // LEN 812
  ASSERT_EQ(n, kMaxTelegramBytes);
  Harness h;
  h.feed(concat({max, Bytes(out, out + n), max}), 0);
  ASSERT_EQ(h.seen.size(), 3u);
  EXPECT_EQ(h.seen[1].data.size(), kMaxLen - 2);
  // LEN 813 is refused at the header: no waiting for 819 bytes.
  Harness g;
  g.feed(concat({{0x02, 0x80, 0x2D, 0x03}, modeReply(0)}), 0);
  ASSERT_EQ(g.seen.size(), 1u);
  EXPECT_EQ(g.seen[0].command, kReplySwitchMode);
  EXPECT_EQ(g.parser().counters().length_errors, 1u);
}

TEST(StreamParserTest, ZeroAndOneLengthRepliesAreRefused) {
  Harness h;
  // LEN 1 cannot hold command and status: refused; the good reply follows.
  h.feed(concat({{0x02, 0x80, 0x01, 0x00, 0xA0}, {0x02, 0x80, 0x00, 0x00}, modeReply(1)}), 0);
  ASSERT_EQ(h.seen.size(), 1u);
  EXPECT_EQ(h.seen[0].command, kReplySwitchMode);
  EXPECT_EQ(h.parser().counters().length_errors, 2u);
}

TEST(StreamParserTest, HostDirectionIgnoresAckBytesAndReplyAddresses) {
  std::uint8_t out[32];
  const std::size_t n = buildSwitchMode(kModeContinuous, out, sizeof(out));
  Harness h(Direction::kToDevice);
  h.feed(concat({{kAck, kNak}, modeReply(0), Bytes(out, out + n)}), 0);
  ASSERT_EQ(h.seen.size(), 1u);
  EXPECT_EQ(h.seen[0].command, kCmdSwitchMode);
  ASSERT_EQ(h.seen[0].data.size(), 1u);
  EXPECT_EQ(h.seen[0].data[0], kModeContinuous);
}

TEST(StreamParserTest, ResetForgetsPartialBytes) {
  const Bytes scan = scanTelegram(101, 1);
  Harness h;
  h.feed(scan.data(), 50, 0);
  h.parser().reset();
  h.feed(scan, 10);
  ASSERT_EQ(h.seen.size(), 1u);
  EXPECT_EQ(h.parser().counters().crc_errors, 0u);
}

// Deterministic fixed-iteration run of random and mutated streams (the fuzz target's logic in
// the normal suite; run under ASan+UBSan by the asan preset). Every event must be consistent
// and every reported telegram must carry a valid CRC.
TEST(StreamParserTest, RandomAndMutatedStreamsNeverBreakIt) {
  std::mt19937 rng(12345);
  const Bytes templates[] = {scanTelegram(181, 1), scanTelegram(401, 2), modeReply(0), Bytes{kAck},
                             Bytes{kNak}};
  std::uint8_t buffer[kMaxTelegramBytes];
  StreamParser parser(buffer, sizeof(buffer), Direction::kFromDevice);
  std::uint64_t telegrams = 0;
  Bytes stream;
  constexpr int kIterations = 200000;
  core::TimestampUs t = 0;
  for (int it = 0; it < kIterations; ++it) {
    stream.clear();
    const int kind = static_cast<int>(rng() % 4);
    if (kind == 0) {  // random bytes, biased towards framing bytes
      const int n = static_cast<int>(rng() % 64);
      for (int i = 0; i < n; ++i) {
        const std::uint32_t r = rng();
        stream.push_back(r % 5 == 0 ? 0x02 : r % 7 == 0 ? 0x80 : static_cast<std::uint8_t>(r >> 8));
      }
    } else {  // a template telegram with a few mutations
      const Bytes& base = templates[rng() % 5];
      stream = base;
      const int mutations = static_cast<int>(rng() % 3);
      for (int m = 0; m < mutations && !stream.empty(); ++m) {
        const std::size_t pos = rng() % stream.size();
        switch (rng() % 3) {
          case 0:
            stream[pos] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
            break;
          case 1:
            stream.erase(stream.begin() + static_cast<long>(pos));
            break;
          default:
            stream.insert(stream.begin() + static_cast<long>(pos),
                          static_cast<std::uint8_t>(rng()));
        }
      }
    }
    t += static_cast<core::TimestampUs>(rng() % 40000);
    std::size_t off = 0;
    while (off < stream.size()) {
      const std::size_t chunk = 1 + rng() % (stream.size() - off);
      std::size_t taken = 0;
      while (taken < chunk) {
        taken += parser.feed(stream.data() + off + taken, chunk - taken, t);
        for (Event e = parser.next(); e != Event::kNone; e = parser.next()) {
          if (e != Event::kTelegram) continue;
          const Telegram& tg = parser.telegram();
          ASSERT_LE(tg.frame_size, kMaxTelegramBytes);
          const std::uint8_t* frame = tg.data - 5;
          const std::uint16_t crc = crc16(frame, tg.frame_size - 2);
          ASSERT_EQ(frame[tg.frame_size - 2], crc & 0xFF);
          ASSERT_EQ(frame[tg.frame_size - 1], crc >> 8);
          MeasuredValues mv;
          if (decodeMeasuredValues(tg, 0x00, false, &mv) == CodecResult::kOk) {
            ASSERT_LE(mv.count, kMaxValues);
          }
          ++telegrams;
        }
      }
      off += chunk;
    }
    ASSERT_LE(parser.pendingBytes(), kMaxTelegramBytes);
  }
  const auto& c = parser.counters();
  EXPECT_EQ(c.telegrams, telegrams);
  EXPECT_GT(c.telegrams, 10000u);  // unmutated templates must get through
  EXPECT_GT(c.crc_errors, 0u);
  EXPECT_GT(c.garbage_bytes, 0u);
}

}  // namespace
}  // namespace deltamap::hal::lms200
