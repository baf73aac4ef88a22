#include "hal/p2os/p2os_stream_parser.h"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <vector>

#include "hal/p2os/p2os_codec.h"

namespace deltamap::hal::p2os {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes intCommand(std::uint8_t cmd, int value) {
  std::array<std::uint8_t, kMaxPacketBytes> buf{};
  std::size_t n = 0;
  EXPECT_EQ(encodeIntCommand(cmd, value, buf.data(), buf.size(), &n), CodecStatus::kOk);
  return Bytes(buf.begin(), buf.begin() + n);
}

// Feeds bytes in chunks of chunk_size and collects the packets found.
std::vector<Bytes> parseAll(StreamParser* parser, const Bytes& stream, std::size_t chunk_size) {
  std::vector<Bytes> packets;
  std::size_t pos = 0;
  while (pos < stream.size()) {
    const std::size_t n = std::min(chunk_size, stream.size() - pos);
    std::size_t taken = 0;
    while (taken < n) {
      taken += parser->append(stream.data() + pos + taken, n - taken);
      PacketView view;
      while (parser->next(&view)) packets.emplace_back(view.data, view.data + view.size);
    }
    pos += n;
  }
  return packets;
}

TEST(StreamParserTest, FindsPacketsAfterGarbageWithSplitReads) {
  Bytes stream = {'W', 'M', 'S', '2', '\r', 0xFA, 0x00, 0xFB, 0xFA};
  const Bytes a = intCommand(kVel, 300);
  const Bytes b = intCommand(kRVel, -20);
  stream.insert(stream.end(), a.begin(), a.end());
  stream.push_back(0x55);
  stream.insert(stream.end(), b.begin(), b.end());
  for (std::size_t chunk : {1u, 2u, 3u, 7u, 64u}) {
    std::array<std::uint8_t, kMaxPacketBytes> buffer{};
    StreamParser parser(buffer.data(), buffer.size());
    const auto packets = parseAll(&parser, stream, chunk);
    ASSERT_EQ(packets.size(), 2u) << "chunk " << chunk;
    EXPECT_EQ(packets[0], a);
    EXPECT_EQ(packets[1], b);
    EXPECT_EQ(parser.counters().packets, 2u);
    EXPECT_EQ(parser.counters().checksum_errors, 0u);
    EXPECT_EQ(parser.counters().skipped_bytes, 10u);
  }
}

TEST(StreamParserTest, BadChecksumRehuntsInsideConsumedBytes) {
  // A corrupted packet whose COUNT swallows a complete good packet: the parser must find the
  // good one inside the bytes of the bad one.
  const Bytes good = intCommand(kEnable, 1);
  Bytes stream = {0xFA, 0xFB, 0x0C, 0x0B, 0x3B};
  stream.insert(stream.end(), good.begin(), good.end());
  stream.push_back(0x00);
  stream.push_back(0x00);
  std::array<std::uint8_t, kMaxPacketBytes> buffer{};
  StreamParser parser(buffer.data(), buffer.size());
  const auto packets = parseAll(&parser, stream, 1);
  ASSERT_EQ(packets.size(), 1u);
  EXPECT_EQ(packets[0], good);
  EXPECT_EQ(parser.counters().checksum_errors, 1u);
}

TEST(StreamParserTest, CountBelowThreeIsRejected) {
  const Bytes good = intCommand(kEnable, 0);
  Bytes stream = {0xFA, 0xFB, 0x02, 0xFA, 0xFB, 0x00};
  stream.insert(stream.end(), good.begin(), good.end());
  std::array<std::uint8_t, kMaxPacketBytes> buffer{};
  StreamParser parser(buffer.data(), buffer.size());
  const auto packets = parseAll(&parser, stream, 5);
  ASSERT_EQ(packets.size(), 1u);
  EXPECT_EQ(packets[0], good);
  EXPECT_EQ(parser.counters().count_errors, 2u);
}

TEST(StreamParserTest, LargestPacketAndStateTracking) {
  std::array<std::uint8_t, kMaxPacketBytes> body{};
  body[0] = 0x32;
  for (std::size_t i = 1; i < body.size(); ++i) body[i] = static_cast<std::uint8_t>(i * 7);
  std::array<std::uint8_t, kMaxPacketBytes> packet{};
  std::size_t n = 0;
  ASSERT_EQ(buildPacket(body.data(), 253, packet.data(), packet.size(), &n, kMaxPacketBytes),
            CodecStatus::kOk);
  std::array<std::uint8_t, kMaxPacketBytes> buffer{};
  StreamParser parser(buffer.data(), buffer.size());
  PacketView view;
  EXPECT_EQ(parser.state(), StreamState::kHunting);
  parser.append(packet.data(), 1);
  EXPECT_FALSE(parser.next(&view));
  EXPECT_EQ(parser.state(), StreamState::kHeader2);
  parser.append(packet.data() + 1, 1);
  EXPECT_EQ(parser.state(), StreamState::kCount);
  parser.append(packet.data() + 2, 100);
  EXPECT_FALSE(parser.next(&view));
  EXPECT_EQ(parser.state(), StreamState::kBody);
  parser.append(packet.data() + 102, n - 102);
  ASSERT_TRUE(parser.next(&view));
  EXPECT_EQ(view.size, n);
  EXPECT_EQ(view.type(), 0x32);
  EXPECT_FALSE(parser.next(&view));
  EXPECT_EQ(parser.buffered(), 0u);
}

TEST(StreamParserTest, ZeroCopyWriteAndReset) {
  const Bytes a = intCommand(kVel, 100);
  std::array<std::uint8_t, kMaxPacketBytes> buffer{};
  StreamParser parser(buffer.data(), buffer.size());
  std::size_t space = 0;
  std::uint8_t* dst = parser.writePointer(&space);
  ASSERT_GE(space, a.size());
  std::copy(a.begin(), a.begin() + 4, dst);
  parser.commit(4);
  parser.reset();
  dst = parser.writePointer(&space);
  std::copy(a.begin(), a.end(), dst);
  parser.commit(a.size());
  PacketView view;
  ASSERT_TRUE(parser.next(&view));
  EXPECT_EQ(Bytes(view.data, view.data + view.size), a);
}

TEST(StreamParserTest, FullBufferRejectsAndRecovers) {
  std::array<std::uint8_t, kMaxPacketBytes> buffer{};
  StreamParser parser(buffer.data(), buffer.size());
  const Bytes junk(1000, 0xFA);
  EXPECT_EQ(parser.append(junk.data(), junk.size()), kMaxPacketBytes);
  EXPECT_EQ(parser.counters().rejected_bytes, 1000u - kMaxPacketBytes);
  PacketView view;
  EXPECT_FALSE(parser.next(&view));
  const Bytes a = intCommand(kVel, 100);
  EXPECT_EQ(parser.append(a.data(), a.size()), a.size());
  ASSERT_TRUE(parser.next(&view));
  EXPECT_EQ(Bytes(view.data, view.data + view.size), a);
}

}  // namespace
}  // namespace deltamap::hal::p2os
