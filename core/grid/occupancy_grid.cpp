#include "core/grid/occupancy_grid.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/common/check.h"

namespace deltamap::core {
namespace {

// Log-odds units per nat (1 unit = 0.01 nats).
constexpr double kUnitsPerNat = 100.0;

std::int16_t clampTo(int v, std::int16_t lo, std::int16_t hi) {
  return static_cast<std::int16_t>(std::min<int>(std::max<int>(v, lo), hi));
}

std::string describe(const GridGeometry& g) {
  std::ostringstream s;
  s << g.width() << "x" << g.height() << " cells at " << g.resolution() << " m, origin ("
    << g.origin().x_m << ", " << g.origin().y_m << ", " << g.origin().theta_rad << ")";
  return s.str();
}

}  // namespace

Status OccupancyGridOptions::validate() const {
  std::ostringstream s;
  if (!(clamp_min < free_threshold && free_threshold < 0 && 0 < occupied_threshold &&
        occupied_threshold < clamp_max)) {
    s << "occupancy thresholds must satisfy clamp_min < free_threshold < 0 < occupied_threshold"
      << " < clamp_max, got " << clamp_min << ", " << free_threshold << ", " << occupied_threshold
      << ", " << clamp_max;
    return invalidArgument(s.str());
  }
  if (hit_delta <= 0 || miss_delta >= 0) {
    s << "occupancy updates need hit_delta > 0 and miss_delta < 0, got " << hit_delta << ", "
      << miss_delta;
    return invalidArgument(s.str());
  }
  return Status::ok();
}

OccupancyGrid::OccupancyGrid(const GridGeometry& geometry, const OccupancyGridOptions& options)
    : geometry_(geometry), options_(options) {
  DELTAMAP_CHECK(options_.validate().isOk());
  DELTAMAP_CHECK(geometry_.cellCount() > 0);
  cells_.assign(static_cast<std::size_t>(geometry_.cellCount()), 0);
  // Smallest percentage that reads back as occupied and largest that reads back as free, so a
  // toProbability / fromProbability round trip keeps every cell's tri-state.
  pct_occupied_min_ = 101;
  pct_free_max_ = -1;
  for (int pct = 0; pct <= 100; ++pct) {
    const std::int16_t l = logOddsFromPercent(pct);
    if (l >= options_.occupied_threshold && pct_occupied_min_ > 100) pct_occupied_min_ = pct;
    if (l <= options_.free_threshold) pct_free_max_ = pct;
  }
}

std::int16_t OccupancyGrid::logOddsFromPercent(int pct) const {
  if (pct <= 0) return options_.clamp_min;
  if (pct >= 100) return options_.clamp_max;
  const double p = pct / 100.0;
  const double l = kUnitsPerNat * std::log(p / (1.0 - p));
  // Rounded away from zero so the percentages written by toProbability read back on the same
  // side of the thresholds.
  const double r = l >= 0.0 ? std::ceil(l - 1e-9) : std::floor(l + 1e-9);
  return clampTo(static_cast<int>(r), options_.clamp_min, options_.clamp_max);
}

void OccupancyGrid::setLogOdds(std::int64_t index, std::int16_t value) {
  cells_[index] = clampTo(value, options_.clamp_min, options_.clamp_max);
}

void OccupancyGrid::applyHit(std::int64_t index) {
  cells_[index] =
      clampTo(cells_[index] + options_.hit_delta, options_.clamp_min, options_.clamp_max);
}

void OccupancyGrid::applyMiss(std::int64_t index) {
  cells_[index] =
      clampTo(cells_[index] + options_.miss_delta, options_.clamp_min, options_.clamp_max);
}

CellState OccupancyGrid::stateOf(std::int16_t l) const {
  if (l >= options_.occupied_threshold) return CellState::kOccupied;
  if (l <= options_.free_threshold) return CellState::kFree;
  return CellState::kUnknown;
}

CellState OccupancyGrid::state(std::int64_t index) const { return stateOf(cells_[index]); }

double OccupancyGrid::probability(std::int64_t index) const {
  const double l = cells_[index] / kUnitsPerNat;
  return 1.0 / (1.0 + std::exp(-l));
}

void OccupancyGrid::toTriState(TriStateGrid* out) const {
  out->geometry = geometry_;
  out->cells.resize(cells_.size());
  for (std::size_t i = 0; i < cells_.size(); ++i) {
    out->cells[i] = static_cast<std::uint8_t>(stateOf(cells_[i]));
  }
}

ProbabilityGrid toProbabilityGrid(const TriStateGrid& grid) {
  ProbabilityGrid p;
  p.geometry = grid.geometry;
  p.cells.resize(grid.cells.size());
  for (std::size_t i = 0; i < grid.cells.size(); ++i) {
    const auto s = static_cast<CellState>(grid.cells[i]);
    p.cells[i] = s == CellState::kOccupied ? 100 : s == CellState::kFree ? 0 : -1;
  }
  return p;
}

void OccupancyGrid::toProbability(ProbabilityGrid* out) const {
  out->geometry = geometry_;
  out->cells.resize(cells_.size());
  for (std::size_t i = 0; i < cells_.size(); ++i) {
    const std::int16_t l = cells_[i];
    if (l == 0) {
      out->cells[i] = -1;
      continue;
    }
    int pct = static_cast<int>(std::lround(100.0 / (1.0 + std::exp(-l / kUnitsPerNat))));
    switch (stateOf(l)) {
      case CellState::kOccupied:
        pct = std::max(pct, pct_occupied_min_);
        break;
      case CellState::kFree:
        pct = std::min(pct, pct_free_max_);
        break;
      case CellState::kUnknown:
        pct = std::min(std::max(pct, pct_free_max_ + 1), pct_occupied_min_ - 1);
        break;
    }
    out->cells[i] = static_cast<std::int8_t>(std::min(std::max(pct, 0), 100));
  }
}

Status OccupancyGrid::fromProbability(const ProbabilityGrid& in) {
  if (!in.geometry.sameAs(geometry_)) {
    return invalidArgument("probability grid geometry " + describe(in.geometry) +
                           " differs from the map's " + describe(geometry_));
  }
  if (in.cells.size() != cells_.size()) {
    std::ostringstream s;
    s << "probability grid holds " << in.cells.size() << " cells, its geometry needs "
      << cells_.size();
    return invalidArgument(s.str());
  }
  for (std::size_t i = 0; i < in.cells.size(); ++i) {
    if (in.cells[i] < -1 || in.cells[i] > 100) {
      std::ostringstream s;
      s << "probability grid cell " << i << " holds " << static_cast<int>(in.cells[i])
        << ", expected -1 or 0..100";
      return invalidArgument(s.str());
    }
  }
  for (std::size_t i = 0; i < in.cells.size(); ++i) {
    cells_[i] = in.cells[i] < 0 ? 0 : logOddsFromPercent(in.cells[i]);
  }
  return Status::ok();
}

Status OccupancyGrid::fromTriState(const TriStateGrid& in) {
  if (!in.geometry.sameAs(geometry_)) {
    return invalidArgument("tri-state grid geometry " + describe(in.geometry) +
                           " differs from the map's " + describe(geometry_));
  }
  if (in.cells.size() != cells_.size()) {
    std::ostringstream s;
    s << "tri-state grid holds " << in.cells.size() << " cells, its geometry needs "
      << cells_.size();
    return invalidArgument(s.str());
  }
  for (std::size_t i = 0; i < in.cells.size(); ++i) {
    if (in.cells[i] > static_cast<std::uint8_t>(CellState::kUnknown)) {
      std::ostringstream s;
      s << "tri-state grid cell " << i << " holds " << static_cast<int>(in.cells[i])
        << ", expected 0 (free), 1 (occupied) or 2 (unknown)";
      return invalidArgument(s.str());
    }
  }
  for (std::size_t i = 0; i < in.cells.size(); ++i) {
    switch (static_cast<CellState>(in.cells[i])) {
      case CellState::kFree:
        cells_[i] = options_.clamp_min;
        break;
      case CellState::kOccupied:
        cells_[i] = options_.clamp_max;
        break;
      case CellState::kUnknown:
        cells_[i] = 0;
        break;
    }
  }
  return Status::ok();
}

std::string describeGeometry(const GridGeometry& geometry) { return describe(geometry); }

}  // namespace deltamap::core
