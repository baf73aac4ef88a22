#pragma once

#include <cstdint>
#include <memory>

#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "core/types/grid_geometry.h"
#include "deltamap/map_geometry_t.hpp"
#include "deltamap/map_tiles_t.hpp"
#include "hal/lcm/tile_batch.h"

// The map tile codec of map_tiles_t (lcmtypes/deltamap/map_tiles_t.lcm): a window of a grid and
// its time-map <-> the raw layout (2-bit tri-state codes, then one uint8 time value per cell)
// <-> zlib (raw when that is not smaller), with the raw layout's crc32. Decoding checks every
// size before touching memory, inflates into a bounded buffer (a tile never grows past its raw
// size: no zip bombs), verifies the crc and the codes. zlib state is reserved at construction;
// encoding and decoding never allocate.
namespace deltamap::hal {

constexpr int kTileSideCells = deltamap::map_tiles_t::TILE_SIDE_CELLS;
constexpr int kMaxRawTileBytes = deltamap::map_tiles_t::MAX_TILE_PAYLOAD_BYTES;

// Bytes of the raw layout of a tile of `cells` cells: ceil(cells / 4) codes + cells times.
constexpr int rawTileBytes(int cells) { return (cells + 3) / 4 + cells; }

// map_tiles_t::CELL_* of a tri-state cell.
std::uint8_t wireCellCode(core::CellState state);
// The rule for received cells (documented in lcmtypes/README.md): a peer's tri-state becomes
// the log-odds OccupancyGrid::fromTriState gives it: occupied -> clamp_max, free -> clamp_min,
// unknown -> 0. A received cell is as certain as the grid allows: the peer judged it, and the
// team merge decides by the time-map, not by log-odds magnitude (a tie aside).
std::int16_t logOddsOfWireCode(std::uint8_t code, const core::OccupancyGridOptions& options);

// The map_geometry_t of a grid geometry.
deltamap::map_geometry_t toWireGeometry(const core::GridGeometry& geometry);
// True when a received geometry describes exactly our cells (size, resolution, origin within
// 1e-9 m / rad, as GridGeometry::sameAs).
bool sameGeometry(const deltamap::map_geometry_t& wire, const core::GridGeometry& ours);

// Tiles along an axis of `cells` cells.
constexpr int tilesAlong(int cells) { return (cells + kTileSideCells - 1) / kTileSideCells; }
// Cell window of tile (tile_x, tile_y) of a grid, clipped at its edges.
core::CellWindow tileWindow(const core::GridGeometry& geometry, int tile_x, int tile_y);

// Writes the raw layout of `window` (at most 32 x 32 cells) of map and time-map into raw
// (capacity rawTileBytes(cells)). Returns the byte count.
int writeRawTile(const core::OccupancyGrid& map, const core::TimeMap& time_map,
                 const core::CellWindow& window, std::uint8_t* raw);

// Outcome of decoding one tile's payload.
enum class TileDecodeResult {
  kOk = 0,
  kBadSize,     // payload size impossible for the encoding and the tile's cell count
  kBadInflate,  // not a zlib stream, or it does not inflate to exactly the raw size
  kBadCrc,      // the raw layout's crc32 differs from raw_crc32
  kBadCode,     // an occupancy code 3, or unused high bits of the last code byte set
};
const char* tileDecodeResultName(TileDecodeResult result);

// Encoder and decoder with their zlib streams reserved once (not thread-safe: one per thread).
class TileCodec {
 public:
  explicit TileCodec(int compression_level = 6);
  ~TileCodec();
  TileCodec(const TileCodec&) = delete;
  TileCodec& operator=(const TileCodec&) = delete;

  // Encodes tile (tile_x, tile_y) of map and time-map: the raw layout, its crc32, and zlib
  // when that is smaller. *entry's payload points into the codec's buffer, valid until the
  // next encodeTile(). Returns false only for a tile outside the map.
  bool encodeTile(const core::OccupancyGrid& map, const core::TimeMap& time_map, int tile_x,
                  int tile_y, std::int32_t version, TileEntry* entry);
  // Encodes an already-written raw layout of a tile of `cells` cells (used by tests and tools).
  void encodeRaw(const std::uint8_t* raw, int cells, TileEntry* entry);

  // Decodes one tile of a validated batch into raw (capacity kMaxRawTileBytes): the raw
  // layout of entry.width_cells x entry.height_cells cells, checked.
  TileDecodeResult decodeTile(const TileEntry& entry, std::uint8_t* raw);

 private:
  struct Streams;
  std::unique_ptr<Streams> streams_;
  std::uint8_t raw_[kMaxRawTileBytes];
  std::uint8_t packed_[kMaxRawTileBytes + 64];
};

// The cells of a decoded raw layout as a peer tile's buffers (cells values each): log-odds by
// logOddsOfWireCode, time values as sent (0..255).
void rawToPeerCells(const std::uint8_t* raw, int cells, const core::OccupancyGridOptions& options,
                    std::int16_t* log_odds, std::uint8_t* time_quantized);
// The occupancy code (map_tiles_t::CELL_*) of cell k of a raw layout.
inline std::uint8_t rawCellCode(const std::uint8_t* raw, int k) {
  return static_cast<std::uint8_t>((raw[k / 4] >> (2 * (k % 4))) & 3);
}

}  // namespace deltamap::hal
