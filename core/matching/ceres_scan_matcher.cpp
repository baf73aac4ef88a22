#include "core/matching/ceres_scan_matcher.h"

#include <algorithm>
#include <cmath>

#include <ceres/autodiff_cost_function.h>
#include <ceres/problem.h>
#include <ceres/solver.h>
#include <Eigen/Dense>

#include "core/common/check.h"

namespace deltamap::core {

void ScanPoints::fromScan(const Scan& scan, const Pose2& T_robot_laser, int stride,
                          const std::uint8_t* keep) {
  count = 0;
  const int step = std::max(1, stride);
  const int n = std::min(scan.beam_count, kMaxBeams);
  for (int i = 0; i < n; i += step) {
    if (!scan.hasReturn(i)) continue;
    if (keep != nullptr && keep[i] == 0) continue;
    const double r = scan.ranges_m[static_cast<std::size_t>(i)];
    const double a = scan.angle(i);
    double x, y;
    T_robot_laser.transformPoint(r * std::cos(a), r * std::sin(a), &x, &y);
    if (!std::isfinite(x) || !std::isfinite(y)) continue;  // corrupt angles: drop the beam
    x_m[static_cast<std::size_t>(count)] = x;
    y_m[static_cast<std::size_t>(count)] = y;
    ++count;
  }
}

ceres::CostFunction* createOccupiedSpaceCostFunction(const LikelihoodField& field, double weight,
                                                     double px_m, double py_m) {
  return new ceres::AutoDiffCostFunction<OccupiedSpaceCostFunctor, 1, 3>(
      new OccupiedSpaceCostFunctor(&field, weight, px_m, py_m));
}

ceres::CostFunction* createPosePriorCostFunction(const Pose2& prior, double translation_weight,
                                                 double rotation_weight) {
  return new ceres::AutoDiffCostFunction<PosePriorCostFunctor, 3, 3>(
      new PosePriorCostFunctor(prior, translation_weight, rotation_weight));
}

Status CeresScanMatcherOptions::validate() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(occupied_space_weight)) {
    return invalidArgument("scan_matcher.occupied_space_weight must be positive and finite");
  }
  if (!std::isfinite(translation_weight) || translation_weight < 0.0 ||
      !std::isfinite(rotation_weight) || rotation_weight < 0.0) {
    return invalidArgument("scan_matcher.translation_weight / rotation_weight must be >= 0");
  }
  if (max_iterations < 1 || max_iterations > 100) {
    return invalidArgument("scan_matcher.max_iterations must be in [1, 100]");
  }
  if (!positive(near_distance_m)) {
    return invalidArgument("scan_matcher.near_distance_m must be positive and finite");
  }
  return Status::ok();
}

CeresScanMatcher::CeresScanMatcher(const CeresScanMatcherOptions& options)
    : options_(options), autodiff_(functor_) {
  DELTAMAP_CHECK(options_.validate().isOk());
  solver_.options.max_num_iterations = options_.max_iterations + 1;  // counts the first update
  solver_.options.parameter_tolerance = 1e-5;  // relative to |x|: ~0.1 mm in a 35 m map
  solver_.options.function_tolerance = 1e-7;
  solver_.options.gradient_tolerance = 1e-10;
  residuals_.setZero();
  jacobian_.setZero();
}

void CeresScanMatcher::score(const LikelihoodField& field, const Pose2& T_map_robot,
                             const ScanPoints& points, double* mean_likelihood,
                             double* near_fraction) const {
  double sum = 0.0;
  int near = 0;
  for (int i = 0; i < points.count; ++i) {
    double wx, wy;
    T_map_robot.transformPoint(points.x_m[static_cast<std::size_t>(i)],
                               points.y_m[static_cast<std::size_t>(i)], &wx, &wy);
    const double d = field.distance(wx, wy);
    sum += field.likelihoodForDistance(d);
    if (d <= options_.near_distance_m) ++near;
  }
  const double n = std::max(1, points.count);
  *mean_likelihood = sum / n;
  *near_fraction = near / n;
}

bool CeresScanMatcher::match(const LikelihoodField& field, const Pose2& prior_T_map_robot,
                             const ScanPoints& points, ScanMatchResult* result) {
  if (points.count <= 0 || !prior_T_map_robot.isFinite()) return false;
  functor_.field = &field;
  functor_.points = &points;
  functor_.prior = prior_T_map_robot;
  functor_.point_weight = options_.occupied_space_weight / std::sqrt(points.count);
  functor_.translation_weight = options_.translation_weight;
  functor_.rotation_weight = options_.rotation_weight;

  Eigen::Vector3d x(prior_T_map_robot.x_m, prior_T_map_robot.y_m, prior_T_map_robot.theta_rad);
  const bool ok = options_.use_ceres_problem ? solveCeres(&x, result) : solveTiny(&x, result);
  if (!ok || !x.allFinite()) return false;
  result->T_map_robot = {x[0], x[1], normalizeAngle(x[2])};
  result->point_count = points.count;
  finish(x, result);
  return true;
}

bool CeresScanMatcher::solveTiny(Eigen::Vector3d* x, ScanMatchResult* result) {
  const Solver::Summary& summary = solver_.Solve(autodiff_, x);
  result->iterations = summary.iterations;
  result->initial_cost = summary.initial_cost;
  result->final_cost = summary.final_cost;
  return true;
}

bool CeresScanMatcher::solveCeres(Eigen::Vector3d* x, ScanMatchResult* result) {
  ceres::Problem problem;
  const ScanPoints& points = *functor_.points;
  for (int i = 0; i < points.count; ++i) {
    problem.AddResidualBlock(
        createOccupiedSpaceCostFunction(*functor_.field, functor_.point_weight,
                                        points.x_m[static_cast<std::size_t>(i)],
                                        points.y_m[static_cast<std::size_t>(i)]),
        nullptr, x->data());
  }
  problem.AddResidualBlock(createPosePriorCostFunction(functor_.prior, functor_.translation_weight,
                                                       functor_.rotation_weight),
                           nullptr, x->data());
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options_.max_iterations;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  result->iterations = static_cast<int>(summary.iterations.size());
  result->initial_cost = summary.initial_cost;
  result->final_cost = summary.final_cost;
  return summary.IsSolutionUsable();
}

void CeresScanMatcher::finish(const Eigen::Vector3d& x, ScanMatchResult* result) {
  // One Jacobian evaluation at the solution gives both the quality (from the endpoint
  // residuals, d = r / w) and the covariance.
  autodiff_(x.data(), residuals_.data(), jacobian_.data());
  const int n = functor_.points->count;
  const double inv_weight = 1.0 / functor_.point_weight;
  const LikelihoodField& field = *functor_.field;
  const double max_d = field.options().max_distance_m;
  double sum = 0.0;
  int near = 0;
  for (int i = 0; i < n; ++i) {
    const double d = std::min(std::max(residuals_[i] * inv_weight, 0.0), max_d);
    sum += field.likelihoodForDistance(d);
    if (d <= options_.near_distance_m) ++near;
  }
  result->mean_likelihood = sum / std::max(1, n);
  result->near_fraction = static_cast<double>(near) / std::max(1, n);
  // Gauss–Newton covariance: σ² (JᵀJ)⁻¹ with σ² the residual variance per degree of freedom.
  const Eigen::Matrix3d jtj = jacobian_.transpose() * jacobian_;
  result->point_information =
      jtj - jacobian_.bottomRows<3>().transpose() * jacobian_.bottomRows<3>();
  const double sigma2 = residuals_.squaredNorm() / std::max(1, n - 3);
  const Eigen::Matrix3d information = jtj / std::max(sigma2, 1e-12);
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(information);
  if (ldlt.info() == Eigen::Success && ldlt.isPositive()) {
    result->covariance = ldlt.solve(Eigen::Matrix3d::Identity());
  } else {
    result->covariance = Eigen::Matrix3d::Identity() * 1e6;
  }
}

}  // namespace deltamap::core
