#include "core/merge/delta_merge.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace deltamap::core {
namespace {

constexpr std::uint8_t kFreeCell = static_cast<std::uint8_t>(CellState::kFree);
constexpr std::uint8_t kOccupiedCell = static_cast<std::uint8_t>(CellState::kOccupied);

Status checkInputs(const TriStateGrid& delta, const Pose2& T_map_delta,
                   const GridGeometry& map_geometry) {
  if (static_cast<std::int64_t>(delta.cells.size()) != delta.geometry.cellCount() ||
      delta.geometry.cellCount() <= 0) {
    return invalidArgument("mergeDeltaMap: Δ-map has " + std::to_string(delta.cells.size()) +
                           " cells, geometry says " + std::to_string(delta.geometry.cellCount()));
  }
  const double res = map_geometry.resolution();
  if (std::abs(res - delta.geometry.resolution()) > 1e-9 * res) {
    return invalidArgument("mergeDeltaMap: resolution mismatch: map " + std::to_string(res) +
                           " m, Δ-map " + std::to_string(delta.geometry.resolution()) + " m");
  }
  if (!T_map_delta.isFinite()) return invalidArgument("mergeDeltaMap: transform not finite");
  return Status::ok();
}

// Calls write(map_index, state, delta_index) for every map cell whose centre lies in a known Δ-map
// cell; returns the bounding window of those cells.
template <typename Writer>
CellWindow forEachCovered(const TriStateGrid& delta, const Pose2& T_map_delta,
                          const GridGeometry& mg, Writer&& write) {
  const GridGeometry& dg = delta.geometry;
  const double res = mg.resolution();
  // Map-grid metric frame -> Δ-grid metric frame: O_d⁻¹ ∘ T⁻¹ ∘ O_m.
  const Pose2 g = dg.origin().inverse().compose(T_map_delta.inverse()).compose(mg.origin());
  // Bounding box in map cells of the Δ-map's corners (Δ-grid -> map-grid is g⁻¹).
  const Pose2 g_inv = g.inverse();
  double min_x = 1e300, min_y = 1e300, max_x = -1e300, max_y = -1e300;
  const double corners[4][2] = {{0.0, 0.0},
                                {dg.widthMeters(), 0.0},
                                {0.0, dg.heightMeters()},
                                {dg.widthMeters(), dg.heightMeters()}};
  for (const auto& c : corners) {
    double x, y;
    g_inv.transformPoint(c[0], c[1], &x, &y);
    min_x = std::min(min_x, x / res);
    max_x = std::max(max_x, x / res);
    min_y = std::min(min_y, y / res);
    max_y = std::max(max_y, y / res);
  }
  const int x0 = std::max(0, static_cast<int>(std::floor(std::max(min_x, -1.0))) - 1);
  const int y0 = std::max(0, static_cast<int>(std::floor(std::max(min_y, -1.0))) - 1);
  const int x1 = std::min(mg.width(), static_cast<int>(std::ceil(std::min(max_x, 1e9))) + 1);
  const int y1 = std::min(mg.height(), static_cast<int>(std::ceil(std::min(max_y, 1e9))) + 1);
  CellWindow written{mg.width(), mg.height(), 0, 0};
  if (x0 >= x1 || y0 >= y1) return {0, 0, 0, 0};
  const double c = std::cos(g.theta_rad), s = std::sin(g.theta_rad);
  const int dw = dg.width(), dh = dg.height();
  for (int y = y0; y < y1; ++y) {
    // Δ-grid coordinates (cells) of the map cell centre (x0 + 0.5, y + 0.5).
    const double mx = (x0 + 0.5) * res, my = (y + 0.5) * res;
    double dx = (g.x_m + c * mx - s * my) / res;
    double dy = (g.y_m + s * mx + c * my) / res;
    for (int x = x0; x < x1; ++x, dx += c, dy += s) {
      if (dx < 0.0 || dy < 0.0) continue;
      const int ix = static_cast<int>(dx), iy = static_cast<int>(dy);
      if (ix >= dw || iy >= dh) continue;
      const std::int64_t d = static_cast<std::int64_t>(iy) * dw + ix;
      const std::uint8_t v = delta.cells[static_cast<std::size_t>(d)];
      if (v != kFreeCell && v != kOccupiedCell) continue;
      write(static_cast<std::int64_t>(y) * mg.width() + x, v, d);
      written.x0 = std::min(written.x0, x);
      written.y0 = std::min(written.y0, y);
      written.x1 = std::max(written.x1, x + 1);
      written.y1 = std::max(written.y1, y + 1);
    }
  }
  if (written.empty()) return {0, 0, 0, 0};
  return written;
}

}  // namespace

Result<CellWindow> mergeDeltaMap(const TriStateGrid& delta, const Pose2& T_map_delta,
                                 OccupancyGrid* map, TimeMap* time_map,
                                 const std::vector<float>* recency, double recency_scale) {
  if (map == nullptr) return invalidArgument("mergeDeltaMap: no map");
  if (Status st = checkInputs(delta, T_map_delta, map->geometry()); !st) return st;
  if (time_map != nullptr && !time_map->geometry().sameAs(map->geometry())) {
    return invalidArgument("mergeDeltaMap: time-map geometry differs from the map's");
  }
  if (!(recency_scale >= 0.0 && recency_scale <= 1.0)) {
    return invalidArgument("mergeDeltaMap: recency_scale must be in [0, 1]");
  }
  if (recency != nullptr && recency->size() != delta.cells.size()) {
    return invalidArgument("mergeDeltaMap: " + std::to_string(recency->size()) +
                           " recency values for " + std::to_string(delta.cells.size()) +
                           " Δ-map cells");
  }
  const std::int16_t free_value = map->options().clamp_min;
  const std::int16_t occupied_value = map->options().clamp_max;
  return forEachCovered(
      delta, T_map_delta, map->geometry(),
      [&](std::int64_t index, std::uint8_t state, std::int64_t d) {
        map->setLogOdds(index, state == kOccupiedCell ? occupied_value : free_value);
        if (time_map == nullptr) return;
        if (recency != nullptr) {
          time_map->setValue(index, recency_scale * (*recency)[static_cast<std::size_t>(d)]);
        } else {
          time_map->touch(index);
        }
      });
}

Result<CellWindow> mergeDeltaMap(const TriStateGrid& delta, const Pose2& T_map_delta,
                                 TriStateGrid* map) {
  if (map == nullptr) return invalidArgument("mergeDeltaMap: no map");
  if (static_cast<std::int64_t>(map->cells.size()) != map->geometry.cellCount()) {
    return invalidArgument("mergeDeltaMap: map cell buffer does not match its geometry");
  }
  if (Status st = checkInputs(delta, T_map_delta, map->geometry); !st) return st;
  return forEachCovered(delta, T_map_delta, map->geometry,
                        [&](std::int64_t index, std::uint8_t state, std::int64_t) {
                          map->cells[static_cast<std::size_t>(index)] = state;
                        });
}

}  // namespace deltamap::core
