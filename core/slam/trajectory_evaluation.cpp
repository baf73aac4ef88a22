#include "core/slam/trajectory_evaluation.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace deltamap::core {

Status OdometryCorruptionOptions::validate() const {
  const auto ok = [](double v) { return std::isfinite(v) && v >= 0.0 && v <= 1.0; };
  if (!ok(scale_sigma) || !ok(lateral_sigma) || !ok(rotation_sigma) || !ok(rotation_per_m_sigma)) {
    return invalidArgument("odometry corruption: every σ must be in [0, 1]");
  }
  if (!std::isfinite(rotation_bias_per_m) || std::abs(rotation_bias_per_m) > 1.0) {
    return invalidArgument("odometry corruption: rotation bias must be in [-1, 1] rad/m");
  }
  return Status::ok();
}

std::vector<Pose2> corruptOdometry(const std::vector<Pose2>& reference,
                                   const OdometryCorruptionOptions& options, std::uint64_t seed) {
  std::vector<Pose2> out;
  out.reserve(reference.size());
  if (reference.empty()) return out;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> unit(0.0, 1.0);
  out.push_back(reference.front());
  for (std::size_t i = 1; i < reference.size(); ++i) {
    const Pose2 step = reference[i - 1].between(reference[i]);
    const double d = std::hypot(step.x_m, step.y_m);
    // Four draws per step whatever the options, so seeds give the same noise in every model.
    const double n1 = unit(rng), n2 = unit(rng), n3 = unit(rng), n4 = unit(rng);
    Pose2 noisy = step;
    const double scale = 1.0 + options.scale_sigma * n1;
    noisy.x_m = step.x_m * scale;
    noisy.y_m = step.y_m * scale;
    if (d > 1e-9) {
      const double lateral = options.lateral_sigma * d * n2;
      noisy.x_m += -step.y_m / d * lateral;
      noisy.y_m += step.x_m / d * lateral;
    }
    noisy.theta_rad =
        normalizeAngle(step.theta_rad + options.rotation_sigma * std::abs(step.theta_rad) * n3 +
                       options.rotation_per_m_sigma * d * n4 + options.rotation_bias_per_m * d);
    out.push_back(out.back().compose(noisy));
  }
  return out;
}

TrajectoryError trajectoryError(const std::vector<Pose2>& estimate,
                                const std::vector<Pose2>& reference) {
  TrajectoryError e;
  const std::size_t n = std::min(estimate.size(), reference.size());
  e.count = static_cast<int>(n);
  if (n == 0) return e;
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double d =
        std::hypot(estimate[i].x_m - reference[i].x_m, estimate[i].y_m - reference[i].y_m);
    sum_sq += d * d;
    e.mean_position_m += d / static_cast<double>(n);
    e.max_position_m = std::max(e.max_position_m, d);
  }
  e.rms_position_m = std::sqrt(sum_sq / static_cast<double>(n));
  // Best rigid alignment (2-D Procrustes / Umeyama without scale) of the estimate's positions
  // onto the reference's.
  double mex = 0, mey = 0, mrx = 0, mry = 0;
  for (std::size_t i = 0; i < n; ++i) {
    mex += estimate[i].x_m;
    mey += estimate[i].y_m;
    mrx += reference[i].x_m;
    mry += reference[i].y_m;
  }
  mex /= n;
  mey /= n;
  mrx /= n;
  mry /= n;
  double sxx = 0, sxy = 0;  // Σ (r · e) and Σ (e × r) of the centred points
  for (std::size_t i = 0; i < n; ++i) {
    const double ex = estimate[i].x_m - mex, ey = estimate[i].y_m - mey;
    const double rx = reference[i].x_m - mrx, ry = reference[i].y_m - mry;
    sxx += ex * rx + ey * ry;
    sxy += ex * ry - ey * rx;
  }
  const double angle = std::atan2(sxy, sxx);
  const double c = std::cos(angle), s = std::sin(angle);
  double aligned_sq = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double ex = estimate[i].x_m - mex, ey = estimate[i].y_m - mey;
    const double ax = c * ex - s * ey + mrx, ay = s * ex + c * ey + mry;
    aligned_sq += (ax - reference[i].x_m) * (ax - reference[i].x_m) +
                  (ay - reference[i].y_m) * (ay - reference[i].y_m);
  }
  e.aligned_rms_position_m = std::sqrt(aligned_sq / static_cast<double>(n));
  if (n < 2) return e;
  for (std::size_t i = 1; i < n; ++i) {
    const Pose2 de = estimate[i - 1].between(estimate[i]);
    const Pose2 dr = reference[i - 1].between(reference[i]);
    const Pose2 err = dr.between(de);
    e.mean_relative_translation_m += std::hypot(err.x_m, err.y_m) / static_cast<double>(n - 1);
    e.mean_relative_rotation_rad += std::abs(err.theta_rad) / static_cast<double>(n - 1);
  }
  return e;
}

RelationError relationError(const std::vector<Pose2>& estimate,
                            const std::vector<PoseRelation>& relations) {
  RelationError e;
  double sum_sq = 0.0;
  for (const PoseRelation& r : relations) {
    if (r.from < 0 || r.to < 0 || r.from >= static_cast<int>(estimate.size()) ||
        r.to >= static_cast<int>(estimate.size())) {
      continue;
    }
    const Pose2 delta = estimate[static_cast<std::size_t>(r.from)].between(
        estimate[static_cast<std::size_t>(r.to)]);
    const Pose2 err = r.relative.between(delta);
    const double t = std::hypot(err.x_m, err.y_m);
    ++e.count;
    e.mean_translation_m += t;
    sum_sq += t * t;
    e.max_translation_m = std::max(e.max_translation_m, t);
    e.mean_rotation_rad += std::abs(err.theta_rad);
  }
  if (e.count > 0) {
    e.mean_translation_m /= e.count;
    e.mean_rotation_rad /= e.count;
    e.rms_translation_m = std::sqrt(sum_sq / e.count);
  }
  return e;
}

std::vector<PoseRelation> relationsFromReference(const std::vector<Pose2>& reference,
                                                 double max_distance_m, double max_angle_rad,
                                                 int min_index_gap, int stride) {
  std::vector<PoseRelation> out;
  const int n = static_cast<int>(reference.size());
  const int step = std::max(1, stride);
  for (int i = 0; i < n; i += step) {
    const Pose2& a = reference[static_cast<std::size_t>(i)];
    for (int j = i + std::max(1, min_index_gap); j < n; ++j) {
      const Pose2& b = reference[static_cast<std::size_t>(j)];
      if (std::hypot(b.x_m - a.x_m, b.y_m - a.y_m) > max_distance_m ||
          std::abs(normalizeAngle(b.theta_rad - a.theta_rad)) > max_angle_rad) {
        continue;
      }
      out.push_back({i, j, a.between(b)});
    }
  }
  return out;
}

}  // namespace deltamap::core
