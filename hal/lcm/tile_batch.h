#pragma once

#include <cstdint>

#include "deltamap/header_t.hpp"
#include "deltamap/map_geometry_t.hpp"
#include "deltamap/map_tiles_t.hpp"

namespace deltamap::hal {

// One tile of a map_tiles_t batch (see lcmtypes/deltamap/map_tiles_t.lcm for the layout).
struct TileEntry {
  int tile_x = 0;
  int tile_y = 0;
  int width_cells = 0;
  int height_cells = 0;
  std::int32_t version = 0;
  std::uint32_t raw_crc32 = 0;  // zlib crc32 of the raw layout
  std::int8_t encoding = deltamap::map_tiles_t::ENCODING_RAW;
  const std::uint8_t* payload = nullptr;
  int payload_size = 0;
};

// Packs tiles into one map_tiles_t whose encoding never exceeds MAX_ENCODED_BYTES (one
// Ethernet frame) nor MAX_TILES tiles. Storage is reserved at construction; reset() and add()
// never allocate.
class TileBatchBuilder {
 public:
  TileBatchBuilder();
  // Starts an empty batch with this header, map geometry and sender tracking state
  // (map_tiles_t::TRACKING_*, match quality in [0, 1] or -1).
  void reset(const deltamap::header_t& header, const deltamap::map_geometry_t& geometry,
             std::int8_t tracking_state = deltamap::map_tiles_t::TRACKING_UNINITIALIZED,
             float match_quality = -1.0f);
  // Appends the tile when it fits; returns false and leaves the batch unchanged when the batch
  // is full or the payload size is outside 1..MAX_TILE_PAYLOAD_BYTES.
  bool add(const TileEntry& tile);
  int tileCount() const { return message_.tile_count; }
  bool empty() const { return message_.tile_count == 0; }
  // Encoded size of the batch so far (hash included), equal to message().getEncodedSize().
  int encodedSize() const { return encoded_size_; }
  const deltamap::map_tiles_t& message() const { return message_; }

 private:
  deltamap::map_tiles_t message_{};
  int encoded_size_ = 0;
};

// Bytes a batch's fixed part takes (hash, header, geometry, tracking state and quality, the two
// counts), and each tile's share of the parallel arrays besides its payload.
constexpr int kTileBatchFixedBytes = 8 + 22 + 40 + 1 + 4 + 2 + 2;
constexpr int kTileBatchPerTileBytes = 2 + 2 + 1 + 1 + 4 + 4 + 1 + 2;

// Calls f(const TileEntry&) for each tile of a validated batch, payloads pointing into msg.
template <typename F>
void forEachTile(const deltamap::map_tiles_t& msg, F&& f) {
  int offset = 0;
  for (int i = 0; i < msg.tile_count; ++i) {
    TileEntry tile;
    tile.tile_x = msg.tile_x[i];
    tile.tile_y = msg.tile_y[i];
    tile.width_cells = msg.width_cells[i];
    tile.height_cells = msg.height_cells[i];
    tile.version = msg.version[i];
    tile.raw_crc32 = static_cast<std::uint32_t>(msg.raw_crc32[i]);
    tile.encoding = msg.encoding[i];
    tile.payload = msg.payload.data() + offset;
    tile.payload_size = msg.payload_size[i];
    offset += tile.payload_size;
    f(static_cast<const TileEntry&>(tile));
  }
}

}  // namespace deltamap::hal
