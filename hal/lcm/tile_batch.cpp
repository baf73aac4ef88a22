#include "hal/lcm/tile_batch.h"

#include "hal/lcm/checked_decode.h"

namespace deltamap::hal {

TileBatchBuilder::TileBatchBuilder() {
  reserveMessage(&message_);
  reset(deltamap::header_t{}, deltamap::map_geometry_t{});
}

void TileBatchBuilder::reset(const deltamap::header_t& header,
                             const deltamap::map_geometry_t& geometry, std::int8_t tracking_state,
                             float match_quality) {
  message_.header = header;
  message_.geometry = geometry;
  message_.tracking_state = tracking_state;
  message_.match_quality = match_quality;
  message_.tile_count = 0;
  message_.tile_x.clear();
  message_.tile_y.clear();
  message_.width_cells.clear();
  message_.height_cells.clear();
  message_.version.clear();
  message_.raw_crc32.clear();
  message_.encoding.clear();
  message_.payload_size.clear();
  message_.payload_bytes = 0;
  message_.payload.clear();
  encoded_size_ = kTileBatchFixedBytes;
}

bool TileBatchBuilder::add(const TileEntry& tile) {
  using T = deltamap::map_tiles_t;
  if (tile.payload == nullptr || tile.payload_size < 1 ||
      tile.payload_size > T::MAX_TILE_PAYLOAD_BYTES || message_.tile_count >= T::MAX_TILES) {
    return false;
  }
  const int grown = encoded_size_ + kTileBatchPerTileBytes + tile.payload_size;
  if (grown > T::MAX_ENCODED_BYTES) return false;
  message_.tile_x.push_back(static_cast<std::int16_t>(tile.tile_x));
  message_.tile_y.push_back(static_cast<std::int16_t>(tile.tile_y));
  message_.width_cells.push_back(static_cast<std::int8_t>(tile.width_cells));
  message_.height_cells.push_back(static_cast<std::int8_t>(tile.height_cells));
  message_.version.push_back(tile.version);
  message_.raw_crc32.push_back(static_cast<std::int32_t>(tile.raw_crc32));
  message_.encoding.push_back(tile.encoding);
  message_.payload_size.push_back(static_cast<std::int16_t>(tile.payload_size));
  message_.payload.insert(message_.payload.end(), tile.payload, tile.payload + tile.payload_size);
  message_.payload_bytes = static_cast<std::int16_t>(message_.payload_bytes + tile.payload_size);
  ++message_.tile_count;
  encoded_size_ = grown;
  return true;
}

}  // namespace deltamap::hal
