#pragma once

#include <lcm/lcm-cpp.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"
#include "core/types/status.h"
#include "core/types/time.h"
#include "deltamap/map_tiles_t.hpp"
#include "hal/lcm/lcm_link.h"
#include "hal/lcm/tile_batch.h"
#include "hal/lcm/tile_codec.h"

namespace deltamap::sim {

// Publishes the simulator's ground truth (a tri-state grid with no unknown cells) as ordinary
// map_tiles_t batches from header_t::WORLD_SERVER_ID (truth_channels.h, <prefix>_TRUTH_TILES):
// every cell's true state and time value 255, the tiles a forklift change touched at once
// (their version + 1) and, on a refresh, every tile, so a monitor that starts late or missed a
// datagram has the whole truth within one refresh period. Each batch fits one Ethernet frame
// (TileBatchBuilder). Buffers are reserved at construction; publishing allocates nothing.
class TruthTilePublisher {
 public:
  TruthTilePublisher(::lcm::LCM* lcm, const std::string& channel,
                     const core::GridGeometry& geometry);

  // Marks the tiles overlapping a window of cells changed (version + 1, sent at the next
  // publish()).
  void markChanged(const core::CellWindow& window);
  // Publishes the changed tiles (every tile when `all`) of truth, stamped stamp_us (simulated
  // time). Returns the number of batches published; failed publishes are counted in errors().
  int publish(const core::TriStateGrid& truth, core::TimestampUs stamp_us, bool all);

  int tileCount() const { return tiles_x_ * tiles_y_; }
  std::int32_t version(int tile) const { return versions_[tile]; }
  std::uint64_t batches() const { return batches_; }
  std::uint64_t bytes() const { return bytes_; }
  std::uint64_t errors() const { return errors_; }

 private:
  void flush();

  hal::RawPublisher publisher_;
  core::GridGeometry geometry_;
  deltamap::map_geometry_t wire_geometry_{};
  int tiles_x_ = 0;
  int tiles_y_ = 0;
  std::vector<std::int32_t> versions_;
  std::vector<std::uint8_t> dirty_;
  std::unique_ptr<hal::TileCodec> codec_;
  hal::TileBatchBuilder builder_;
  std::uint8_t raw_[hal::kMaxRawTileBytes];
  std::uint64_t batches_ = 0;
  std::uint64_t bytes_ = 0;
  std::uint64_t errors_ = 0;
};

// Checked decoding of a truth batch: every check of hal::checkedDecode (lengths and counts before
// memory is touched, geometry, tiles, payload sizes), except that the sender must be
// header_t::WORLD_SERVER_ID where the robots' decoder admits robot ids only. scratch holds a
// copy of the bytes (grown once to the largest batch).
core::Status checkedDecodeTruthTiles(const std::uint8_t* data, std::size_t size,
                                     deltamap::map_tiles_t* msg,
                                     std::vector<std::uint8_t>* scratch);

// The receiving side for monitors: the ground truth rebuilt from truth batches.
class TruthMapMirror {
 public:
  TruthMapMirror();
  ~TruthMapMirror();
  // Takes the tiles of a decoded batch (checkedDecodeTruthTiles). The first batch sets the
  // geometry; a batch of another geometry restarts the mirror (the world server restarted with
  // another world). Errors: a tile that does not decode (nothing of it is taken).
  core::Status apply(const deltamap::map_tiles_t& batch);
  // False until a first batch arrived.
  bool hasGeometry() const { return has_geometry_; }
  // The truth as received (unknown where no tile arrived yet).
  const core::TriStateGrid& grid() const { return grid_; }
  int tilesReceived() const { return tiles_received_; }
  int tileCount() const { return static_cast<int>(versions_.size()); }
  // Bumped whenever a cell changed.
  std::uint64_t changeCount() const { return change_count_; }

 private:
  bool has_geometry_ = false;
  core::TriStateGrid grid_;
  std::vector<std::int32_t> versions_;  // -1: not received
  int tiles_received_ = 0;
  std::uint64_t change_count_ = 0;
  std::unique_ptr<hal::TileCodec> codec_;
  std::vector<std::uint8_t> raw_;
};

}  // namespace deltamap::sim
