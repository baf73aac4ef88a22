#include "core/coverage/wavefront_planner.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/common/check.h"
#include "core/grid/ray_tracer.h"

namespace deltamap::core {
namespace {

constexpr float kSqrt2 = 1.41421356237f;

bool positiveFinite(double v) { return std::isfinite(v) && v > 0.0; }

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
  factor_.assign(n, 1.0f);
  field_.assign(n, kUnreachable);
  heap_.reserve(n);
  heap_pos_.assign(n, -1);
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
      factor_[i] = 1.0f + penalty * k;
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

float WavefrontPlanner::stepFactor(std::int64_t i) const {
  return factor_[static_cast<std::size_t>(i)];
}

void WavefrontPlanner::siftUp(std::int32_t pos) {
  const std::int32_t item = heap_[static_cast<std::size_t>(pos)];
  const float key = field_[static_cast<std::size_t>(item)];
  while (pos > 0) {
    const std::int32_t parent = (pos - 1) / 2;
    const std::int32_t p = heap_[static_cast<std::size_t>(parent)];
    if (field_[static_cast<std::size_t>(p)] <= key) break;
    heap_[static_cast<std::size_t>(pos)] = p;
    heap_pos_[static_cast<std::size_t>(p)] = pos;
    pos = parent;
  }
  heap_[static_cast<std::size_t>(pos)] = item;
  heap_pos_[static_cast<std::size_t>(item)] = pos;
}

void WavefrontPlanner::siftDown(std::int32_t pos) {
  const auto n = static_cast<std::int32_t>(heap_.size());
  const std::int32_t item = heap_[static_cast<std::size_t>(pos)];
  const float key = field_[static_cast<std::size_t>(item)];
  while (true) {
    std::int32_t child = 2 * pos + 1;
    if (child >= n) break;
    if (child + 1 < n && field_[static_cast<std::size_t>(heap_[child + 1])] <
                             field_[static_cast<std::size_t>(heap_[child])]) {
      ++child;
    }
    const std::int32_t c = heap_[static_cast<std::size_t>(child)];
    if (field_[static_cast<std::size_t>(c)] >= key) break;
    heap_[static_cast<std::size_t>(pos)] = c;
    heap_pos_[static_cast<std::size_t>(c)] = pos;
    pos = child;
  }
  heap_[static_cast<std::size_t>(pos)] = item;
  heap_pos_[static_cast<std::size_t>(item)] = pos;
}

void WavefrontPlanner::heapPush(std::int32_t i) {
  heap_.push_back(i);
  siftUp(static_cast<std::int32_t>(heap_.size()) - 1);
}

void WavefrontPlanner::heapDecrease(std::int32_t i) {
  siftUp(heap_pos_[static_cast<std::size_t>(i)]);
}

std::int32_t WavefrontPlanner::heapPop() {
  const std::int32_t top = heap_.front();
  heap_pos_[static_cast<std::size_t>(top)] = -1;
  const std::int32_t last = heap_.back();
  heap_.pop_back();
  if (!heap_.empty()) {
    heap_[0] = last;
    heap_pos_[static_cast<std::size_t>(last)] = 0;
    siftDown(0);
  }
  return top;
}

bool WavefrontPlanner::computeField(double x_m, double y_m) {
  std::fill(field_.begin(), field_.end(), kUnreachable);
  field_valid_ = false;
  settled_ = 0;
  CellIndex s;
  if (!snap(x_m, y_m, &s)) return false;
  source_ = s;
  const int w = geometry_.width();
  const float res = static_cast<float>(geometry_.resolution());
  // Neighbour offsets: 4 sides then 4 diagonals (with the two sides each diagonal passes).
  const std::int32_t side[4] = {1, -1, w, -w};
  const std::int32_t diag[4] = {w + 1, w - 1, -w + 1, -w - 1};
  const std::int32_t diag_a[4] = {1, -1, 1, -1};
  const std::int32_t diag_b[4] = {w, w, -w, -w};
  heap_.clear();
  const auto si = static_cast<std::int32_t>(geometry_.linear(s));
  field_[static_cast<std::size_t>(si)] = 0.0f;
  heapPush(si);
  const std::uint8_t* trav = traversable_.data();
  while (!heap_.empty()) {
    const std::int32_t i = heapPop();
    ++settled_;
    const float fi = field_[static_cast<std::size_t>(i)];
    const float ki = factor_[static_cast<std::size_t>(i)];
    auto relax = [&](std::int32_t n, float length) {
      const float c = fi + length * 0.5f * (ki + factor_[static_cast<std::size_t>(n)]);
      float& fn = field_[static_cast<std::size_t>(n)];
      if (!(c < fn)) return;
      if (fn == kUnreachable) {
        fn = c;
        heapPush(n);
      } else if (heap_pos_[static_cast<std::size_t>(n)] >= 0) {
        fn = c;
        heapDecrease(n);
      }
    };
    for (int k = 0; k < 4; ++k) {
      const std::int32_t n = i + side[k];
      if (trav[n]) relax(n, res);
    }
    for (int k = 0; k < 4; ++k) {
      const std::int32_t n = i + diag[k];
      if (trav[n] && trav[i + diag_a[k]] && trav[i + diag_b[k]]) relax(n, res * kSqrt2);
    }
  }
  field_valid_ = true;
  return true;
}

double WavefrontPlanner::costTo(double x_m, double y_m) const {
  if (!field_valid_) return kUnreachable;
  CellIndex c;
  if (!snap(x_m, y_m, &c)) return kUnreachable;
  const float f = field_[static_cast<std::size_t>(geometry_.linear(c))];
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
  const float res = static_cast<float>(geometry_.resolution());
  auto si = static_cast<std::int32_t>(geometry_.linear(start));
  if (field_[static_cast<std::size_t>(si)] == kUnreachable) return false;
  // Steepest descent: from each cell, the neighbour through which the field was reached.
  const std::int32_t offsets[8] = {1, -1, w, -w, w + 1, w - 1, -w + 1, -w - 1};
  const std::uint8_t* trav = traversable_.data();
  raw_path_.clear();
  raw_path_.push_back(si);
  std::int32_t cur = si;
  while (field_[static_cast<std::size_t>(cur)] > 0.0f && raw_path_.size() < raw_path_.capacity()) {
    const float kc = factor_[static_cast<std::size_t>(cur)];
    std::int32_t best = -1;
    float best_through = kUnreachable;
    const float fc = field_[static_cast<std::size_t>(cur)];
    for (int k = 0; k < 8; ++k) {
      const std::int32_t n = cur + offsets[k];
      const float via = field_[static_cast<std::size_t>(n)];
      if (!trav[n] || !(via < fc)) continue;
      float length = res;
      if (k >= 4) {
        const std::int32_t dx = (k == 4 || k == 6) ? 1 : -1;
        const std::int32_t dy = k < 6 ? w : -w;
        if (!trav[cur + dx] || !trav[cur + dy]) continue;
        length = res * kSqrt2;
      }
      const float through = via + length * 0.5f * (kc + factor_[static_cast<std::size_t>(n)]);
      if (through < best_through) {
        best = n;
        best_through = through;
      }
    }
    if (best < 0) break;  // cannot happen in a Dijkstra field; guards against float ties
    raw_path_.push_back(best);
    cur = best;
  }
  if (field_[static_cast<std::size_t>(cur)] > 0.0f) return false;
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
  path->cost_m =
      static_cast<double>(field_[static_cast<std::size_t>(si)]) + std::hypot(cx - x_m, cy - y_m);
  if (reverse) std::reverse(path->points.begin(), path->points.end());
  return true;
}

}  // namespace deltamap::core
