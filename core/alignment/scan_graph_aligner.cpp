#include "core/alignment/scan_graph_aligner.h"

#include <algorithm>
#include <cmath>

#include <ceres/autodiff_cost_function.h>
#include <ceres/loss_function.h>
#include <ceres/problem.h>
#include <ceres/solver.h>
#include <Eigen/Cholesky>

#include "core/common/check.h"
#include "core/matching/ceres_scan_matcher.h"

namespace deltamap::core {

ceres::CostFunction* createRelativePoseCostFunction(const Pose2& measurement,
                                                    const Eigen::Matrix3d& sqrt_information) {
  return new ceres::AutoDiffCostFunction<RelativePoseCostFunctor, 3, 3, 3>(
      new RelativePoseCostFunctor(measurement, sqrt_information));
}

Status ScanGraphAlignerOptions::validate() const {
  if (capacity < 2 || capacity > 10000) {
    return invalidArgument("scan_graph.capacity must be in [2, 10000]");
  }
  if (!T_robot_laser.isFinite()) return invalidArgument("scan_graph.T_robot_laser is not finite");
  Status s = icp.validate();
  if (!s) return s;
  if (sequential_neighbours < 0 || sequential_neighbours > 50 || max_extra_pairs_per_node < 0 ||
      max_extra_pairs_per_node > 50) {
    return invalidArgument(
        "scan_graph.sequential_neighbours and max_extra_pairs_per_node must be in [0, 50]");
  }
  if (extra_pair_spacing < 1 || extra_pair_spacing > 1000) {
    return invalidArgument("scan_graph.extra_pair_spacing must be in [1, 1000]");
  }
  if (!(max_pair_distance_m >= 0.0) || !(max_pair_angle_rad >= 0.0)) {
    return invalidArgument("scan_graph pair distance / angle limits must be >= 0");
  }
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!(odometry_translation_fraction >= 0.0) || !positive(odometry_translation_min_m) ||
      !(odometry_rotation_per_m >= 0.0) || !(odometry_rotation_fraction >= 0.0) ||
      !positive(odometry_rotation_min_rad)) {
    return invalidArgument("scan_graph odometry noise: fractions >= 0, minimum σ > 0");
  }
  if (!positive(huber_delta) || !positive(anchor_sigma_m) || !positive(anchor_sigma_rad)) {
    return invalidArgument("scan_graph huber_delta and anchor σ must be positive");
  }
  if (solver_max_iterations < 1 || solver_max_iterations > 1000) {
    return invalidArgument("scan_graph.solver_max_iterations must be in [1, 1000]");
  }
  if (chunk_nodes < 1 || loop_min_index_gap < 1 || loop_candidates_per_node < 0 ||
      loop_candidates_per_node > 50 || loop_candidate_spacing < 1 || loop_submap_half_width < 0 ||
      loop_submap_half_width > 50 || loop_query_stride < 1 || loop_final_passes < 0 ||
      loop_final_passes > 10) {
    return invalidArgument(
        "scan_graph loop closure: chunk, gap, spacing, stride >= 1, candidates and submap half "
        "width in [0, 50], final passes in [0, 10]");
  }
  if (!(loop_search_radius_m >= 0.0) || !(loop_min_score >= 0.0 && loop_min_score <= 1.0) ||
      !positive(loop_max_icp_shift_m) || !positive(loop_max_icp_shift_rad) ||
      !positive(loop_cauchy_scale) || !positive(loop_information_factor)) {
    return invalidArgument(
        "scan_graph loop closure: radius >= 0, score in [0, 1], shifts, Cauchy scale and "
        "information factor > 0");
  }
  return correlative.validate();
}

ScanGraphAligner::ScanGraphAligner(const ScanGraphAlignerOptions& options)
    : options_(options), icp_(options.icp) {
  DELTAMAP_CHECK(options_.validate().isOk());
  nodes_.resize(static_cast<std::size_t>(options_.capacity));
  if (options_.incremental) {
    correlative_ = std::make_unique<CorrelativeMatcher>(options_.correlative);
    submap_points_.resize(static_cast<std::size_t>(2 * options_.loop_submap_half_width + 1));
    submap_poses_.resize(submap_points_.size());
    candidates_.reserve(static_cast<std::size_t>(options_.capacity));
  }
  edges_.reserve(static_cast<std::size_t>(options_.capacity) *
                 static_cast<std::size_t>(
                     1 + options_.sequential_neighbours + options_.max_extra_pairs_per_node +
                     (options_.incremental ? options_.loop_candidates_per_node : 0)));
}

void ScanGraphAligner::clear() {
  size_ = 0;
  edges_.clear();
  stats_ = Stats();
}

Status ScanGraphAligner::addScan(const Pose2& T_map_robot, const Pose2& T_odom_robot,
                                 const Scan& scan) {
  if (!T_map_robot.isFinite() || !T_odom_robot.isFinite()) {
    return invalidArgument("scan_graph: pose of a stored scan is not finite");
  }
  if (size_ >= options_.capacity) {
    return outOfRange("scan_graph: capacity of " + std::to_string(options_.capacity) +
                      " scans reached");
  }
  Node& n = nodes_[static_cast<std::size_t>(size_)];
  n.T_map_robot = T_map_robot;
  n.T_odom_robot = T_odom_robot;
  n.scan = scan;
  n.points.fromScan(scan, options_.T_robot_laser, options_.icp.point_stride,
                    options_.icp.normal_neighbour_distance_m);
  // Initial guess: the first localisation estimate, then chained odometry.
  const Node& first = nodes_[0];
  n.initial =
      size_ == 0 ? T_map_robot : first.initial.compose(first.T_odom_robot.between(T_odom_robot));
  n.pose[0] = n.initial.x_m;
  n.pose[1] = n.initial.y_m;
  n.pose[2] = n.initial.theta_rad;
  ++size_;
  return Status::ok();
}

Status ScanGraphAligner::load(const ScanStore& store) {
  clear();
  if (store.size() > options_.capacity) {
    return outOfRange("scan_graph: store holds " + std::to_string(store.size()) +
                      " scans, capacity is " + std::to_string(options_.capacity));
  }
  for (int i = 0; i < store.size(); ++i) {
    const StoredScan& e = store.at(i);
    Status s = addScan(e.T_map_robot, e.T_odom_robot, e.scan);
    if (!s) {
      clear();
      return s;
    }
  }
  return Status::ok();
}

Pose2 ScanGraphAligner::alignedPose(int i) const {
  const Node& n = nodes_[static_cast<std::size_t>(i)];
  return {n.pose[0], n.pose[1], normalizeAngle(n.pose[2])};
}

bool ScanGraphAligner::addIcpEdge(int a, int b) {
  const Pose2 guess = alignedPose(a).between(alignedPose(b));
  ++stats_.icp_attempts;
  const IcpResult r = icp_.match(nodes_[static_cast<std::size_t>(b)].points, guess);
  if (!r.accepted) return false;
  Eigen::Matrix3d information = r.information;
  information.diagonal().array() += 1e-6;
  const Eigen::LLT<Eigen::Matrix3d> llt(information);
  if (llt.info() != Eigen::Success) return false;
  Edge e;
  e.a = a;
  e.b = b;
  e.measurement = r.T_reference_query;
  e.sqrt_information = llt.matrixU();  // Uᵀ U = Ω, so |U e|² = eᵀ Ω e
  e.robust = true;
  edges_.push_back(e);
  ++stats_.icp_accepted;
  return true;
}

void ScanGraphAligner::addOdometryEdge(int i) {
  const Node& a = nodes_[static_cast<std::size_t>(i)];
  const Node& b = nodes_[static_cast<std::size_t>(i + 1)];
  Edge e;
  e.a = i;
  e.b = i + 1;
  e.measurement = a.T_odom_robot.between(b.T_odom_robot);
  const double d = std::hypot(e.measurement.x_m, e.measurement.y_m);
  const double st =
      std::max(options_.odometry_translation_min_m, options_.odometry_translation_fraction * d);
  const double sr =
      std::max(options_.odometry_rotation_min_rad,
               options_.odometry_rotation_per_m * d +
                   options_.odometry_rotation_fraction * std::abs(e.measurement.theta_rad));
  e.sqrt_information = Eigen::Vector3d(1.0 / st, 1.0 / st, 1.0 / sr).asDiagonal();
  edges_.push_back(e);
  ++stats_.odometry_edges;
}

Status ScanGraphAligner::align() {
  stats_ = Stats();
  edges_.clear();
  if (size_ < 2) {
    return Status(StatusCode::kFailedPrecondition, "scan_graph: need at least 2 scans to align");
  }
  for (int i = 0; i < size_; ++i) {
    Node& n = nodes_[static_cast<std::size_t>(i)];
    n.pose[0] = n.initial.x_m;
    n.pose[1] = n.initial.y_m;
    n.pose[2] = n.initial.theta_rad;
  }
  return options_.incremental ? alignIncremental() : alignBatch();
}

Status ScanGraphAligner::alignIncremental() {
  int last_closed = 0;
  Status s = Status::ok();
  for (int k = 1; k < size_; ++k) {
    addOdometryEdge(k - 1);
    double* p = nodes_[static_cast<std::size_t>(k)].pose;
    const auto set = [p](const Pose2& q) {
      p[0] = q.x_m;
      p[1] = q.y_m;
      p[2] = q.theta_rad;
    };
    set(alignedPose(k - 1).compose(edges_.back().measurement));
    // Sequential matches; the one with the predecessor chains the first estimate.
    for (int a = k - 1; a >= std::max(0, k - options_.sequential_neighbours); --a) {
      icp_.setReference(nodes_[static_cast<std::size_t>(a)].points);
      if (addIcpEdge(a, k) && a == k - 1) {
        set(alignedPose(k - 1).compose(edges_.back().measurement));
      }
    }
    if (k % options_.chunk_nodes != 0 && k != size_ - 1) continue;
    int closed = 0;
    for (int q = last_closed + 1; q <= k; ++q) closed += closeLoops(q);
    last_closed = k;
    if (closed > 0 || k == size_ - 1) {
      const int iterations = stats_.solver_iterations;
      const double initial_cost = stats_.solves == 0 ? -1.0 : stats_.initial_cost;
      s = solve();
      if (!s) return s;
      stats_.solver_iterations += iterations;
      if (initial_cost >= 0.0) stats_.initial_cost = initial_cost;
    }
  }
  // Final passes: every node looks for closures again from the optimised estimates.
  for (int pass = 0; pass < options_.loop_final_passes; ++pass) {
    int closed = 0;
    for (int q = 0; q < size_; ++q) closed += closeLoops(q);
    if (closed == 0) break;
    const int iterations = stats_.solver_iterations;
    const double initial_cost = stats_.initial_cost;
    s = solve();
    if (!s) return s;
    stats_.solver_iterations += iterations;
    stats_.initial_cost = initial_cost;
  }
  return s;
}

int ScanGraphAligner::closeLoops(int q) {
  const int last = q - options_.loop_min_index_gap;
  if (last < 0 || options_.loop_candidates_per_node == 0) return 0;
  const Pose2 pq = alignedPose(q);
  candidates_.clear();
  for (int j = 0; j <= last; ++j) {
    const Node& n = nodes_[static_cast<std::size_t>(j)];
    const double d = std::hypot(n.pose[0] - pq.x_m, n.pose[1] - pq.y_m);
    if (d <= options_.loop_search_radius_m) candidates_.emplace_back(d, j);
  }
  std::sort(candidates_.begin(), candidates_.end());
  int tried = 0, added = 0;
  int chosen[50];
  const Node& query = nodes_[static_cast<std::size_t>(q)];
  for (const auto& c : candidates_) {
    if (tried >= options_.loop_candidates_per_node) break;
    const int j = c.second;
    bool near_chosen = false;
    for (int t = 0; t < tried; ++t) {
      if (std::abs(chosen[t] - j) < options_.loop_candidate_spacing) near_chosen = true;
    }
    if (near_chosen) continue;
    chosen[tried++] = j;
    ++stats_.loop_candidates;
    // Submap: the candidate and its neighbours (all older than the gap), in its frame.
    const Pose2 pj = alignedPose(j);
    int m = 0;
    for (int i = std::max(0, j - options_.loop_submap_half_width);
         i <= std::min(last, j + options_.loop_submap_half_width); ++i) {
      submap_points_[static_cast<std::size_t>(m)] = &nodes_[static_cast<std::size_t>(i)].points;
      submap_poses_[static_cast<std::size_t>(m)] = pj.between(alignedPose(i));
      ++m;
    }
    correlative_->setReference(submap_points_.data(), submap_poses_.data(), m);
    const CorrelativeResult cr =
        correlative_->match(query.points, pj.between(pq), options_.loop_query_stride);
    if (cr.score < options_.loop_min_score || cr.on_border) continue;
    icp_.setReference(nodes_[static_cast<std::size_t>(j)].points);
    ++stats_.icp_attempts;
    const IcpResult r = icp_.match(query.points, cr.T_reference_query);
    if (!r.accepted) continue;
    const Pose2 shift = cr.T_reference_query.between(r.T_reference_query);
    if (std::hypot(shift.x_m, shift.y_m) > options_.loop_max_icp_shift_m ||
        std::abs(shift.theta_rad) > options_.loop_max_icp_shift_rad) {
      continue;
    }
    Eigen::Matrix3d information = options_.loop_information_factor * r.information;
    information.diagonal().array() += 1e-6;
    const Eigen::LLT<Eigen::Matrix3d> llt(information);
    if (llt.info() != Eigen::Success) continue;
    Edge e;
    e.a = j;
    e.b = q;
    e.measurement = r.T_reference_query;
    e.sqrt_information = llt.matrixU();
    e.robust = true;
    e.loop = true;
    edges_.push_back(e);
    ++stats_.icp_accepted;
    ++stats_.loop_closures;
    ++added;
  }
  return added;
}

Status ScanGraphAligner::alignBatch() {
  // Odometry edges between consecutive stored scans.
  for (int i = 0; i + 1 < size_; ++i) addOdometryEdge(i);
  // Round 1: scan matches between each node and its next few neighbours.
  for (int a = 0; a < size_; ++a) {
    icp_.setReference(nodes_[static_cast<std::size_t>(a)].points);
    for (int b = a + 1; b <= std::min(size_ - 1, a + options_.sequential_neighbours); ++b) {
      addIcpEdge(a, b);
    }
  }
  Status s = solve();
  if (!s) return s;
  // Round 2: non-sequential overlapping pairs, found with the improved estimates.
  if (options_.max_extra_pairs_per_node > 0) {
    const int before = stats_.icp_accepted;
    for (int a = 0; a < size_; ++a) {
      const Pose2 pa = alignedPose(a);
      int added = 0;
      bool reference_set = false;
      for (int b = a + options_.sequential_neighbours + 1;
           b < size_ && added < options_.max_extra_pairs_per_node;
           b += options_.extra_pair_spacing) {
        const Pose2 pb = alignedPose(b);
        if (std::hypot(pb.x_m - pa.x_m, pb.y_m - pa.y_m) > options_.max_pair_distance_m ||
            std::abs(normalizeAngle(pb.theta_rad - pa.theta_rad)) > options_.max_pair_angle_rad) {
          continue;
        }
        if (!reference_set) {
          icp_.setReference(nodes_[static_cast<std::size_t>(a)].points);
          reference_set = true;
        }
        const int accepted = stats_.icp_accepted;
        addIcpEdge(a, b);
        if (stats_.icp_accepted > accepted) ++added;
      }
    }
    if (stats_.icp_accepted > before) {
      const int iterations = stats_.solver_iterations;
      const double initial_cost = stats_.initial_cost;
      s = solve();
      stats_.solver_iterations += iterations;
      stats_.initial_cost = initial_cost;
    }
  }
  return s;
}

Status ScanGraphAligner::solve() {
  ceres::Problem problem;
  for (const Edge& e : edges_) {
    ceres::LossFunction* loss =
        e.loop
            ? static_cast<ceres::LossFunction*>(new ceres::CauchyLoss(options_.loop_cauchy_scale))
        : e.robust ? new ceres::HuberLoss(options_.huber_delta)
                   : nullptr;
    problem.AddResidualBlock(createRelativePoseCostFunction(e.measurement, e.sqrt_information),
                             loss, nodes_[static_cast<std::size_t>(e.a)].pose,
                             nodes_[static_cast<std::size_t>(e.b)].pose);
  }
  if (options_.fix_first_node) {
    problem.SetParameterBlockConstant(nodes_[0].pose);
  } else {
    for (int i = 0; i < size_; ++i) {
      Node& n = nodes_[static_cast<std::size_t>(i)];
      problem.AddResidualBlock(
          createPosePriorCostFunction(n.T_map_robot, 1.0 / options_.anchor_sigma_m,
                                      1.0 / options_.anchor_sigma_rad),
          new ceres::HuberLoss(options_.huber_delta), n.pose);
    }
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  solver_options.max_num_iterations = options_.solver_max_iterations;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  ++stats_.solves;
  stats_.solver_iterations = static_cast<int>(summary.iterations.size());
  stats_.initial_cost = summary.initial_cost;
  stats_.final_cost = summary.final_cost;
  if (!summary.IsSolutionUsable()) {
    for (int i = 0; i < size_; ++i) {
      Node& n = nodes_[static_cast<std::size_t>(i)];
      n.pose[0] = n.initial.x_m;
      n.pose[1] = n.initial.y_m;
      n.pose[2] = n.initial.theta_rad;
    }
    return Status(StatusCode::kInternal, "scan_graph: Ceres found no usable solution");
  }
  for (int i = 0; i < size_; ++i) {
    double* p = nodes_[static_cast<std::size_t>(i)].pose;
    p[2] = normalizeAngle(p[2]);
  }
  return Status::ok();
}

}  // namespace deltamap::core
