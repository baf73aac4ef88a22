#include "simulator/world/world.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

namespace deltamap::sim {
namespace {

constexpr std::uint8_t kFree = static_cast<std::uint8_t>(core::CellState::kFree);
constexpr std::uint8_t kOccupied = static_cast<std::uint8_t>(core::CellState::kOccupied);

double pointSegmentDistance(double px, double py, const WallSegment& w) {
  const double dx = w.x1_m - w.x0_m, dy = w.y1_m - w.y0_m;
  const double len2 = dx * dx + dy * dy;
  double t = len2 > 0.0 ? ((px - w.x0_m) * dx + (py - w.y0_m) * dy) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  const double cx = w.x0_m + t * dx - px, cy = w.y0_m + t * dy - py;
  return std::sqrt(cx * cx + cy * cy);
}

}  // namespace

core::CellWindow World::rectWindow(const RectM& r) const {
  // Cells whose centre lies inside the rectangle.
  const core::GridGeometry& g = static_.geometry;
  double gx0, gy0, gx1, gy1;
  g.worldToGrid(r.x_m, r.y_m, &gx0, &gy0);
  g.worldToGrid(r.x_m + r.w_m, r.y_m + r.h_m, &gx1, &gy1);
  if (gx1 < gx0) std::swap(gx0, gx1);
  if (gy1 < gy0) std::swap(gy0, gy1);
  core::CellWindow w;
  w.x0 = std::max(0, static_cast<int>(std::ceil(gx0 - 0.5 - 1e-9)));
  w.y0 = std::max(0, static_cast<int>(std::ceil(gy0 - 0.5 - 1e-9)));
  w.x1 = std::min(g.width(), static_cast<int>(std::ceil(gx1 - 0.5 - 1e-9)));
  w.y1 = std::min(g.height(), static_cast<int>(std::ceil(gy1 - 0.5 - 1e-9)));
  if (w.x1 < w.x0) w.x1 = w.x0;
  if (w.y1 < w.y0) w.y1 = w.y0;
  return w;
}

void World::paintRect(const RectM& r, core::TriStateGrid* grid) const {
  const core::CellWindow w = rectWindow(r);
  for (int cy = w.y0; cy < w.y1; ++cy) {
    for (int cx = w.x0; cx < w.x1; ++cx) {
      grid->cells[grid->geometry.linear({cx, cy})] = kOccupied;
    }
  }
}

void World::paintWall(const WallSegment& wall, core::TriStateGrid* grid) const {
  const core::GridGeometry& g = grid->geometry;
  const double half = 0.5 * wall.thickness_m;
  const double xmin = std::min(wall.x0_m, wall.x1_m) - half;
  const double xmax = std::max(wall.x0_m, wall.x1_m) + half;
  const double ymin = std::min(wall.y0_m, wall.y1_m) - half;
  const double ymax = std::max(wall.y0_m, wall.y1_m) + half;
  const core::CellWindow w = rectWindow({xmin, ymin, xmax - xmin, ymax - ymin});
  for (int cy = w.y0; cy < w.y1; ++cy) {
    for (int cx = w.x0; cx < w.x1; ++cx) {
      double wx, wy;
      g.cellCenter({cx, cy}, &wx, &wy);
      if (pointSegmentDistance(wx, wy, wall) <= half + 1e-9) {
        grid->cells[g.linear({cx, cy})] = kOccupied;
      }
    }
  }
}

core::Result<World> World::create(const Layout& layout, std::uint64_t seed,
                                  const core::ProbabilityGrid* static_map) {
  core::Status valid = layout.validate();
  if (!valid) return valid;
  World world;
  world.layout_ = layout;
  if (static_map != nullptr) {
    if (static_cast<std::int64_t>(static_map->cells.size()) != static_map->geometry.cellCount()) {
      return core::invalidArgument("static map: cell count does not match its geometry");
    }
    world.static_.geometry = static_map->geometry;
    world.static_.cells.resize(static_map->cells.size());
    for (std::size_t i = 0; i < static_map->cells.size(); ++i) {
      const int v = static_map->cells[i];
      world.static_.cells[i] = (v < 0 || v >= 50) ? kOccupied : kFree;
    }
    world.layout_.width_m = static_map->geometry.widthMeters();
    world.layout_.height_m = static_map->geometry.heightMeters();
    world.layout_.resolution_m = static_map->geometry.resolution();
  } else {
    const int w = static_cast<int>(std::lround(layout.width_m / layout.resolution_m));
    const int h = static_cast<int>(std::lround(layout.height_m / layout.resolution_m));
    auto geometry = core::GridGeometry::create(core::Pose2{}, layout.resolution_m, w, h);
    if (!geometry) return geometry.status();
    world.static_.geometry = *geometry;
    world.static_.cells.assign(geometry->cellCount(), kFree);
  }
  const double t = layout.outer_wall_thickness_m;
  if (t > 0.0) {
    const double W = world.layout_.width_m, H = world.layout_.height_m;
    const core::Pose2& o = world.static_.geometry.origin();
    const double x0 = o.x_m, y0 = o.y_m;
    world.paintRect({x0, y0, W, t}, &world.static_);
    world.paintRect({x0, y0 + H - t, W, t}, &world.static_);
    world.paintRect({x0, y0, t, H}, &world.static_);
    world.paintRect({x0 + W - t, y0, t, H}, &world.static_);
  }
  for (const WallSegment& wall : layout.walls) world.paintWall(wall, &world.static_);
  for (const RectM& r : layout.solid_rects) world.paintRect(r, &world.static_);

  world.slots_ = layout.expandSlots();
  world.slot_windows_.reserve(world.slots_.size());
  for (const SlotSpec& s : world.slots_) world.slot_windows_.push_back(world.rectWindow(s.area));
  world.filled_.assign(world.slots_.size(), 0);
  world.truth_ = world.static_;

  std::vector<int> order(world.slots_.size());
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 rng(seed ^ 0x5107f111ULL);
  // Fisher-Yates with our own index draw so the order does not depend on the STL version.
  for (std::size_t i = order.size(); i > 1; --i) {
    const std::size_t j = static_cast<std::size_t>(rng() % i);
    std::swap(order[i - 1], order[j]);
  }
  const int n_fill =
      static_cast<int>(std::lround(layout.initial_fill * static_cast<double>(order.size())));
  for (int k = 0; k < n_fill; ++k) world.setSlotFilled(order[k], true);
  world.version_ = 0;
  return world;
}

void World::setSlotFilled(int i, bool filled) {
  if ((filled_[i] != 0) == filled) return;
  filled_[i] = filled ? 1 : 0;
  filled_count_ += filled ? 1 : -1;
  const core::CellWindow& w = slot_windows_[i];
  const core::GridGeometry& g = truth_.geometry;
  for (int cy = w.y0; cy < w.y1; ++cy) {
    for (int cx = w.x0; cx < w.x1; ++cx) {
      const std::int64_t idx = g.linear({cx, cy});
      truth_.cells[idx] = filled ? kOccupied : static_.cells[idx];
    }
  }
  ++version_;
}

bool World::occupied(const core::CellIndex& c) const {
  if (!truth_.geometry.contains(c)) return true;
  return truth_.cells[truth_.geometry.linear(c)] != kFree;
}

bool World::diskCollides(double x_m, double y_m, double radius_m) const {
  const core::GridGeometry& g = truth_.geometry;
  const double res = g.resolution();
  double gx, gy;
  g.worldToGrid(x_m, y_m, &gx, &gy);
  const double rc = radius_m / res;  // radius in cells
  const int x0 = static_cast<int>(std::floor(gx - rc)), x1 = static_cast<int>(std::floor(gx + rc));
  const int y0 = static_cast<int>(std::floor(gy - rc)), y1 = static_cast<int>(std::floor(gy + rc));
  const double rc2 = rc * rc;
  for (int cy = y0; cy <= y1; ++cy) {
    for (int cx = x0; cx <= x1; ++cx) {
      // Closest point of the cell square [cx, cx+1) × [cy, cy+1) to the disk centre.
      const double px = std::clamp(gx, static_cast<double>(cx), cx + 1.0);
      const double py = std::clamp(gy, static_cast<double>(cy), cy + 1.0);
      const double d2 = (px - gx) * (px - gx) + (py - gy) * (py - gy);
      if (d2 < rc2 && occupied({cx, cy})) return true;
    }
  }
  return false;
}

}  // namespace deltamap::sim
