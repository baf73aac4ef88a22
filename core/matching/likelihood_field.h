#pragma once

#include <cstdint>
#include <vector>

#include <ceres/cubic_interpolation.h>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"
#include "core/types/status.h"

namespace deltamap::core {

// Parameters of the likelihood field (distance truncation and likelihood width).
struct LikelihoodFieldOptions {
  // Width of the Gaussian that turns distance into likelihood: p = exp(-d² / (2 σ²)).
  double sigma_m = 0.10;
  // Distances are truncated here (constant beyond, so far outliers pull nothing); also the
  // reach of a map change.
  double max_distance_m = 0.40;
  // Checks 0 < sigma_m, 0 < max_distance_m <= 10 m, both finite.
  Status validate() const;
};

// Smooth scan-matching target made from the exact Euclidean distance transform of the
// surface cells of a map (DESIGN.md "Pose tracking"): per cell the distance d from its centre
// to the boundary of the nearest surface cell — an occupied cell with at least one
// non-occupied 8-neighbour (or on the grid's border) — so d is 0 on surfaces and grows again
// inside solid obstacles (an endpoint pushed into a solid rack costs as much as one in front
// of it; with plain occupied cells it would cost nothing and bias the matcher toward solid
// blocks). d is truncated at R, sampled
// with bicubic interpolation. The endpoint likelihood is exp(-d² / 2σ²) (Thrun's likelihood
// field); the matcher minimises d² itself, which is quadratic near the optimum.
// All storage is reserved at construction; rebuild() and update() never allocate.
class LikelihoodField {
 public:
  using Grid = ceres::Grid2D<double, 1>;
  using Interpolator = ceres::BiCubicInterpolator<Grid>;

  // Reserves field and scratch buffers for the geometry (options must validate).
  LikelihoodField(const GridGeometry& geometry, const LikelihoodFieldOptions& options);
  LikelihoodField(const LikelihoodField&) = delete;
  LikelihoodField& operator=(const LikelihoodField&) = delete;

  // Recomputes the whole field from the map's surface cells (tri-state kOccupied).
  Status rebuild(const OccupancyGrid& map);
  // Recomputes only the cells whose truncated distance can depend on the changed window: the
  // window grown by one cell (surface status) plus the truncation distance (reading map cells
  // up to twice that far).
  // Gives exactly what rebuild() would give. Refuses a map of another geometry.
  Status update(const OccupancyGrid& map, const CellWindow& changed);

  // Interpolated truncated distance at a world point, metres; R outside the grid.
  double distance(double wx, double wy) const;
  // Endpoint likelihood exp(-d² / 2σ²) at a world point; exp(-R² / 2σ²) outside the grid.
  double likelihood(double wx, double wy) const { return likelihoodForDistance(distance(wx, wy)); }
  // Interpolated truncated distance (metres) at a world point for automatic differentiation
  // (T = double or ceres::Jet); outside the grid the border values are repeated.
  template <typename T>
  void evaluate(const T& wx, const T& wy, T* distance_m) const {
    const T dx = wx - origin_x_m_;
    const T dy = wy - origin_y_m_;
    const T gx = (cos_yaw_ * dx + sin_yaw_ * dy) * inv_resolution_;
    const T gy = (cos_yaw_ * dy - sin_yaw_ * dx) * inv_resolution_;
    // Sample (row r, column c) sits at the centre of cell (cx = c, cy = r).
    interpolator_.Evaluate(gy - 0.5, gx - 0.5, distance_m);
  }
  // True when the world point lies inside the grid.
  bool contains(double wx, double wy) const;

  // Truncated distance of a cell (no interpolation), metres.
  double cellDistance(int cx, int cy) const { return distances_[index(cx, cy)]; }
  // Likelihood belonging to a distance (same truncation).
  double likelihoodForDistance(double distance_m) const;

  const GridGeometry& geometry() const { return geometry_; }
  const LikelihoodFieldOptions& options() const { return options_; }
  const std::vector<double>& distances() const { return distances_; }
  // The window recomputed by the last update() (full grid after rebuild()).
  const CellWindow& lastUpdatedWindow() const { return last_updated_; }

 private:
  std::size_t index(int cx, int cy) const {
    return static_cast<std::size_t>(cy) * static_cast<std::size_t>(geometry_.width()) +
           static_cast<std::size_t>(cx);
  }
  CellWindow clip(const CellWindow& w) const;
  // True for an occupied cell with a non-occupied 8-neighbour or on the grid's border.
  bool isSurface(const OccupancyGrid& map, int cx, int cy) const;
  // Squared-distance transform (cells²) of the surface cells of `source` over `window`,
  // written to dist2_ (window-local, row-major), Felzenszwalb & Huttenlocher (2012).
  void distanceTransform(const OccupancyGrid& map, const CellWindow& window);
  void transform1d(int n);

  GridGeometry geometry_;
  LikelihoodFieldOptions options_;
  double origin_x_m_, origin_y_m_, cos_yaw_, sin_yaw_, inv_resolution_;
  int reach_cells_;                // ceil(max_distance / resolution + 1/2)
  std::vector<double> distances_;  // field, row-major over the grid, metres
  std::vector<double> dist2_;      // scratch: window-local squared distances
  std::vector<double> line_in_;    // scratch for the 1-D transform
  std::vector<double> line_out_;
  std::vector<int> hull_v_;
  std::vector<double> hull_z_;
  Grid grid_;
  Interpolator interpolator_;
  CellWindow last_updated_;
};

}  // namespace deltamap::core
