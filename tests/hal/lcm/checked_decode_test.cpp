#include "hal/lcm/checked_decode.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "tests/lcmtypes/sample_messages.h"

namespace deltamap::hal {
namespace {

using deltamap::testing::forEachSample;

template <typename T>
std::vector<std::uint8_t> encode(const T& msg) {
  std::vector<std::uint8_t> bytes(msg.getEncodedSize());
  EXPECT_EQ(msg.encode(bytes.data(), 0, static_cast<int>(bytes.size())),
            static_cast<int>(bytes.size()));
  return bytes;
}

template <typename T>
core::Status decodeCopy(const std::vector<std::uint8_t>& bytes, T* msg) {
  // An exact-size heap copy, so ASan flags any read beyond the message.
  std::vector<std::uint8_t> copy(bytes);
  return checkedDecode(copy.data(), copy.size(), msg);
}

void writeI16(std::vector<std::uint8_t>* b, std::size_t offset, int v) {
  (*b)[offset] = static_cast<std::uint8_t>((v >> 8) & 0xff);
  (*b)[offset + 1] = static_cast<std::uint8_t>(v & 0xff);
}
void writeI32(std::vector<std::uint8_t>* b, std::size_t offset, std::int64_t v) {
  for (int i = 0; i < 4; ++i) {
    (*b)[offset + i] = static_cast<std::uint8_t>((v >> (24 - 8 * i)) & 0xff);
  }
}

// Offsets of the length fields in the encoded samples, worked out by hand from the .lcm files
// (hash 8, header_t 22, map_geometry_t 40 bytes; map_tiles_t's tracking_state 1 and
// match_quality 4), independently of the decoder's arithmetic.
constexpr std::size_t kHeaderEnd = 8 + 22;
constexpr std::size_t kTilesTileCount = kHeaderEnd + 40 + 1 + 4;
constexpr std::size_t kTilesPayloadBytes = kTilesTileCount + 2 + 17;  // one tile
constexpr std::size_t kDigestEntryCount = kHeaderEnd + 40 + 4 + 4;
constexpr std::size_t kRequestTileCount = kHeaderEnd + 4;
constexpr std::size_t kScanBeamCount = kHeaderEnd + 8 + 8 + 4 + 4;
constexpr std::size_t kStatusCounterCount = kHeaderEnd + 1 + 4 + 4 + 4 + 2 + 8;
constexpr std::size_t kStatusFirstNameLength = kStatusCounterCount + 2;

TEST(CheckedDecodeTest, AcceptsEverySampleAndKeepsItsContent) {
  forEachSample([](const char* name, const auto& sample) {
    using T = std::decay_t<decltype(sample)>;
    const auto bytes = encode(sample);
    T decoded;
    const core::Status s = decodeCopy(bytes, &decoded);
    ASSERT_TRUE(s.isOk()) << name << ": " << s.toString();
    EXPECT_EQ(encode(decoded), bytes) << name;
    EXPECT_TRUE(validateMessage(sample).isOk()) << name;
  });
}

TEST(CheckedDecodeTest, LengthFieldOffsetsMatchTheEncodings) {
  EXPECT_EQ(encode(deltamap::testing::sampleMapTiles())[kTilesPayloadBytes + 1],
            static_cast<std::uint8_t>(1280 & 0xff));
  EXPECT_EQ(encode(deltamap::testing::sampleTileDigest())[kDigestEntryCount + 1], 320 & 0xff);
  EXPECT_EQ(encode(deltamap::testing::sampleTileRequest())[kRequestTileCount + 1], 320 & 0xff);
  EXPECT_EQ(encode(deltamap::testing::sampleLaserScan())[kScanBeamCount + 1], 401 & 0xff);
  EXPECT_EQ(encode(deltamap::testing::sampleRobotStatus())[kStatusCounterCount + 1], 64);
  EXPECT_EQ(encode(deltamap::testing::sampleRobotStatus())[kStatusFirstNameLength + 3], 49);
}

TEST(CheckedDecodeTest, RefusesEveryTruncationAsDataLoss) {
  forEachSample([](const char* name, const auto& sample) {
    using T = std::decay_t<decltype(sample)>;
    const auto bytes = encode(sample);
    T decoded;
    for (std::size_t len = 0; len < bytes.size(); ++len) {
      std::vector<std::uint8_t> truncated(bytes.begin(), bytes.begin() + len);
      const core::Status s = checkedDecode(truncated.data(), truncated.size(), &decoded);
      EXPECT_EQ(s.code(), core::StatusCode::kDataLoss) << name << " length " << len;
    }
    EXPECT_EQ(checkedDecode(nullptr, 0, &decoded).code(), core::StatusCode::kDataLoss);
  });
}

TEST(CheckedDecodeTest, RefusesTrailingBytes) {
  forEachSample([](const char* name, const auto& sample) {
    using T = std::decay_t<decltype(sample)>;
    auto bytes = encode(sample);
    bytes.push_back(0);
    T decoded;
    EXPECT_FALSE(decodeCopy(bytes, &decoded).isOk()) << name;
  });
}

TEST(CheckedDecodeTest, RefusesEveryBitFlipInTheTypeHash) {
  forEachSample([](const char* name, const auto& sample) {
    using T = std::decay_t<decltype(sample)>;
    const auto bytes = encode(sample);
    T decoded;
    for (int bit = 0; bit < 64; ++bit) {
      auto flipped = bytes;
      flipped[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
      EXPECT_EQ(decodeCopy(flipped, &decoded).code(), core::StatusCode::kDataLoss)
          << name << " bit " << bit;
    }
  });
}

template <typename T>
void expectEveryLengthBitFlipRefused(const T& sample, std::size_t offset, int width_bytes) {
  const auto bytes = encode(sample);
  T decoded;
  for (int bit = 0; bit < 8 * width_bytes; ++bit) {
    auto flipped = bytes;
    flipped[offset + bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
    EXPECT_FALSE(decodeCopy(flipped, &decoded).isOk())
        << T::getTypeName() << " offset " << offset << " bit " << bit;
  }
}

TEST(CheckedDecodeTest, RefusesEveryBitFlipInALengthField) {
  expectEveryLengthBitFlipRefused(deltamap::testing::sampleMapTiles(), kTilesTileCount, 2);
  expectEveryLengthBitFlipRefused(deltamap::testing::sampleMapTiles(), kTilesPayloadBytes, 2);
  expectEveryLengthBitFlipRefused(deltamap::testing::sampleTileDigest(), kDigestEntryCount, 2);
  expectEveryLengthBitFlipRefused(deltamap::testing::sampleTileRequest(), kRequestTileCount, 2);
  expectEveryLengthBitFlipRefused(deltamap::testing::sampleLaserScan(), kScanBeamCount, 2);
  expectEveryLengthBitFlipRefused(deltamap::testing::sampleRobotStatus(), kStatusCounterCount, 2);
  expectEveryLengthBitFlipRefused(deltamap::testing::sampleRobotStatus(), kStatusFirstNameLength,
                                  4);
}

template <typename T>
void expectAbsurdCountsRefused(const T& sample, std::size_t offset) {
  for (int count : {-1, -32768, 32767, 0x4000, 0x1000}) {
    auto bytes = encode(sample);
    writeI16(&bytes, offset, count);
    T decoded;
    const core::Status s = decodeCopy(bytes, &decoded);
    EXPECT_FALSE(s.isOk()) << T::getTypeName() << " count " << count;
    EXPECT_NE(s.code(), core::StatusCode::kInvalidArgument) << s.toString();
  }
}

TEST(CheckedDecodeTest, RefusesAbsurdArrayLengthsBeforeDecoding) {
  expectAbsurdCountsRefused(deltamap::testing::sampleMapTiles(), kTilesTileCount);
  expectAbsurdCountsRefused(deltamap::testing::sampleMapTiles(), kTilesPayloadBytes);
  expectAbsurdCountsRefused(deltamap::testing::sampleTileDigest(), kDigestEntryCount);
  expectAbsurdCountsRefused(deltamap::testing::sampleTileRequest(), kRequestTileCount);
  expectAbsurdCountsRefused(deltamap::testing::sampleLaserScan(), kScanBeamCount);
  expectAbsurdCountsRefused(deltamap::testing::sampleRobotStatus(), kStatusCounterCount);
  for (std::int64_t length : {0LL, -1LL, 0x7fffffffLL, -0x80000000LL, 50LL, 5000LL}) {
    auto bytes = encode(deltamap::testing::sampleRobotStatus());
    writeI32(&bytes, kStatusFirstNameLength, length);
    deltamap::robot_status_t decoded;
    EXPECT_FALSE(decodeCopy(bytes, &decoded).isOk()) << "name length " << length;
  }
}

TEST(CheckedDecodeTest, GeneratedDecoderAloneCannotBeTrustedWithANegativeCount) {
  // Why the pre-check exists: LCM's generated code resizes to the raw count it reads.
  auto bytes = encode(deltamap::testing::sampleLaserScan());
  writeI16(&bytes, kScanBeamCount, -1);
  deltamap::laser_scan_t raw;
  EXPECT_THROW(raw.decode(bytes.data(), 0, static_cast<int>(bytes.size())), std::length_error);
  deltamap::laser_scan_t checked;
  EXPECT_EQ(decodeCopy(bytes, &checked).code(), core::StatusCode::kDataLoss);
}

TEST(CheckedDecodeTest, SurvivesRandomCorruptionOfEveryType) {
  std::mt19937 rng(20261214);
  int refused = 0, total = 0;
  forEachSample([&](const char* name, const auto& sample) {
    using T = std::decay_t<decltype(sample)>;
    const auto bytes = encode(sample);
    T decoded;
    reserveMessage(&decoded);
    for (int trial = 0; trial < 400; ++trial) {
      auto corrupted = bytes;
      const int flips = 1 + static_cast<int>(rng() % 4);
      for (int f = 0; f < flips; ++f) {
        // Skip the hash half the time so the corruption reaches the decoder.
        const std::size_t lo = trial % 2 == 0 ? 8 : 0;
        const std::size_t pos = lo + rng() % (corrupted.size() - lo);
        corrupted[pos] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
      }
      const core::Status s = decodeCopy(corrupted, &decoded);
      ++total;
      if (!s.isOk()) {
        ++refused;
      } else {
        EXPECT_TRUE(validateMessage(decoded).isOk()) << name;
      }
    }
  });
  // Many flips land in plain value fields and stay valid; the rest must be refused, not crash.
  EXPECT_GT(refused, total / 4);
  EXPECT_LT(refused, total);
}

template <typename T, typename Mutate>
core::Status decodeMutated(T msg, Mutate mutate) {
  mutate(&msg);
  T decoded;
  return decodeCopy(encode(msg), &decoded);
}

bool refusedAsInvalid(const core::Status& s) {
  return s.code() == core::StatusCode::kInvalidArgument ||
         s.code() == core::StatusCode::kOutOfRange;
}

TEST(CheckedDecodeTest, RefusesWrongSchemaVersionAndSender) {
  using deltamap::testing::samplePose;
  EXPECT_TRUE(refusedAsInvalid(decodeMutated(samplePose(), [](deltamap::pose_t* m) {
    m->header.schema_version = deltamap::header_t::SCHEMA_VERSION + 1;
  })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(samplePose(), [](deltamap::pose_t* m) { m->header.sender_id = 256; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(samplePose(), [](deltamap::pose_t* m) { m->header.sender_id = -1; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(samplePose(), [](deltamap::pose_t* m) { m->header.seq = -5; })));
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(deltamap::testing::sampleSimClock(),
                                     [](deltamap::sim_clock_t* m) { m->header.sender_id = 3; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(deltamap::testing::sampleVelocityCommand(),
                    [](deltamap::velocity_command_t* m) { m->header.sender_id = -1; })));
  EXPECT_TRUE(decodeMutated(deltamap::testing::sampleVelocityCommand(),
                            [](deltamap::velocity_command_t* m) { m->header.sender_id = -2; })
                  .isOk());
  // A tool's map mirror asks for tiles as OPERATOR_ID; the world server never does.
  EXPECT_TRUE(
      decodeMutated(deltamap::testing::sampleTileRequest(), [](deltamap::tile_request_t* m) {
        m->header.sender_id = -2;
      }).isOk());
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(deltamap::testing::sampleTileRequest(),
                    [](deltamap::tile_request_t* m) { m->header.sender_id = -1; })));
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(deltamap::testing::sampleMapTiles(),
                                     [](deltamap::map_tiles_t* m) { m->header.sender_id = -2; })));
}

TEST(CheckedDecodeTest, RefusesNonFinitePosesAndVelocities) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  using deltamap::testing::sampleOdometry;
  using deltamap::testing::samplePose;
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(samplePose(), [&](deltamap::pose_t* m) { m->x_m = nan; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(samplePose(), [&](deltamap::pose_t* m) { m->theta_rad = 4.0; })));
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(samplePose(), [&](deltamap::pose_t* m) { m->y_m = 2e6; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(samplePose(), [&](deltamap::pose_t* m) { m->match_quality = 1.5f; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleOdometry(), [&](deltamap::odometry_t* m) { m->v_mps = inf; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleOdometry(), [&](deltamap::odometry_t* m) { m->theta_rad = nan; })));
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(deltamap::testing::sampleVelocityCommand(),
                                     [&](deltamap::velocity_command_t* m) { m->w_radps = nan; })));
  EXPECT_TRUE(refusedAsInvalid(decodeMutated(deltamap::testing::sampleBid(),
                                             [&](deltamap::bid_t* m) { m->cost_m = -1.0; })));
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(deltamap::testing::sampleAuctionCall(),
                                     [&](deltamap::auction_call_t* m) { m->goal_x_m = nan; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(deltamap::testing::sampleGoal(), [&](deltamap::goal_t* m) { m->y_m = inf; })));
  // The auction's epoch, round and queue fields (issue #14) are never negative.
  using namespace deltamap::testing;  // NOLINT
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleAuctionCall(), [](deltamap::auction_call_t* m) { m->epoch = -1; })));
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(sampleBid(), [](deltamap::bid_t* m) { m->round = -1; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleBid(), [](deltamap::bid_t* m) { m->queue_length = -2; })));
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(sampleAward(), [](deltamap::award_t* m) { m->epoch = -3; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleAwardAck(), [](deltamap::award_ack_t* m) { m->round = -1; })));
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(sampleGoal(), [](deltamap::goal_t* m) { m->epoch = -1; })));
}

TEST(CheckedDecodeTest, RefusesTilesThatDoNotFitTheMap) {
  using deltamap::map_tiles_t;
  using deltamap::testing::sampleMapTiles;
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(sampleMapTiles(), [](map_tiles_t* m) { m->tile_x[0] = 13; })));
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(sampleMapTiles(), [](map_tiles_t* m) { m->tile_y[0] = -1; })));
  // Tile column 12 of a 400-cell-wide map is 16 cells wide, not 32.
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(sampleMapTiles(), [](map_tiles_t* m) { m->tile_x[0] = 12; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleMapTiles(), [](map_tiles_t* m) { m->version[0] = -1; })));
  // Version 0 (the tile as the sender started) is valid since schema 2.
  EXPECT_TRUE(decodeMutated(sampleMapTiles(), [](map_tiles_t* m) { m->version[0] = 0; }).isOk());
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleMapTiles(), [](map_tiles_t* m) { m->tracking_state = 4; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleMapTiles(), [](map_tiles_t* m) { m->tracking_state = -1; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleMapTiles(), [](map_tiles_t* m) { m->match_quality = 1.01f; })));
  EXPECT_TRUE(refusedAsInvalid(decodeMutated(sampleMapTiles(), [](map_tiles_t* m) {
    m->match_quality = std::numeric_limits<float>::quiet_NaN();
  })));
  EXPECT_TRUE(decodeMutated(sampleMapTiles(), [](map_tiles_t* m) {
                m->tracking_state = map_tiles_t::TRACKING_POOR;
                m->match_quality = -1.0f;
              }).isOk());
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleMapTiles(), [](map_tiles_t* m) { m->encoding[0] = 7; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleMapTiles(), [](map_tiles_t* m) { m->payload[0] |= 3; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleMapTiles(), [](map_tiles_t* m) { m->geometry.resolution_m = 0.0; })));
  EXPECT_TRUE(refusedAsInvalid(decodeMutated(sampleMapTiles(), [](map_tiles_t* m) {
    m->geometry.width_cells = 65536;
    m->geometry.height_cells = 65536;
  })));
  EXPECT_TRUE(refusedAsInvalid(decodeMutated(sampleMapTiles(), [](map_tiles_t* m) {
    m->geometry.origin_yaw_rad = std::numeric_limits<double>::quiet_NaN();
  })));
  // The same tile twice in one batch.
  EXPECT_TRUE(refusedAsInvalid(decodeMutated(sampleMapTiles(), [](map_tiles_t* m) {
    m->tile_count = 2;
    m->tile_x.push_back(m->tile_x[0]);
    m->tile_y.push_back(m->tile_y[0]);
    m->width_cells.push_back(32);
    m->height_cells.push_back(32);
    m->version.push_back(1);
    m->raw_crc32.push_back(0);
    m->encoding.push_back(std::int8_t{map_tiles_t::ENCODING_ZLIB});
    m->payload_size.push_back(10);
    m->payload_bytes = static_cast<std::int16_t>(m->payload_bytes + 10);
    m->payload.resize(m->payload_bytes, 0);
  })));
}

TEST(CheckedDecodeTest, AcceptsACompressedTileBatchWithPartialEdgeTiles) {
  using deltamap::map_tiles_t;
  map_tiles_t m = deltamap::testing::sampleMapTiles();
  m.tile_count = 2;
  m.tile_x = {12, 0};
  m.tile_y = {9, 0};
  m.width_cells = {16, 32};   // 400 - 12 * 32
  m.height_cells = {16, 32};  // 304 - 9 * 32
  m.version = {1, 2};
  m.raw_crc32 = {5, 6};
  m.encoding = {map_tiles_t::ENCODING_RAW, map_tiles_t::ENCODING_ZLIB};
  m.payload_size = {16 * 16 / 4 + 16 * 16, 40};
  m.payload_bytes = static_cast<std::int16_t>(m.payload_size[0] + m.payload_size[1]);
  m.payload.assign(m.payload_bytes, 0x11);
  map_tiles_t decoded;
  const core::Status s = decodeCopy(encode(m), &decoded);
  EXPECT_TRUE(s.isOk()) << s.toString();
  m.payload_size[0] = 100;  // raw size must match the cells
  m.payload_bytes = 140;
  m.payload.assign(140, 0x11);
  EXPECT_TRUE(refusedAsInvalid(decodeCopy(encode(m), &decoded)));
}

TEST(CheckedDecodeTest, RefusesDigestRangesOutsideTheMap) {
  using deltamap::tile_digest_t;
  using deltamap::testing::sampleTileDigest;
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleTileDigest(), [](tile_digest_t* m) { m->first_tile = 800; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleTileDigest(), [](tile_digest_t* m) { m->total_tiles = 1000; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleTileDigest(), [](tile_digest_t* m) { m->versions[3] = -1; })));
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(deltamap::testing::sampleTileRequest(),
                                     [](deltamap::tile_request_t* m) { m->tile_index[0] = -3; })));
}

TEST(CheckedDecodeTest, RefusesBadScans) {
  using deltamap::laser_scan_t;
  using deltamap::testing::sampleLaserScan;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleLaserScan(), [&](laser_scan_t* m) { m->ranges_m[0] = nan; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleLaserScan(), [&](laser_scan_t* m) { m->ranges_m[5] = -1.0f; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleLaserScan(), [&](laser_scan_t* m) { m->flags[2] = 0x80; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleLaserScan(), [&](laser_scan_t* m) { m->range_max_m = 0.0f; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleLaserScan(), [&](laser_scan_t* m) { m->angle_increment_rad = 0.1; })));
  // A NaN range is fine on a flagged beam: it carries no range.
  EXPECT_TRUE(decodeMutated(sampleLaserScan(), [&](laser_scan_t* m) {
                m->ranges_m[0] = nan;
                m->flags[0] = laser_scan_t::FLAG_INVALID;
              }).isOk());
}

TEST(CheckedDecodeTest, RefusesBadStatusCounters) {
  using deltamap::robot_status_t;
  using deltamap::testing::sampleRobotStatus;
  EXPECT_TRUE(refusedAsInvalid(decodeMutated(
      sampleRobotStatus(), [](robot_status_t* m) { m->counter_name[1] = "Bad Name"; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleRobotStatus(), [](robot_status_t* m) { m->counter_name[2] = ""; })));
  EXPECT_TRUE(refusedAsInvalid(
      decodeMutated(sampleRobotStatus(), [](robot_status_t* m) { m->counter_value[0] = -1; })));
  EXPECT_TRUE(
      refusedAsInvalid(decodeMutated(sampleRobotStatus(), [](robot_status_t* m) { m->mode = 9; })));
  EXPECT_TRUE(refusedAsInvalid(decodeMutated(sampleRobotStatus(), [](robot_status_t* m) {
    m->counter_name[0] = std::string(robot_status_t::MAX_NAME_LENGTH + 1, 'a');
  })));
}

TEST(CheckedDecodeTest, ValidationComparesArraySizesWithCounts) {
  deltamap::laser_scan_t scan = deltamap::testing::sampleLaserScan();
  scan.ranges_m.pop_back();
  EXPECT_TRUE(refusedAsInvalid(validateMessage(scan)));
  deltamap::map_tiles_t tiles = deltamap::testing::sampleMapTiles();
  tiles.payload_bytes = 1000;
  EXPECT_TRUE(refusedAsInvalid(validateMessage(tiles)));
  deltamap::robot_status_t status = deltamap::testing::sampleRobotStatus();
  status.counter_value.pop_back();
  EXPECT_TRUE(refusedAsInvalid(validateMessage(status)));
}

TEST(CheckedDecodeTest, ReusesReservedStorageAndClearsEmptiedArrays) {
  deltamap::laser_scan_t scan;
  reserveMessage(&scan);
  const float* ranges = scan.ranges_m.data();
  const std::uint8_t* flags = scan.flags.data();
  ASSERT_TRUE(decodeCopy(encode(deltamap::testing::sampleLaserScan()), &scan).isOk());
  EXPECT_EQ(scan.ranges_m.data(), ranges);
  EXPECT_EQ(scan.flags.data(), flags);
  deltamap::laser_scan_t empty = deltamap::testing::sampleLaserScan();
  empty.beam_count = 0;
  empty.ranges_m.clear();
  empty.flags.clear();
  ASSERT_TRUE(decodeCopy(encode(empty), &scan).isOk());
  EXPECT_TRUE(scan.ranges_m.empty());  // not the 401 beams of the previous message
  EXPECT_EQ(scan.ranges_m.data(), ranges);

  deltamap::map_tiles_t tiles;
  reserveMessage(&tiles);
  const std::uint8_t* payload = tiles.payload.data();
  ASSERT_TRUE(decodeCopy(encode(deltamap::testing::sampleMapTiles()), &tiles).isOk());
  EXPECT_EQ(tiles.payload.data(), payload);
}

TEST(CheckedDecodeTest, DecodeCountersTallyOutcomes) {
  DecodeCounters counters;
  deltamap::pose_t pose;
  const auto good = encode(deltamap::testing::samplePose());
  counters.count(decodeCopy(good, &pose));
  counters.count(decodeCopy(std::vector<std::uint8_t>(good.begin(), good.begin() + 20), &pose));
  counters.count(decodeMutated(deltamap::testing::samplePose(),
                               [](deltamap::pose_t* m) { m->tracking_state = 9; }));
  EXPECT_EQ(counters.ok, 1u);
  EXPECT_EQ(counters.data_loss, 1u);
  EXPECT_EQ(counters.invalid, 1u);
  EXPECT_EQ(counters.failures(), 2u);
}

}  // namespace
}  // namespace deltamap::hal
