#include "core/merge/team_merge.h"

#include <cmath>
#include <string>

namespace deltamap::core {
namespace {

Status checkTarget(const CellWindow& window, const OccupancyGrid* map, const TimeMap* time_map) {
  if (map == nullptr || time_map == nullptr) return invalidArgument("teamMerge: no map");
  if (!time_map->geometry().sameAs(map->geometry())) {
    return invalidArgument("teamMerge: time-map geometry differs from the map's");
  }
  const GridGeometry& g = map->geometry();
  if (window.empty() || window.x0 < 0 || window.y0 < 0 || window.x1 > g.width() ||
      window.y1 > g.height()) {
    return invalidArgument("teamMerge: window [" + std::to_string(window.x0) + "," +
                           std::to_string(window.x1) + ")x[" + std::to_string(window.y0) + "," +
                           std::to_string(window.y1) + ") empty or outside the " +
                           std::to_string(g.width()) + "x" + std::to_string(g.height()) + " map");
  }
  return Status::ok();
}

int quantize(double value) {
  const double v = std::fmin(1.0, std::fmax(0.0, value));
  return static_cast<int>(std::lround(v * 255.0));
}

}  // namespace

Result<std::int64_t> teamMergeTile(const PeerTile& peer, OccupancyGrid* map, TimeMap* time_map) {
  if (Status st = checkTarget(peer.window, map, time_map); !st) return st;
  if (peer.log_odds == nullptr ||
      (peer.time_values == nullptr) == (peer.time_quantized == nullptr)) {
    return invalidArgument("teamMergeTile: need log-odds and exactly one time buffer");
  }
  const int width = map->geometry().width();
  const int tile_width = peer.window.width();
  std::int64_t taken = 0;
  for (int y = peer.window.y0; y < peer.window.y1; ++y) {
    for (int x = peer.window.x0; x < peer.window.x1; ++x) {
      const std::int64_t tile_index =
          static_cast<std::int64_t>(y - peer.window.y0) * tile_width + (x - peer.window.x0);
      const std::int64_t index = static_cast<std::int64_t>(y) * width + x;
      const std::int16_t own_log_odds = map->logOdds(index);
      const std::int16_t peer_log_odds = peer.log_odds[tile_index];
      bool take = false;
      double peer_value = 0.0;
      if (peer.time_values != nullptr) {
        peer_value = peer.time_values[tile_index];
        if (!(peer_value >= 0.0 && peer_value <= 1.0)) continue;  // never trust a bad value
        const MergeCell own{own_log_odds, time_map->value(index)};
        const MergeCell theirs{peer_log_odds, peer_value};
        const MergeCell out = teamMergeCell(own, theirs);
        take = out.time_value != own.time_value || out.log_odds != own.log_odds;
      } else {
        const int q_peer = peer.time_quantized[tile_index];
        const MergeCell own{own_log_odds, static_cast<double>(quantize(time_map->value(index)))};
        const MergeCell theirs{peer_log_odds, static_cast<double>(q_peer)};
        const MergeCell out = teamMergeCell(own, theirs);
        take = out.time_value != own.time_value || out.log_odds != own.log_odds;
        peer_value = q_peer / 255.0;
      }
      if (!take) continue;
      map->setLogOdds(index, peer_log_odds);
      time_map->setValue(index, peer_value);
      ++taken;
    }
  }
  return taken;
}

Result<std::int64_t> teamMerge(const OccupancyGrid& peer_map, const TimeMap& peer_time,
                               const CellWindow& window, OccupancyGrid* map, TimeMap* time_map) {
  if (Status st = checkTarget(window, map, time_map); !st) return st;
  if (!peer_map.geometry().sameAs(map->geometry()) ||
      !peer_time.geometry().sameAs(map->geometry())) {
    return invalidArgument("teamMerge: peer geometry differs from ours");
  }
  const int width = map->geometry().width();
  std::int64_t taken = 0;
  for (int y = window.y0; y < window.y1; ++y) {
    for (int x = window.x0; x < window.x1; ++x) {
      const std::int64_t index = static_cast<std::int64_t>(y) * width + x;
      const MergeCell own{map->logOdds(index), time_map->value(index)};
      const MergeCell theirs{peer_map.logOdds(index), peer_time.value(index)};
      const MergeCell out = teamMergeCell(own, theirs);
      if (out.time_value == own.time_value && out.log_odds == own.log_odds) continue;
      map->setLogOdds(index, out.log_odds);
      time_map->setValue(index, out.time_value);
      ++taken;
    }
  }
  return taken;
}

}  // namespace deltamap::core
