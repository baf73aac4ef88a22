#include "core/coverage/wavefront_planner.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/common/check.h"
#include "core/grid/ray_tracer.h"

namespace deltamap::core {
namespace {

bool positiveFinite(double v) { return std::isfinite(v) && v > 0.0; }

// A diagonal step's cost from the sum of the two cells' half weights: x sqrt(2) as
// 46341 / 32768 (1e-7 off), rounded.
inline std::int32_t diagonal(std::int32_t side_cost) {
  return static_cast<std::int32_t>((static_cast<std::int64_t>(side_cost) * 46341 + 16384) >> 15);
}

}  // namespace

double Path::length_m() const {
  double sum = 0.0;
  for (std::size_t i = 1; i < points.size(); ++i) {
    sum += std::hypot(points[i].x_m - points[i - 1].x_m, points[i].y_m - points[i - 1].y_m);
  }
  return sum;
}

Status WavefrontPlannerOptions::validate() const {
  if (!positiveFinite(robot_radius_m)) return invalidArgument("robot_radius_m must be > 0");
  if (!(std::isfinite(safety_margin_m) && safety_margin_m >= 0.0)) {
    return invalidArgument("safety_margin_m must be >= 0");
  }
  if (!(std::isfinite(comfort_clearance_m) &&
        comfort_clearance_m >= robot_radius_m + safety_margin_m)) {
    return invalidArgument("comfort_clearance_m must be >= robot_radius_m + safety_margin_m");
  }
  if (!(std::isfinite(clearance_penalty) && clearance_penalty >= 0.0)) {
    return invalidArgument("clearance_penalty must be >= 0");
  }
  if (!(std::isfinite(max_snap_m) && max_snap_m >= 0.0)) {
    return invalidArgument("max_snap_m must be >= 0");
  }
  if (!(std::isfinite(temporary_obstacle_radius_m) && temporary_obstacle_radius_m >= 0.0)) {
    return invalidArgument("temporary_obstacle_radius_m must be >= 0");
  }
  return Status::ok();
}

WavefrontPlanner::WavefrontPlanner(const GridGeometry& geometry,
                                   const WavefrontPlannerOptions& options)
    : geometry_(geometry), options_(options) {
  DELTAMAP_CHECK(options.validate().isOk());
  DELTAMAP_CHECK(geometry.cellCount() > 0 && geometry.cellCount() < (std::int64_t{1} << 31));
  const auto n = static_cast<std::size_t>(geometry.cellCount());
  block_clearance_m_ = static_cast<float>(options.robot_radius_m + options.safety_margin_m);
  obstacle_.assign(n, 1);
  clearance_.assign(n, 0.0f);
  base_traversable_.assign(n, 0);
  traversable_.assign(n, 0);
  unit_m_ = static_cast<float>(geometry.resolution() / 1024.0);
  half_weight_.assign(n, 512);
  dist_.assign(n, kNoDist);
  state_.assign(n, 0);
  next_.assign(n, -1);
  prev_.assign(n, -1);
  // Steps cost at most (1 + penalty) * 64 * sqrt(2) units: the buckets must cover that range.
  const double max_step = (1.0 + options.clearance_penalty) * 1024.0 * 1.415 + 2.0;
  std::size_t b = 1;
  while (b <= static_cast<std::size_t>(max_step)) b <<= 1;
  buckets_.assign(b, -1);
  raw_path_.reserve(n);
}

Status WavefrontPlanner::setMap(const OccupancyGrid& map) {
  if (!map.geometry().sameAs(geometry_)) {
    return invalidArgument("planner: map geometry " + describeGeometry(map.geometry()) +
                           " differs from " + describeGeometry(geometry_));
  }
  for (std::int64_t i = 0; i < geometry_.cellCount(); ++i) {
    const CellState s = map.state(i);
    obstacle_[static_cast<std::size_t>(i)] =
        s == CellState::kOccupied || (s == CellState::kUnknown && options_.unknown_is_obstacle);
  }
  rebuild();
  return Status::ok();
}

Status WavefrontPlanner::setMap(const TriStateGrid& map) {
  if (!map.geometry.sameAs(geometry_) ||
      static_cast<std::int64_t>(map.cells.size()) != geometry_.cellCount()) {
    return invalidArgument("planner: map geometry " + describeGeometry(map.geometry) +
                           " differs from " + describeGeometry(geometry_));
  }
  const auto occupied = static_cast<std::uint8_t>(CellState::kOccupied);
  const auto unknown = static_cast<std::uint8_t>(CellState::kUnknown);
  for (std::size_t i = 0; i < map.cells.size(); ++i) {
    const std::uint8_t s = map.cells[i];
    obstacle_[i] = s == occupied || (s == unknown && options_.unknown_is_obstacle) || s > unknown;
  }
  rebuild();
  return Status::ok();
}

void WavefrontPlanner::rebuild() {
  const int w = geometry_.width(), h = geometry_.height();
  const double res = geometry_.resolution();
  // Distance from each cell centre to the nearest obstacle cell centre (OpenCV: to the nearest
  // zero pixel), minus half a cell: the distance to that cell's boundary.
  cv::Mat free_mask(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y) {
    std::uint8_t* row = free_mask.ptr<std::uint8_t>(y);
    const std::uint8_t* obs = obstacle_.data() + static_cast<std::size_t>(y) * w;
    for (int x = 0; x < w; ++x) row[x] = obs[x] ? 0 : 255;
  }
  cv::Mat dist(h, w, CV_32FC1, clearance_.data());
  cv::distanceTransform(free_mask, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  DELTAMAP_CHECK(dist.data == reinterpret_cast<uchar*>(clearance_.data()));
  const float comfort = static_cast<float>(options_.comfort_clearance_m);
  const float band = std::max(1e-6f, comfort - block_clearance_m_);
  const float penalty = static_cast<float>(options_.clearance_penalty);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      const float c = obstacle_[i] ? 0.0f : static_cast<float>((clearance_[i] - 0.5) * res);
      clearance_[i] = std::max(0.0f, c);
      // The outer ring of cells is blocked, so every neighbour of a traversable cell exists.
      const bool border = x == 0 || y == 0 || x == w - 1 || y == h - 1;
      base_traversable_[i] = !border && !obstacle_[i] && c >= block_clearance_m_;
      const float k = std::clamp((comfort - clearance_[i]) / band, 0.0f, 1.0f);
      half_weight_[i] = static_cast<std::int32_t>(std::lround(512.0f * (1.0f + penalty * k)));
    }
  }
  traversable_ = base_traversable_;
  field_valid_ = false;
}

void WavefrontPlanner::clearTemporaryObstacles() {
  traversable_ = base_traversable_;
  field_valid_ = false;
}

int WavefrontPlanner::addTemporaryObstacles(const double* xy, int count) {
  const double r = options_.temporary_obstacle_radius_m + block_clearance_m_;
  const double res = geometry_.resolution();
  const int rc = static_cast<int>(std::ceil(r / res));
  int blocked = 0;
  for (int k = 0; k < count; ++k) {
    const double px = xy[2 * k], py = xy[2 * k + 1];
    if (!std::isfinite(px) || !std::isfinite(py)) continue;
    const CellIndex c = geometry_.worldToCell(px, py);
    for (int dy = -rc; dy <= rc; ++dy) {
      for (int dx = -rc; dx <= rc; ++dx) {
        const CellIndex n{c.cx + dx, c.cy + dy};
        if (!geometry_.contains(n)) continue;
        double cx, cy;
        geometry_.cellCenter(n, &cx, &cy);
        if ((cx - px) * (cx - px) + (cy - py) * (cy - py) > r * r) continue;
        std::uint8_t& t = traversable_[static_cast<std::size_t>(geometry_.linear(n))];
        if (t) {
          t = 0;
          ++blocked;
        }
      }
    }
  }
  if (blocked > 0) field_valid_ = false;
  return blocked;
}

bool WavefrontPlanner::snap(double x_m, double y_m, CellIndex* cell) const {
  if (!std::isfinite(x_m) || !std::isfinite(y_m)) return false;
  const CellIndex c = geometry_.worldToCell(x_m, y_m);
  if (traversable(c)) {
    *cell = c;
    return true;
  }
  const double res = geometry_.resolution();
  const int rc = static_cast<int>(std::ceil(options_.max_snap_m / res));
  double best = options_.max_snap_m * options_.max_snap_m;
  bool found = false;
  for (int dy = -rc; dy <= rc; ++dy) {
    for (int dx = -rc; dx <= rc; ++dx) {
      const CellIndex n{c.cx + dx, c.cy + dy};
      if (!traversable(n)) continue;
      double cx, cy;
      geometry_.cellCenter(n, &cx, &cy);
      const double d2 = (cx - x_m) * (cx - x_m) + (cy - y_m) * (cy - y_m);
      // Ties go to the lower (row, column), so the choice does not depend on loop order quirks.
      if (d2 < best || (!found && d2 <= best)) {
        best = d2;
        *cell = n;
        found = true;
      }
    }
  }
  return found;
}

void WavefrontPlanner::bucketInsert(std::int32_t i) {
  const std::size_t b =
      static_cast<std::size_t>(dist_[static_cast<std::size_t>(i)]) & (buckets_.size() - 1);
  const std::int32_t head = buckets_[b];
  next_[static_cast<std::size_t>(i)] = head;
  prev_[static_cast<std::size_t>(i)] = -1;
  if (head >= 0) prev_[static_cast<std::size_t>(head)] = i;
  buckets_[b] = i;
}

void WavefrontPlanner::bucketRemove(std::int32_t i) {
  const std::size_t b =
      static_cast<std::size_t>(dist_[static_cast<std::size_t>(i)]) & (buckets_.size() - 1);
  const std::int32_t p = prev_[static_cast<std::size_t>(i)];
  const std::int32_t n = next_[static_cast<std::size_t>(i)];
  if (p >= 0) {
    next_[static_cast<std::size_t>(p)] = n;
  } else {
    buckets_[b] = n;
  }
  if (n >= 0) prev_[static_cast<std::size_t>(n)] = p;
}

bool WavefrontPlanner::computeField(double x_m, double y_m) {
  std::fill(dist_.begin(), dist_.end(), kNoDist);
  std::fill(state_.begin(), state_.end(), 0);
  std::fill(buckets_.begin(), buckets_.end(), -1);
  field_valid_ = false;
  settled_ = 0;
  CellIndex s;
  if (!snap(x_m, y_m, &s)) return false;
  source_ = s;
  const int w = geometry_.width();
  // Neighbour offsets: 4 sides then 4 diagonals (with the two sides each diagonal passes).
  const std::int32_t side[4] = {1, -1, w, -w};
  const std::int32_t diag[4] = {w + 1, w - 1, -w + 1, -w - 1};
  const std::int32_t diag_a[4] = {1, -1, 1, -1};
  const std::int32_t diag_b[4] = {w, w, -w, -w};
  const std::uint8_t* trav = traversable_.data();
  const std::int32_t* hw = half_weight_.data();
  std::int32_t* dist = dist_.data();
  std::uint8_t* state = state_.data();
  const auto si = static_cast<std::int32_t>(geometry_.linear(s));
  dist[si] = 0;
  state[si] = 1;
  bucketInsert(si);
  std::int64_t queued = 1;
  std::int32_t current = 0;
  const std::size_t mask = buckets_.size() - 1;
  auto relax = [&](std::int32_t n, std::int32_t d) {
    if (state[n] == 0) {
      dist[n] = d;
      state[n] = 1;
      bucketInsert(n);
      ++queued;
    } else if (state[n] == 1 && d < dist[n]) {
      bucketRemove(n);
      dist[n] = d;
      bucketInsert(n);
    }
  };
  while (queued > 0) {
    // Every queued distance lies in [current, current + largest step]: one bucket each.
    while (buckets_[static_cast<std::size_t>(current) & mask] < 0) ++current;
    const std::int32_t i = buckets_[static_cast<std::size_t>(current) & mask];
    bucketRemove(i);
    state[i] = 2;
    --queued;
    ++settled_;
    const std::int32_t di = dist[i];
    for (int k = 0; k < 4; ++k) {
      const std::int32_t n = i + side[k];
      if (trav[n] && state[n] != 2) relax(n, di + hw[i] + hw[n]);
    }
    for (int k = 0; k < 4; ++k) {
      const std::int32_t n = i + diag[k];
      if (trav[n] && state[n] != 2 && trav[i + diag_a[k]] && trav[i + diag_b[k]]) {
        relax(n, di + diagonal(hw[i] + hw[n]));
      }
    }
  }
  field_valid_ = true;
  return true;
}

double WavefrontPlanner::costTo(double x_m, double y_m) const {
  if (!field_valid_) return kUnreachable;
  CellIndex c;
  if (!snap(x_m, y_m, &c)) return kUnreachable;
  const float f = toMetres(dist_[static_cast<std::size_t>(geometry_.linear(c))]);
  if (f == kUnreachable) return kUnreachable;
  double cx, cy;
  geometry_.cellCenter(c, &cx, &cy);
  return static_cast<double>(f) + std::hypot(cx - x_m, cy - y_m);
}

bool WavefrontPlanner::lineClear(std::int64_t a, std::int64_t b, float min_clearance) const {
  double ax, ay, bx, by;
  geometry_.cellCenter(geometry_.fromLinear(a), &ax, &ay);
  geometry_.cellCenter(geometry_.fromLinear(b), &bx, &by);
  bool clear = true;
  traverseRay(geometry_, ax, ay, bx, by, [&](int cx, int cy) {
    const auto i = static_cast<std::size_t>(geometry_.linear({cx, cy}));
    if (!traversable_[i] || clearance_[i] < min_clearance) {
      clear = false;
      return false;
    }
    return true;
  });
  return clear;
}

void WavefrontPlanner::reservePath(Path* path) const {
  path->points.reserve(static_cast<std::size_t>(4 * (geometry_.width() + geometry_.height())));
}

bool WavefrontPlanner::extractPath(double x_m, double y_m, bool reverse, Path* path) const {
  path->clear();
  if (!field_valid_) return false;
  CellIndex start;
  if (!snap(x_m, y_m, &start)) return false;
  const int w = geometry_.width();
  const auto si = static_cast<std::int32_t>(geometry_.linear(start));
  if (dist_[static_cast<std::size_t>(si)] == kNoDist) return false;
  // Steepest descent: from each cell, the neighbour through which the field was reached.
  const std::int32_t offsets[8] = {1, -1, w, -w, w + 1, w - 1, -w + 1, -w - 1};
  const std::uint8_t* trav = traversable_.data();
  const std::int32_t* hw = half_weight_.data();
  raw_path_.clear();
  raw_path_.push_back(si);
  std::int32_t cur = si;
  while (dist_[static_cast<std::size_t>(cur)] > 0 && raw_path_.size() < raw_path_.capacity()) {
    std::int32_t best = -1;
    std::int64_t best_through = std::numeric_limits<std::int64_t>::max();
    const std::int32_t dc = dist_[static_cast<std::size_t>(cur)];
    for (int k = 0; k < 8; ++k) {
      const std::int32_t n = cur + offsets[k];
      const std::int32_t dn = dist_[static_cast<std::size_t>(n)];
      if (!trav[n] || !(dn < dc)) continue;
      std::int32_t step = hw[cur] + hw[n];
      if (k >= 4) {
        const std::int32_t dx = (k == 4 || k == 6) ? 1 : -1;
        const std::int32_t dy = k < 6 ? w : -w;
        if (!trav[cur + dx] || !trav[cur + dy]) continue;
        step = diagonal(step);
      }
      const std::int64_t through = static_cast<std::int64_t>(dn) + step;
      if (through < best_through) {
        best = n;
        best_through = through;
      }
    }
    if (best < 0) break;  // cannot happen in a settled field
    raw_path_.push_back(best);
    cur = best;
  }
  if (dist_[static_cast<std::size_t>(cur)] > 0) return false;
  // Line-of-sight shortening that never comes closer to obstacles than the descent did (within
  // the comfort band).
  const float comfort = static_cast<float>(options_.comfort_clearance_m);
  auto emit = [&](std::int32_t i) {
    double x, y;
    geometry_.cellCenter(geometry_.fromLinear(i), &x, &y);
    path->points.push_back({x, y});
  };
  std::size_t anchor = 0;
  emit(raw_path_[0]);
  float min_clear = clearance_[static_cast<std::size_t>(raw_path_[0])];
  for (std::size_t j = 1; j < raw_path_.size(); ++j) {
    const float cj = clearance_[static_cast<std::size_t>(raw_path_[j])];
    const float trial = std::min(min_clear, cj);
    if (j - anchor > 1 && !lineClear(raw_path_[anchor], raw_path_[j], std::min(trial, comfort))) {
      anchor = j - 1;
      emit(raw_path_[anchor]);
      min_clear = std::min(clearance_[static_cast<std::size_t>(raw_path_[anchor])], cj);
    } else {
      min_clear = trial;
    }
  }
  if (raw_path_.size() > 1) emit(raw_path_.back());
  double cx, cy;
  geometry_.cellCenter(start, &cx, &cy);
  path->cost_m = static_cast<double>(toMetres(dist_[static_cast<std::size_t>(si)])) +
                 std::hypot(cx - x_m, cy - y_m);
  if (reverse) std::reverse(path->points.begin(), path->points.end());
  return true;
}

}  // namespace deltamap::core
