#pragma once

#include <cstdint>

#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "core/types/grid_geometry.h"
#include "core/types/status.h"

namespace deltamap::core {

// One cell as the team merge sees it: occupancy (log-odds) and time-map value in [0, 1].
struct MergeCell {
  std::int16_t log_odds = 0;
  double time_value = 0.0;
};

// Time values closer than this relative difference are a tie (TimeMap stores values as
// log-stamps, so a value set and read back differs from the original in the last bits).
constexpr double kTeamMergeTimeTie = 1e-9;

// Paper §3.1 (mergeMap / updateTimeMap): the peer's cell wins where T'(i,j) > T(i,j). Where
// T' == T (within kTeamMergeTimeTie) the larger log-odds wins (our addition), which makes the
// rule a join on (time value, log-odds): commutative, associative and idempotent, so resending
// and reordering peer messages is safe.
inline MergeCell teamMergeCell(const MergeCell& own, const MergeCell& peer) {
  const double larger = peer.time_value > own.time_value ? peer.time_value : own.time_value;
  const double gap = peer.time_value - own.time_value;
  if (gap > kTeamMergeTimeTie * larger) return peer;
  if (-gap > kTeamMergeTimeTie * larger) return own;
  return peer.log_odds > own.log_odds ? peer : own;
}

// A peer's map tile: a window of cells, row-major within the window. Exactly one of
// time_values (values in [0, 1]) or time_quantized (0..255 as TimeMap::exportQuantized) is set;
// with quantized values the comparison is done on our quantized value too, so the merge stays
// idempotent under quantisation.
struct PeerTile {
  CellWindow window;
  const std::int16_t* log_odds = nullptr;
  const double* time_values = nullptr;
  const std::uint8_t* time_quantized = nullptr;
};

// Applies teamMergeCell to every cell of a peer tile. Returns the number of cells taken from
// the peer. Errors: window outside the map, missing buffers, map/time-map geometry mismatch.
// Allocates nothing.
Result<std::int64_t> teamMergeTile(const PeerTile& peer, OccupancyGrid* map, TimeMap* time_map);

// Applies teamMergeCell over a window of a peer's whole map and time-map (same geometry as
// ours). Returns the number of cells taken from the peer.
Result<std::int64_t> teamMerge(const OccupancyGrid& peer_map, const TimeMap& peer_time,
                               const CellWindow& window, OccupancyGrid* map, TimeMap* time_map);

}  // namespace deltamap::core
