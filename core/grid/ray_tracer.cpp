#include "core/grid/ray_tracer.h"

#include <cmath>

#include "core/common/check.h"

namespace deltamap::core {
namespace {

// Shared body of both castRay overloads; state_at(linear index) gives the CellState.
template <typename StateAt>
RayCastResult castRayImpl(const GridGeometry& geometry, double x, double y, double angle_rad,
                          double max_range_m, const StateAt& state_at) {
  RayCastResult result;
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(angle_rad) ||
      !std::isfinite(max_range_m) || max_range_m < 0.0) {
    result.left_grid = true;
    return result;
  }
  result.range_m = max_range_m;
  detail::GridSegment s;
  geometry.worldToGrid(x, y, &s.x0, &s.y0);
  geometry.worldToGrid(x + max_range_m * std::cos(angle_rad), y + max_range_m * std::sin(angle_rad),
                       &s.x1, &s.y1);
  const double gx0 = s.x0, gy0 = s.y0, gdx = s.x1 - s.x0, gdy = s.y1 - s.y0;
  const bool start_inside =
      geometry.contains({static_cast<int>(std::floor(s.x0)), static_cast<int>(std::floor(s.y0))});
  const bool end_inside = std::floor(s.x1) >= 0.0 && std::floor(s.y1) >= 0.0 &&
                          std::floor(s.x1) < geometry.width() &&
                          std::floor(s.y1) < geometry.height();
  if (!detail::clipToGrid(geometry, &s)) {
    result.left_grid = true;
    return result;
  }
  detail::Walk w;
  w.init(s, 0, 0, geometry.width() - 1, geometry.height() - 1);
  const int width = geometry.width();
  bool known = true;
  double t_entry = s.t0;  // parameter where the walk entered the current cell
  for (;;) {
    const CellState state = state_at(static_cast<std::int64_t>(w.cy) * width + w.cx);
    if (state == CellState::kOccupied) {
      result.hit = true;
      result.range_m = std::min(std::max(t_entry, 0.0), 1.0) * max_range_m;
      break;
    }
    if (state != CellState::kFree) known = false;
    if (w.rx + w.ry == 0) break;
    if (w.advance()) {
      const double boundary = w.sx > 0 ? w.cx : w.cx + 1.0;
      t_entry = (boundary - gx0) / gdx;
    } else {
      const double boundary = w.sy > 0 ? w.cy : w.cy + 1.0;
      t_entry = (boundary - gy0) / gdy;
    }
  }
  result.left_grid = !start_inside || (!result.hit && !end_inside);
  result.all_known = known && !result.left_grid;
  return result;
}

}  // namespace

RayCastResult castRay(const OccupancyGrid& grid, double x, double y, double angle_rad,
                      double max_range_m) {
  const std::int16_t* cells = grid.data().data();
  return castRayImpl(grid.geometry(), x, y, angle_rad, max_range_m,
                     [&](std::int64_t i) { return grid.stateOf(cells[i]); });
}

RayCastResult castRay(const TriStateGrid& grid, double x, double y, double angle_rad,
                      double max_range_m) {
  DELTAMAP_CHECK(static_cast<std::int64_t>(grid.cells.size()) == grid.geometry.cellCount());
  const std::uint8_t* cells = grid.cells.data();
  return castRayImpl(grid.geometry, x, y, angle_rad, max_range_m, [&](std::int64_t i) {
    const std::uint8_t v = cells[i];
    return v <= static_cast<std::uint8_t>(CellState::kUnknown) ? static_cast<CellState>(v)
                                                               : CellState::kUnknown;
  });
}

}  // namespace deltamap::core
