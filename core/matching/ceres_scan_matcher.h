#pragma once

#include <array>

#include <ceres/cost_function.h>
#include <ceres/jet.h>
#include <ceres/tiny_solver.h>
#include <ceres/tiny_solver_autodiff_function.h>
#include <Eigen/Core>

#include "core/matching/likelihood_field.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"

namespace deltamap::core {

// Beam endpoints of one scan in the robot frame, fixed capacity (no allocation).
struct ScanPoints {
  std::array<double, kMaxBeams> x_m{};
  std::array<double, kMaxBeams> y_m{};
  int count = 0;

  // Fills from the beams with a return, taking every `stride`-th beam, transformed by
  // T_robot_laser (the laser mounting pose). With `keep` (one flag per beam), only beams
  // whose flag is non-zero.
  void fromScan(const Scan& scan, const Pose2& T_robot_laser, int stride,
                const std::uint8_t* keep = nullptr);
};

// Residual of one scan endpoint p (robot frame) against the likelihood field:
// weight · d(T_map_robot · p), d the field's truncated distance (metres), pose = (x, y, θ).
class OccupiedSpaceCostFunctor {
 public:
  OccupiedSpaceCostFunctor(const LikelihoodField* field, double weight, double px_m, double py_m)
      : field_(field), weight_(weight), px_m_(px_m), py_m_(py_m) {}

  template <typename T>
  bool operator()(const T* pose, T* residual) const {
    residual[0] = compute(*field_, weight_, px_m_, py_m_, pose);
    return true;
  }

  // The residual itself, shared with the fixed-size real-time solver.
  template <typename T>
  static T compute(const LikelihoodField& field, double weight, double px_m, double py_m,
                   const T* pose) {
    using std::cos;
    using std::sin;
    return compute(field, weight, px_m, py_m, pose, cos(pose[2]), sin(pose[2]));
  }
  // Same with cos θ and sin θ precomputed (one evaluation per scan instead of per point).
  template <typename T>
  static T compute(const LikelihoodField& field, double weight, double px_m, double py_m,
                   const T* pose, const T& c, const T& s) {
    const T wx = pose[0] + c * px_m - s * py_m;
    const T wy = pose[1] + s * px_m + c * py_m;
    T distance_m;
    field.evaluate(wx, wy, &distance_m);
    return weight * distance_m;
  }

 private:
  const LikelihoodField* field_;
  double weight_, px_m_, py_m_;
};

// Regulariser pulling the pose toward a prior: (w_t·Δx, w_t·Δy, w_r·wrap(Δθ)).
class PosePriorCostFunctor {
 public:
  PosePriorCostFunctor(const Pose2& prior, double translation_weight, double rotation_weight)
      : prior_(prior), translation_weight_(translation_weight), rotation_weight_(rotation_weight) {}

  template <typename T>
  bool operator()(const T* pose, T* residual) const {
    compute(prior_, translation_weight_, rotation_weight_, pose, residual);
    return true;
  }

  // Writes the three residuals (shared with the fixed-size real-time solver).
  template <typename T>
  static void compute(const Pose2& prior, double translation_weight, double rotation_weight,
                      const T* pose, T* residual) {
    residual[0] = translation_weight * (pose[0] - prior.x_m);
    residual[1] = translation_weight * (pose[1] - prior.y_m);
    residual[2] = rotation_weight * wrapAngle(pose[2] - prior.theta_rad);
  }

  // Wraps an angle to [-π, π) for doubles and Jets alike.
  template <typename T>
  static T wrapAngle(const T& a) {
    using std::floor;
    constexpr double kPi = 3.14159265358979323846;
    return a - 2.0 * kPi * floor((a + kPi) / (2.0 * kPi));
  }

 private:
  Pose2 prior_;
  double translation_weight_, rotation_weight_;
};

// Auto-differentiated Ceres cost (1 residual, one 3-parameter pose block) of one endpoint.
// The caller owns the result (or hands it to a ceres::Problem).
ceres::CostFunction* createOccupiedSpaceCostFunction(const LikelihoodField& field, double weight,
                                                     double px_m, double py_m);
// Auto-differentiated Ceres cost (3 residuals, one pose block) of the prior regulariser.
ceres::CostFunction* createPosePriorCostFunction(const Pose2& prior, double translation_weight,
                                                 double rotation_weight);

// Weights and limits of the scan-to-map least-squares problem.
struct CeresScanMatcherOptions {
  double occupied_space_weight = 10.0;  // per metre of distance, all endpoints (divided by √n)
  // Regulariser toward the odometry prediction, per metre. Strong enough that along a corridor
  // (no constraint from the walls) a changed container face cannot drag the pose: at 1.0 the
  // single-robot 3000 s run lost track at t = 2200 s (mean error 7.5 m), at 8.0 it holds 5 cm.
  double translation_weight = 8.0;
  double rotation_weight = 1.0;   // regulariser toward the prior, per radian
  int max_iterations = 5;         // Levenberg–Marquardt iterations per match
  double near_distance_m = 0.10;  // an endpoint this close to an occupied cell is "near"
  // true: solve with ceres::Problem / ceres::Solve (reference path, allocates per match);
  // false: ceres::TinySolver on fixed-size buffers (real-time path, allocation-free).
  bool use_ceres_problem = false;
  Status validate() const;
};

// Outcome of one scan-to-map match.
struct ScanMatchResult {
  Pose2 T_map_robot;                                         // corrected pose
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();  // of (x, y, θ), m² / rad²
  // JᵀJ of the endpoint residuals alone at the solution (no prior): what the scan itself
  // says about each direction of (x, y, θ).
  Eigen::Matrix3d point_information = Eigen::Matrix3d::Zero();
  double mean_likelihood = 0.0;  // mean exp(-d²/2σ²) of the endpoints, in [0, 1]
  double near_fraction = 0.0;    // fraction within near_distance_m of an occupied cell
  int point_count = 0;
  int iterations = 0;
  double initial_cost = 0.0;
  double final_cost = 0.0;
};

// Scan-to-map matcher (DESIGN.md "Pose tracking"): least squares over the likelihood field of
// the endpoints plus translation / rotation regularisers toward the prior pose.
class CeresScanMatcher {
 public:
  // options must validate (DELTAMAP_CHECK).
  explicit CeresScanMatcher(const CeresScanMatcherOptions& options);
  CeresScanMatcher(const CeresScanMatcher&) = delete;
  CeresScanMatcher& operator=(const CeresScanMatcher&) = delete;

  // Matches points (robot frame) against the field starting from (and regularised toward)
  // prior_T_map_robot. Returns false (result untouched) for an empty point set or a
  // non-finite prior. Never allocates unless options.use_ceres_problem.
  bool match(const LikelihoodField& field, const Pose2& prior_T_map_robot, const ScanPoints& points,
             ScanMatchResult* result);

  // Mean likelihood and near fraction of the points at a given pose (quality, no matching).
  void score(const LikelihoodField& field, const Pose2& T_map_robot, const ScanPoints& points,
             double* mean_likelihood, double* near_fraction) const;

  const CeresScanMatcherOptions& options() const { return options_; }

  static constexpr int kResidualCount = kMaxBeams + 3;

  // The stacked residual vector of a whole scan, for ceres::TinySolver.
  struct StackedFunctor {
    enum { NUM_RESIDUALS = kResidualCount, NUM_PARAMETERS = 3 };
    const LikelihoodField* field = nullptr;
    const ScanPoints* points = nullptr;
    Pose2 prior;
    double point_weight = 0.0, translation_weight = 0.0, rotation_weight = 0.0;

    template <typename T>
    bool operator()(const T* pose, T* residuals) const {
      using std::cos;
      using std::sin;
      const T c = cos(pose[2]), s = sin(pose[2]);
      const int n = points->count;
      for (int i = 0; i < n; ++i) {
        residuals[i] = OccupiedSpaceCostFunctor::compute(*field, point_weight, points->x_m[i],
                                                         points->y_m[i], pose, c, s);
      }
      for (int i = n; i < kMaxBeams; ++i) residuals[i] = T(0.0);
      PosePriorCostFunctor::compute(prior, translation_weight, rotation_weight, pose,
                                    residuals + kMaxBeams);
      return true;
    }
  };

 private:
  using AutoDiff = ceres::TinySolverAutoDiffFunction<StackedFunctor, kResidualCount, 3>;
  using Solver = ceres::TinySolver<AutoDiff>;

  bool solveTiny(Eigen::Vector3d* x, ScanMatchResult* result);
  bool solveCeres(Eigen::Vector3d* x, ScanMatchResult* result);
  void finish(const Eigen::Vector3d& x, ScanMatchResult* result);

  CeresScanMatcherOptions options_;
  StackedFunctor functor_;
  AutoDiff autodiff_;
  Solver solver_;
  Eigen::Matrix<double, kResidualCount, 1> residuals_;
  Eigen::Matrix<double, kResidualCount, 3> jacobian_;
};

}  // namespace deltamap::core
