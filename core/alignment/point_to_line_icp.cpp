#include "core/alignment/point_to_line_icp.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "core/common/check.h"

namespace deltamap::core {
namespace {

constexpr int kNormalWindow = 5;  // endpoints on each side (in beam order) for a normal

}  // namespace

void OrientedPoints::fromScan(const Scan& scan, const Pose2& T_robot_laser, int stride,
                              double neighbour_distance_m) {
  // All returns first (normals need the full neighbourhood), then keep every stride-th.
  std::array<double, kMaxBeams> ax{}, ay{};
  std::array<int, kMaxBeams> beam{};
  int n = 0;
  const int beams = std::min(std::max(scan.beam_count, 0), kMaxBeams);
  for (int i = 0; i < beams; ++i) {
    if (!scan.hasReturn(i)) continue;
    const double r = scan.ranges_m[static_cast<std::size_t>(i)], a = scan.angle(i);
    T_robot_laser.transformPoint(r * std::cos(a), r * std::sin(a), &ax[static_cast<std::size_t>(n)],
                                 &ay[static_cast<std::size_t>(n)]);
    if (!std::isfinite(ax[static_cast<std::size_t>(n)]) ||
        !std::isfinite(ay[static_cast<std::size_t>(n)])) {
      continue;  // corrupt angles: drop the beam
    }
    beam[static_cast<std::size_t>(n)] = i;
    ++n;
  }
  const int step = std::max(1, stride);
  const double increment = std::abs(scan.angle_increment_rad);
  count = 0;
  for (int k = 0; k < n; k += step) {
    const std::size_t ks = static_cast<std::size_t>(k);
    double sx = 0.0, sy = 0.0, sxx = 0.0, sxy = 0.0, syy = 0.0;
    int m = 0;
    // Far endpoints are sparse: the neighbourhood grows to four beam spacings at their range.
    const double reach = std::max(
        neighbour_distance_m, 4.0 * increment * scan.ranges_m[static_cast<std::size_t>(beam[ks])]);
    const double max_d2 = reach * reach;
    for (int j = std::max(0, k - kNormalWindow); j <= std::min(n - 1, k + kNormalWindow); ++j) {
      const std::size_t js = static_cast<std::size_t>(j);
      if (std::abs(beam[js] - beam[ks]) > 2 * kNormalWindow) continue;
      const double dx = ax[js] - ax[ks], dy = ay[js] - ay[ks];
      if (dx * dx + dy * dy > max_d2) continue;
      sx += dx;
      sy += dy;
      sxx += dx * dx;
      sxy += dx * dy;
      syy += dy * dy;
      ++m;
    }
    const std::size_t c = static_cast<std::size_t>(count);
    x_m[c] = ax[ks];
    y_m[c] = ay[ks];
    has_normal[c] = 0;
    if (m >= 4) {
      const double mx = sx / m, my = sy / m;
      const double cxx = sxx / m - mx * mx, cxy = sxy / m - mx * my, cyy = syy / m - my * my;
      // Smallest-eigenvalue eigenvector of the 2×2 covariance = line normal.
      const double tr = cxx + cyy, det = cxx * cyy - cxy * cxy;
      const double disc = std::sqrt(std::max(0.0, tr * tr / 4.0 - det));
      const double lmin = tr / 2.0 - disc, lmax = tr / 2.0 + disc;
      if (lmax > 1e-8 && lmin < 0.1 * lmax) {  // a line, not a blob
        double vx = cxy, vy = lmin - cxx;
        if (std::abs(vx) + std::abs(vy) < 1e-12) {
          vx = lmin - cyy;
          vy = cxy;
        }
        const double norm = std::hypot(vx, vy);
        if (norm > 1e-12) {
          nx[c] = vx / norm;
          ny[c] = vy / norm;
          has_normal[c] = 1;
        }
      }
    }
    ++count;
  }
}

Status IcpOptions::validate() const {
  if (max_iterations < 1 || max_iterations > 200) {
    return invalidArgument("icp.max_iterations must be in [1, 200]");
  }
  if (!(final_correspondence_distance_m > 0.0 &&
        initial_correspondence_distance_m >= final_correspondence_distance_m &&
        initial_correspondence_distance_m <= 5.0)) {
    return invalidArgument("icp correspondence distances must satisfy 0 < final <= initial <= 5 m");
  }
  if (point_stride < 1 || point_stride > kMaxBeams || query_stride < 1 ||
      query_stride > kMaxBeams) {
    return invalidArgument("icp.point_stride and icp.query_stride must be in [1, 401]");
  }
  if (!(normal_neighbour_distance_m > 0.0 && normal_neighbour_distance_m <= 5.0)) {
    return invalidArgument("icp.normal_neighbour_distance_m must be in (0, 5] m");
  }
  if (!(min_overlap >= 0.0 && min_overlap <= 1.0) || !(max_rms_m > 0.0) ||
      min_correspondences < 3) {
    return invalidArgument(
        "icp gate: min_overlap in [0, 1], max_rms_m > 0, "
        "min_correspondences >= 3");
  }
  if (!(robust_scale_m > 0.0)) return invalidArgument("icp.robust_scale_m must be > 0");
  if (!(residual_sigma_m > 0.0) || !(information_scale > 0.0 && information_scale <= 1.0)) {
    return invalidArgument("icp: residual_sigma_m > 0 and information_scale in (0, 1]");
  }
  return Status::ok();
}

PointToLineIcp::PointToLineIcp(const IcpOptions& options)
    : options_(options),
      cell_m_(options.initial_correspondence_distance_m),
      bucket_head_(kBuckets, -1),
      bucket_stamp_(kBuckets, 0),
      next_(kMaxBeams, -1) {
  DELTAMAP_CHECK(options_.validate().isOk());
}

void PointToLineIcp::setReference(const OrientedPoints& reference) {
  reference_ = &reference;
  ++stamp_;
  if (stamp_ == 0) {  // wrapped: invalidate every bucket explicitly
    std::fill(bucket_stamp_.begin(), bucket_stamp_.end(), 0u);
    stamp_ = 1;
  }
  for (int i = 0; i < reference.count; ++i) {
    const std::size_t is = static_cast<std::size_t>(i);
    if (!reference.has_normal[is]) continue;
    const int b = bucketOf(static_cast<int>(std::floor(reference.x_m[is] / cell_m_)),
                           static_cast<int>(std::floor(reference.y_m[is] / cell_m_)));
    const std::size_t bs = static_cast<std::size_t>(b);
    if (bucket_stamp_[bs] != stamp_) {
      bucket_stamp_[bs] = stamp_;
      bucket_head_[bs] = -1;
    }
    next_[is] = bucket_head_[bs];
    bucket_head_[bs] = i;
  }
}

int PointToLineIcp::nearest(double x, double y, double max_distance_m) const {
  const int cx = static_cast<int>(std::floor(x / cell_m_));
  const int cy = static_cast<int>(std::floor(y / cell_m_));
  double best = max_distance_m * max_distance_m;
  int best_i = -1;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const std::size_t b = static_cast<std::size_t>(bucketOf(cx + dx, cy + dy));
      if (bucket_stamp_[b] != stamp_) continue;
      for (int i = bucket_head_[b]; i >= 0; i = next_[static_cast<std::size_t>(i)]) {
        const double ex = reference_->x_m[static_cast<std::size_t>(i)] - x;
        const double ey = reference_->y_m[static_cast<std::size_t>(i)] - y;
        const double d2 = ex * ex + ey * ey;
        if (d2 < best) {
          best = d2;
          best_i = i;
        }
      }
    }
  }
  return best_i;
}

IcpResult PointToLineIcp::match(const OrientedPoints& query, const Pose2& guess) {
  DELTAMAP_CHECK(reference_ != nullptr);
  IcpResult result;
  double tx = guess.x_m, ty = guess.y_m, th = guess.theta_rad;
  Eigen::Matrix3d H;
  Eigen::Vector3d g;
  int matched = 0;
  double sum_e2 = 0.0;
  const double inv_robust = 1.0 / options_.robust_scale_m;
  // Linearised point-to-line normal equations at the current estimate.
  const auto accumulate = [&](double max_d, int stride) {
    const double c = std::cos(th), s = std::sin(th);
    H.setZero();
    g.setZero();
    matched = 0;
    sum_e2 = 0.0;
    for (int k = 0; k < query.count; k += stride) {
      const std::size_t ks = static_cast<std::size_t>(k);
      const double qx = query.x_m[ks], qy = query.y_m[ks];
      const double rx = c * qx - s * qy, ry = s * qx + c * qy;  // rotated query point
      const double px = rx + tx, py = ry + ty;
      const int j = nearest(px, py, max_d);
      if (j < 0) continue;
      const std::size_t js = static_cast<std::size_t>(j);
      const double nx = reference_->nx[js], ny = reference_->ny[js];
      const double e = nx * (px - reference_->x_m[js]) + ny * (py - reference_->y_m[js]);
      const Eigen::Vector3d J(nx, ny, nx * -ry + ny * rx);
      // Cauchy weight: corners, occlusion edges and moved objects pull little.
      const double u = e * inv_robust;
      const double w = 1.0 / (1.0 + u * u);
      H.noalias() += w * J * J.transpose();
      g.noalias() += w * J * e;
      sum_e2 += e * e;
      ++matched;
    }
  };
  // The correspondence gate shrinks geometrically from the initial to the final distance;
  // iterations stop once the step is negligible at the final gate.
  double max_d = options_.initial_correspondence_distance_m;
  const double final_d = options_.final_correspondence_distance_m;
  for (int it = 0; it < options_.max_iterations; ++it) {
    // Coarse iterations (gate still shrinking) use every other query point.
    accumulate(max_d, max_d > final_d ? 2 * options_.query_stride : options_.query_stride);
    result.iterations = it + 1;
    if (matched < 3) break;
    Eigen::Matrix3d A = H;
    A.diagonal().array() += 1e-6 * (1.0 + A.diagonal().array());
    const Eigen::Vector3d step = -A.ldlt().solve(g);
    if (!step.allFinite()) break;
    tx += step[0];
    ty += step[1];
    th = normalizeAngle(th + step[2]);
    const bool small = step.head<2>().norm() < 1e-4 && std::abs(step[2]) < 1e-4;
    if (small && max_d <= final_d) break;
    max_d = std::max(final_d, max_d * 0.5);
  }
  accumulate(final_d, options_.query_stride);
  result.T_reference_query = {tx, ty, th};
  result.correspondences = matched;
  const int queries = (query.count + options_.query_stride - 1) / options_.query_stride;
  result.overlap = queries > 0 ? static_cast<double>(matched) / queries : 0.0;
  result.rms_m = matched > 0 ? std::sqrt(sum_e2 / matched) : 0.0;
  const double sigma = std::max(options_.residual_sigma_m, result.rms_m);
  result.information = options_.information_scale * H / (sigma * sigma);
  result.accepted = matched >= options_.min_correspondences &&
                    result.overlap >= options_.min_overlap && result.rms_m <= options_.max_rms_m;
  return result;
}

}  // namespace deltamap::core
