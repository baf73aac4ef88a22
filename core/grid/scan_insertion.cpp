#include "core/grid/scan_insertion.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

#include "core/common/check.h"
#include "core/grid/ray_tracer.h"
#include "core/grid/segment_marker.h"

namespace deltamap::core {

Status ScanInsertionOptions::validate() const {
  if (!std::isfinite(max_free_range_m) || max_free_range_m < 0.0) {
    std::ostringstream s;
    s << "scan insertion max_free_range_m must be finite and >= 0, got " << max_free_range_m;
    return invalidArgument(s.str());
  }
  return Status::ok();
}

ScanInserter::ScanInserter(const GridGeometry& geometry, const ScanInsertionOptions& options)
    : geometry_(geometry), options_(options) {
  DELTAMAP_CHECK(options_.validate().isOk());
  DELTAMAP_CHECK(geometry_.cellCount() > 0);
  // 8 spare bytes so applyMarks may read a whole 8-byte chunk at the end of the last row.
  marks_.assign(static_cast<std::size_t>(geometry_.cellCount()) + 8, 0);
  clearDirty();
}

void ScanInserter::clearDirty() { dirty_ = CellWindow{0, 0, 0, 0}; }

template <bool kOccupancy, bool kTimeMap>
void ScanInserter::applyMarks(const CellWindow& window, OccupancyGrid* grid, TimeMap* time_map) {
  const std::int64_t width = geometry_.width();
  std::int16_t* occ = nullptr;
  std::int16_t lo = 0, hi = 0;
  std::int16_t delta[4] = {0, 0, 0, 0};  // by mark value: untouched, miss, hit
  if constexpr (kOccupancy) {
    occ = grid->mutableData().data();
    lo = grid->options().clamp_min;
    hi = grid->options().clamp_max;
    delta[1] = grid->options().miss_delta;
    delta[2] = grid->options().hit_delta;
  }
  double* stamps = nullptr;
  double g = 0.0;
  if constexpr (kTimeMap) {
    stamps = time_map->mutableStamps();
    g = time_map->accumulator();
  }
  std::uint8_t* marks = marks_.data();
  // Marked cells come in dense runs (near the laser every cell of the sector is crossed), so
  // the window is scanned in 8-cell chunks; an empty chunk costs one load and a compare.
  auto applyCell = [&](std::int64_t i) {
    const std::uint8_t m = marks[i];
    if (m == 0) return;
    marks[i] = 0;
    if constexpr (kOccupancy) {
      const int v = occ[i] + delta[m];
      occ[i] = static_cast<std::int16_t>(v < lo ? lo : (v > hi ? hi : v));
    }
    if constexpr (kTimeMap) stamps[i] = g;
  };
  for (int y = window.y0; y < window.y1; ++y) {
    const std::int64_t row = y * width;
    std::int64_t i = row + window.x0;
    const std::int64_t end = row + window.x1;
    for (; i + 8 <= end; i += 8) {
      std::uint64_t chunk;
      std::memcpy(&chunk, marks + i, sizeof(chunk));
      if (chunk == 0) continue;
      for (int j = 0; j < 8; ++j) applyCell(i + j);
    }
    for (; i < end; ++i) applyCell(i);
  }
}

void ScanInserter::insert(const Pose2& T_world_laser, const Scan& scan, OccupancyGrid* grid,
                          TimeMap* time_map) {
  if (!T_world_laser.isFinite()) {
    ++rejected_scans_;
    return;
  }
  if (grid != nullptr) DELTAMAP_CHECK(grid->geometry().sameAs(geometry_));
  if (time_map != nullptr) DELTAMAP_CHECK(time_map->geometry().sameAs(geometry_));
  if (!options_.update_occupancy) grid = nullptr;
  const int beams = std::min(std::max(scan.beam_count, 0), kMaxBeams);
  if (beams != cached_beam_count_ || scan.angle_min_rad != cached_angle_min_rad_ ||
      scan.angle_increment_rad != cached_increment_rad_) {
    for (int i = 0; i < beams; ++i) {
      beam_cos_[i] = std::cos(scan.angle(i));
      beam_sin_[i] = std::sin(scan.angle(i));
    }
    cached_beam_count_ = beams;
    cached_angle_min_rad_ = scan.angle_min_rad;
    cached_increment_rad_ = scan.angle_increment_rad;
  }
  double ox, oy;
  geometry_.worldToGrid(T_world_laser.x_m, T_world_laser.y_m, &ox, &oy);
  const double rel = T_world_laser.theta_rad - geometry_.origin().theta_rad;
  const double cr = std::cos(rel), sr = std::sin(rel);
  const double inv_res = 1.0 / geometry_.resolution();
  const int width = geometry_.width(), height = geometry_.height();
  CellWindow win{width, height, 0, 0};
  const detail::SegmentMarker marker(width, height, marks_.data());
  hit_count_ = 0;
  for (int i = 0; i < beams; ++i) {
    const std::uint8_t flags = scan.flags[i];
    const double r = scan.ranges_m[i];
    double range_m;
    bool is_hit;
    if (flags & (kBeamInvalid | kBeamDazzle)) {
      ++skipped_beams_;
      continue;
    }
    if (scan.hasReturn(i)) {
      range_m = r;
      is_hit = true;
    } else if ((flags & kBeamOverflow) || r >= scan.range_max_m) {
      if (options_.max_free_range_m <= 0.0) {
        ++skipped_beams_;
        continue;
      }
      range_m = options_.max_free_range_m;
      is_hit = false;
    } else {  // below range_min or NaN
      ++skipped_beams_;
      continue;
    }
    const double dxg = (cr * beam_cos_[i] - sr * beam_sin_[i]) * range_m * inv_res;
    const double dyg = (sr * beam_cos_[i] + cr * beam_sin_[i]) * range_m * inv_res;
    const double ex = ox + dxg, ey = oy + dyg;
    detail::GridSegment seg;
    seg.x0 = ox;
    seg.y0 = oy;
    seg.x1 = ex;
    seg.y1 = ey;
    const bool inside = ox >= 0.0 && oy >= 0.0 && ex >= 0.0 && ey >= 0.0 && ox < width &&
                        oy < height && ex < width && ey < height;
    if (!inside && !detail::clipToGrid(geometry_, &seg)) continue;
    marker.mark(seg, &win);
    if (is_hit) {
      const double fx = std::floor(ex), fy = std::floor(ey);
      if (fx >= 0.0 && fy >= 0.0 && fx < width && fy < height) {
        hit_cells_[hit_count_++] = static_cast<std::int64_t>(fy) * width + static_cast<int>(fx);
      }
    }
  }
  for (int k = 0; k < hit_count_; ++k) marks_[hit_cells_[k]] = 2;
  if (win.empty()) return;
  if (grid != nullptr && time_map != nullptr) {
    applyMarks<true, true>(win, grid, time_map);
  } else if (grid != nullptr) {
    applyMarks<true, false>(win, grid, time_map);
  } else if (time_map != nullptr) {
    applyMarks<false, true>(win, grid, time_map);
  } else {
    applyMarks<false, false>(win, grid, time_map);
  }
  if (dirty_.empty()) {
    dirty_ = win;
  } else {
    dirty_.x0 = std::min(dirty_.x0, win.x0);
    dirty_.y0 = std::min(dirty_.y0, win.y0);
    dirty_.x1 = std::max(dirty_.x1, win.x1);
    dirty_.y1 = std::max(dirty_.y1, win.y1);
  }
}

}  // namespace deltamap::core
