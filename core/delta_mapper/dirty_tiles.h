#pragma once

#include <cstdint>
#include <vector>

#include "core/types/grid_geometry.h"

namespace deltamap::core {

// Tracks which square tiles of a grid changed since the last dispatch, with a version counter
// per tile (STYLE.md habit 8: dirty regions; the exchange sends only changed tiles).
class DirtyTiles {
 public:
  DirtyTiles(const GridGeometry& geometry, int tile_size_cells);

  int tileSize() const { return tile_size_; }
  int tilesX() const { return tiles_x_; }
  int tilesY() const { return tiles_y_; }
  int tileCount() const { return tiles_x_ * tiles_y_; }
  // Cell window of tile t (clipped at the grid's edge).
  CellWindow tileWindow(int tile) const;

  // Marks every tile overlapping the window dirty and bumps its version.
  void markWindow(const CellWindow& window);
  // Dirty tiles in increasing order, written into out (capacity tileCount()); returns the count.
  int collectDirty(int* out, int capacity) const;
  void clearDirty();
  bool isDirty(int tile) const { return dirty_[static_cast<std::size_t>(tile)] != 0; }
  std::uint32_t version(int tile) const { return versions_[static_cast<std::size_t>(tile)]; }
  int dirtyCount() const { return dirty_count_; }

 private:
  int width_, height_, tile_size_, tiles_x_, tiles_y_;
  std::vector<std::uint8_t> dirty_;
  std::vector<std::uint32_t> versions_;
  int dirty_count_ = 0;
};

}  // namespace deltamap::core
