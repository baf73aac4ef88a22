#include "hal/lcm/tile_codec.h"

#include <zlib.h>

#include <algorithm>
#include <cstring>

#include "core/common/check.h"

namespace deltamap::hal {

using T = deltamap::map_tiles_t;

std::uint8_t wireCellCode(core::CellState state) {
  switch (state) {
    case core::CellState::kFree:
      return T::CELL_FREE;
    case core::CellState::kOccupied:
      return T::CELL_OCCUPIED;
    case core::CellState::kUnknown:
      return T::CELL_UNKNOWN;
  }
  return T::CELL_UNKNOWN;
}

std::int16_t logOddsOfWireCode(std::uint8_t code, const core::OccupancyGridOptions& options) {
  if (code == T::CELL_OCCUPIED) return options.clamp_max;
  if (code == T::CELL_FREE) return options.clamp_min;
  return 0;
}

deltamap::map_geometry_t toWireGeometry(const core::GridGeometry& geometry) {
  deltamap::map_geometry_t g{};
  g.origin_x_m = geometry.origin().x_m;
  g.origin_y_m = geometry.origin().y_m;
  g.origin_yaw_rad = geometry.origin().theta_rad;
  g.resolution_m = geometry.resolution();
  g.width_cells = geometry.width();
  g.height_cells = geometry.height();
  return g;
}

bool sameGeometry(const deltamap::map_geometry_t& wire, const core::GridGeometry& ours) {
  if (wire.width_cells != ours.width() || wire.height_cells != ours.height()) return false;
  const core::Result<core::GridGeometry> theirs =
      core::GridGeometry::create({wire.origin_x_m, wire.origin_y_m, wire.origin_yaw_rad},
                                 wire.resolution_m, wire.width_cells, wire.height_cells);
  return theirs.isOk() && theirs->sameAs(ours);
}

core::CellWindow tileWindow(const core::GridGeometry& geometry, int tile_x, int tile_y) {
  const int x0 = tile_x * kTileSideCells, y0 = tile_y * kTileSideCells;
  return {x0, y0, std::min(geometry.width(), x0 + kTileSideCells),
          std::min(geometry.height(), y0 + kTileSideCells)};
}

int writeRawTile(const core::OccupancyGrid& map, const core::TimeMap& time_map,
                 const core::CellWindow& window, std::uint8_t* raw) {
  const int cells = window.width() * window.height();
  DELTAMAP_CHECK(cells > 0 && cells <= kTileSideCells * kTileSideCells);
  const int code_bytes = (cells + 3) / 4;
  std::memset(raw, 0, static_cast<std::size_t>(code_bytes));
  const int width = map.geometry().width();
  int k = 0;
  for (int y = window.y0; y < window.y1; ++y) {
    for (int x = window.x0; x < window.x1; ++x, ++k) {
      const std::uint8_t code = wireCellCode(map.state(static_cast<std::int64_t>(y) * width + x));
      raw[k / 4] = static_cast<std::uint8_t>(raw[k / 4] | code << (2 * (k % 4)));
    }
  }
  time_map.exportQuantized(window, raw + code_bytes);
  return code_bytes + cells;
}

const char* tileDecodeResultName(TileDecodeResult result) {
  switch (result) {
    case TileDecodeResult::kOk:
      return "ok";
    case TileDecodeResult::kBadSize:
      return "bad_size";
    case TileDecodeResult::kBadInflate:
      return "bad_inflate";
    case TileDecodeResult::kBadCrc:
      return "bad_crc";
    case TileDecodeResult::kBadCode:
      return "bad_code";
  }
  return "unknown";
}

struct TileCodec::Streams {
  z_stream deflater{};
  z_stream inflater{};
  bool deflater_ok = false;
  bool inflater_ok = false;
};

TileCodec::TileCodec(int compression_level) : streams_(std::make_unique<Streams>()) {
  DELTAMAP_CHECK(compression_level >= 1 && compression_level <= 9);
  std::memset(raw_, 0, sizeof(raw_));
  std::memset(packed_, 0, sizeof(packed_));
  streams_->deflater_ok = deflateInit2(&streams_->deflater, compression_level, Z_DEFLATED, 15, 8,
                                       Z_DEFAULT_STRATEGY) == Z_OK;
  streams_->inflater_ok = inflateInit2(&streams_->inflater, 15) == Z_OK;
  DELTAMAP_CHECK(streams_->deflater_ok && streams_->inflater_ok);
  // Warm-up: zlib allocates the inflate window on the first call that leaves the stream
  // unfinished; do that here, so no decode ever allocates.
  z_stream& d = streams_->deflater;
  d.next_in = raw_;
  d.avail_in = 64;
  d.next_out = packed_;
  d.avail_out = sizeof(packed_);
  DELTAMAP_CHECK(deflate(&d, Z_FINISH) == Z_STREAM_END);
  const uInt packed_size = static_cast<uInt>(d.total_out);
  deflateReset(&d);
  z_stream& i = streams_->inflater;
  std::uint8_t out[64];
  i.next_in = packed_;
  i.avail_in = packed_size;
  i.next_out = out;
  i.avail_out = 8;
  inflate(&i, Z_NO_FLUSH);
  inflateReset(&i);
}

TileCodec::~TileCodec() {
  if (streams_->deflater_ok) deflateEnd(&streams_->deflater);
  if (streams_->inflater_ok) inflateEnd(&streams_->inflater);
}

bool TileCodec::encodeTile(const core::OccupancyGrid& map, const core::TimeMap& time_map,
                           int tile_x, int tile_y, std::int32_t version, TileEntry* entry) {
  const core::GridGeometry& g = map.geometry();
  if (tile_x < 0 || tile_y < 0 || tile_x >= tilesAlong(g.width()) ||
      tile_y >= tilesAlong(g.height())) {
    return false;
  }
  const core::CellWindow w = tileWindow(g, tile_x, tile_y);
  const int cells = w.width() * w.height();
  writeRawTile(map, time_map, w, raw_);
  entry->tile_x = tile_x;
  entry->tile_y = tile_y;
  entry->width_cells = w.width();
  entry->height_cells = w.height();
  entry->version = version;
  encodeRaw(raw_, cells, entry);
  return true;
}

void TileCodec::encodeRaw(const std::uint8_t* raw, int cells, TileEntry* entry) {
  const int raw_size = rawTileBytes(cells);
  DELTAMAP_CHECK(raw_size >= 1 && raw_size <= kMaxRawTileBytes);
  if (raw != raw_) std::memcpy(raw_, raw, static_cast<std::size_t>(raw_size));
  entry->raw_crc32 = static_cast<std::uint32_t>(crc32(0L, raw_, static_cast<uInt>(raw_size)));
  z_stream& d = streams_->deflater;
  deflateReset(&d);
  d.next_in = raw_;
  d.avail_in = static_cast<uInt>(raw_size);
  d.next_out = packed_;
  d.avail_out = static_cast<uInt>(raw_size - 1);  // only a smaller result is worth sending
  const int rc = deflate(&d, Z_FINISH);
  if (rc == Z_STREAM_END && d.total_out >= 1 && static_cast<int>(d.total_out) < raw_size) {
    entry->encoding = T::ENCODING_ZLIB;
    entry->payload = packed_;
    entry->payload_size = static_cast<int>(d.total_out);
  } else {
    entry->encoding = T::ENCODING_RAW;
    entry->payload = raw_;
    entry->payload_size = raw_size;
  }
}

TileDecodeResult TileCodec::decodeTile(const TileEntry& entry, std::uint8_t* raw) {
  if (entry.width_cells < 1 || entry.width_cells > kTileSideCells || entry.height_cells < 1 ||
      entry.height_cells > kTileSideCells || entry.payload == nullptr || entry.payload_size < 1 ||
      entry.payload_size > kMaxRawTileBytes) {
    return TileDecodeResult::kBadSize;
  }
  const int cells = entry.width_cells * entry.height_cells;
  const int raw_size = rawTileBytes(cells);
  if (entry.encoding == T::ENCODING_RAW) {
    if (entry.payload_size != raw_size) return TileDecodeResult::kBadSize;
    std::memcpy(raw, entry.payload, static_cast<std::size_t>(raw_size));
  } else if (entry.encoding == T::ENCODING_ZLIB) {
    // A zlib stream is at least 8 bytes (2 header, 2 empty block, 4 adler); the output is
    // bounded by the raw size: inflating stops there, whatever the stream claims.
    if (entry.payload_size < 8) {
      return TileDecodeResult::kBadSize;
    }
    z_stream& i = streams_->inflater;
    inflateReset(&i);
    i.next_in = const_cast<Bytef*>(entry.payload);
    i.avail_in = static_cast<uInt>(entry.payload_size);
    i.next_out = raw;
    i.avail_out = static_cast<uInt>(raw_size);
    const int rc = inflate(&i, Z_FINISH);
    const bool exact = rc == Z_STREAM_END && i.avail_out == 0 && i.avail_in == 0;
    inflateReset(&i);
    if (!exact) return TileDecodeResult::kBadInflate;
  } else {
    return TileDecodeResult::kBadSize;
  }
  if (static_cast<std::uint32_t>(crc32(0L, raw, static_cast<uInt>(raw_size))) != entry.raw_crc32) {
    return TileDecodeResult::kBadCrc;
  }
  for (int k = 0; k < cells; ++k) {
    if (rawCellCode(raw, k) == 3) return TileDecodeResult::kBadCode;
  }
  if (cells % 4 != 0 && (raw[cells / 4] >> (2 * (cells % 4))) != 0) {
    return TileDecodeResult::kBadCode;
  }
  return TileDecodeResult::kOk;
}

void rawToPeerCells(const std::uint8_t* raw, int cells, const core::OccupancyGridOptions& options,
                    std::int16_t* log_odds, std::uint8_t* time_quantized) {
  const std::int16_t by_code[4] = {logOddsOfWireCode(T::CELL_UNKNOWN, options),
                                   logOddsOfWireCode(T::CELL_FREE, options),
                                   logOddsOfWireCode(T::CELL_OCCUPIED, options), 0};
  for (int k = 0; k < cells; ++k) log_odds[k] = by_code[rawCellCode(raw, k)];
  std::memcpy(time_quantized, raw + (cells + 3) / 4, static_cast<std::size_t>(cells));
}

}  // namespace deltamap::hal
