#include "hal/lcm/tile_batch.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "hal/lcm/checked_decode.h"
#include "tests/lcmtypes/sample_messages.h"

namespace deltamap::hal {
namespace {

using deltamap::map_tiles_t;

std::vector<std::uint8_t> encode(const map_tiles_t& msg) {
  std::vector<std::uint8_t> bytes(msg.getEncodedSize());
  EXPECT_EQ(msg.encode(bytes.data(), 0, static_cast<int>(bytes.size())),
            static_cast<int>(bytes.size()));
  return bytes;
}

// A 1024 x 1024-cell map: 32 x 32 full tiles.
deltamap::map_geometry_t squareGeometry() {
  deltamap::map_geometry_t g = deltamap::testing::sampleGeometry();
  g.width_cells = 1024;
  g.height_cells = 1024;
  return g;
}

TileEntry zlibTile(int index, const std::vector<std::uint8_t>& payload) {
  TileEntry t;
  t.tile_x = index % 32;
  t.tile_y = index / 32;
  t.width_cells = 32;
  t.height_cells = 32;
  t.version = 1 + index;
  t.raw_crc32 = 0xf0000000u + static_cast<std::uint32_t>(index);
  t.encoding = map_tiles_t::ENCODING_ZLIB;
  t.payload = payload.data();
  t.payload_size = static_cast<int>(payload.size());
  return t;
}

TEST(TileBatchBuilderTest, FillsABatchUpToTheFrameBudgetAndNoFurther) {
  TileBatchBuilder builder;
  builder.reset(deltamap::testing::sampleHeader(2, 0), squareGeometry());
  EXPECT_TRUE(builder.empty());
  EXPECT_EQ(builder.encodedSize(), builder.message().getEncodedSize());
  std::vector<std::uint8_t> payload(90, 0x5a);
  int added = 0;
  while (builder.add(zlibTile(added, payload))) {
    ++added;
    ASSERT_EQ(builder.encodedSize(), builder.message().getEncodedSize());
  }
  // 79 + n * (17 + 90) <= 1400 -> n = 12.
  EXPECT_EQ(added, 12);
  EXPECT_LE(builder.encodedSize(), static_cast<int>(map_tiles_t::MAX_ENCODED_BYTES));
  EXPECT_EQ(builder.tileCount(), 12);
  map_tiles_t decoded;
  const core::Status s =
      checkedDecode(encode(builder.message()).data(), builder.message().getEncodedSize(), &decoded);
  EXPECT_TRUE(s.isOk()) << s.toString();
}

TEST(TileBatchBuilderTest, StopsAtMaxTilesForTinyTiles) {
  TileBatchBuilder builder;
  builder.reset(deltamap::testing::sampleHeader(2, 1), squareGeometry());
  std::vector<std::uint8_t> payload(2, 0x01);
  int added = 0;
  while (builder.add(zlibTile(added, payload))) ++added;
  EXPECT_EQ(added, static_cast<int>(map_tiles_t::MAX_TILES));
  EXPECT_LE(builder.encodedSize(), static_cast<int>(map_tiles_t::MAX_ENCODED_BYTES));
}

TEST(TileBatchBuilderTest, AFullRawTileFitsAloneAndASecondDoesNot) {
  const map_tiles_t sample = deltamap::testing::sampleMapTiles();
  TileBatchBuilder builder;
  builder.reset(sample.header, sample.geometry, sample.tracking_state, sample.match_quality);
  TileEntry raw;
  raw.tile_x = 2;
  raw.tile_y = 5;
  raw.width_cells = 32;
  raw.height_cells = 32;
  raw.version = 17;
  raw.raw_crc32 = 0x89abcdefu;
  raw.encoding = map_tiles_t::ENCODING_RAW;
  raw.payload = sample.payload.data();
  raw.payload_size = sample.payload_bytes;
  ASSERT_TRUE(builder.add(raw));
  EXPECT_EQ(encode(builder.message()), encode(sample));
  raw.tile_x = 3;
  EXPECT_FALSE(builder.add(raw));
  EXPECT_EQ(builder.tileCount(), 1);
}

TEST(TileBatchBuilderTest, RefusesBadPayloadSizes) {
  TileBatchBuilder builder;
  builder.reset(deltamap::testing::sampleHeader(2, 2), squareGeometry());
  std::vector<std::uint8_t> big(map_tiles_t::MAX_TILE_PAYLOAD_BYTES + 1, 0);
  EXPECT_FALSE(builder.add(zlibTile(0, big)));
  std::vector<std::uint8_t> none;
  EXPECT_FALSE(builder.add(zlibTile(0, none)));
  EXPECT_TRUE(builder.empty());
}

TEST(TileBatchBuilderTest, ResetReusesStorage) {
  TileBatchBuilder builder;
  std::vector<std::uint8_t> payload(100, 7);
  builder.reset(deltamap::testing::sampleHeader(2, 3), squareGeometry());
  const std::uint8_t* storage = builder.message().payload.data();
  for (int round = 0; round < 3; ++round) {
    builder.reset(deltamap::testing::sampleHeader(2, 4 + round), squareGeometry());
    int added = 0;
    while (builder.add(zlibTile(added, payload))) ++added;
    EXPECT_GT(added, 0);
    EXPECT_EQ(builder.message().payload.data(), storage);
  }
}

TEST(TileBatchBuilderTest, ForEachTileWalksPayloadsInOrder) {
  TileBatchBuilder builder;
  builder.reset(deltamap::testing::sampleHeader(2, 9), squareGeometry());
  std::vector<std::uint8_t> a(10, 1), b(20, 2), c(5, 3);
  ASSERT_TRUE(builder.add(zlibTile(0, a)));
  ASSERT_TRUE(builder.add(zlibTile(1, b)));
  ASSERT_TRUE(builder.add(zlibTile(33, c)));
  map_tiles_t decoded;
  ASSERT_TRUE(
      checkedDecode(encode(builder.message()).data(), builder.encodedSize(), &decoded).isOk());
  std::vector<int> sizes, first_bytes, xs, ys;
  std::vector<std::uint32_t> crcs;
  forEachTile(decoded, [&](const TileEntry& t) {
    sizes.push_back(t.payload_size);
    first_bytes.push_back(t.payload[0]);
    xs.push_back(t.tile_x);
    ys.push_back(t.tile_y);
    crcs.push_back(t.raw_crc32);
  });
  EXPECT_EQ(sizes, (std::vector<int>{10, 20, 5}));
  EXPECT_EQ(first_bytes, (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(xs, (std::vector<int>{0, 1, 1}));
  EXPECT_EQ(ys, (std::vector<int>{0, 0, 1}));
  EXPECT_EQ(crcs[2], 0xf0000000u + 33u);
}

}  // namespace
}  // namespace deltamap::hal
