#pragma once

#include <cstdint>

#include "core/types/pose2.h"
#include "core/types/status.h"

namespace deltamap::core {

// Integer cell coordinates: cx along the grid's x axis (columns), cy along y (rows, row 0 at the
// origin, i.e. the bottom of a ROS map image).
struct CellIndex {
  int cx = 0;
  int cy = 0;
  bool operator==(const CellIndex& o) const { return cx == o.cx && cy == o.cy; }
  bool operator!=(const CellIndex& o) const { return !(*this == o); }
};

// An axis-aligned rectangle of cells [x0, x1) × [y0, y1).
struct CellWindow {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
  bool empty() const { return x1 <= x0 || y1 <= y0; }
};

// Geometry shared by every grid (map, time-map, Δ-map): where cell (0,0) lies in the world,
// the cell size and the number of cells. The origin pose is the world pose of the outer corner
// of cell (0,0), as in ROS map_server (origin x, y, yaw).
class GridGeometry {
 public:
  // Limits applied by create(): cells beyond max_cells are refused (memory is reserved from it).
  static constexpr std::int64_t kDefaultMaxCells = 64LL * 1024 * 1024;

  GridGeometry() = default;

  // Validated constructor: refuses non-finite origin, non-positive or non-finite resolution,
  // non-positive sizes and width*height over max_cells.
  static Result<GridGeometry> create(const Pose2& origin, double resolution_m, int width,
                                     int height, std::int64_t max_cells = kDefaultMaxCells);

  const Pose2& origin() const { return origin_; }
  double resolution() const { return resolution_m_; }
  int width() const { return width_; }
  int height() const { return height_; }
  std::int64_t cellCount() const { return static_cast<std::int64_t>(width_) * height_; }
  double widthMeters() const { return width_ * resolution_m_; }
  double heightMeters() const { return height_ * resolution_m_; }
  CellWindow fullWindow() const { return {0, 0, width_, height_}; }

  bool contains(const CellIndex& c) const {
    return c.cx >= 0 && c.cy >= 0 && c.cx < width_ && c.cy < height_;
  }
  // Row-major linear index (cy * width + cx). Requires contains(c).
  std::int64_t linear(const CellIndex& c) const {
    return static_cast<std::int64_t>(c.cy) * width_ + c.cx;
  }
  CellIndex fromLinear(std::int64_t i) const {
    return {static_cast<int>(i % width_), static_cast<int>(i / width_)};
  }

  // World point → continuous grid coordinates (in cells, cell (0,0) spans [0,1)²).
  void worldToGrid(double wx, double wy, double* gx, double* gy) const;
  // Continuous grid coordinates → world point.
  void gridToWorld(double gx, double gy, double* wx, double* wy) const;
  // The cell containing a world point (may lie outside the grid; check contains()).
  CellIndex worldToCell(double wx, double wy) const;
  // World coordinates of a cell's centre.
  void cellCenter(const CellIndex& c, double* wx, double* wy) const;

  // True when both geometries describe the same cells (same size, resolution and origin
  // within 1e-9 m / rad).
  bool sameAs(const GridGeometry& other) const;

 private:
  Pose2 origin_;
  double resolution_m_ = 0.05;
  int width_ = 0;
  int height_ = 0;
  double cos_yaw_ = 1.0;
  double sin_yaw_ = 0.0;
};

}  // namespace deltamap::core
