#pragma once

#include <cmath>
#include <cstdint>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"

namespace deltamap::core {

// Exact grid traversal (Amanatides & Woo 1987): calls visit(cx, cy) for every cell the
// segment from (x0,y0) to (x1,y1) (world metres) crosses, in order, starting with the cell of
// the start point and ending with the cell of the end point. Cells outside the grid are
// visited too (the caller checks bounds) unless clip is true, in which case the segment is
// clipped to the grid first. visit returns false to stop early. Returns the number of cells
// visited. Where the segment passes exactly through a cell corner, the traversal steps in x
// first, then in y (both neighbouring cells of the corner are not visited).
template <typename Visitor>
int traverseRay(const GridGeometry& geometry, double x0, double y0, double x1, double y1,
                Visitor&& visit, bool clip = true);

// Result of casting one ray against a map.
struct RayCastResult {
  double range_m = 0.0;       // distance to the first occupied cell's boundary, or max range
  bool hit = false;           // an occupied cell was found before max range
  bool all_known = false;     // every cell up to the hit (or max range) was known (not unknown)
  bool left_grid = false;     // the ray left the grid before hitting
};

// Casts a ray from (x, y) at angle (world frame) against a tri-state view of the grid, for
// expected ranges (change detection) and simulated ranges (simulator).
RayCastResult castRay(const OccupancyGrid& grid, double x, double y, double angle_rad,
                      double max_range_m);
RayCastResult castRay(const TriStateGrid& grid, double x, double y, double angle_rad,
                      double max_range_m);

}  // namespace deltamap::core

#include "core/grid/ray_tracer_impl.h"
