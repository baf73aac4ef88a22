#include "core/types/grid_geometry.h"

#include <cmath>
#include <sstream>

namespace deltamap::core {

Result<GridGeometry> GridGeometry::create(const Pose2& origin, double resolution_m, int width,
                                          int height, std::int64_t max_cells) {
  if (!origin.isFinite()) return invalidArgument("grid origin is not finite");
  if (!std::isfinite(resolution_m) || resolution_m <= 0.0) {
    std::ostringstream s;
    s << "grid resolution must be a positive finite number of metres, got " << resolution_m;
    return invalidArgument(s.str());
  }
  if (width <= 0 || height <= 0) {
    std::ostringstream s;
    s << "grid size must be positive, got " << width << "x" << height;
    return invalidArgument(s.str());
  }
  const std::int64_t cells = static_cast<std::int64_t>(width) * height;
  if (cells > max_cells) {
    std::ostringstream s;
    s << "grid of " << width << "x" << height << " cells exceeds the limit of " << max_cells
      << " cells";
    return outOfRange(s.str());
  }
  GridGeometry g;
  g.origin_ = origin;
  g.resolution_m_ = resolution_m;
  g.width_ = width;
  g.height_ = height;
  g.cos_yaw_ = std::cos(origin.theta_rad);
  g.sin_yaw_ = std::sin(origin.theta_rad);
  return g;
}

void GridGeometry::worldToGrid(double wx, double wy, double* gx, double* gy) const {
  const double dx = wx - origin_.x_m, dy = wy - origin_.y_m;
  *gx = (cos_yaw_ * dx + sin_yaw_ * dy) / resolution_m_;
  *gy = (-sin_yaw_ * dx + cos_yaw_ * dy) / resolution_m_;
}

void GridGeometry::gridToWorld(double gx, double gy, double* wx, double* wy) const {
  const double lx = gx * resolution_m_, ly = gy * resolution_m_;
  *wx = origin_.x_m + cos_yaw_ * lx - sin_yaw_ * ly;
  *wy = origin_.y_m + sin_yaw_ * lx + cos_yaw_ * ly;
}

CellIndex GridGeometry::worldToCell(double wx, double wy) const {
  double gx, gy;
  worldToGrid(wx, wy, &gx, &gy);
  return {static_cast<int>(std::floor(gx)), static_cast<int>(std::floor(gy))};
}

void GridGeometry::cellCenter(const CellIndex& c, double* wx, double* wy) const {
  gridToWorld(c.cx + 0.5, c.cy + 0.5, wx, wy);
}

bool GridGeometry::sameAs(const GridGeometry& other) const {
  constexpr double kTol = 1e-9;
  return width_ == other.width_ && height_ == other.height_ &&
         std::abs(resolution_m_ - other.resolution_m_) < kTol &&
         std::abs(origin_.x_m - other.origin_.x_m) < kTol &&
         std::abs(origin_.y_m - other.origin_.y_m) < kTol &&
         std::abs(normalizeAngle(origin_.theta_rad - other.origin_.theta_rad)) < kTol;
}

}  // namespace deltamap::core
