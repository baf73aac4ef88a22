#include "core/grid/ray_tracer.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "core/common/check.h"

namespace deltamap::core {
namespace {

// Walks the cells of the clipped segment s in traverseRay's order, column by column along the
// major axis a (x when kXMajor), and stops at the first occupied cell. Within one major column
// the walk only moves along the minor axis, from the row where it entered the column to the
// row where it leaves it, so the cells are visited by computing the minor coordinate once per
// major boundary (32.32 fixed point, exact recomputation near integers, as SegmentMarker).
// ga0, gda / gb0, gdb: start and extent of the unclipped segment, for the entry parameter.
template <bool kXMajor, typename StateAt>
bool castMajor(const detail::GridSegment& s, std::int64_t width, int ca0, int ca1, int cb0, int cb1,
               double ga0, double gda, double gb0, double gdb, const StateAt& state_at, bool* known,
               double* t_hit) {
  const double a0 = kXMajor ? s.x0 : s.y0, b0 = kXMajor ? s.y0 : s.x0;
  const double da = kXMajor ? s.x1 - s.x0 : s.y1 - s.y0;
  const double db = kXMajor ? s.y1 - s.y0 : s.x1 - s.x0;
  const bool ceil_rule = kXMajor ? db > 0.0 : db < 0.0;
  const int sa = da < 0.0 ? -1 : 1, sb = db < 0.0 ? -1 : 1;
  const int n = sa > 0 ? ca1 - ca0 : ca0 - ca1;
  const int lo = std::min(cb0, cb1), hi = std::max(cb0, cb1);
  const double slope = da != 0.0 ? db / da : 0.0;
  const double a_first = sa > 0 ? ca0 + 1.0 : static_cast<double>(ca0);
  constexpr double kOne = 4294967296.0;
  constexpr std::uint32_t kBand = 1u << 20;
  std::int64_t b_fixed = static_cast<std::int64_t>((b0 + (a_first - a0) * slope) * kOne);
  const std::int64_t step_fixed = static_cast<std::int64_t>(sa * slope * kOne);
  auto index = [&](int a, int b) {
    return kXMajor ? static_cast<std::int64_t>(b) * width + a
                   : static_cast<std::int64_t>(a) * width + b;
  };
  int entry = cb0;
  for (int j = 0; j <= n; ++j) {
    const int a = ca0 + j * sa;
    int exit = cb1;
    if (j < n) {  // minor cell at the boundary between this column and the next
      const std::uint32_t frac = static_cast<std::uint32_t>(b_fixed);
      if (static_cast<std::uint32_t>(frac + kBand) < 2 * kBand) {
        const double boundary = a_first + sa * j;
        const double b = ((boundary - a0) * db) / da + b0;
        const double f = std::floor(b);
        exit = static_cast<int>(f) - ((ceil_rule && f == b) ? 1 : 0);
        exit = std::min(std::max(exit, lo), hi);
      } else {
        exit = static_cast<int>(b_fixed >> 32);
      }
      b_fixed += step_fixed;
    }
    for (int b = entry;; b += sb) {
      const CellState state = state_at(index(a, b));
      if (state == CellState::kOccupied) {
        if (j == 0 && b == cb0) {
          *t_hit = s.t0;
        } else if (b == entry) {  // entered across the major boundary
          *t_hit = ((sa > 0 ? a : a + 1.0) - ga0) / gda;
        } else {  // across a minor boundary
          *t_hit = ((sb > 0 ? b : b + 1.0) - gb0) / gdb;
        }
        return true;
      }
      *known = *known && state == CellState::kFree;
      if ((exit - b) * sb <= 0) break;  // reached (never passes) the exit row
    }
    entry = exit;
  }
  return false;
}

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
  const double w = geometry.width(), h = geometry.height();
  const bool start_inside = s.x0 >= 0.0 && s.y0 >= 0.0 && s.x0 < w && s.y0 < h;
  const bool end_inside = s.x1 >= 0.0 && s.y1 >= 0.0 && s.x1 < w && s.y1 < h;
  if (!detail::clipToGrid(geometry, &s)) {
    result.left_grid = true;
    return result;
  }
  auto cell = [](double v, int n) {
    return std::min(std::max(static_cast<int>(v), 0), n - 1);  // v in [0, n] after clipping
  };
  const int cx0 = cell(s.x0, geometry.width()), cy0 = cell(s.y0, geometry.height());
  const int cx1 = cell(s.x1, geometry.width()), cy1 = cell(s.y1, geometry.height());
  bool known = true;
  double t_hit = 0.0;
  const bool hit = std::abs(s.x1 - s.x0) >= std::abs(s.y1 - s.y0)
                       ? castMajor<true>(s, geometry.width(), cx0, cx1, cy0, cy1, gx0, gdx, gy0,
                                         gdy, state_at, &known, &t_hit)
                       : castMajor<false>(s, geometry.width(), cy0, cy1, cx0, cx1, gy0, gdy, gx0,
                                          gdx, state_at, &known, &t_hit);
  if (hit) {
    result.hit = true;
    result.range_m = std::min(std::max(t_hit, 0.0), 1.0) * max_range_m;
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
