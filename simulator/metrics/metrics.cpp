#include "simulator/metrics/metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace deltamap::sim {

namespace {

// True when the map's state of `cell` differs from the truth only by where a surface lies,
// within r cells: an occupied map cell with occupied truth that near, or a free map cell over
// occupied truth with an occupied map cell that near.
bool surfaceOffByAtMost(const core::OccupancyGrid& map, const core::TriStateGrid& truth,
                        const core::CellIndex& cell, int r) {
  const core::GridGeometry& g = map.geometry();
  const auto kOccupied = static_cast<std::uint8_t>(core::CellState::kOccupied);
  const core::CellState m = map.state(g.linear(cell));
  const bool truth_occupied = truth.cells[static_cast<std::size_t>(g.linear(cell))] == kOccupied;
  if (m != core::CellState::kOccupied && !(m == core::CellState::kFree && truth_occupied)) {
    return false;
  }
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      const core::CellIndex q{cell.cx + dx, cell.cy + dy};
      if ((dx == 0 && dy == 0) || !g.contains(q)) continue;
      const std::int64_t j = g.linear(q);
      if (m == core::CellState::kOccupied ? truth.cells[static_cast<std::size_t>(j)] == kOccupied
                                          : map.state(j) == core::CellState::kOccupied) {
        return true;
      }
    }
  }
  return false;
}

// True when the centre of `cell` lies in the area of a change of a slot other than `slot`.
bool inOtherChangedSlot(const std::vector<MapChange>& changes, int slot,
                        const core::GridGeometry& g, const core::CellIndex& cell) {
  double x, y;
  g.cellCenter(cell, &x, &y);
  for (const MapChange& c : changes) {
    if (c.slot == slot) continue;
    if (x >= c.area.x_m && x <= c.area.x_m + c.area.w_m && y >= c.area.y_m &&
        y <= c.area.y_m + c.area.h_m) {
      return true;
    }
  }
  return false;
}

}  // namespace

double localizationError(const core::Pose2& gt, const core::Pose2& est) {
  return std::hypot(gt.x_m - est.x_m, gt.y_m - est.y_m);
}

void AveragedSeries::add(int k, double t_s, double value) {
  if (k < 0) return;
  if (k >= size()) samples_.resize(k + 1);
  Sample& s = samples_[k];
  if (s.count == 0) s.t_s = t_s;
  s.sum += value;
  ++s.count;
}

double AveragedSeries::mean(int k) const {
  const Sample& s = samples_[k];
  return s.count == 0 ? 0.0 : s.sum / s.count;
}

std::string AveragedSeries::toCsv(const std::string& value_name) const {
  std::string out = "t_s," + value_name + ",contributors\n";
  char line[96];
  for (int k = 0; k < size(); ++k) {
    if (samples_[k].count == 0) continue;
    std::snprintf(line, sizeof(line), "%.3f,%.6f,%d\n", samples_[k].t_s, mean(k),
                  samples_[k].count);
    out += line;
  }
  return out;
}

core::Result<core::AcceptanceResult> mapAcceptance(const core::OccupancyGrid& map,
                                                   const core::TriStateGrid& truth,
                                                   core::TriStateGrid* scratch) {
  map.toTriState(scratch);
  return core::acceptanceIndex(*scratch, truth);
}

namespace {

// Liang–Barsky clipping of p + t d, t in [t0, t1], to the rectangle [xmin, xmax] × [ymin, ymax]:
// false when it misses, else the clipped [t0, t1].
bool clipToRect(double px, double py, double dx, double dy, double xmin, double ymin, double xmax,
                double ymax, double* t0, double* t1) {
  const double d[2] = {dx, dy};
  const double p[2] = {px, py};
  const double lo[2] = {xmin, ymin}, hi[2] = {xmax, ymax};
  for (int a = 0; a < 2; ++a) {
    if (std::abs(d[a]) < 1e-15) {
      if (p[a] < lo[a] || p[a] > hi[a]) return false;
      continue;
    }
    double ta = (lo[a] - p[a]) / d[a], tb = (hi[a] - p[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    *t0 = std::max(*t0, ta);
    *t1 = std::min(*t1, tb);
    if (*t0 > *t1) return false;
  }
  return true;
}

// Distances along the ray (x, y) + t (c, s), t >= 0, (c, s) a unit vector, where it enters and
// leaves the rectangle; false when it misses.
bool rayThroughRect(double x, double y, double c, double s, const RectM& r, double* t_in,
                    double* t_out) {
  *t_in = 0.0;
  *t_out = 1e9;
  return clipToRect(x, y, c, s, r.x_m, r.y_m, r.x_m + r.w_m, r.y_m + r.h_m, t_in, t_out);
}

}  // namespace

bool segmentHitsRect(double x0, double y0, double x1, double y1, const RectM& r, double margin_m) {
  double t0 = 0.0, t1 = 1.0;
  return clipToRect(x0, y0, x1 - x0, y1 - y0, r.x_m - margin_m, r.y_m - margin_m,
                    r.x_m + r.w_m + margin_m, r.y_m + r.h_m + margin_m, &t0, &t1);
}

void ChangeObserver::addChange(int change_index, const MapChange& change) {
  if (change_index >= static_cast<int>(seen_at_.size())) {
    seen_at_.resize(change_index + 1, -1);
    touched_at_.resize(change_index + 1, -1);
    peak_altered_.resize(change_index + 1, 0);
    total_altered_.resize(change_index + 1, 0);
  }
  pending_.erase(std::remove_if(pending_.begin(), pending_.end(),
                                [&](const Pending& p) { return p.slot == change.slot; }),
                 pending_.end());
  pending_.push_back({change_index, change.slot, change.added, change.area});
}

void ChangeObserver::onScan(const core::Pose2& T_world_laser, const core::Scan& scan,
                            core::TimestampUs now_us) {
  if (pending_.empty()) return;
  const double lx = T_world_laser.x_m, ly = T_world_laser.y_m;
  const double tol = altered_tolerance_m_;
  for (std::size_t k = 0; k < pending_.size();) {
    const Pending& p = pending_[k];
    const core::TimestampUs seen = seen_at_[p.index];
    if (seen >= 0 && now_us > seen + window_us_) {
      pending_.erase(pending_.begin() + static_cast<long>(k));
      continue;
    }
    // Cheap rejection: the slot is out of laser range.
    const double px = std::clamp(lx, p.area.x_m, p.area.x_m + p.area.w_m);
    const double py = std::clamp(ly, p.area.y_m, p.area.y_m + p.area.h_m);
    int altered = 0;
    bool touched = false;
    if (std::hypot(px - lx, py - ly) <= scan.range_max_m) {
      for (int i = 0; i < scan.beam_count; ++i) {
        if (scan.flags[i] & (core::kBeamInvalid | core::kBeamDazzle)) continue;
        const double r = scan.hasReturn(i) ? scan.ranges_m[i] : scan.range_max_m;
        const double a = T_world_laser.theta_rad + scan.angle(i);
        const double c = std::cos(a), s = std::sin(a);
        if (!touched) touched = segmentHitsRect(lx, ly, lx + r * c, ly + r * s, p.area, margin_m_);
        double t_in = 0.0, t_out = 0.0;
        if (!rayThroughRect(lx, ly, c, s, p.area, &t_in, &t_out)) continue;
        if (p.added) {
          // Ends on the new container's surface, well short of where the old beam went.
          if (scan.hasReturn(i) && std::abs(r - t_in) <= tol && t_out - r > tol) ++altered;
        } else if (r > t_in + tol) {
          ++altered;  // runs into the vacated slot
        }
      }
    }
    if (touched && touched_at_[p.index] < 0) touched_at_[p.index] = now_us;
    peak_altered_[p.index] = std::max(peak_altered_[p.index], altered);
    total_altered_[p.index] += altered;
    if (seen < 0 && altered >= min_altered_beams_) seen_at_[p.index] = now_us;
    ++k;
  }
}

int ChangeObserver::seenCount() const {
  int n = 0;
  for (core::TimestampUs t : seen_at_) n += t >= 0;
  return n;
}

int ChangeObserver::touchedCount() const {
  int n = 0;
  for (core::TimestampUs t : touched_at_) n += t >= 0;
  return n;
}

void ChangeMapScorer::check(core::TimestampUs now_us, const std::vector<core::TimestampUs>& seen_at,
                            const std::vector<MapChange>& changes,
                            const core::GridGeometry& geometry, const core::TriStateGrid& truth,
                            const core::OccupancyGrid& map, const core::TimeMap& time_map) {
  if (done_.size() < changes.size()) done_.resize(changes.size(), 0);
  const double now_s = core::usToSeconds(now_us);
  for (std::size_t c = 0; c < changes.size() && c < seen_at.size(); ++c) {
    if (done_[c] || seen_at[c] < 0) continue;
    const double seen_s = core::usToSeconds(seen_at[c]);
    if (now_s < seen_s + deadline_s_) continue;
    done_[c] = 1;
    ChangeScore score;
    score.change = static_cast<int>(c);
    score.seen_s = seen_s;
    score.checked_s = now_s;
    const MapChange& ch = changes[c];
    const double threshold =
        std::exp(-(now_s - core::usToSeconds(ch.stamp_us)) / forgetting_time_s_);
    const core::CellIndex lo = geometry.worldToCell(ch.area.x_m, ch.area.y_m);
    const core::CellIndex hi =
        geometry.worldToCell(ch.area.x_m + ch.area.w_m, ch.area.y_m + ch.area.h_m);
    for (int cy = lo.cy - 1; cy <= hi.cy + 1; ++cy) {
      for (int cx = lo.cx - 1; cx <= hi.cx + 1; ++cx) {
        const core::CellIndex cell{cx, cy};
        if (!geometry.contains(cell)) continue;
        const std::int64_t i = geometry.linear(cell);
        if (time_map.value(i) <= threshold) continue;  // not observed since the change
        // The one-cell ring is judged only outside the other slots the fork-lift changed:
        // their cells are scored with their own changes.
        double x, y;
        geometry.cellCenter(cell, &x, &y);
        const bool ring = x < ch.area.x_m || x > ch.area.x_m + ch.area.w_m || y < ch.area.y_m ||
                          y > ch.area.y_m + ch.area.h_m;
        if (ring && inOtherChangedSlot(changes, ch.slot, geometry, cell)) continue;
        const core::CellState m = map.state(i);
        if (m == core::CellState::kUnknown) continue;
        const auto t = static_cast<core::CellState>(truth.cells[static_cast<std::size_t>(i)]);
        if (m == t) {
          ++score.agree_strict;
          ++score.agree;
          continue;
        }
        ++score.disagree_strict;
        // A surface mapped a cell or so off still agrees with the tolerance.
        const bool near = surfaceOffByAtMost(map, truth, cell, surface_tolerance_cells_);
        if (near) {
          ++score.agree;
        } else {
          ++score.disagree;
        }
      }
    }
    const std::int64_t n = score.agree + score.disagree;
    score.mapped = n >= min_cells_ && double(score.agree) >= min_agreement_ * double(n);
    score.mapped_strict =
        n >= min_cells_ && double(score.agree_strict) >= min_agreement_ * double(n);
    scores_.push_back(score);
  }
}

int ChangeMapScorer::mappedCount() const {
  int n = 0;
  for (const auto& s : scores_) n += s.mapped ? 1 : 0;
  return n;
}

int ChangeMapScorer::mappedStrictCount() const {
  int n = 0;
  for (const auto& s : scores_) n += s.mapped_strict ? 1 : 0;
  return n;
}

FalseChangeCount countFalseChanges(const core::OccupancyGrid& map, const core::TriStateGrid& m0,
                                   const core::TriStateGrid& truth_now,
                                   const std::vector<MapChange>& changes) {
  FalseChangeCount out;
  const core::GridGeometry& g = map.geometry();
  const std::int64_t n = g.cellCount();
  if (static_cast<std::int64_t>(m0.cells.size()) != n ||
      static_cast<std::int64_t>(truth_now.cells.size()) != n) {
    return out;
  }
  // Cells whose centre some change covered.
  std::vector<std::uint8_t> dynamic(static_cast<std::size_t>(n), 0);
  for (const MapChange& c : changes) {
    const core::CellIndex lo = g.worldToCell(c.area.x_m, c.area.y_m);
    const core::CellIndex hi = g.worldToCell(c.area.x_m + c.area.w_m, c.area.y_m + c.area.h_m);
    for (int cy = std::max(0, lo.cy); cy <= std::min(g.height() - 1, hi.cy); ++cy) {
      for (int cx = std::max(0, lo.cx); cx <= std::min(g.width() - 1, hi.cx); ++cx) {
        double x, y;
        g.cellCenter({cx, cy}, &x, &y);
        if (x >= c.area.x_m && x <= c.area.x_m + c.area.w_m && y >= c.area.y_m &&
            y <= c.area.y_m + c.area.h_m) {
          dynamic[static_cast<std::size_t>(g.linear({cx, cy}))] = 1;
        }
      }
    }
  }
  const auto kUnknown = static_cast<std::uint8_t>(core::CellState::kUnknown);
  for (std::int64_t i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const auto s = static_cast<std::uint8_t>(map.state(i));
    if (s == kUnknown) continue;
    if (dynamic[k] && s != truth_now.cells[k]) ++out.stale;
    if (s == m0.cells[k]) continue;
    ++out.changed;
    if (dynamic[k]) continue;
    ++out.false_changes;
    const bool near = surfaceOffByAtMost(map, truth_now, g.fromLinear(i), 1);
    if (!near) ++out.false_changes_tolerant;
  }
  return out;
}

}  // namespace deltamap::sim
