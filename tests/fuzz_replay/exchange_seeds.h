#pragma once

// Seeds for the map exchange fuzz body (tests/fuzz/exchange_on_message_fuzz_body.h): record
// sequences of valid messages for its 100 x 70 map, built with the real codec, so mutations
// start from messages that get past decoding.

#include <cstdint>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "hal/lcm/checked_decode.h"
#include "hal/lcm/tile_batch.h"
#include "hal/lcm/tile_codec.h"
#include "tests/fuzz/exchange_on_message_fuzz_body.h"

namespace deltamap::fuzz_replay {

using ExchangeSeed = std::vector<std::uint8_t>;

template <typename M>
void appendRecord(ExchangeSeed* seed, int channel, int advance_100ms, const M& msg) {
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(msg.getEncodedSize()));
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  seed->push_back(static_cast<std::uint8_t>(channel | (advance_100ms & 15) << 2));
  seed->push_back(static_cast<std::uint8_t>(bytes.size() >> 8));
  seed->push_back(static_cast<std::uint8_t>(bytes.size() & 0xff));
  seed->insert(seed->end(), bytes.begin(), bytes.end());
}

inline deltamap::header_t exchangeSeedHeader(int sender, std::int64_t seq) {
  deltamap::header_t h{};
  h.schema_version = deltamap::header_t::SCHEMA_VERSION;
  h.sender_id = sender;
  h.seq = seq;
  h.stamp_us = 1000 + seq;
  return h;
}

// A batch of tiles (tx, ty) of a map where the block at cells [40, 50) x [10, 20) is occupied.
inline deltamap::map_tiles_t exchangeSeedBatch(int sender, std::int64_t seq, std::int32_t version,
                                               std::int8_t tracking = 1) {
  const core::OccupancyGrid& prior = daemon::fuzzPriorMap();
  core::OccupancyGrid map(prior.geometry(), prior.options());
  map.mutableData() = prior.data();
  core::TimeMap time(prior.geometry(), core::TimeMapOptions());
  for (int y = 10; y < 20; ++y)
    for (int x = 40; x < 50; ++x) map.setLogOdds(prior.geometry().linear({x, y}), 500);
  hal::TileCodec codec;
  hal::TileBatchBuilder builder;
  builder.reset(exchangeSeedHeader(sender, seq), hal::toWireGeometry(prior.geometry()), tracking,
                0.8f);
  for (int t : {1, 3, 5}) {
    hal::TileEntry entry;
    codec.encodeTile(map, time, t % 4, t / 4, version, &entry);
    builder.add(entry);
  }
  return builder.message();
}

inline std::vector<ExchangeSeed> exchangeSeeds() {
  std::vector<ExchangeSeed> seeds;
  const deltamap::map_geometry_t geometry = hal::toWireGeometry(daemon::fuzzPriorMap().geometry());
  // A batch, then the same again (duplicate), an older one, a restart, a lost sender.
  ExchangeSeed tiles;
  appendRecord(&tiles, 0, 1, exchangeSeedBatch(3, 5, 2));
  appendRecord(&tiles, 0, 1, exchangeSeedBatch(3, 5, 2));
  appendRecord(&tiles, 0, 1, exchangeSeedBatch(3, 4, 2));
  appendRecord(&tiles, 0, 1, exchangeSeedBatch(3, 0, 1));
  appendRecord(&tiles, 0, 1, exchangeSeedBatch(2, 0, 1, 2));
  seeds.push_back(tiles);
  // A digest showing newer versions (we ask for them), then a request for our tiles.
  ExchangeSeed digest;
  deltamap::tile_digest_t d{};
  d.header = exchangeSeedHeader(3, 0);
  d.geometry = geometry;
  d.first_tile = 0;
  d.total_tiles = 12;
  d.entry_count = 12;
  d.versions = {0, 4, 0, 1, 0, 2, 0, 0, 0, 0, 0, 7};
  appendRecord(&digest, 1, 2, d);
  deltamap::tile_request_t r{};
  r.header = exchangeSeedHeader(3, 0);
  r.target_id = 0;
  r.tile_count = 3;
  r.tile_index = {0, 5, 11};
  appendRecord(&digest, 2, 15, r);
  r.header = exchangeSeedHeader(deltamap::header_t::OPERATOR_ID, 9);
  appendRecord(&digest, 2, 15, r);
  appendRecord(&digest, 0, 3, exchangeSeedBatch(3, 1, 4));
  seeds.push_back(digest);
  return seeds;
}

}  // namespace deltamap::fuzz_replay
