#pragma once

// Implementation of traverseRay (included by ray_tracer.h; do not include directly).

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <type_traits>

#include "core/types/grid_geometry.h"

namespace deltamap::core {
namespace detail {

// Even unclipped traversals are clipped to this many cells around the grid, so that cell
// indices always fit in an int and a wild segment cannot loop for ever.
constexpr int kUnclippedMarginCells = 1 << 24;

// A segment in continuous grid coordinates (cells), plus the parameter range [t0, t1] of the
// original segment that clipping kept.
struct GridSegment {
  double x0 = 0.0, y0 = 0.0, x1 = 0.0, y1 = 0.0;
  double t0 = 0.0, t1 = 1.0;
};

// Liang–Barsky clipping of s to the closed box [xmin, xmax] × [ymin, ymax]. A clipped end is
// put exactly on the side that clipped it. Returns false when the segment misses the box.
inline bool clipSegment(double xmin, double ymin, double xmax, double ymax, GridSegment* s) {
  const double dx = s->x1 - s->x0, dy = s->y1 - s->y0;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {s->x0 - xmin, xmax - s->x0, s->y0 - ymin, ymax - s->y0};
  const double side_value[4] = {xmin, xmax, ymin, ymax};
  double t0 = 0.0, t1 = 1.0;
  int side0 = -1, side1 = -1;
  for (int k = 0; k < 4; ++k) {
    if (p[k] == 0.0) {
      if (q[k] < 0.0) return false;  // parallel to this side and outside it
      continue;
    }
    const double r = q[k] / p[k];
    if (p[k] < 0.0) {
      if (r > t0) {
        t0 = r;
        side0 = k;
      }
    } else if (r < t1) {
      t1 = r;
      side1 = k;
    }
  }
  if (t0 > t1) return false;
  const double ox = s->x0, oy = s->y0;
  if (side1 >= 0) {
    s->x1 = ox + t1 * dx;
    s->y1 = oy + t1 * dy;
    (side1 < 2 ? s->x1 : s->y1) = side_value[side1];
  }
  if (side0 >= 0) {
    s->x0 = ox + t0 * dx;
    s->y0 = oy + t0 * dy;
    (side0 < 2 ? s->x0 : s->y0) = side_value[side0];
  }
  s->x0 = std::min(std::max(s->x0, xmin), xmax);
  s->x1 = std::min(std::max(s->x1, xmin), xmax);
  s->y0 = std::min(std::max(s->y0, ymin), ymax);
  s->y1 = std::min(std::max(s->y1, ymin), ymax);
  s->t0 = t0;
  s->t1 = t1;
  return true;
}

// Clips a grid-coordinate segment to the grid [0, W) × [0, H). False when no cell of the grid
// holds a point of it (including segments lying on the top or right outer border).
inline bool clipToGrid(const GridGeometry& geometry, GridSegment* s) {
  const double w = geometry.width(), h = geometry.height();
  if (!clipSegment(0.0, 0.0, w, h, s)) return false;
  if ((s->x0 >= w && s->x1 >= w) || (s->y0 >= h && s->y1 >= h)) return false;
  return true;
}

template <typename Visitor>
inline bool callVisitor(Visitor& visit, int cx, int cy) {
  if constexpr (std::is_void_v<decltype(visit(cx, cy))>) {
    visit(cx, cy);
    return true;
  } else {
    return static_cast<bool>(visit(cx, cy));
  }
}

// Incremental traversal state of one segment: the current cell, the steps left along each
// axis and the error term e = fx*|dy| - fy*|dx| (fx, fy: distances to the next x / y cell
// boundary). The next step is along x when e <= 0, i.e. when the x boundary comes first or at
// the same time (the corner rule). The step counters make the walk end exactly in the end
// cell whatever the rounding.
struct Walk {
  int cx = 0, cy = 0;  // current cell
  int sx = 1, sy = 1;  // step directions
  int rx = 0, ry = 0;  // steps left along x and y
  double adx = 0.0, ady = 0.0;
  double e = 0.0;

  // Cells are clamped to [lo_x, hi_x] × [lo_y, hi_y] (a clipped end lying on the top or right
  // side belongs to the last column / row).
  void init(const GridSegment& s, int lo_x, int lo_y, int hi_x, int hi_y) {
    auto cell = [](double v, int lo, int hi) {
      return static_cast<int>(std::min<double>(std::max<double>(std::floor(v), lo), hi));
    };
    cx = cell(s.x0, lo_x, hi_x);
    cy = cell(s.y0, lo_y, hi_y);
    const int ex = cell(s.x1, lo_x, hi_x), ey = cell(s.y1, lo_y, hi_y);
    const double dx = s.x1 - s.x0, dy = s.y1 - s.y0;
    sx = dx < 0.0 ? -1 : 1;
    sy = dy < 0.0 ? -1 : 1;
    adx = std::abs(dx);
    ady = std::abs(dy);
    const double fx = sx > 0 ? (cx + 1.0) - s.x0 : s.x0 - cx;
    const double fy = sy > 0 ? (cy + 1.0) - s.y0 : s.y0 - cy;
    e = fx * ady - fy * adx;
    rx = std::abs(ex - cx);
    ry = std::abs(ey - cy);
  }
  int cellsLeft() const { return rx + ry + 1; }
  // Moves to the next cell; true if the step was along x.
  bool advance() {
    const bool step_x = rx > 0 && (e <= 0.0 || ry == 0);
    if (step_x) {
      cx += sx;
      e += ady;
      --rx;
    } else {
      cy += sy;
      e -= adx;
      --ry;
    }
    return step_x;
  }
};

template <typename Visitor>
int walkSegment(const GridSegment& s, int lo_x, int lo_y, int hi_x, int hi_y, Visitor& visit) {
  Walk w;
  w.init(s, lo_x, lo_y, hi_x, hi_y);
  int count = 0;
  for (;;) {
    ++count;
    if (!callVisitor(visit, w.cx, w.cy)) return count;
    if (w.rx + w.ry == 0) return count;
    w.advance();
  }
}

}  // namespace detail

template <typename Visitor>
int traverseRay(const GridGeometry& geometry, double x0, double y0, double x1, double y1,
                Visitor&& visit, bool clip) {
  if (!std::isfinite(x0) || !std::isfinite(y0) || !std::isfinite(x1) || !std::isfinite(y1)) {
    return 0;
  }
  detail::GridSegment s;
  geometry.worldToGrid(x0, y0, &s.x0, &s.y0);
  geometry.worldToGrid(x1, y1, &s.x1, &s.y1);
  if (clip) {
    if (!detail::clipToGrid(geometry, &s)) return 0;
    return detail::walkSegment(s, 0, 0, geometry.width() - 1, geometry.height() - 1, visit);
  }
  const int m = detail::kUnclippedMarginCells;
  if (!detail::clipSegment(-m, -m, geometry.width() + static_cast<double>(m),
                           geometry.height() + static_cast<double>(m), &s)) {
    return 0;
  }
  return detail::walkSegment(s, -m, -m, geometry.width() + m - 1, geometry.height() + m - 1, visit);
}

}  // namespace deltamap::core
