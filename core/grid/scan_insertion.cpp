#include "core/grid/scan_insertion.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/common/check.h"
#include "core/grid/ray_tracer.h"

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
  stride_ = geometry_.width() + 2;
  // One padding cell on every side, plus 16 bytes so row-chunked scans may read past a row.
  marks_.assign(static_cast<std::size_t>(stride_) * (geometry_.height() + 2) + 16, 0);
  clearDirty();
}

void ScanInserter::clearDirty() { dirty_ = CellWindow{0, 0, 0, 0}; }

bool ScanInserter::traceSegment(double x0, double y0, double x1, double y1,
                                CellWindow* scan_window) {
  detail::GridSegment s;
  s.x0 = x0;
  s.y0 = y0;
  s.x1 = x1;
  s.y1 = y1;
  if (!detail::clipToGrid(geometry_, &s)) return false;
  detail::Walk w;
  w.init(s, 0, 0, geometry_.width() - 1, geometry_.height() - 1);
  const int ex = w.cx + w.sx * w.rx, ey = w.cy + w.sy * w.ry;
  scan_window->x0 = std::min({scan_window->x0, w.cx, ex});
  scan_window->x1 = std::max({scan_window->x1, w.cx + 1, ex + 1});
  scan_window->y0 = std::min({scan_window->y0, w.cy, ey});
  scan_window->y1 = std::max({scan_window->y1, w.cy + 1, ey + 1});
  std::uint8_t* m = marks_.data() + static_cast<std::int64_t>(w.cy + 1) * stride_ + (w.cx + 1);
  const std::int64_t step_x = w.sx, step_y = static_cast<std::int64_t>(w.sy) * stride_;
  *m = 1;
  for (int k = w.rx + w.ry; k > 0; --k) {
    m += w.advance() ? step_x : step_y;
    *m = 1;
  }
  return true;
}

void ScanInserter::applyMarks(const CellWindow& window, OccupancyGrid* grid, TimeMap* time_map) {
  const int width = geometry_.width();
  std::int16_t* occ = grid != nullptr ? grid->mutableData().data() : nullptr;
  double* stamps = time_map != nullptr ? time_map->mutableStamps() : nullptr;
  const double g = time_map != nullptr ? time_map->accumulator() : 0.0;
  std::int16_t lo = 0, hi = 0, hit = 0, miss = 0;
  if (occ != nullptr) {
    lo = grid->options().clamp_min;
    hi = grid->options().clamp_max;
    hit = grid->options().hit_delta;
    miss = grid->options().miss_delta;
  }
  for (int y = window.y0; y < window.y1; ++y) {
    std::uint8_t* mrow = marks_.data() + static_cast<std::int64_t>(y + 1) * stride_ + 1;
    const std::int64_t row = static_cast<std::int64_t>(y) * width;
    for (int x = window.x0; x < window.x1; ++x) {
      const std::uint8_t mk = mrow[x];
      if (mk == 0) continue;
      mrow[x] = 0;
      if (occ != nullptr) {
        const int v = occ[row + x] + (mk == 2 ? hit : miss);
        occ[row + x] = static_cast<std::int16_t>(std::min<int>(std::max<int>(v, lo), hi));
      }
      if (stamps != nullptr) stamps[row + x] = g;
    }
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
    if (!traceSegment(ox, oy, ex, ey, &win)) continue;
    if (is_hit) {
      const double fx = std::floor(ex), fy = std::floor(ey);
      if (fx >= 0.0 && fy >= 0.0 && fx < width && fy < height) {
        hit_cells_[hit_count_++] = static_cast<std::int64_t>(fy) * width + static_cast<int>(fx);
      }
    }
  }
  for (int k = 0; k < hit_count_; ++k) {
    const CellIndex c = geometry_.fromLinear(hit_cells_[k]);
    marks_[static_cast<std::int64_t>(c.cy + 1) * stride_ + (c.cx + 1)] = 2;
  }
  if (win.empty()) return;
  applyMarks(win, grid, time_map);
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
