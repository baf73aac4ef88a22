#include "simulator/world/forklift_planner.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace deltamap::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr std::uint8_t kFree = static_cast<std::uint8_t>(core::CellState::kFree);

}  // namespace

bool ForkliftPlanner::cellOf(double x_m, double y_m, int* i, int* j) const {
  double gx, gy;
  world_geometry_.worldToGrid(x_m, y_m, &gx, &gy);
  if (!std::isfinite(gx) || !std::isfinite(gy)) return false;
  const double fi = std::floor(gx / block_), fj = std::floor(gy / block_);
  if (fi < 0.0 || fj < 0.0 || fi >= width_ || fj >= height_) return false;
  *i = static_cast<int>(fi);
  *j = static_cast<int>(fj);
  return true;
}

void ForkliftPlanner::centreOf(int i, int j, double* x_m, double* y_m) const {
  world_geometry_.gridToWorld((i + 0.5) * block_, (j + 0.5) * block_, x_m, y_m);
}

bool ForkliftPlanner::drivable(double x_m, double y_m) const { return component(x_m, y_m) >= 0; }

int ForkliftPlanner::component(double x_m, double y_m) const {
  int i, j;
  if (!cellOf(x_m, y_m, &i, &j)) return -1;
  return label_[static_cast<std::size_t>(j) * width_ + i];
}

double ForkliftPlanner::clearance(double x_m, double y_m) const {
  int i, j;
  if (!cellOf(x_m, y_m, &i, &j)) return 0.0;
  return clearance_m_[static_cast<std::size_t>(j) * width_ + i];
}

core::Result<ForkliftPlanner> ForkliftPlanner::create(const World& world,
                                                      const ForkliftGeometry& geometry) {
  if (!(geometry.body_length_m > 0.0) || !(geometry.body_width_m > 0.0) ||
      !(geometry.fork_length_m > 0.0) || geometry.totalLength() > 20.0 ||
      geometry.body_width_m > 10.0) {
    return core::invalidArgument("forklift: body and fork sizes must be positive (and sane)");
  }
  ForkliftPlanner p;
  p.world_geometry_ = world.geometry();
  p.geometry_ = geometry;
  const core::GridGeometry& g = world.geometry();
  p.block_ = std::max(1, static_cast<int>(std::lround(0.1 / g.resolution())));
  p.cell_m_ = p.block_ * g.resolution();
  p.width_ = (g.width() + p.block_ - 1) / p.block_;
  p.height_ = (g.height() + p.block_ - 1) / p.block_;
  p.drive_clearance_m_ = 0.5 * geometry.body_width_m + 0.1;

  // Obstacles for driving: static structure and every slot (storage places are not roads).
  std::vector<std::uint8_t> blocked(static_cast<std::size_t>(g.cellCount()), 0);
  for (std::int64_t k = 0; k < g.cellCount(); ++k) {
    blocked[k] = world.staticPart().cells[k] != kFree ? 1 : 0;
  }
  for (int s = 0; s < world.slotCount(); ++s) {
    const core::CellWindow& w = world.slotWindow(s);
    for (int cy = w.y0; cy < w.y1; ++cy) {
      for (int cx = w.x0; cx < w.x1; ++cx) blocked[g.linear({cx, cy})] = 1;
    }
  }
  // Free = 255, obstacle = 0, with a frame of obstacles around the grid.
  cv::Mat mask(p.height_ + 2, p.width_ + 2, CV_8UC1, cv::Scalar(0));
  for (int j = 0; j < p.height_; ++j) {
    for (int i = 0; i < p.width_; ++i) {
      bool obstacle = false;
      for (int dy = 0; dy < p.block_ && !obstacle; ++dy) {
        for (int dx = 0; dx < p.block_ && !obstacle; ++dx) {
          const int cx = i * p.block_ + dx, cy = j * p.block_ + dy;
          obstacle = cx >= g.width() || cy >= g.height() || blocked[g.linear({cx, cy})] != 0;
        }
      }
      mask.at<std::uint8_t>(j + 1, i + 1) = obstacle ? 0 : 255;
    }
  }
  cv::Mat dist;
  cv::distanceTransform(mask, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  const std::size_t cells = static_cast<std::size_t>(p.width_) * p.height_;
  p.clearance_m_.assign(cells, 0.0f);
  p.label_.assign(cells, -1);
  for (int j = 0; j < p.height_; ++j) {
    for (int i = 0; i < p.width_; ++i) {
      const float d = dist.at<float>(j + 1, i + 1);
      p.clearance_m_[static_cast<std::size_t>(j) * p.width_ + i] =
          d > 0.0f ? static_cast<float>((d - 0.5) * p.cell_m_) : 0.0f;
    }
  }
  // Components of the drivable cells (8-connected flood fill).
  std::vector<std::int32_t> stack;
  stack.reserve(cells);
  int next_label = 0;
  for (std::size_t start = 0; start < cells; ++start) {
    if (p.label_[start] >= 0 || p.clearance_m_[start] < p.drive_clearance_m_) continue;
    p.label_[start] = next_label;
    stack.push_back(static_cast<std::int32_t>(start));
    while (!stack.empty()) {
      const std::int32_t c = stack.back();
      stack.pop_back();
      const int ci = c % p.width_, cj = c / p.width_;
      for (int dj = -1; dj <= 1; ++dj) {
        for (int di = -1; di <= 1; ++di) {
          const int ni = ci + di, nj = cj + dj;
          if (ni < 0 || nj < 0 || ni >= p.width_ || nj >= p.height_) continue;
          const std::size_t n = static_cast<std::size_t>(nj) * p.width_ + ni;
          if (p.label_[n] >= 0 || p.clearance_m_[n] < p.drive_clearance_m_) continue;
          p.label_[n] = next_label;
          stack.push_back(static_cast<std::int32_t>(n));
        }
      }
    }
    ++next_label;
  }
  p.computeLanes(world);
  p.cost_.assign(cells, kInf);
  p.parent_.assign(cells, -1);
  p.heap_.reserve(4 * cells);
  p.cells_.reserve(cells);
  return p;
}

void ForkliftPlanner::computeLanes(const World& world) {
  const core::GridGeometry& g = world.geometry();
  const double res = g.resolution();
  // Which slot covers each world cell.
  std::vector<std::int32_t> slot_at(static_cast<std::size_t>(g.cellCount()), -1);
  for (int s = 0; s < world.slotCount(); ++s) {
    const core::CellWindow& w = world.slotWindow(s);
    for (int cy = w.y0; cy < w.y1; ++cy) {
      for (int cx = w.x0; cx < w.x1; ++cx) slot_at[g.linear({cx, cy})] = s;
    }
  }
  // -2: outside the grid, -3: static structure, -1: free, else the slot there.
  auto probe = [&](double x, double y) -> int {
    const core::CellIndex c = g.worldToCell(x, y);
    if (!g.contains(c)) return -2;
    const std::int64_t k = g.linear(c);
    if (world.staticPart().cells[k] != kFree) return -3;
    return slot_at[k];
  };
  const double length = geometry_.totalLength();
  const double wide = 0.5 * geometry_.body_width_m + 0.1;
  const double step = 0.5 * res;
  lanes_.assign(world.slotCount(), SlotLane{});
  std::vector<int> front;
  const std::vector<StorageBlock>& blocks = world.layout().blocks;
  for (int s = 0; s < world.slotCount(); ++s) {
    const SlotSpec& spec = world.slot(s);
    if (!spec.forklift_access) continue;
    const double cx = spec.area.x_m + 0.5 * spec.area.w_m, cy = spec.area.y_m + 0.5 * spec.area.h_m;
    // A slot of a block is reached through other slots only along the block's depth (its
    // shorter side: the lanes of a rack row); from any other side only directly.
    int depth_axis = -1;  // 0: x, 1: y, -1: not in a block (or a square one)
    for (const StorageBlock& b : blocks) {
      if (!b.area.contains(cx, cy)) continue;
      if (b.area.w_m < b.area.h_m - 1e-9) depth_axis = 0;
      if (b.area.h_m < b.area.w_m - 1e-9) depth_axis = 1;
      break;
    }
    SlotLane best;
    for (int d = 0; d < 4; ++d) {
      const double ux = d == 0 ? 1.0 : d == 2 ? -1.0 : 0.0;
      const double uy = d == 1 ? 1.0 : d == 3 ? -1.0 : 0.0;
      const double vx = -uy, vy = ux;
      const double along = d % 2 == 0 ? spec.area.w_m : spec.area.h_m;
      const double across = d % 2 == 0 ? spec.area.h_m : spec.area.w_m;
      const double narrow = 0.4 * across;
      front.clear();
      double free_start = -1.0;
      bool ok = false, blocked = false;
      // A lane through other slots is only taken along the block's depth, and never through
      // more than kMaxFront of them: stop looking as soon as this one cannot be taken.
      constexpr std::size_t kMaxFront = 8;
      const bool along_depth = depth_axis == d % 2;
      for (double t = 0.5 * along + 0.5 * step; t < 30.0 && !ok && !blocked; t += step) {
        if (front.size() > kMaxFront || (!front.empty() && !along_depth)) {
          blocked = true;
          break;
        }
        bool narrow_clear = true;
        for (double k = -narrow; k <= narrow + 1e-9 && !blocked; k += step) {
          const int v = probe(cx + t * ux + k * vx, cy + t * uy + k * vy);
          if (v == -2 || v == -3) {
            blocked = true;  // structure or the building's edge in the lane itself
          } else if (v >= 0 && v != s) {
            narrow_clear = false;
            if (std::find(front.begin(), front.end(), v) == front.end()) front.push_back(v);
          }
        }
        if (blocked) break;
        bool wide_clear = narrow_clear;
        for (double k = -wide; k <= wide + 1e-9 && wide_clear; k += step) {
          const int v = probe(cx + t * ux + k * vx, cy + t * uy + k * vy);
          wide_clear = v == -1 || v == s;
        }
        if (!wide_clear) {
          free_start = -1.0;
          continue;
        }
        if (free_start < 0.0) free_start = t;
        ok = t - free_start >= length + 0.1;
      }
      if (!ok) continue;
      SlotLane lane;
      const double t_approach = free_start + 0.5 * length + 0.05;
      lane.approach = {cx + t_approach * ux, cy + t_approach * uy,
                       core::normalizeAngle(std::atan2(-uy, -ux))};
      if (!drivable(lane.approach.x_m, lane.approach.y_m)) continue;
      lane.reachable = true;
      lane.direction = d;
      lane.front = front;
      // At the slot the fork tips touch its back face: centre at L/2 - along/2 from its centre.
      lane.enter_m = t_approach - (0.5 * length - 0.5 * along);
      // Fewest slots in the way; on a tie the lane along the depth (the rack's aisle side).
      const bool better = !best.reachable || lane.front.size() < best.front.size() ||
                          (lane.front.size() == best.front.size() && along_depth &&
                           best.direction % 2 != depth_axis);
      if (better) best = lane;
    }
    lanes_[s] = best;
  }
}

bool ForkliftPlanner::lineOfSight(int i0, int j0, int i1, int j1) const {
  const int n = 2 * std::max(std::abs(i1 - i0), std::abs(j1 - j0)) + 1;
  for (int k = 0; k <= n; ++k) {
    const double f = static_cast<double>(k) / n;
    const int i = static_cast<int>(std::lround(i0 + f * (i1 - i0)));
    const int j = static_cast<int>(std::lround(j0 + f * (j1 - j0)));
    if (label_[static_cast<std::size_t>(j) * width_ + i] < 0) return false;
  }
  return true;
}

bool ForkliftPlanner::plan(double x0_m, double y0_m, double x1_m, double y1_m,
                           std::vector<PathPoint>* path) {
  path->clear();
  int i0, j0, i1, j1;
  if (!cellOf(x0_m, y0_m, &i0, &j0) || !cellOf(x1_m, y1_m, &i1, &j1)) return false;
  const std::size_t start = static_cast<std::size_t>(j0) * width_ + i0;
  const std::size_t goal = static_cast<std::size_t>(j1) * width_ + i1;
  if (label_[start] < 0 || label_[goal] < 0 || label_[start] != label_[goal]) return false;
  // A* over the planning cells; the step cost grows near structure so paths keep to the middle
  // of aisles (never below the Euclidean length: the heuristic stays admissible).
  std::fill(cost_.begin(), cost_.end(), kInf);
  heap_.clear();
  auto h = [&](std::size_t c) {
    const double di = static_cast<double>(c % width_) - i1;
    const double dj = static_cast<double>(c / width_) - j1;
    return static_cast<float>(std::sqrt(di * di + dj * dj));
  };
  auto greater = [](const std::pair<float, std::int32_t>& a,
                    const std::pair<float, std::int32_t>& b) { return a.first > b.first; };
  cost_[start] = 0.0f;
  parent_[start] = -1;
  heap_.emplace_back(h(start), static_cast<std::int32_t>(start));
  bool found = false;
  while (!heap_.empty()) {
    std::pop_heap(heap_.begin(), heap_.end(), greater);
    const auto [f, c] = heap_.back();
    heap_.pop_back();
    if (static_cast<std::size_t>(c) == goal) {
      found = true;
      break;
    }
    if (f - h(c) > cost_[c] + 1e-4f) continue;  // a stale entry
    const int ci = c % width_, cj = c / width_;
    for (int dj = -1; dj <= 1; ++dj) {
      for (int di = -1; di <= 1; ++di) {
        if (di == 0 && dj == 0) continue;
        const int ni = ci + di, nj = cj + dj;
        if (ni < 0 || nj < 0 || ni >= width_ || nj >= height_) continue;
        const std::size_t n = static_cast<std::size_t>(nj) * width_ + ni;
        if (label_[n] < 0) continue;
        const float near = std::max(0.0f, 1.0f - clearance_m_[n] / 1.5f);
        const float step = (di != 0 && dj != 0 ? 1.41421356f : 1.0f) * (1.0f + 2.0f * near);
        const float g = cost_[c] + step;
        if (g >= cost_[n]) continue;
        cost_[n] = g;
        parent_[n] = c;
        // Lazy deletion: stale entries are skipped above (4 entries per cell are reserved).
        heap_.emplace_back(g + h(n), static_cast<std::int32_t>(n));
        std::push_heap(heap_.begin(), heap_.end(), greater);
      }
    }
  }
  if (!found) return false;
  cells_.clear();
  for (std::int32_t c = static_cast<std::int32_t>(goal); c >= 0; c = parent_[c]) {
    cells_.push_back(c);
    if (static_cast<std::size_t>(c) == start) break;
  }
  std::reverse(cells_.begin(), cells_.end());
  // Shortened along lines of sight: keep a cell only where the straight way past it is blocked.
  std::size_t anchor = 0;
  for (std::size_t k = 2; k < cells_.size(); ++k) {
    const int ai = cells_[anchor] % width_, aj = cells_[anchor] / width_;
    const int ki = cells_[k] % width_, kj = cells_[k] / width_;
    if (lineOfSight(ai, aj, ki, kj)) continue;
    anchor = k - 1;
    PathPoint p;
    centreOf(cells_[anchor] % width_, cells_[anchor] / width_, &p.x_m, &p.y_m);
    path->push_back(p);
  }
  path->push_back({x1_m, y1_m});
  return true;
}

core::Result<core::Pose2> ForkliftPlanner::chooseDock(const std::vector<PathPoint>& avoid,
                                                      double keep_away_m) const {
  double corner_x, corner_y;
  world_geometry_.gridToWorld(world_geometry_.width(), 0.0, &corner_x, &corner_y);
  const double turn_room = 0.5 * std::hypot(geometry_.totalLength(), geometry_.body_width_m);
  double best = 1e300;
  core::Pose2 dock;
  for (int j = 0; j < height_; ++j) {
    for (int i = 0; i < width_; ++i) {
      const std::size_t k = static_cast<std::size_t>(j) * width_ + i;
      if (label_[k] < 0 || clearance_m_[k] < turn_room) continue;
      double x, y;
      centreOf(i, j, &x, &y);
      bool clear = true;
      for (const PathPoint& a : avoid)
        clear = clear && std::hypot(a.x_m - x, a.y_m - y) >= keep_away_m;
      if (!clear) continue;
      const double d = std::hypot(x - corner_x, y - corner_y);
      if (d < best) {
        best = d;
        dock = {x, y, 0.5 * kPi};
      }
    }
  }
  if (best == 1e300) {
    return core::invalidArgument("forklift: no place to park with room to turn (dock)");
  }
  return dock;
}

}  // namespace deltamap::sim
