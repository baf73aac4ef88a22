#pragma once

#include <cmath>
#include <cstdint>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"

namespace deltamap::core {

// Exact grid traversal (Amanatides & Woo 1987): calls visit(cx, cy) for every cell the
// segment from (x0,y0) to (x1,y1) (world metres) crosses, in order, starting with the cell of
// the start point and ending with the cell of the end point; consecutive cells share a side
// (4-connected), none repeats. A point belongs to the cell floor(grid coordinates), so a
// segment running exactly along a cell edge visits the cells on the +x / +y side of it.
// Corner rule: where the segment passes exactly through a cell corner, the traversal steps in
// x first, then in y: between the cell before the corner, (cx, cy), and the cell after it,
// (cx', cy'), it visits (cx', cy) and never (cx, cy'), even when the latter holds the corner
// point itself under the floor convention. Away from corners the cells visited are exactly
// those whose interior the segment meets, plus the cells of its two end points.
// Cells outside the grid are visited too (the caller checks bounds; the segment is still
// clipped to 2^24 cells around the grid) unless clip is true, in which case the segment is
// clipped to the grid first and only grid cells are visited (a segment lying on the top or
// right outer border of the grid visits nothing). visit returns false to stop early (it may
// also return void). Non-finite coordinates visit nothing. Returns the number of cells visited.
template <typename Visitor>
int traverseRay(const GridGeometry& geometry, double x0, double y0, double x1, double y1,
                Visitor&& visit, bool clip = true);

// Result of casting one ray against a map.
struct RayCastResult {
  double range_m = 0.0;    // distance to the first occupied cell's boundary, or max range
  bool hit = false;        // an occupied cell was found before max range
  bool all_known = false;  // every cell up to the hit (or max range) was known (not unknown)
  bool left_grid = false;  // the ray left the grid before hitting (or started outside it)
};

// Casts a ray from (x, y) at angle (world frame) against a tri-state view of the grid, for
// expected ranges (change detection) and simulated ranges (simulator). The ray is traversed
// with traverseRay (clipped); cells outside the grid count as unknown. range_m is the distance
// from (x, y) to where the ray enters the first occupied cell (0 if it starts in one).
// Non-finite input or a negative max range gives range 0, no hit, left_grid and not all_known.
RayCastResult castRay(const OccupancyGrid& grid, double x, double y, double angle_rad,
                      double max_range_m);
RayCastResult castRay(const TriStateGrid& grid, double x, double y, double angle_rad,
                      double max_range_m);

}  // namespace deltamap::core

#include "core/grid/ray_tracer_impl.h"
