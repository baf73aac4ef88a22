// hal::TileCodec: map + time-map windows <-> the map_tiles_t raw layout <-> zlib, with every
// hostile payload refused before it touches memory it does not own.

#include "hal/lcm/tile_codec.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "hal/lcm/checked_decode.h"
#include "hal/lcm/tile_batch.h"
#include "tests/support/allocation_counter.h"

namespace deltamap::hal {
namespace {

using T = deltamap::map_tiles_t;

core::GridGeometry geometry(int width, int height) {
  return *core::GridGeometry::create({1.5, -2.0, 0.0}, 0.05, width, height);
}

// A map with occupied, free and unknown cells in a pattern, and a time-map with a ramp of
// values (decayed differently per cell).
struct Maps {
  explicit Maps(const core::GridGeometry& g, std::uint32_t seed = 1)
      : map(g, core::OccupancyGridOptions()), time(g, core::TimeMapOptions()) {
    std::mt19937 rng(seed);
    const core::OccupancyGridOptions& o = map.options();
    for (std::int64_t i = 0; i < g.cellCount(); ++i) {
      const int r = static_cast<int>(rng() % 10);
      map.setLogOdds(i, r < 2 ? o.clamp_max : r < 8 ? o.clamp_min : 0);
      time.setValue(i, (i % 97) / 96.0);
    }
  }
  core::OccupancyGrid map;
  core::TimeMap time;
};

// Decodes an entry and compares every cell with the source window.
void expectTileMatches(TileCodec* codec, const TileEntry& entry, const Maps& maps) {
  std::vector<std::uint8_t> raw(kMaxRawTileBytes);
  ASSERT_EQ(codec->decodeTile(entry, raw.data()), TileDecodeResult::kOk);
  const core::CellWindow w = tileWindow(maps.map.geometry(), entry.tile_x, entry.tile_y);
  ASSERT_EQ(entry.width_cells, w.width());
  ASSERT_EQ(entry.height_cells, w.height());
  const int cells = w.width() * w.height();
  std::vector<std::int16_t> log_odds(static_cast<std::size_t>(cells));
  std::vector<std::uint8_t> times(static_cast<std::size_t>(cells));
  rawToPeerCells(raw.data(), cells, maps.map.options(), log_odds.data(), times.data());
  std::vector<std::uint8_t> expected_times(static_cast<std::size_t>(cells));
  maps.time.exportQuantized(w, expected_times.data());
  int k = 0;
  for (int y = w.y0; y < w.y1; ++y) {
    for (int x = w.x0; x < w.x1; ++x, ++k) {
      const std::int64_t i = maps.map.geometry().linear({x, y});
      EXPECT_EQ(maps.map.stateOf(log_odds[static_cast<std::size_t>(k)]), maps.map.state(i))
          << x << "," << y;
      EXPECT_EQ(times[static_cast<std::size_t>(k)], expected_times[static_cast<std::size_t>(k)]);
    }
  }
}

TEST(TileCodecTest, RoundTripsFullAndEdgeTiles) {
  const Maps maps(geometry(100, 70));  // 4 x 3 tiles, the last column 4 cells, last row 6
  TileCodec codec;
  for (int ty = 0; ty < 3; ++ty) {
    for (int tx = 0; tx < 4; ++tx) {
      TileEntry entry;
      ASSERT_TRUE(codec.encodeTile(maps.map, maps.time, tx, ty, 7, &entry));
      EXPECT_EQ(entry.version, 7);
      EXPECT_GE(entry.payload_size, 1);
      EXPECT_LE(entry.payload_size, rawTileBytes(entry.width_cells * entry.height_cells));
      expectTileMatches(&codec, entry, maps);
    }
  }
  TileEntry entry;
  EXPECT_FALSE(codec.encodeTile(maps.map, maps.time, 4, 0, 1, &entry));
  EXPECT_FALSE(codec.encodeTile(maps.map, maps.time, 0, -1, 1, &entry));
}

TEST(TileCodecTest, CompressesAUniformTileAndFallsBackToRawForNoise) {
  const core::GridGeometry g = geometry(64, 32);
  core::OccupancyGrid map(g, core::OccupancyGridOptions());
  core::TimeMap time(g, core::TimeMapOptions());  // every cell 1.0
  std::mt19937 rng(5);
  for (int y = 0; y < 32; ++y) {
    for (int x = 32; x < 64; ++x) time.setValue(g.linear({x, y}), (rng() % 256) / 255.0);
  }
  TileCodec codec(9);
  TileEntry uniform, noisy;
  ASSERT_TRUE(codec.encodeTile(map, time, 0, 0, 1, &uniform));
  EXPECT_EQ(uniform.encoding, +T::ENCODING_ZLIB);
  EXPECT_LT(uniform.payload_size, 40);  // 1280 identical-ish bytes
  const std::vector<std::uint8_t> uniform_payload(uniform.payload,
                                                  uniform.payload + uniform.payload_size);
  ASSERT_TRUE(codec.encodeTile(map, time, 1, 0, 1, &noisy));
  // 1024 random time bytes do not compress below 1280 - a few: raw (or barely smaller zlib).
  EXPECT_GT(noisy.payload_size, 1024);
  EXPECT_LE(noisy.payload_size, kMaxRawTileBytes);
  if (noisy.encoding == T::ENCODING_RAW) {
    EXPECT_EQ(noisy.payload_size, kMaxRawTileBytes);
  }
  std::vector<std::uint8_t> raw(kMaxRawTileBytes);
  EXPECT_EQ(codec.decodeTile(noisy, raw.data()), TileDecodeResult::kOk);
  uniform.payload = uniform_payload.data();
  EXPECT_EQ(codec.decodeTile(uniform, raw.data()), TileDecodeResult::kOk);
}

TEST(TileCodecTest, ReceivedCellsBecomeConfidentLogOdds) {
  core::OccupancyGridOptions o;
  EXPECT_EQ(logOddsOfWireCode(T::CELL_OCCUPIED, o), o.clamp_max);
  EXPECT_EQ(logOddsOfWireCode(T::CELL_FREE, o), o.clamp_min);
  EXPECT_EQ(logOddsOfWireCode(T::CELL_UNKNOWN, o), 0);
  EXPECT_EQ(wireCellCode(core::CellState::kOccupied), +T::CELL_OCCUPIED);
  EXPECT_EQ(wireCellCode(core::CellState::kFree), +T::CELL_FREE);
  EXPECT_EQ(wireCellCode(core::CellState::kUnknown), +T::CELL_UNKNOWN);
  // And back through a grid: the same tri-state.
  core::OccupancyGrid grid(geometry(4, 4), o);
  for (std::uint8_t code : {T::CELL_OCCUPIED, T::CELL_FREE, T::CELL_UNKNOWN}) {
    EXPECT_EQ(wireCellCode(grid.stateOf(logOddsOfWireCode(code, o))), code);
  }
}

TEST(TileCodecTest, GeometryComparisonIsExact) {
  const core::GridGeometry g = geometry(100, 70);
  deltamap::map_geometry_t wire = toWireGeometry(g);
  EXPECT_TRUE(sameGeometry(wire, g));
  wire.width_cells = 101;
  EXPECT_FALSE(sameGeometry(wire, g));
  wire = toWireGeometry(g);
  wire.origin_x_m += 0.01;
  EXPECT_FALSE(sameGeometry(wire, g));
  wire = toWireGeometry(g);
  wire.resolution_m = 0.1;
  EXPECT_FALSE(sameGeometry(wire, g));
}

// A tile entry over a caller-owned payload.
TileEntry entryOver(const std::vector<std::uint8_t>& payload, std::int8_t encoding,
                    std::uint32_t crc, int width = 32, int height = 32) {
  TileEntry e;
  e.width_cells = width;
  e.height_cells = height;
  e.version = 1;
  e.raw_crc32 = crc;
  e.encoding = encoding;
  e.payload = payload.data();
  e.payload_size = static_cast<int>(payload.size());
  return e;
}

std::vector<std::uint8_t> deflateBytes(const std::vector<std::uint8_t>& in) {
  uLongf size = compressBound(static_cast<uLong>(in.size()));
  std::vector<std::uint8_t> out(size);
  EXPECT_EQ(compress2(out.data(), &size, in.data(), static_cast<uLong>(in.size()), 9), Z_OK);
  out.resize(size);
  return out;
}

std::uint32_t crcOf(const std::vector<std::uint8_t>& raw) {
  return static_cast<std::uint32_t>(crc32(0L, raw.data(), static_cast<uInt>(raw.size())));
}

TEST(TileCodecTest, RefusesHostilePayloads) {
  TileCodec codec;
  std::vector<std::uint8_t> out(kMaxRawTileBytes);
  std::vector<std::uint8_t> raw(kMaxRawTileBytes, 0);
  for (int k = 0; k < 256; ++k) raw[static_cast<std::size_t>(k)] = 0x55;  // every cell free
  const std::uint32_t crc = crcOf(raw);
  ASSERT_EQ(codec.decodeTile(entryOver(raw, T::ENCODING_RAW, crc), out.data()),
            TileDecodeResult::kOk);
  // Bad crc.
  EXPECT_EQ(codec.decodeTile(entryOver(raw, T::ENCODING_RAW, crc ^ 1), out.data()),
            TileDecodeResult::kBadCrc);
  // A raw payload of the wrong size.
  std::vector<std::uint8_t> short_raw(raw.begin(), raw.end() - 1);
  EXPECT_EQ(codec.decodeTile(entryOver(short_raw, T::ENCODING_RAW, crc), out.data()),
            TileDecodeResult::kBadSize);
  // Occupancy code 3 (with a matching crc).
  std::vector<std::uint8_t> bad_code = raw;
  bad_code[10] = 0xff;
  EXPECT_EQ(codec.decodeTile(entryOver(bad_code, T::ENCODING_RAW, crcOf(bad_code)), out.data()),
            TileDecodeResult::kBadCode);
  // Unused high bits of the last code byte: a 3 x 1 tile has 3 codes in one byte.
  std::vector<std::uint8_t> tiny = {0x15 | 0x40, 10, 20, 30};
  EXPECT_EQ(codec.decodeTile(entryOver(tiny, T::ENCODING_RAW, crcOf(tiny), 3, 1), out.data()),
            TileDecodeResult::kBadCode);
  tiny[0] = 0x15;
  EXPECT_EQ(codec.decodeTile(entryOver(tiny, T::ENCODING_RAW, crcOf(tiny), 3, 1), out.data()),
            TileDecodeResult::kOk);
  // Impossible sizes.
  EXPECT_EQ(codec.decodeTile(entryOver(raw, T::ENCODING_RAW, crc, 33, 32), out.data()),
            TileDecodeResult::kBadSize);
  EXPECT_EQ(codec.decodeTile(entryOver(raw, T::ENCODING_RAW, crc, 0, 32), out.data()),
            TileDecodeResult::kBadSize);
  EXPECT_EQ(codec.decodeTile(entryOver(raw, 5, crc), out.data()), TileDecodeResult::kBadSize);

  // zlib: good, truncated, garbage, trailing bytes, too short, too long (a bomb).
  const std::vector<std::uint8_t> packed = deflateBytes(raw);
  ASSERT_EQ(codec.decodeTile(entryOver(packed, T::ENCODING_ZLIB, crc), out.data()),
            TileDecodeResult::kOk);
  EXPECT_EQ(out, raw);
  std::vector<std::uint8_t> cut(packed.begin(), packed.end() - 3);
  EXPECT_EQ(codec.decodeTile(entryOver(cut, T::ENCODING_ZLIB, crc), out.data()),
            TileDecodeResult::kBadInflate);
  std::vector<std::uint8_t> garbage(40, 0xa7);
  EXPECT_EQ(codec.decodeTile(entryOver(garbage, T::ENCODING_ZLIB, crc), out.data()),
            TileDecodeResult::kBadInflate);
  std::vector<std::uint8_t> trailing = packed;
  trailing.push_back(0);
  EXPECT_EQ(codec.decodeTile(entryOver(trailing, T::ENCODING_ZLIB, crc), out.data()),
            TileDecodeResult::kBadInflate);
  std::vector<std::uint8_t> less(raw.begin(), raw.end() - 100);
  EXPECT_EQ(codec.decodeTile(entryOver(deflateBytes(less), T::ENCODING_ZLIB, crc), out.data()),
            TileDecodeResult::kBadInflate);
  // 16 MiB of zeros deflate to ~16 kB; the first 1.2 kB fit a payload: inflation stops at the
  // raw size and the tile is refused.
  const std::vector<std::uint8_t> bomb_source(16u << 20, 0);
  std::vector<std::uint8_t> bomb = deflateBytes(bomb_source);
  bomb.resize(1200);
  EXPECT_EQ(codec.decodeTile(entryOver(bomb, T::ENCODING_ZLIB, crc), out.data()),
            TileDecodeResult::kBadInflate);
  std::vector<std::uint8_t> tiny_zlib = {0x78, 0x9c, 0x03};
  EXPECT_EQ(codec.decodeTile(entryOver(tiny_zlib, T::ENCODING_ZLIB, crc), out.data()),
            TileDecodeResult::kBadSize);
  // The codec still works after all that.
  EXPECT_EQ(codec.decodeTile(entryOver(packed, T::ENCODING_ZLIB, crc), out.data()),
            TileDecodeResult::kOk);
}

TEST(TileCodecTest, RandomPayloadsNeverCrashAndAreRefused) {
  TileCodec codec;
  std::mt19937 rng(11);
  std::vector<std::uint8_t> out(kMaxRawTileBytes);
  int refused = 0;
  for (int i = 0; i < 2000; ++i) {
    std::vector<std::uint8_t> payload(1 + rng() % kMaxRawTileBytes);
    for (auto& b : payload) b = static_cast<std::uint8_t>(rng());
    if (i % 2 == 0 && payload.size() > 2) {
      payload[0] = 0x78;  // a zlib header, so inflate goes further
      payload[1] = 0x9c;
    }
    const TileEntry e =
        entryOver(payload, static_cast<std::int8_t>(i % 3), rng(), 1 + static_cast<int>(rng() % 32),
                  1 + static_cast<int>(rng() % 32));
    refused += codec.decodeTile(e, out.data()) != TileDecodeResult::kOk ? 1 : 0;
  }
  EXPECT_EQ(refused, 2000);
}

TEST(TileCodecTest, EncodingAndDecodingAllocateNothing) {
  const Maps maps(geometry(96, 96));
  TileCodec codec;
  std::vector<std::uint8_t> raw(kMaxRawTileBytes);
  TileBatchBuilder builder;
  deltamap::map_tiles_t decoded;
  reserveMessage(&decoded);
  std::vector<std::uint8_t> bytes(T::MAX_ENCODED_BYTES);
  // Warm up once (first calls may touch lazily initialised library state).
  TileEntry entry;
  ASSERT_TRUE(codec.encodeTile(maps.map, maps.time, 0, 0, 1, &entry));
  ASSERT_EQ(codec.decodeTile(entry, raw.data()), TileDecodeResult::kOk);
  deltamap::header_t header{};
  header.schema_version = deltamap::header_t::SCHEMA_VERSION;
  const auto round_trip = [&](int round) {
    for (int t = 0; t < 9; ++t) {
      ASSERT_TRUE(codec.encodeTile(maps.map, maps.time, t % 3, t / 3, round, &entry));
      builder.reset(header, toWireGeometry(maps.map.geometry()), T::TRACKING_OK, 0.9f);
      ASSERT_TRUE(builder.add(entry));
      const int size = builder.message().encode(bytes.data(), 0, static_cast<int>(bytes.size()));
      ASSERT_GT(size, 0);
      ASSERT_TRUE(checkedDecode(bytes.data(), static_cast<std::size_t>(size), &decoded).isOk());
      forEachTile(decoded, [&](const TileEntry& e) {
        EXPECT_EQ(codec.decodeTile(e, raw.data()), TileDecodeResult::kOk);
      });
    }
  };
  round_trip(0);  // warm-up: first calls may initialise library state
  std::int64_t allocations = 0;
  {
    testing_support::AllocationScope scope;
    for (int round = 1; round <= 20; ++round) round_trip(round);
    allocations = scope.count();
  }
  EXPECT_EQ(allocations, 0);
}

}  // namespace
}  // namespace deltamap::hal
