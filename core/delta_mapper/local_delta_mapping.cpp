#include "core/delta_mapper/local_delta_mapping.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

#include "core/grid/ray_tracer.h"
#include "core/merge/delta_merge.h"

namespace deltamap::core {
namespace {

// Reserves n elements and writes them once (then empties the vector, keeping its capacity).
template <typename T>
void reserveTouched(std::vector<T>* v, std::size_t n) {
  v->resize(n);
  v->clear();
}

// Cells of margin around the Δ-map's observed window: the aligner needs some static
// structure beyond the changed cells.
constexpr int kCropMarginCells = 4;

ScanGraphAlignerOptions withLaser(ScanGraphAlignerOptions o, const Pose2& T_robot_laser,
                                  int capacity) {
  o.T_robot_laser = T_robot_laser;
  o.capacity = std::max(o.capacity, capacity);
  return o;
}

}  // namespace

std::int64_t suppressSurfaceJitter(const TriStateGrid& map, const Pose2& T_map_delta,
                                   int tolerance_cells, TriStateGrid* delta) {
  if (tolerance_cells <= 0) return 0;
  const GridGeometry& dg = delta->geometry;
  const GridGeometry& mg = map.geometry;
  const auto kOcc = static_cast<std::uint8_t>(CellState::kOccupied);
  const auto kFree = static_cast<std::uint8_t>(CellState::kFree);
  const int t = tolerance_cells;
  // Map cell under each Δ cell (-1 outside the map).
  auto mapCellOf = [&](int cx, int cy) -> std::int64_t {
    double wx, wy, mx, my;
    dg.cellCenter({cx, cy}, &wx, &wy);
    T_map_delta.transformPoint(wx, wy, &mx, &my);
    const CellIndex c = mg.worldToCell(mx, my);
    return mg.contains(c) ? mg.linear(c) : -1;
  };
  auto mapOccupiedNear = [&](std::int64_t m) {
    const CellIndex c = mg.fromLinear(m);
    for (int dy = -t; dy <= t; ++dy)
      for (int dx = -t; dx <= t; ++dx) {
        const CellIndex n{c.cx + dx, c.cy + dy};
        if (mg.contains(n) && map.cells[static_cast<std::size_t>(mg.linear(n))] == kOcc)
          return true;
      }
    return false;
  };
  auto deltaOccupiedNear = [&](int cx, int cy) {
    for (int dy = -t; dy <= t; ++dy)
      for (int dx = -t; dx <= t; ++dx) {
        const CellIndex n{cx + dx, cy + dy};
        if (dg.contains(n) && delta->cells[static_cast<std::size_t>(dg.linear(n))] == kOcc)
          return true;
      }
    return false;
  };
  // Decide on the unmodified Δ-map first, then clear, so the order of cells does not matter.
  std::vector<std::int64_t> clear;
  for (int cy = 0; cy < dg.height(); ++cy) {
    for (int cx = 0; cx < dg.width(); ++cx) {
      const std::uint8_t d = delta->cells[static_cast<std::size_t>(dg.linear({cx, cy}))];
      if (d != kOcc && d != kFree) continue;
      const std::int64_t m = mapCellOf(cx, cy);
      if (m < 0) continue;
      const std::uint8_t mv = map.cells[static_cast<std::size_t>(m)];
      if (d == kOcc && mv != kOcc && mapOccupiedNear(m)) clear.push_back(dg.linear({cx, cy}));
      if (d == kFree && mv == kOcc && deltaOccupiedNear(cx, cy)) {
        clear.push_back(dg.linear({cx, cy}));
      }
    }
  }
  for (std::int64_t i : clear) {
    delta->cells[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(CellState::kUnknown);
  }
  return static_cast<std::int64_t>(clear.size());
}

Status LocalDeltaMappingOptions::validate() const {
  if (auto s = graph.validate(); !s.isOk()) return s;
  if (auto s = renderer.validate(); !s.isOk()) return s;
  if (auto s = aligner.validate(); !s.isOk()) return s;
  if (!std::isfinite(search_radius_m) || search_radius_m < 0.0 || search_radius_m > 10.0) {
    return invalidArgument("local_delta_mapping.search_radius_m must be in [0, 10]");
  }
  if (!std::isfinite(search_angle_rad) || search_angle_rad < 0.0 || search_angle_rad > 3.2) {
    return invalidArgument("local_delta_mapping.search_angle_rad must be in [0, pi]");
  }
  if (!std::isfinite(prior_margin) || prior_margin < 0.0 || prior_margin > 10.0) {
    return invalidArgument("local_delta_mapping.prior_margin must be in [0, 10]");
  }
  if (min_scans < 1) return invalidArgument("local_delta_mapping.min_scans must be >= 1");
  if (!(max_pose_deviation_m > 0.0) || !(max_pose_deviation_rad > 0.0)) {
    return invalidArgument("local_delta_mapping.max_pose_deviation_* must be > 0");
  }
  if (!std::isfinite(change_support_radius_m) || change_support_radius_m < 0.0 ||
      !std::isfinite(removal_support_radius_m) || removal_support_radius_m < 0.0 ||
      !(unflagged_removal_depth_m >= 0.0 && unflagged_removal_depth_m <= 5.0) ||
      !(unflagged_addition_clearance_m >= 0.0 && unflagged_addition_clearance_m <= 5.0)) {
    return invalidArgument(
        "local_delta_mapping.change_support_radius_m and removal_support_radius_m must be >= 0, "
        "unflagged_removal_depth_m and unflagged_addition_clearance_m in [0, 5]");
  }
  if (!(max_changed_structure_fraction >= 0.0 && max_changed_structure_fraction <= 1.0)) {
    return invalidArgument("local_delta_mapping.max_changed_structure_fraction must be in [0, 1]");
  }
  if (!(min_removal_depth_m >= 0.0 && min_removal_depth_m <= 5.0)) {
    return invalidArgument("local_delta_mapping.min_removal_depth_m must be in [0, 5]");
  }
  if (surface_tolerance_cells < 0 || surface_tolerance_cells > 5) {
    return invalidArgument("local_delta_mapping.surface_tolerance_cells must be in [0, 5]");
  }
  return Status::ok();
}

LocalDeltaMappingJob::LocalDeltaMappingJob(const GridGeometry& geometry,
                                           const OccupancyGridOptions& grid_options,
                                           const LocalDeltaMappingOptions& options, int capacity,
                                           const Pose2& T_robot_laser)
    : geometry_(geometry),
      options_(options),
      T_robot_laser_(T_robot_laser),
      capacity_(capacity),
      snapshot_(geometry, grid_options),
      graph_(withLaser(options.graph, T_robot_laser, capacity)),
      renderer_(geometry, options.renderer),
      aligner_(options.aligner) {
  // Every per-cell buffer is reserved for the whole map and written once here, so its pages
  // are resident from the start: a job over a larger window than any before touches no new
  // memory, and a daemon's RSS does not step up hours into a run when such an episode comes.
  const auto cells = static_cast<std::size_t>(geometry.cellCount());
  reserveTouched(&tracked_, static_cast<std::size_t>(capacity));
  reserveTouched(&aligned_, static_cast<std::size_t>(capacity));
  reserveTouched(&support_, cells);
  reserveTouched(&recency_, cells);
  reserveTouched(&removal_, cells);
  reserveTouched(&scratch_, cells);
  reserveTouched(&dist_free_, cells);
  reserveTouched(&dist_occupied_, cells);
  reserveTouched(&delta_.cells, cells);
  verdicts_.resize(static_cast<std::size_t>(capacity) * kMaxBeams);
  snapshot_tri_.geometry = geometry;
  snapshot_tri_.cells.resize(cells);
  delta_full_.geometry = geometry;
  delta_full_.cells.resize(cells);
}

Status LocalDeltaMappingJob::load(const ScanStore& store, const OccupancyGrid& map) {
  if (!map.geometry().sameAs(geometry_)) {
    return invalidArgument("local Δ-mapping job: map geometry differs from the job's");
  }
  if (store.size() > capacity_) {
    return outOfRange("local Δ-mapping job: more stored scans than the job's capacity");
  }
  graph_.clear();
  tracked_.clear();
  aligned_.clear();
  for (int i = 0; i < store.size(); ++i) {
    const StoredScan& e = store.at(i);
    if (auto s = graph_.addScan(e.T_map_robot, e.T_odom_robot, e.scan); !s.isOk()) return s;
    tracked_.push_back(e.T_map_robot);
    std::copy(e.verdicts.begin(), e.verdicts.end(),
              verdicts_.begin() + static_cast<std::ptrdiff_t>(i) * kMaxBeams);
  }
  count_ = store.size();
  last_scan_stamp_us_ = count_ > 0 ? store.at(count_ - 1).scan.stamp_us : 0;
  suppressed_cells_ = 0;
  unsupported_cells_ = 0;
  std::memcpy(snapshot_.mutableData().data(), map.data().data(),
              map.data().size() * sizeof(std::int16_t));
  accepted_ = false;
  reason_.clear();
  alignment_ = AlignmentResult();
  return Status::ok();
}

Status LocalDeltaMappingJob::run() {
  accepted_ = false;
  aligned_.clear();
  suppressed_cells_ = 0;
  unsupported_cells_ = 0;
  shallow_beams_ = 0;
  changed_structure_fraction_ = -1.0;
  if (count_ < options_.min_scans) {
    reason_ = "too few stored scans (" + std::to_string(count_) + ")";
    return Status::ok();
  }
  // Scan Alignment: a Lu–Milios pose graph gives consistent poses, softly anchored to the
  // localisation so the Δ-map lands in the map frame.
  if (auto s = graph_.align(); !s.isOk()) {
    reason_ = "scan graph alignment failed: " + s.message();
    return Status::ok();
  }
  for (int i = 0; i < count_; ++i) {
    aligned_.push_back(graph_.alignedPose(i));
    const Pose2 d = tracked_[static_cast<std::size_t>(i)].between(aligned_.back());
    if (std::hypot(d.x_m, d.y_m) > options_.max_pose_deviation_m ||
        std::abs(d.theta_rad) > options_.max_pose_deviation_rad) {
      std::ostringstream s;
      s << "scan graph disagrees with localisation at scan " << i << " by "
        << std::hypot(d.x_m, d.y_m) << " m / " << d.theta_rad << " rad";
      reason_ = s.str();
      return Status::ok();
    }
  }
  renderer_.render(graph_);
  const CellWindow w = renderer_.window();
  if (w.empty() || renderer_.observedCellCount() == 0) {
    reason_ = "the stored scans observed no cell";
    return Status::ok();
  }
  renderer_.toTriState(&delta_full_);

  // Crop the Δ-map to its observed window plus a margin (a smaller grid to align).
  const int x0 = std::max(0, w.x0 - kCropMarginCells), y0 = std::max(0, w.y0 - kCropMarginCells);
  const int x1 = std::min(geometry_.width(), w.x1 + kCropMarginCells);
  const int y1 = std::min(geometry_.height(), w.y1 + kCropMarginCells);
  double ox, oy;
  geometry_.gridToWorld(x0, y0, &ox, &oy);
  auto crop = GridGeometry::create({ox, oy, geometry_.origin().theta_rad}, geometry_.resolution(),
                                   x1 - x0, y1 - y0);
  if (!crop.isOk()) {
    reason_ = "Δ-map crop: " + crop.status().message();
    return Status::ok();
  }
  crop_x0_ = x0;
  crop_y0_ = y0;
  delta_.geometry = *crop;
  delta_.cells.resize(static_cast<std::size_t>(crop->cellCount()));
  for (int cy = y0; cy < y1; ++cy) {
    std::memcpy(&delta_.cells[static_cast<std::size_t>(cy - y0) * (x1 - x0)],
                &delta_full_.cells[static_cast<std::size_t>(geometry_.linear({x0, cy}))],
                static_cast<std::size_t>(x1 - x0));
  }
  recency_.clear();
  if (useRecency()) {
    recency_.resize(delta_.cells.size());
    for (int cy = y0; cy < y1; ++cy) {
      for (int cx = x0; cx < x1; ++cx) {
        recency_[static_cast<std::size_t>(cy - y0) * (x1 - x0) + (cx - x0)] =
            static_cast<float>(renderer_.recency(geometry_.linear({cx, cy})));
      }
    }
  }

  // Map Merge, alignment part: the rigid transform that overlays the Δ-map on the map,
  // searched around the graph's estimate (identity: the Δ-map is already in the map frame).
  snapshot_.toTriState(&snapshot_tri_);
  // The change support (where the detector's disagreeing beams went) is computed first: an
  // episode whose Δ-map disagrees with the map nearly everywhere is a pose error, not a change.
  computeSnapshotDistances();
  computeChangeSupport();
  if (options_.change_support_radius_m > 0.0) {
    std::int64_t occupied = 0, changed = 0;
    const auto kOccupied = static_cast<std::uint8_t>(CellState::kOccupied);
    for (std::size_t k = 0; k < delta_.cells.size(); ++k) {
      if (delta_.cells[k] != kOccupied) continue;
      ++occupied;
      if (support_[k]) ++changed;
    }
    changed_structure_fraction_ = occupied > 0 ? double(changed) / double(occupied) : 0.0;
    if (changed_structure_fraction_ > options_.max_changed_structure_fraction) {
      std::ostringstream m;
      m << "refused: " << changed << " of " << occupied
        << " occupied Δ-map cells disagree with the map (a pose error, not a change)";
      reason_ = m.str();
      return Status::ok();
    }
  }
  AlignmentPrior prior;
  prior.search_radius_m = options_.search_radius_m;
  prior.search_angle_rad = options_.search_angle_rad;
  prior.prior_margin = options_.prior_margin;
  auto result = aligner_.alignLocal(snapshot_tri_, delta_, prior);
  if (!result.isOk()) {
    reason_ = "map alignment refused: " + result.status().message();
    return Status::ok();
  }
  alignment_ = std::move(result).value();
  accepted_ = alignment_.accepted;
  reason_ = alignment_.reason;
  if (accepted_) {
    applyChangeSupport();
    suppressed_cells_ = suppressSurfaceJitter(snapshot_tri_, alignment_.transform(),
                                              options_.surface_tolerance_cells, &delta_);
  }
  return Status::ok();
}

namespace {

// Grows the 1-cells of mask (width × height) by r cells (square Chebyshev neighbourhood,
// separable); tmp is scratch of the same size.
void growMask(int width, int height, int r, std::vector<std::uint8_t>* mask,
              std::vector<std::uint8_t>* tmp) {
  std::vector<std::uint8_t>& m = *mask;
  std::vector<std::uint8_t>& t = *tmp;
  t.assign(m.size(), 0);
  auto at = [width](int x, int y) { return static_cast<std::size_t>(y) * width + x; };
  for (int y = 0; y < height; ++y) {
    int last = -1000000;
    for (int x = 0; x < width; ++x) {
      if (m[at(x, y)]) last = x;
      if (x - last <= r) t[at(x, y)] = 1;
    }
    last = 1000000;
    for (int x = width - 1; x >= 0; --x) {
      if (m[at(x, y)]) last = x;
      if (last - x <= r) t[at(x, y)] = 1;
    }
  }
  for (int x = 0; x < width; ++x) {
    int last = -1000000;
    for (int y = 0; y < height; ++y) {
      if (t[at(x, y)]) last = y;
      m[at(x, y)] = (y - last <= r) ? 1 : 0;
    }
    last = 1000000;
    for (int y = height - 1; y >= 0; --y) {
      if (t[at(x, y)]) last = y;
      if (last - y <= r) m[at(x, y)] = 1;
    }
  }
}

}  // namespace

CellState LocalDeltaMappingJob::snapshotState(int cx, int cy) const {
  const CellIndex full{cx + crop_x0_, cy + crop_y0_};
  if (!geometry_.contains(full)) return CellState::kUnknown;
  return static_cast<CellState>(
      snapshot_tri_.cells[static_cast<std::size_t>(geometry_.linear(full))]);
}

bool LocalDeltaMappingJob::snapshotOccupied(int cx, int cy) const {
  return snapshotState(cx, cy) == CellState::kOccupied;
}

bool LocalDeltaMappingJob::snapshotFree(int cx, int cy) const {
  return snapshotState(cx, cy) == CellState::kFree;
}

void LocalDeltaMappingJob::computeChangeSupport() {
  shallow_beams_ = 0;
  unflagged_support_beams_ = 0;
  if (options_.change_support_radius_m <= 0.0) return;
  const GridGeometry& g = delta_.geometry;
  const auto kFreeState = static_cast<std::uint8_t>(CellState::kFree);
  const int depth_cells =
      options_.min_removal_depth_m <= 0.0
          ? 0
          : std::max(1,
                     static_cast<int>(std::lround(options_.min_removal_depth_m / g.resolution())));
  support_.assign(static_cast<std::size_t>(g.cellCount()), 0);
  removal_.assign(static_cast<std::size_t>(g.cellCount()), 0);
  auto mark = [&](std::vector<std::uint8_t>* mask, int cx, int cy) {
    if (cx >= 0 && cy >= 0 && cx < g.width() && cy < g.height()) {
      (*mask)[static_cast<std::size_t>(g.linear({cx, cy}))] = 1;
    }
  };
  const int unflagged_depth =
      options_.unflagged_removal_depth_m <= 0.0
          ? 0
          : std::max(1, static_cast<int>(
                            std::lround(options_.unflagged_removal_depth_m / g.resolution())));
  const int unflagged_clearance =
      options_.unflagged_addition_clearance_m <= 0.0
          ? 0
          : std::max(1, static_cast<int>(
                            std::lround(options_.unflagged_addition_clearance_m / g.resolution())));
  const auto kOccupiedState = static_cast<std::uint8_t>(CellState::kOccupied);
  for (int i = 0; i < count_; ++i) {
    const Scan& scan = graph_.scan(i);
    const Pose2 laser = aligned_[static_cast<std::size_t>(i)].compose(T_robot_laser_);
    const std::uint8_t* verdict = &verdicts_[static_cast<std::size_t>(i) * kMaxBeams];
    for (int b = 0; b < scan.beam_count; ++b) {
      const bool flagged = verdict[b] != 0;
      if (!flagged && (!scan.hasReturn(b) || (unflagged_depth == 0 && unflagged_clearance == 0))) {
        continue;
      }
      const double range = scan.hasReturn(b) ? scan.ranges_m[b] : scan.range_max_m;
      double ex, ey;
      laser.transformPoint(range * std::cos(scan.angle(b)), range * std::sin(scan.angle(b)), &ex,
                           &ey);
      bool supported = false;
      if (scan.hasReturn(b)) {
        const CellIndex c = g.worldToCell(ex, ey);
        // A new surface: any flagged return; an unflagged one only in open map space.
        if (flagged || (unflagged_clearance > 0 && snapshotFree(c.cx, c.cy) &&
                        farInSnapshot(c.cx, c.cy, unflagged_clearance, kOccupiedState))) {
          mark(&support_, c.cx, c.cy);
          supported = !flagged;
        }
      }
      // Map surfaces the beam passed through: something left there. Unless it ran deep into
      // the map's structure, or through it into free space beyond, it is a shallow overshoot
      // (a pose error) and supports no removal (see min_removal_depth_m). An unflagged beam
      // must run deep (unflagged_removal_depth_m).
      const int need_depth = flagged ? depth_cells : unflagged_depth;
      if (!flagged && need_depth == 0) {
        unflagged_support_beams_ += supported;
        continue;
      }
      // An unflagged beam is traced from where it first comes near map structure: steps of
      // the distance to the nearest map-occupied cell skip the open space (most beams agree
      // with the map and meet structure only at their return).
      double sx = laser.x_m, sy = laser.y_m;
      if (!flagged && !skipToStructure(laser.x_m, laser.y_m, ex, ey, &sx, &sy)) {
        unflagged_support_beams_ += supported;
        continue;
      }
      path_count_ = 0;
      bool entered = false, deep = need_depth == 0;
      int free_after = 0;
      traverseRay(g, sx, sy, ex, ey, [&](int cx, int cy) {
        if (snapshotOccupied(cx, cy)) {
          entered = true;
          if (path_count_ < static_cast<int>(path_.size())) path_[path_count_++] = {cx, cy};
          if (!deep) deep = farInSnapshot(cx, cy, need_depth, kFreeState);
        } else if (entered && snapshotFree(cx, cy)) {
          ++free_after;
        }
        return true;
      });
      // The return cell itself (and the one before it) may be the far surface.
      const bool through = flagged && free_after >= depth_cells + 2;
      if (!deep && !through) {
        if (flagged) ++shallow_beams_;
        unflagged_support_beams_ += supported;
        continue;
      }
      unflagged_support_beams_ += !flagged;
      for (int k = 0; k < path_count_; ++k) {
        mark(&support_, path_[k].cx, path_[k].cy);
        mark(&removal_, path_[k].cx, path_[k].cy);
      }
    }
  }
  const double res = g.resolution();
  const int r_new =
      std::max(1, static_cast<int>(std::lround(options_.change_support_radius_m / res)));
  const double removal_m = options_.removal_support_radius_m > 0.0
                               ? options_.removal_support_radius_m
                               : options_.change_support_radius_m;
  const int r_removal = std::max(1, static_cast<int>(std::lround(removal_m / res)));
  growMask(g.width(), g.height(), r_new, &support_, &scratch_);
  growMask(g.width(), g.height(), r_removal, &removal_, &scratch_);
}

void LocalDeltaMappingJob::applyChangeSupport() {
  unsupported_cells_ = 0;
  if (options_.change_support_radius_m <= 0.0) return;
  const GridGeometry& g = delta_.geometry;
  const auto kFree = static_cast<std::uint8_t>(CellState::kFree);
  const auto kUnknown = static_cast<std::uint8_t>(CellState::kUnknown);
  for (int cy = 0; cy < g.height(); ++cy) {
    for (int cx = 0; cx < g.width(); ++cx) {
      const auto k = static_cast<std::size_t>(g.linear({cx, cy}));
      const std::uint8_t d = delta_.cells[k];
      if (d == kUnknown) continue;
      // Clearing a map surface needs removal support; anything else the wider support.
      const bool clears = d == kFree && snapshotOccupied(cx, cy);
      const bool supported = clears ? removal_[k] != 0 : support_[k] != 0;
      if (!supported) {
        delta_.cells[k] = kUnknown;
        ++unsupported_cells_;
      }
    }
  }
}

bool LocalDeltaMappingJob::farInSnapshot(int cx, int cy, int r, std::uint8_t other) const {
  const int x = cx + crop_x0_ - dist_x0_, y = cy + crop_y0_ - dist_y0_;
  const auto kOccupied = static_cast<std::uint8_t>(CellState::kOccupied);
  const auto kFree = static_cast<std::uint8_t>(CellState::kFree);
  if (r <= kDistanceMarginCells && (other == kFree || other == kOccupied) && x >= 0 && y >= 0 &&
      x < dist_w_ && y < dist_h_) {
    const std::vector<std::uint8_t>& d = other == kFree ? dist_free_ : dist_occupied_;
    return d[static_cast<std::size_t>(y) * dist_w_ + x] > r;
  }
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      if (snapshotState(cx + dx, cy + dy) == static_cast<CellState>(other)) return false;
    }
  }
  return true;
}

bool LocalDeltaMappingJob::skipToStructure(double x0, double y0, double x1, double y1, double* sx,
                                           double* sy) const {
  const GridGeometry& g = delta_.geometry;
  const double len = std::hypot(x1 - x0, y1 - y0);
  if (!(len > 0.0)) return false;
  const double ux = (x1 - x0) / len, uy = (y1 - y0) / len, res = g.resolution();
  double t = 0.0;
  while (t < len) {
    const double x = x0 + ux * t, y = y0 + uy * t;
    const CellIndex c = g.worldToCell(x, y);
    const int wx = c.cx + crop_x0_ - dist_x0_, wy = c.cy + crop_y0_ - dist_y0_;
    if (wx < 0 || wy < 0 || wx >= dist_w_ || wy >= dist_h_) break;  // trace from here
    const int d = dist_occupied_[static_cast<std::size_t>(wy) * dist_w_ + wx];
    // No occupied cell within d cells of this one: d - 1 cells further along the beam (in
    // either axis) are still in that square.
    if (d <= 1) break;
    t += (d - 1) * res;
  }
  // The last step's square covered the return too: open space all the way.
  if (t >= len) return false;
  *sx = x0 + ux * t;
  *sy = y0 + uy * t;
  return true;
}

void LocalDeltaMappingJob::computeSnapshotDistances() {
  // The crop grown by the margin: a cell of the crop has every cell within the margin inside
  // the window (or outside the map, where the snapshot is unknown), so the distances of the two
  // passes below are exact up to the margin.
  const int m = kDistanceMarginCells;
  dist_x0_ = std::max(0, crop_x0_ - m);
  dist_y0_ = std::max(0, crop_y0_ - m);
  const int x1 = std::min(geometry_.width(), crop_x0_ + delta_.geometry.width() + m);
  const int y1 = std::min(geometry_.height(), crop_y0_ + delta_.geometry.height() + m);
  dist_w_ = std::max(0, x1 - dist_x0_);
  dist_h_ = std::max(0, y1 - dist_y0_);
  const auto n = static_cast<std::size_t>(dist_w_) * static_cast<std::size_t>(dist_h_);
  dist_free_.assign(n, 255);
  dist_occupied_.assign(n, 255);
  const auto kOccupied = static_cast<std::uint8_t>(CellState::kOccupied);
  const auto kFree = static_cast<std::uint8_t>(CellState::kFree);
  for (int y = 0; y < dist_h_; ++y) {
    const std::uint8_t* row =
        &snapshot_tri_.cells[static_cast<std::size_t>(geometry_.linear({dist_x0_, dist_y0_ + y}))];
    for (int x = 0; x < dist_w_; ++x) {
      const std::size_t k = static_cast<std::size_t>(y) * dist_w_ + x;
      if (row[x] == kFree) dist_free_[k] = 0;
      if (row[x] == kOccupied) dist_occupied_[k] = 0;
    }
  }
  // Two-pass chamfer with unit weights on all 8 neighbours: the exact Chebyshev distance.
  const int w = dist_w_, h = dist_h_;
  for (std::vector<std::uint8_t>* dist : {&dist_free_, &dist_occupied_}) {
    std::uint8_t* d = dist->data();
    auto relax = [&](std::size_t k, int x, int y) {
      if (x < 0 || y < 0 || x >= w || y >= h) return;
      const std::uint8_t v = d[static_cast<std::size_t>(y) * w + x];
      if (v < 255 && v + 1 < d[k]) d[k] = static_cast<std::uint8_t>(v + 1);
    };
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const std::size_t k = static_cast<std::size_t>(y) * w + x;
        relax(k, x - 1, y);
        relax(k, x - 1, y - 1);
        relax(k, x, y - 1);
        relax(k, x + 1, y - 1);
      }
    }
    for (int y = h - 1; y >= 0; --y) {
      for (int x = w - 1; x >= 0; --x) {
        const std::size_t k = static_cast<std::size_t>(y) * w + x;
        relax(k, x + 1, y);
        relax(k, x + 1, y + 1);
        relax(k, x, y + 1);
        relax(k, x - 1, y + 1);
      }
    }
  }
}

Status LocalDeltaMappingJob::mergeInto(OccupancyGrid* map, TimeMap* time_map, CellWindow* changed,
                                       TimestampUs now_us) const {
  if (!accepted_) return Status(StatusCode::kFailedPrecondition, "job result was not accepted");
  double scale = 1.0;
  if (useRecency() && time_map != nullptr && now_us > last_scan_stamp_us_) {
    scale = std::exp(-static_cast<double>(now_us - last_scan_stamp_us_) * 1e-6 /
                     time_map->options().forgetting_time_s);
  }
  auto window = mergeDeltaMap(delta_, alignment_.transform(), map, time_map,
                              useRecency() ? &recency_ : nullptr, scale);
  if (!window.isOk()) return window.status();
  *changed = *window;
  return Status::ok();
}

}  // namespace deltamap::core
