#pragma once

#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "core/types/grid_geometry.h"
#include "core/types/pose2.h"
#include "core/types/status.h"

namespace deltamap::core {

// Map Merge of the paper (§3.1, after the MapAligner): every map cell whose centre falls in a
// known cell of the aligned Δ-map (nearest neighbour) takes that cell's state (free → the
// clamp_min log-odds, occupied → clamp_max) and, when time_map is given, its time-map value
// is set to 1 (the cell has just been observed). T_map_delta is the Δ-map's world frame in
// the map's world frame (an AlignmentResult's transform). Returns the window of map cells
// written (empty when nothing overlapped). Errors: resolution mismatch, a malformed Δ-map, a
// time-map whose geometry differs from the map's, a non-finite transform.
// recency (beyond the paper; may be null): per Δ-map cell, the time-map value to give the map
// cell instead of 1 (how long ago the episode's scans last observed it, see
// DeltaMapRenderer::recency): a cell seen only by the episode's early scans is not made as
// fresh as one its last scan saw. Its size must be the Δ-map's. recency_scale (in [0, 1])
// multiplies it: the decay since that last scan.
Result<CellWindow> mergeDeltaMap(const TriStateGrid& delta, const Pose2& T_map_delta,
                                 OccupancyGrid* map, TimeMap* time_map,
                                 const std::vector<float>* recency = nullptr,
                                 double recency_scale = 1.0);

// Same rule on a tri-state map (tools and tests); no time-map.
Result<CellWindow> mergeDeltaMap(const TriStateGrid& delta, const Pose2& T_map_delta,
                                 TriStateGrid* map);

}  // namespace deltamap::core
