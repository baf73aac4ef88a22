#include "core/alignment/correlative_matcher.h"

#include <algorithm>
#include <cmath>

#include "core/common/check.h"

namespace deltamap::core {

Status CorrelativeMatcherOptions::validate() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(resolution_m) || !positive(grid_size_m) || grid_size_m / resolution_m > 4000.0) {
    return invalidArgument(
        "correlative matcher: resolution and grid size must be positive, at most 4000 cells");
  }
  if (!positive(kernel_sigma_m) || kernel_sigma_m > 10.0 * resolution_m) {
    return invalidArgument("correlative matcher: kernel σ must be in (0, 10 cells]");
  }
  if (!(window_m >= 0.0 && window_m <= 10.0) || !(window_rad >= 0.0 && window_rad <= M_PI) ||
      !positive(angle_step_rad) || window_rad / angle_step_rad > 1000.0 ||
      window_m / resolution_m > 200.0) {
    return invalidArgument(
        "correlative matcher: window in [0, 10] m, [0, π] rad, at most 200 cells and 1000 "
        "heading steps each way");
  }
  return Status::ok();
}

CorrelativeMatcher::CorrelativeMatcher(const CorrelativeMatcherOptions& options)
    : options_(options) {
  DELTAMAP_CHECK(options_.validate().isOk());
  cells_ = static_cast<int>(std::ceil(options_.grid_size_m / options_.resolution_m));
  kernel_cells_ =
      static_cast<int>(std::ceil(3.0 * options_.kernel_sigma_m / options_.resolution_m));
  score_.assign(static_cast<std::size_t>(cells_) * static_cast<std::size_t>(cells_), 0.0f);
  const int side = 2 * kernel_cells_ + 1;
  kernel_.resize(static_cast<std::size_t>(side) * static_cast<std::size_t>(side));
  for (int dy = -kernel_cells_; dy <= kernel_cells_; ++dy) {
    for (int dx = -kernel_cells_; dx <= kernel_cells_; ++dx) {
      const double d = std::hypot(dx, dy) * options_.resolution_m;
      kernel_[static_cast<std::size_t>((dy + kernel_cells_) * side + dx + kernel_cells_)] =
          static_cast<float>(
              std::exp(-d * d / (2.0 * options_.kernel_sigma_m * options_.kernel_sigma_m)));
    }
  }
}

void CorrelativeMatcher::setReference(const OrientedPoints* const* points,
                                      const Pose2* T_reference_points, int count) {
  std::fill(score_.begin(), score_.end(), 0.0f);
  const double inv = 1.0 / options_.resolution_m;
  const double half = 0.5 * cells_;
  const int side = 2 * kernel_cells_ + 1;
  for (int s = 0; s < count; ++s) {
    const OrientedPoints& p = *points[s];
    const Pose2& T = T_reference_points[s];
    for (int i = 0; i < p.count; ++i) {
      double x, y;
      T.transformPoint(p.x_m[static_cast<std::size_t>(i)], p.y_m[static_cast<std::size_t>(i)], &x,
                       &y);
      const double gx = x * inv + half, gy = y * inv + half;
      if (!(gx >= 0.0 && gy >= 0.0 && gx < cells_ && gy < cells_)) continue;
      const int cx = static_cast<int>(gx), cy = static_cast<int>(gy);
      for (int dy = -kernel_cells_; dy <= kernel_cells_; ++dy) {
        const int y_cell = cy + dy;
        if (y_cell < 0 || y_cell >= cells_) continue;
        float* row = &score_[static_cast<std::size_t>(y_cell) * static_cast<std::size_t>(cells_)];
        const float* k = &kernel_[static_cast<std::size_t>((dy + kernel_cells_) * side)];
        for (int dx = -kernel_cells_; dx <= kernel_cells_; ++dx) {
          const int x_cell = cx + dx;
          if (x_cell < 0 || x_cell >= cells_) continue;
          row[x_cell] = std::max(row[x_cell], k[dx + kernel_cells_]);
        }
      }
    }
  }
}

CorrelativeResult CorrelativeMatcher::match(const OrientedPoints& query, const Pose2& guess,
                                            int stride) const {
  CorrelativeResult best;
  best.T_reference_query = guess;
  const int step = std::max(1, stride);
  const int used = (query.count + step - 1) / step;
  if (used == 0) return best;
  const double res = options_.resolution_m, inv = 1.0 / res, half = 0.5 * cells_;
  const int wt = static_cast<int>(std::round(options_.window_m / res));
  const int wa = static_cast<int>(std::round(options_.window_rad / options_.angle_step_rad));
  // Integer cell of each rotated query point (relative to the guessed translation), reused for
  // every translation of the window.
  std::array<int, kMaxBeams> qx{}, qy{};
  double best_sum = -1.0;
  for (int a = -wa; a <= wa; ++a) {
    const double th = guess.theta_rad + a * options_.angle_step_rad;
    const double c = std::cos(th), s = std::sin(th);
    int n = 0;
    for (int i = 0; i < query.count; i += step) {
      const double px = query.x_m[static_cast<std::size_t>(i)];
      const double py = query.y_m[static_cast<std::size_t>(i)];
      const double gx = (c * px - s * py + guess.x_m) * inv + half;
      const double gy = (s * px + c * py + guess.y_m) * inv + half;
      qx[static_cast<std::size_t>(n)] = static_cast<int>(std::floor(gx));
      qy[static_cast<std::size_t>(n)] = static_cast<int>(std::floor(gy));
      ++n;
    }
    for (int ty = -wt; ty <= wt; ++ty) {
      for (int tx = -wt; tx <= wt; ++tx) {
        double sum = 0.0;
        for (int k = 0; k < n; ++k) {
          const int x = qx[static_cast<std::size_t>(k)] + tx;
          const int y = qy[static_cast<std::size_t>(k)] + ty;
          if (x < 0 || y < 0 || x >= cells_ || y >= cells_) continue;
          sum += score_[static_cast<std::size_t>(y) * static_cast<std::size_t>(cells_) +
                        static_cast<std::size_t>(x)];
        }
        if (sum > best_sum) {
          best_sum = sum;
          best.T_reference_query = {guess.x_m + tx * res, guess.y_m + ty * res, normalizeAngle(th)};
          best.on_border = a == -wa || a == wa || tx == -wt || tx == wt || ty == -wt || ty == wt;
        }
      }
    }
  }
  best.score = best_sum / used;
  return best;
}

}  // namespace deltamap::core
