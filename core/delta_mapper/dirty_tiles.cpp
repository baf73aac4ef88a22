#include "core/delta_mapper/dirty_tiles.h"

#include <algorithm>

#include "core/common/check.h"

namespace deltamap::core {

DirtyTiles::DirtyTiles(const GridGeometry& geometry, int tile_size_cells)
    : width_(geometry.width()),
      height_(geometry.height()),
      tile_size_(tile_size_cells),
      tiles_x_((geometry.width() + tile_size_cells - 1) / tile_size_cells),
      tiles_y_((geometry.height() + tile_size_cells - 1) / tile_size_cells),
      dirty_(static_cast<std::size_t>(tiles_x_ * tiles_y_), 0),
      versions_(static_cast<std::size_t>(tiles_x_ * tiles_y_), 0) {
  DELTAMAP_CHECK(tile_size_cells > 0);
}

CellWindow DirtyTiles::tileWindow(int tile) const {
  const int tx = tile % tiles_x_, ty = tile / tiles_x_;
  return {tx * tile_size_, ty * tile_size_, std::min(width_, (tx + 1) * tile_size_),
          std::min(height_, (ty + 1) * tile_size_)};
}

void DirtyTiles::markWindow(const CellWindow& w) {
  const int x0 = std::max(0, w.x0), y0 = std::max(0, w.y0);
  const int x1 = std::min(width_, w.x1), y1 = std::min(height_, w.y1);
  if (x1 <= x0 || y1 <= y0) return;
  for (int ty = y0 / tile_size_; ty <= (y1 - 1) / tile_size_; ++ty) {
    for (int tx = x0 / tile_size_; tx <= (x1 - 1) / tile_size_; ++tx) {
      const std::size_t t = static_cast<std::size_t>(ty * tiles_x_ + tx);
      if (!dirty_[t]) {
        dirty_[t] = 1;
        ++dirty_count_;
      }
      ++versions_[t];
    }
  }
}

int DirtyTiles::collectDirty(int* out, int capacity) const {
  int n = 0;
  for (int t = 0; t < tileCount() && n < capacity; ++t) {
    if (dirty_[static_cast<std::size_t>(t)]) out[n++] = t;
  }
  return n;
}

void DirtyTiles::clearDirty() {
  std::fill(dirty_.begin(), dirty_.end(), 0);
  dirty_count_ = 0;
}

}  // namespace deltamap::core
