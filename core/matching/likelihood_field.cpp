#include "core/matching/likelihood_field.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "core/common/check.h"

namespace deltamap::core {
namespace {

constexpr double kNoFeature = 1e20;  // "infinite" squared distance, exact in double arithmetic

}  // namespace

Status LikelihoodFieldOptions::validate() const {
  if (!std::isfinite(sigma_m) || sigma_m <= 0.0) {
    return invalidArgument("likelihood_field.sigma_m must be a positive finite number of metres");
  }
  if (!std::isfinite(max_distance_m) || max_distance_m <= 0.0 || max_distance_m > 10.0) {
    return invalidArgument("likelihood_field.max_distance_m must be in (0, 10] metres");
  }
  return Status::ok();
}

LikelihoodField::LikelihoodField(const GridGeometry& geometry,
                                 const LikelihoodFieldOptions& options)
    : geometry_(geometry),
      options_(options),
      origin_x_m_(geometry.origin().x_m),
      origin_y_m_(geometry.origin().y_m),
      cos_yaw_(std::cos(geometry.origin().theta_rad)),
      sin_yaw_(std::sin(geometry.origin().theta_rad)),
      inv_resolution_(1.0 / geometry.resolution()),
      reach_cells_(
          static_cast<int>(std::ceil(options.max_distance_m / geometry.resolution() + 0.5))),
      distances_(static_cast<std::size_t>(geometry.cellCount()), options.max_distance_m),
      dist2_(static_cast<std::size_t>(geometry.cellCount()), 0.0),
      line_in_(static_cast<std::size_t>(std::max(geometry.width(), geometry.height())) + 1),
      line_out_(line_in_.size()),
      hull_v_(line_in_.size()),
      hull_z_(line_in_.size() + 1),
      grid_(distances_.data(), 0, geometry.height(), 0, geometry.width()),
      interpolator_(grid_) {
  DELTAMAP_CHECK(options_.validate().isOk());
  DELTAMAP_CHECK(geometry_.cellCount() > 0);
}

double LikelihoodField::likelihoodForDistance(double distance_m) const {
  const double d = std::min(std::abs(distance_m), options_.max_distance_m);
  return std::exp(-d * d / (2.0 * options_.sigma_m * options_.sigma_m));
}

bool LikelihoodField::contains(double wx, double wy) const {
  double gx, gy;
  geometry_.worldToGrid(wx, wy, &gx, &gy);
  return gx >= 0.0 && gy >= 0.0 && gx < geometry_.width() && gy < geometry_.height();
}

double LikelihoodField::distance(double wx, double wy) const {
  if (!contains(wx, wy)) return options_.max_distance_m;
  double d;
  evaluate(wx, wy, &d);
  return std::min(std::max(d, 0.0), options_.max_distance_m);
}

CellWindow LikelihoodField::clip(const CellWindow& w) const {
  return {std::max(0, w.x0), std::max(0, w.y0), std::min(geometry_.width(), w.x1),
          std::min(geometry_.height(), w.y1)};
}

Status LikelihoodField::rebuild(const OccupancyGrid& map) {
  return update(map, geometry_.fullWindow());
}

Status LikelihoodField::update(const OccupancyGrid& map, const CellWindow& changed) {
  if (!map.geometry().sameAs(geometry_)) {
    std::ostringstream s;
    s << "likelihood field of " << geometry_.width() << "x" << geometry_.height()
      << " cells cannot be updated from a map of " << map.geometry().width() << "x"
      << map.geometry().height() << " cells (or another origin / resolution)";
    return invalidArgument(s.str());
  }
  if (changed.empty()) {
    last_updated_ = CellWindow{0, 0, 0, 0};
    return Status::ok();
  }
  // A changed cell can change whether its 8 neighbours are surface cells (one cell further),
  // and a surface cell reaches reach_cells_ further.
  const int grow = reach_cells_ + 1;
  const CellWindow target =
      clip({changed.x0 - grow, changed.y0 - grow, changed.x1 + grow, changed.y1 + grow});
  last_updated_ = target;
  if (target.empty()) return Status::ok();
  const CellWindow source = clip({target.x0 - reach_cells_, target.y0 - reach_cells_,
                                  target.x1 + reach_cells_, target.y1 + reach_cells_});
  distanceTransform(map, source);
  const int sw = source.width();
  const double res = geometry_.resolution();
  for (int cy = target.y0; cy < target.y1; ++cy) {
    const double* row = &dist2_[static_cast<std::size_t>(cy - source.y0) * sw];
    double* out = &distances_[index(0, cy)];
    for (int cx = target.x0; cx < target.x1; ++cx) {
      // Centre-to-centre distance minus half a cell: distance to the occupied cell's boundary,
      // so a wall surface (not the centre of its first cell) is where d reaches 0.
      const double d_m = std::sqrt(row[cx - source.x0]) * res - 0.5 * res;
      out[cx] = std::min(std::max(d_m, 0.0), options_.max_distance_m);
    }
  }
  return Status::ok();
}

void LikelihoodField::distanceTransform(const OccupancyGrid& map, const CellWindow& window) {
  const int w = window.width(), h = window.height();
  // Initialise: 0 on surface cells, "infinity" elsewhere; then columns, then rows.
  for (int y = 0; y < h; ++y) {
    double* row = &dist2_[static_cast<std::size_t>(y) * w];
    for (int x = 0; x < w; ++x) {
      row[x] = isSurface(map, window.x0 + x, window.y0 + y) ? 0.0 : kNoFeature;
    }
  }
  for (int x = 0; x < w; ++x) {
    for (int y = 0; y < h; ++y) line_in_[y] = dist2_[static_cast<std::size_t>(y) * w + x];
    transform1d(h);
    for (int y = 0; y < h; ++y) dist2_[static_cast<std::size_t>(y) * w + x] = line_out_[y];
  }
  for (int y = 0; y < h; ++y) {
    double* row = &dist2_[static_cast<std::size_t>(y) * w];
    std::copy(row, row + w, line_in_.begin());
    transform1d(w);
    std::copy(line_out_.begin(), line_out_.begin() + w, row);
  }
}

bool LikelihoodField::isSurface(const OccupancyGrid& map, int cx, int cy) const {
  const int width = geometry_.width(), height = geometry_.height();
  const std::int64_t i = geometry_.linear({cx, cy});
  if (map.state(i) != CellState::kOccupied) return false;
  // Cells on the grid's border count as surface (what lies beyond is unknown).
  if (cx == 0 || cy == 0 || cx == width - 1 || cy == height - 1) return true;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      if ((dx != 0 || dy != 0) && map.state(i + dy * width + dx) != CellState::kOccupied) {
        return true;
      }
    }
  }
  return false;
}

void LikelihoodField::transform1d(int n) {
  // Lower envelope of the parabolas f(q) + (p - q)² (Felzenszwalb & Huttenlocher).
  const double* f = line_in_.data();
  int* v = hull_v_.data();
  double* z = hull_z_.data();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  int k = 0;
  v[0] = 0;
  z[0] = -kInf;
  z[1] = kInf;
  const auto intersection = [f](int q, int p) {
    return ((f[q] + static_cast<double>(q) * q) - (f[p] + static_cast<double>(p) * p)) /
           (2.0 * (q - p));
  };
  for (int q = 1; q < n; ++q) {
    double s = intersection(q, v[k]);
    while (s <= z[k]) {  // terminates: z[0] = -inf
      --k;
      s = intersection(q, v[k]);
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = kInf;
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    const double dq = q - v[k];
    line_out_[q] = dq * dq + f[v[k]];
  }
}

}  // namespace deltamap::core
