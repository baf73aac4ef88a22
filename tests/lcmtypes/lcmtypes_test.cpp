#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <iostream>
#include <vector>

#include "tests/lcmtypes/sample_messages.h"

namespace deltamap::testing {
namespace {

template <typename T>
std::vector<std::uint8_t> encode(const T& msg) {
  std::vector<std::uint8_t> bytes(msg.getEncodedSize());
  const int n = msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  EXPECT_EQ(n, static_cast<int>(bytes.size()));
  return bytes;
}

// LCM over UDP: a small message is one datagram of an 8-byte header (magic, sequence number),
// the NUL-terminated channel name and the encoded message; IPv4 + UDP headers take 28 bytes.
constexpr int kEthernetMtu = 1500;
constexpr int kIpUdpHeaderBytes = 28;
constexpr int kLcmShortHeaderBytes = 8;

TEST(LcmTypesTest, EveryTypeRoundTripsThroughEncodeDecode) {
  int types = 0;
  forEachSample([&](const char* name, const auto& sample) {
    using T = std::decay_t<decltype(sample)>;
    const std::vector<std::uint8_t> bytes = encode(sample);
    T decoded;
    ASSERT_EQ(decoded.decode(bytes.data(), 0, static_cast<int>(bytes.size())),
              static_cast<int>(bytes.size()))
        << name;
    // Encoding is a bijection for a given type: equal bytes mean equal messages.
    EXPECT_EQ(encode(decoded), bytes) << name;
    EXPECT_EQ(decoded.header.seq, sample.header.seq) << name;
    EXPECT_EQ(decoded.header.sender_id, sample.header.sender_id) << name;
    ++types;
  });
  EXPECT_EQ(types, 14);
}

TEST(LcmTypesTest, DecodedFieldsEqualTheOriginals) {
  const deltamap::map_tiles_t tiles = sampleMapTiles();
  deltamap::map_tiles_t tiles_out;
  const auto tile_bytes = encode(tiles);
  ASSERT_GT(tiles_out.decode(tile_bytes.data(), 0, static_cast<int>(tile_bytes.size())), 0);
  EXPECT_EQ(tiles_out.payload, tiles.payload);
  EXPECT_EQ(tiles_out.raw_crc32, tiles.raw_crc32);
  EXPECT_DOUBLE_EQ(tiles_out.geometry.resolution_m, tiles.geometry.resolution_m);

  const deltamap::laser_scan_t scan = sampleLaserScan();
  deltamap::laser_scan_t scan_out;
  const auto scan_bytes = encode(scan);
  ASSERT_GT(scan_out.decode(scan_bytes.data(), 0, static_cast<int>(scan_bytes.size())), 0);
  EXPECT_EQ(scan_out.ranges_m, scan.ranges_m);
  EXPECT_EQ(scan_out.flags, scan.flags);
  EXPECT_DOUBLE_EQ(scan_out.angle_increment_rad, scan.angle_increment_rad);

  const deltamap::robot_status_t status = sampleRobotStatus();
  deltamap::robot_status_t status_out;
  const auto status_bytes = encode(status);
  ASSERT_GT(status_out.decode(status_bytes.data(), 0, static_cast<int>(status_bytes.size())), 0);
  EXPECT_EQ(status_out.counter_name, status.counter_name);
  EXPECT_EQ(status_out.counter_value, status.counter_value);
}

TEST(LcmTypesTest, MaximumContentTileFitsOneEthernetFrame) {
  using T = deltamap::map_tiles_t;
  constexpr int kSide = T::TILE_SIDE_CELLS;
  constexpr int kMaxPayload = T::MAX_TILE_PAYLOAD_BYTES;
  EXPECT_EQ(kMaxPayload, kSide * kSide / 4 + kSide * kSide);
  const T tile = sampleMapTiles();
  ASSERT_EQ(tile.payload_bytes, kMaxPayload);
  const int encoded = tile.getEncodedSize();
  EXPECT_LE(encoded, static_cast<int>(T::MAX_ENCODED_BYTES));
  // Budget for any channel name up to 63 characters.
  EXPECT_LE(kIpUdpHeaderBytes + kLcmShortHeaderBytes + 64 + encoded, kEthernetMtu);
  const int datagram =
      kLcmShortHeaderBytes + static_cast<int>(std::strlen("DELTAMAP_TILES")) + 1 + encoded;
  std::cout << "map_tiles_t max content: " << encoded << " bytes encoded, " << datagram
            << " bytes UDP payload, " << datagram + kIpUdpHeaderBytes << " bytes IP packet\n";
  RecordProperty("map_tiles_max_encoded_bytes", encoded);
  // lcmtypes/README.md's budget: 8 + 22 + 40 + 1 + 4 + 2 + 17 + 2 + 1280.
  EXPECT_EQ(encoded, 1376);
}

TEST(LcmTypesTest, DigestAndRequestOfMaximumSizeFitOneEthernetFrame) {
  EXPECT_LE(sampleTileDigest().getEncodedSize(), 1400);
  EXPECT_LE(sampleTileRequest().getEncodedSize(), 1400);
}

TEST(LcmTypesTest, ReportsEncodedSizeOfEveryType) {
  forEachSample([&](const char* name, const auto& sample) {
    using T = std::decay_t<decltype(sample)>;
    const int size = sample.getEncodedSize();
    EXPECT_GT(size, 8) << name;
    EXPECT_EQ(std::string(T::getTypeName()), name);
    std::cout << "encoded size " << name << ": " << size << " bytes (maximum content)\n";
    RecordProperty(std::string(name) + "_encoded_bytes", size);
  });
}

TEST(LcmTypesTest, GeneratedDecodeRejectsEveryTruncation) {
  forEachSample([&](const char* name, const auto& sample) {
    using T = std::decay_t<decltype(sample)>;
    const std::vector<std::uint8_t> bytes = encode(sample);
    for (std::size_t len = 0; len < bytes.size(); ++len) {
      // A copy of exactly len bytes, so ASan sees any read past the end.
      std::vector<std::uint8_t> truncated(bytes.begin(), bytes.begin() + len);
      T decoded;
      EXPECT_LT(decoded.decode(truncated.data(), 0, static_cast<int>(len)), 0)
          << name << " truncated to " << len;
    }
  });
}

TEST(LcmTypesTest, GeneratedDecodeRejectsAnotherTypesBytes) {
  const auto pose_bytes = encode(samplePose());
  deltamap::odometry_t odometry;
  EXPECT_LT(odometry.decode(pose_bytes.data(), 0, static_cast<int>(pose_bytes.size())), 0);
  EXPECT_NE(deltamap::pose_t::getHash(), deltamap::odometry_t::getHash());
}

// Schema 2: map_tiles_t carries the sender's tracking state and match quality.
TEST(LcmTypesTest, SchemaVersionIsTwo) {
  EXPECT_EQ(static_cast<int>(deltamap::header_t::SCHEMA_VERSION), 2);
  EXPECT_EQ(sampleHeader(0, 0).schema_version,
            static_cast<int>(deltamap::header_t::SCHEMA_VERSION));
}

}  // namespace
}  // namespace deltamap::testing
