#include "simulator/world_server/truth_tiles.h"

#include <algorithm>
#include <cstring>

#include "deltamap/header_t.hpp"
#include "hal/lcm/checked_decode.h"

namespace deltamap::sim {

TruthTilePublisher::TruthTilePublisher(::lcm::LCM* lcm, const std::string& channel,
                                       const core::GridGeometry& geometry)
    : publisher_(lcm, channel, deltamap::map_tiles_t::MAX_ENCODED_BYTES + 64),
      geometry_(geometry),
      wire_geometry_(hal::toWireGeometry(geometry)),
      tiles_x_(hal::tilesAlong(geometry.width())),
      tiles_y_(hal::tilesAlong(geometry.height())),
      versions_(static_cast<std::size_t>(tiles_x_) * tiles_y_, 0),
      dirty_(versions_.size(), 0),
      codec_(std::make_unique<hal::TileCodec>()) {}

void TruthTilePublisher::markChanged(const core::CellWindow& window) {
  const int x0 = std::max(0, window.x0) / hal::kTileSideCells;
  const int y0 = std::max(0, window.y0) / hal::kTileSideCells;
  const int x1 =
      std::min(tiles_x_ - 1, (std::min(window.x1, geometry_.width()) - 1) / hal::kTileSideCells);
  const int y1 =
      std::min(tiles_y_ - 1, (std::min(window.y1, geometry_.height()) - 1) / hal::kTileSideCells);
  for (int ty = y0; ty <= y1; ++ty) {
    for (int tx = x0; tx <= x1; ++tx) {
      const int t = ty * tiles_x_ + tx;
      if (dirty_[t] == 0) ++versions_[t];  // one version per publish, however many changes
      dirty_[t] = 1;
    }
  }
}

void TruthTilePublisher::flush() {
  if (builder_.empty()) return;
  if (publisher_.publish(builder_.message()).isOk()) {
    ++batches_;
    bytes_ += static_cast<std::uint64_t>(builder_.encodedSize());
  } else {
    ++errors_;
  }
}

int TruthTilePublisher::publish(const core::TriStateGrid& truth, core::TimestampUs stamp_us,
                                bool all) {
  const std::uint64_t before = batches_;
  deltamap::header_t header{};
  header.schema_version = deltamap::header_t::SCHEMA_VERSION;
  header.sender_id = deltamap::header_t::WORLD_SERVER_ID;
  header.stamp_us = stamp_us;
  bool open = false;
  for (int ty = 0; ty < tiles_y_; ++ty) {
    for (int tx = 0; tx < tiles_x_; ++tx) {
      const int t = ty * tiles_x_ + tx;
      if (!all && dirty_[t] == 0) continue;
      dirty_[t] = 0;
      const core::CellWindow w = hal::tileWindow(geometry_, tx, ty);
      const int cells = w.width() * w.height();
      // Raw layout: 2-bit codes (LSB first), then the time value 255 ("observed now") per cell.
      const int code_bytes = (cells + 3) / 4;
      std::memset(raw_, 0, static_cast<std::size_t>(code_bytes));
      int k = 0;
      for (int cy = w.y0; cy < w.y1; ++cy) {
        for (int cx = w.x0; cx < w.x1; ++cx, ++k) {
          const auto state = static_cast<core::CellState>(truth.cells[geometry_.linear({cx, cy})]);
          raw_[k / 4] |= static_cast<std::uint8_t>(hal::wireCellCode(state) << (2 * (k % 4)));
        }
      }
      std::memset(raw_ + code_bytes, 255, static_cast<std::size_t>(cells));
      hal::TileEntry entry;
      codec_->encodeRaw(raw_, cells, &entry);
      entry.tile_x = tx;
      entry.tile_y = ty;
      entry.width_cells = w.width();
      entry.height_cells = w.height();
      entry.version = versions_[t];
      if (open && builder_.add(entry)) continue;
      if (open) flush();
      header.seq = publisher_.nextSeq();
      builder_.reset(header, wire_geometry_, deltamap::map_tiles_t::TRACKING_OK, 1.0f);
      open = true;
      builder_.add(entry);  // one tile always fits (one raw tile <= MAX_ENCODED_BYTES)
    }
  }
  if (open) flush();
  return static_cast<int>(batches_ - before);
}

// ---------------------------------------------------------------------------------------------
core::Status checkedDecodeTruthTiles(const std::uint8_t* data, std::size_t size,
                                     deltamap::map_tiles_t* msg,
                                     std::vector<std::uint8_t>* scratch) {
  // LCM layout: 8-byte type hash, then header_t: int16 schema_version, int32 sender_id (big
  // endian). The robots' checked decoder admits robot senders only, so the world server's
  // batches are checked as robot 0's and their sender restored.
  constexpr std::size_t kSenderOffset = 8 + 2;
  if (size < kSenderOffset + 4) {
    return core::Status(core::StatusCode::kDataLoss, "truth tiles: truncated");
  }
  if (size > hal::kMaxEncodedMessageBytes) {
    return core::Status(core::StatusCode::kOutOfRange, "truth tiles: too large");
  }
  const std::uint8_t* s = data + kSenderOffset;
  const std::int32_t sender = static_cast<std::int32_t>(
      static_cast<std::uint32_t>(s[0]) << 24 | static_cast<std::uint32_t>(s[1]) << 16 |
      static_cast<std::uint32_t>(s[2]) << 8 | s[3]);
  if (sender != deltamap::header_t::WORLD_SERVER_ID) {
    return core::invalidArgument("truth tiles: sender is not the world server");
  }
  scratch->assign(data, data + size);
  std::memset(scratch->data() + kSenderOffset, 0, 4);
  const core::Status status = hal::checkedDecode(scratch->data(), scratch->size(), msg);
  msg->header.sender_id = deltamap::header_t::WORLD_SERVER_ID;
  return status;
}

TruthMapMirror::TruthMapMirror()
    : codec_(std::make_unique<hal::TileCodec>()), raw_(hal::kMaxRawTileBytes) {}
TruthMapMirror::~TruthMapMirror() = default;

core::Status TruthMapMirror::apply(const deltamap::map_tiles_t& batch) {
  const deltamap::map_geometry_t& g = batch.geometry;
  if (!has_geometry_ || !hal::sameGeometry(g, grid_.geometry)) {
    auto geometry = core::GridGeometry::create({g.origin_x_m, g.origin_y_m, g.origin_yaw_rad},
                                               g.resolution_m, g.width_cells, g.height_cells);
    if (!geometry) return geometry.status();
    grid_.geometry = *geometry;
    grid_.cells.assign(static_cast<std::size_t>(geometry->cellCount()),
                       static_cast<std::uint8_t>(core::CellState::kUnknown));
    versions_.assign(
        static_cast<std::size_t>(hal::tilesAlong(g.width_cells)) * hal::tilesAlong(g.height_cells),
        -1);
    tiles_received_ = 0;
    has_geometry_ = true;
    ++change_count_;
  }
  const int tiles_x = hal::tilesAlong(g.width_cells);
  core::Status status = core::Status::ok();
  hal::forEachTile(batch, [&](const hal::TileEntry& tile) {
    const hal::TileDecodeResult r = codec_->decodeTile(tile, raw_.data());
    if (r != hal::TileDecodeResult::kOk) {
      status = core::Status(core::StatusCode::kDataLoss,
                            std::string("truth tile: ") + hal::tileDecodeResultName(r));
      return;
    }
    const core::CellWindow w = hal::tileWindow(grid_.geometry, tile.tile_x, tile.tile_y);
    int k = 0;
    bool changed = false;
    for (int cy = w.y0; cy < w.y1; ++cy) {
      for (int cx = w.x0; cx < w.x1; ++cx, ++k) {
        const std::uint8_t code = hal::rawCellCode(raw_.data(), k);
        const core::CellState state =
            code == deltamap::map_tiles_t::CELL_OCCUPIED ? core::CellState::kOccupied
            : code == deltamap::map_tiles_t::CELL_FREE   ? core::CellState::kFree
                                                         : core::CellState::kUnknown;
        std::uint8_t& cell = grid_.cells[grid_.geometry.linear({cx, cy})];
        changed |= cell != static_cast<std::uint8_t>(state);
        cell = static_cast<std::uint8_t>(state);
      }
    }
    std::int32_t& version =
        versions_[static_cast<std::size_t>(tile.tile_y) * tiles_x + tile.tile_x];
    if (version < 0) ++tiles_received_;
    version = tile.version;
    if (changed) ++change_count_;
  });
  return status;
}

}  // namespace deltamap::sim
