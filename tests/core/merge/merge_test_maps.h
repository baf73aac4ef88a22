#pragma once

// Synthetic maps for the merge tests: a warehouse-like tri-state grid, resampling of a grid
// through a known transform, and sensor-like corruption of a Δ-map.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"
#include "core/types/pose2.h"

namespace deltamap::core::testing {

constexpr std::uint8_t kFree = static_cast<std::uint8_t>(CellState::kFree);
constexpr std::uint8_t kOcc = static_cast<std::uint8_t>(CellState::kOccupied);
constexpr std::uint8_t kUnk = static_cast<std::uint8_t>(CellState::kUnknown);

inline TriStateGrid makeGrid(const Pose2& origin, double res, int w, int h, std::uint8_t fill) {
  TriStateGrid g;
  g.geometry = GridGeometry::create(origin, res, w, h).value();
  g.cells.assign(static_cast<std::size_t>(w) * h, fill);
  return g;
}

inline void setCell(TriStateGrid* g, int x, int y, std::uint8_t v) {
  if (x < 0 || y < 0 || x >= g->geometry.width() || y >= g->geometry.height()) return;
  g->cells[static_cast<std::size_t>(y) * g->geometry.width() + x] = v;
}

inline std::uint8_t getCell(const TriStateGrid& g, int x, int y) {
  if (x < 0 || y < 0 || x >= g.geometry.width() || y >= g.geometry.height()) return kUnk;
  return g.cells[static_cast<std::size_t>(y) * g.geometry.width() + x];
}

inline void fillRect(TriStateGrid* g, int x0, int y0, int x1, int y1, std::uint8_t v) {
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) setCell(g, x, y, v);
  }
}

// Occupied outline, unknown inside (what a laser sees of a solid block).
inline void block(TriStateGrid* g, int x0, int y0, int x1, int y1) {
  fillRect(g, x0, y0, x1, y1, kOcc);
  fillRect(g, x0 + 1, y0 + 1, x1 - 1, y1 - 1, kUnk);
}

// A warehouse: outer walls, rows of racks with gaps, scattered pallets and pillars, a partial
// inner wall; everything outside the walls unknown. Deterministic in `seed`.
inline TriStateGrid makeWarehouse(int w, int h, double res, std::uint32_t seed,
                                  const Pose2& origin = {}) {
  std::mt19937 rng(seed);
  auto uni = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  TriStateGrid g = makeGrid(origin, res, w, h, kUnk);
  const int m = 4;
  fillRect(&g, m, m, w - m, h - m, kOcc);
  fillRect(&g, m + 2, m + 2, w - m - 2, h - m - 2, kFree);
  // Rack rows along x.
  const int rows = uni(2, 4);
  const int span = (h - 2 * m - 30) / rows;
  for (int r = 0; r < rows; ++r) {
    const int y0 = m + 20 + r * span + uni(0, 6);
    int x = m + uni(10, 25);
    while (x < w - m - 20) {
      const int len = uni(20, 50);
      block(&g, x, y0, std::min(x + len, w - m - 10), y0 + uni(5, 9));
      x += len + uni(8, 16);
    }
  }
  // Partial inner wall with a door.
  const int wx = uni(w / 3, 2 * w / 3);
  fillRect(&g, wx, m, wx + 2, m + uni(15, 30), kOcc);
  // Pallets and pillars.
  const int pallets = uni(10, 18);
  for (int i = 0; i < pallets; ++i) {
    const int px = uni(m + 5, w - m - 12), py = uni(m + 5, h - m - 12);
    const int s = uni(3, 7);
    block(&g, px, py, px + s, py + uni(3, 7));
  }
  for (int i = 0; i < 6; ++i) {
    const int px = uni(m + 5, w - m - 8), py = uni(m + 5, h - m - 8);
    fillRect(&g, px, py, px + 2, py + 2, kOcc);
  }
  return g;
}

// A grid of geometry `geometry` whose cells are those of `src` seen through T_src_out
// (out world frame -> src world frame), nearest neighbour; outside src: unknown.
inline TriStateGrid resample(const TriStateGrid& src, const GridGeometry& geometry,
                             const Pose2& T_src_out) {
  TriStateGrid out;
  out.geometry = geometry;
  out.cells.assign(static_cast<std::size_t>(geometry.cellCount()), kUnk);
  for (int y = 0; y < geometry.height(); ++y) {
    for (int x = 0; x < geometry.width(); ++x) {
      double wx, wy, sx, sy;
      geometry.cellCenter({x, y}, &wx, &wy);
      T_src_out.transformPoint(wx, wy, &sx, &sy);
      const CellIndex c = src.geometry.worldToCell(sx, sy);
      out.cells[static_cast<std::size_t>(y) * geometry.width() + x] = getCell(src, c.cx, c.cy);
    }
  }
  return out;
}

// Sensor-like corruption: unknown blobs, an unobserved half-plane (sometimes), flipped cells
// and moved goods (new and removed pallets).
inline void corrupt(TriStateGrid* g, std::mt19937* rng, double flip_fraction) {
  const int w = g->geometry.width(), h = g->geometry.height();
  auto uni = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(*rng); };
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const int blobs = uni(2, 6);
  for (int i = 0; i < blobs; ++i) {
    const int cx = uni(0, w - 1), cy = uni(0, h - 1), r = uni(4, std::max(5, w / 8));
    for (int y = cy - r; y <= cy + r; ++y) {
      for (int x = cx - r; x <= cx + r; ++x) {
        if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= r * r) setCell(g, x, y, kUnk);
      }
    }
  }
  if (unit(*rng) < 0.5) {
    const double a = unit(*rng) * 6.283185307179586;
    const double nx = std::cos(a), ny = std::sin(a);
    const double cut = 0.25 * w;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        if ((x - 0.5 * w) * nx + (y - 0.5 * h) * ny > cut) setCell(g, x, y, kUnk);
      }
    }
  }
  for (int i = 0; i < 3; ++i) {  // new goods where it was free
    const int px = uni(0, w - 8), py = uni(0, h - 8);
    if (getCell(*g, px, py) == kFree) block(g, px, py, px + uni(3, 6), py + uni(3, 6));
  }
  for (std::uint8_t& v : g->cells) {
    if (v == kUnk) continue;
    if (unit(*rng) < flip_fraction) v = v == kFree ? kOcc : kFree;
  }
}

}  // namespace deltamap::core::testing
