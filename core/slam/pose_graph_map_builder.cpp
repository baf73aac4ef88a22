#include "core/slam/pose_graph_map_builder.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <string>
#include <utility>

#include <ceres/autodiff_cost_function.h>
#include <ceres/loss_function.h>
#include <ceres/problem.h>
#include <ceres/solver.h>
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "core/alignment/scan_graph_aligner.h"
#include "core/common/check.h"

namespace deltamap::core {

struct PoseGraphMapBuilder::Node {
  int input = 0;
  Pose2 odom;
  Scan scan;
  OrientedPoints points;       // ICP (options.icp.point_stride)
  std::vector<double> mx, my;  // correlative matching, robot frame, range-limited
  double pose[3] = {0.0, 0.0, 0.0};
  double path_m = 0.0;             // odometry travel from the first node
  std::vector<int> loop_partners;  // nodes joined to this one by an active loop closure
};

struct PoseGraphMapBuilder::Edge {
  enum class Kind { kOdometry, kSequential, kLoop };
  int a = 0, b = 0;
  Pose2 z;  // T_a_b
  Eigen::Matrix3d sqrt_information = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();  // of z, in a's frame
  Kind kind = Kind::kOdometry;
  bool active = true;
  int group = -1;
  LoopClosure closure;
};

struct PoseGraphMapBuilder::Submap {
  int anchor = -1;
  int version = -1;
  std::vector<int> members;
  std::unique_ptr<BranchAndBoundMatcher> matcher;
  int last_used = 0;
};

struct PoseGraphMapBuilder::Hypothesis {
  int from = 0;  // older node (ICP reference)
  int to = 0;    // query
  Pose2 z;       // T_from_to (ICP)
  Eigen::Matrix3d information = Eigen::Matrix3d::Identity();
  Pose2 implied;  // global pose of the query it implies (at proposal time)
  double score = 0.0, runner_up = 0.0, significance = 0.0, window_m = 0.0, correction_m = 0.0;
  bool final_pass = false;
  int group = -1;
};

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// ∂(T⁻¹)/∂T for T = (x, y, θ).
Eigen::Matrix3d inverseJacobian(const Pose2& t) {
  const double c = std::cos(t.theta_rad), s = std::sin(t.theta_rad);
  Eigen::Matrix3d j;
  j << -c, -s, s * t.x_m - c * t.y_m, s, -c, c * t.x_m + s * t.y_m, 0.0, 0.0, -1.0;
  return j;
}

bool sqrtInformation(const Eigen::Matrix3d& information, Eigen::Matrix3d* out) {
  Eigen::Matrix3d m = 0.5 * (information + information.transpose());
  m.diagonal().array() += 1e-9;
  const Eigen::LLT<Eigen::Matrix3d> llt(m);
  if (llt.info() != Eigen::Success) return false;
  *out = llt.matrixU();  // Uᵀ U = Ω
  return out->allFinite();
}

// The loop matcher looks for a runner-up only where it would reject the match.
BranchAndBoundMatcherOptions loopMatcherOptions(const PoseGraphMapBuilderOptions& o) {
  BranchAndBoundMatcherOptions m = o.loop_matcher;
  m.runner_up_floor = o.loop_max_runner_up_ratio;
  return m;
}

}  // namespace

Status PoseGraphMapBuilderOptions::validate() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  const auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!T_robot_laser.isFinite()) return invalidArgument("map builder: T_robot_laser not finite");
  if (max_nodes < 2 || max_nodes > 200000) {
    return invalidArgument("map builder: max_nodes in [2, 200000]");
  }
  if (!non_negative(min_travel_m) || !non_negative(min_rotation_rad) ||
      !positive(max_match_range_m)) {
    return invalidArgument("map builder: node gates >= 0, match range > 0");
  }
  if (!non_negative(odometry_translation_fraction) || !positive(odometry_translation_min_m) ||
      !non_negative(odometry_rotation_fraction) || !non_negative(odometry_rotation_per_m) ||
      !positive(odometry_rotation_min_rad) || !non_negative(drift_translation_fraction) ||
      !positive(drift_translation_min_m) || !non_negative(drift_rotation_fraction) ||
      !non_negative(drift_rotation_per_m) || !positive(drift_rotation_min_rad)) {
    return invalidArgument("map builder: noise models need fractions >= 0 and minimums > 0");
  }
  if (Status s = icp.validate(); !s) return s;
  if (sequential_neighbours < 1 || sequential_neighbours > 20 || local_map_nodes < 1 ||
      local_map_nodes > 100 || !positive(sequential_gate_sigmas)) {
    return invalidArgument(
        "map builder: sequential neighbours in [1, 20], local map nodes in [1, 100], gate > 0");
  }
  if (!positive(sequential_information_scale) || !positive(loop_information_scale) ||
      !positive(huber_delta) || !positive(loop_cauchy_scale)) {
    return invalidArgument("map builder: information scales and loss scales must be > 0");
  }
  if (!positive(submap_spacing_m) || !positive(submap_half_path_m) ||
      !non_negative(loop_min_path_m) || !non_negative(loop_max_distance_m) ||
      !positive(window_sigmas) || !non_negative(window_min_m) || !non_negative(window_min_rad) ||
      !(window_max_m >= window_min_m) || !(window_max_rad >= window_min_rad) ||
      window_max_rad > M_PI || loop_max_submaps_per_query < 0 || loop_max_submaps_per_query > 50 ||
      !positive(loop_query_spacing_m) || query_max_points < 10) {
    return invalidArgument(
        "map builder: loop candidate distances >= 0, spacings > 0, window min <= max <= π, "
        "submaps per query in [0, 50], query points >= 10");
  }
  if (Status s = loop_matcher.validate(); !s) return s;
  if (Status s = local_matcher.validate(); !s) return s;
  if (!(loop_min_score >= 0.0 && loop_min_score < 1.0) || !non_negative(loop_min_significance) ||
      !(loop_max_runner_up_ratio > 0.0 && loop_max_runner_up_ratio <= 1.0) ||
      !positive(loop_max_icp_shift_m) || !positive(loop_max_icp_shift_rad) || loop_group_size < 1 ||
      loop_group_size > 100 || !positive(loop_group_path_m) || !positive(loop_group_tolerance_m) ||
      !positive(loop_group_tolerance_rad) || !positive(loop_max_residual_m) ||
      !positive(loop_max_residual_rad) || !positive(loop_max_residual_chi2)) {
    return invalidArgument(
        "map builder: loop verification: score in [0, 1), runner-up ratio in (0, 1], group "
        "size in [1, 100], tolerances and residual limits > 0");
  }
  if (final_passes < 0 || final_passes > 10 || solver_max_iterations < 1 ||
      solver_max_iterations > 10000) {
    return invalidArgument("map builder: final passes in [0, 10], solver iterations >= 1");
  }
  return Status::ok();
}

PoseGraphMapBuilder::PoseGraphMapBuilder(const PoseGraphMapBuilderOptions& options)
    : options_(options), icp_(options.icp), local_matcher_(options.local_matcher) {
  DELTAMAP_CHECK(options_.validate().isOk());
  constexpr int kCachedSubmaps = 8;
  for (int i = 0; i < kCachedSubmaps; ++i) {
    submaps_.push_back(std::make_unique<Submap>());
    submaps_.back()->matcher =
        std::make_unique<BranchAndBoundMatcher>(loopMatcherOptions(options_));
  }
}

PoseGraphMapBuilder::~PoseGraphMapBuilder() = default;

int PoseGraphMapBuilder::nodeInput(int i) const {
  return nodes_[static_cast<std::size_t>(i)]->input;
}

Pose2 PoseGraphMapBuilder::pose(int i) const {
  const double* p = nodes_[static_cast<std::size_t>(i)]->pose;
  return {p[0], p[1], normalizeAngle(p[2])};
}

Pose2 PoseGraphMapBuilder::nodePose(int i) const { return pose(i); }

const Pose2& PoseGraphMapBuilder::nodeOdometry(int i) const {
  return nodes_[static_cast<std::size_t>(i)]->odom;
}

const Scan& PoseGraphMapBuilder::nodeScan(int i) const {
  return nodes_[static_cast<std::size_t>(i)]->scan;
}

void PoseGraphMapBuilder::setPose(int i, const Pose2& p) {
  double* q = nodes_[static_cast<std::size_t>(i)]->pose;
  q[0] = p.x_m;
  q[1] = p.y_m;
  q[2] = p.theta_rad;
}

Eigen::Matrix3d PoseGraphMapBuilder::odometryCovariance(const Pose2& step) const {
  const double d = std::hypot(step.x_m, step.y_m);
  const double st =
      options_.odometry_translation_min_m + options_.odometry_translation_fraction * d;
  const double sr = options_.odometry_rotation_min_rad + options_.odometry_rotation_per_m * d +
                    options_.odometry_rotation_fraction * std::abs(step.theta_rad);
  return Eigen::Vector3d(st * st, st * st, sr * sr).asDiagonal();
}

Eigen::Matrix3d PoseGraphMapBuilder::driftCovariance(const Pose2& step) const {
  const double d = std::hypot(step.x_m, step.y_m);
  const double st = options_.drift_translation_min_m + options_.drift_translation_fraction * d;
  const double sr = options_.drift_rotation_min_rad + options_.drift_rotation_per_m * d +
                    options_.drift_rotation_fraction * std::abs(step.theta_rad);
  return Eigen::Vector3d(st * st, st * st, sr * sr).asDiagonal();
}

Result<bool> PoseGraphMapBuilder::addScan(const Pose2& T_odom_robot, const Scan& scan) {
  if (finished_) {
    return Status(StatusCode::kFailedPrecondition, "map builder: addScan after finish");
  }
  if (!T_odom_robot.isFinite()) return invalidArgument("map builder: odometry pose not finite");
  if (scan.beam_count <= 0 || scan.beam_count > kMaxBeams) {
    return invalidArgument("map builder: scan without beams");
  }
  const int input = offered_++;
  ++diagnostics_.scans_offered;
  double path = 0.0;
  if (!nodes_.empty()) {
    const Node& last = *nodes_.back();
    const Pose2 d = last.odom.between(T_odom_robot);
    const double travel = std::hypot(d.x_m, d.y_m);
    if (travel < options_.min_travel_m && std::abs(d.theta_rad) < options_.min_rotation_rad) {
      return false;
    }
    path = last.path_m + travel;
  }
  if (static_cast<int>(nodes_.size()) >= options_.max_nodes) {
    return outOfRange("map builder: more than " + std::to_string(options_.max_nodes) + " nodes");
  }
  auto node = std::make_unique<Node>();
  node->input = input;
  node->odom = T_odom_robot;
  node->scan = scan;
  node->path_m = path;
  node->points.fromScan(scan, options_.T_robot_laser, options_.icp.point_stride,
                        options_.icp.normal_neighbour_distance_m);
  for (int b = 0; b < scan.beam_count; ++b) {
    if (!scan.hasReturn(b)) continue;
    const double r = scan.ranges_m[static_cast<std::size_t>(b)];
    if (r > options_.max_match_range_m) continue;
    double x, y;
    options_.T_robot_laser.transformPoint(r * std::cos(scan.angle(b)), r * std::sin(scan.angle(b)),
                                          &x, &y);
    node->mx.push_back(x);
    node->my.push_back(y);
  }
  nodes_.push_back(std::move(node));
  adjacency_.emplace_back();
  const int k = static_cast<int>(nodes_.size()) - 1;
  ++diagnostics_.nodes;
  if (k == 0) {
    setPose(0, T_odom_robot);
  } else {
    addOdometryEdge(k);
    matchSequential(k);
  }
  if (path - last_anchor_path_m_ >= options_.submap_spacing_m) {
    anchors_.push_back(k);
    last_anchor_path_m_ = path;
  }
  if (path - last_query_path_m_ >= options_.loop_query_spacing_m) {
    last_query_path_m_ = path;
    queryLoops(k, false);
  }
  expireHypotheses(path);
  return true;
}

void PoseGraphMapBuilder::addOdometryEdge(int b) {
  Edge e;
  e.a = b - 1;
  e.b = b;
  e.z = nodes_[static_cast<std::size_t>(b - 1)]->odom.between(
      nodes_[static_cast<std::size_t>(b)]->odom);
  e.covariance = odometryCovariance(e.z);
  e.sqrt_information = e.covariance.inverse().llt().matrixU();
  e.kind = Edge::Kind::kOdometry;
  adjacency_[static_cast<std::size_t>(e.a)].push_back(static_cast<int>(edges_.size()));
  adjacency_[static_cast<std::size_t>(e.b)].push_back(static_cast<int>(edges_.size()));
  edges_.push_back(e);
  ++diagnostics_.odometry_edges;
}

void PoseGraphMapBuilder::matchSequential(int k) {
  Node& node = *nodes_[static_cast<std::size_t>(k)];
  const Node& prev = *nodes_[static_cast<std::size_t>(k - 1)];
  const Pose2 odo_step = prev.odom.between(node.odom);
  const Eigen::Matrix3d odo_cov = odometryCovariance(odo_step);
  const double gate_t = options_.sequential_gate_sigmas * std::sqrt(odo_cov(0, 0));
  const double gate_r = options_.sequential_gate_sigmas * std::sqrt(odo_cov(2, 2));
  const double gate_chi2 = options_.sequential_gate_sigmas * options_.sequential_gate_sigmas;
  // A match agrees with a prior (pose and covariance) when their difference is within the
  // gate under the sum of both covariances; in directions the scan does not constrain (along
  // a corridor) its information is small and so is its say. *fused: the prior moved toward
  // the match by the information-weighted amount.
  const auto agrees = [&](const Pose2& prior, const Eigen::Matrix3d& prior_cov, const IcpResult& r,
                          Pose2* fused) {
    if (!r.accepted) return false;
    const Pose2 d = prior.between(r.T_reference_query);
    const Eigen::Vector3d e(d.x_m, d.y_m, d.theta_rad);
    const Eigen::Matrix3d information =
        options_.sequential_information_scale * r.information + 1e-9 * Eigen::Matrix3d::Identity();
    const Eigen::Matrix3d prior_information = prior_cov.inverse();
    const Eigen::Matrix3d s = prior_cov + information.inverse();
    const double d2 = e.dot(s.ldlt().solve(e));
    if (!(d2 <= gate_chi2)) return false;
    if (fused) {
      const Eigen::Vector3d delta = (prior_information + information).ldlt().solve(information * e);
      *fused = prior.compose(Pose2{delta[0], delta[1], delta[2]});
    }
    return true;
  };
  const auto add_edge = [&](int a, const IcpResult& r) {
    Edge e;
    e.a = a;
    e.b = k;
    e.z = r.T_reference_query;
    e.kind = Edge::Kind::kSequential;
    // Weighted by the match's information; the covariance that sizes search windows adds the
    // drift model's (a chain of matches drifts more than their Hessians say). Flooring the
    // weights with the drift model too made Intel's tuning seeds worse (RMS 0.115 against
    // 0.088 m on seeds 1-5).
    Eigen::Matrix3d information = options_.sequential_information_scale * r.information;
    if (!sqrtInformation(information, &e.sqrt_information)) return false;
    information.diagonal().array() += 1e-6;
    e.covariance = information.inverse() + driftCovariance(e.z);
    adjacency_[static_cast<std::size_t>(a)].push_back(static_cast<int>(edges_.size()));
    adjacency_[static_cast<std::size_t>(k)].push_back(static_cast<int>(edges_.size()));
    edges_.push_back(e);
    ++diagnostics_.sequential_edges;
    return true;
  };
  // Predecessor: ICP from the odometry prediction, else from a correlative search over the
  // local map of the last nodes.
  icp_.setReference(prev.points);
  ++diagnostics_.sequential_attempts;
  IcpResult r = icp_.match(node.points, odo_step);
  Pose2 start = odo_step;
  bool matched = agrees(odo_step, odo_cov, r, &start);
  if (!matched) {
    ++diagnostics_.correlative_starts;
    ref_x_.clear();
    ref_y_.clear();
    const Pose2 frame = pose(k - 1);
    for (int j = k - 1; j >= std::max(0, k - options_.local_map_nodes); --j) {
      const Node& n = *nodes_[static_cast<std::size_t>(j)];
      const Pose2 t = frame.between(pose(j));
      for (std::size_t i = 0; i < n.mx.size(); ++i) {
        double x, y;
        t.transformPoint(n.mx[i], n.my[i], &x, &y);
        ref_x_.push_back(x);
        ref_y_.push_back(y);
      }
    }
    if (!node.mx.empty() && !ref_x_.empty() &&
        local_matcher_.setReference(ref_x_.data(), ref_y_.data(), static_cast<int>(ref_x_.size()))
            .isOk()) {
      SearchWindow w;
      w.center = odo_step;
      w.half_width_m = gate_t + 0.1;
      w.half_angle_rad = std::min(M_PI, gate_r + 0.05);
      auto m = local_matcher_.match(node.mx.data(), node.my.data(),
                                    static_cast<int>(node.mx.size()), w, options_.loop_min_score);
      if (m.isOk() && m->found) {
        diagnostics_.matcher_nodes_scored += m->nodes_scored;
        ++diagnostics_.sequential_attempts;
        r = icp_.match(node.points, m->T_reference_query);
        matched = agrees(odo_step, odo_cov, r, &start);
      }
    }
  }
  if (!(matched && add_edge(k - 1, r))) {
    start = odo_step;
    ++diagnostics_.sequential_unmatched;
  }
  setPose(k, pose(k - 1).compose(start));
  // Further predecessors, from the chained estimate.
  for (int a = k - 2; a >= std::max(0, k - options_.sequential_neighbours); --a) {
    icp_.setReference(nodes_[static_cast<std::size_t>(a)]->points);
    ++diagnostics_.sequential_attempts;
    const Pose2 guess = pose(a).between(pose(k));
    const IcpResult ra = icp_.match(node.points, guess);
    if (agrees(guess, odo_cov, ra, nullptr)) add_edge(a, ra);
  }
}

void PoseGraphMapBuilder::propagateUncertainty(int source, int stop,
                                               UncertaintyField* field) const {
  const int n = nodeCount();
  field->pose.assign(static_cast<std::size_t>(n), Pose2{});
  field->cov.assign(static_cast<std::size_t>(n), Eigen::Matrix3d::Zero());
  field->cost.assign(static_cast<std::size_t>(n), kInf);
  field->settled.assign(static_cast<std::size_t>(n), 0);
  constexpr double kLength2 = 9.0;  // (3 m)²: weight of heading variance in the path cost
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  field->cost[static_cast<std::size_t>(source)] = 0.0;
  const Pose2 origin_inverse = pose(source).inverse();
  queue.push({0.0, source});
  while (!queue.empty()) {
    const auto [cost, i] = queue.top();
    queue.pop();
    if (field->settled[static_cast<std::size_t>(i)]) continue;
    field->settled[static_cast<std::size_t>(i)] = 1;
    if (i == stop) return;
    const Pose2 xi = field->pose[static_cast<std::size_t>(i)];
    const Eigen::Matrix3d si = field->cov[static_cast<std::size_t>(i)];
    for (int ei : adjacency_[static_cast<std::size_t>(i)]) {
      const Edge& e = edges_[static_cast<std::size_t>(ei)];
      if (!e.active) continue;
      const int j = e.a == i ? e.b : e.a;
      if (j >= n || field->settled[static_cast<std::size_t>(j)]) continue;
      // The edge's covariance in i's frame.
      Eigen::Matrix3d ci;
      if (e.a == i) {
        ci = e.covariance;
      } else {
        const Eigen::Matrix3d jinv = inverseJacobian(e.z);
        ci = jinv * e.covariance * jinv.transpose();
      }
      const Pose2 xj = origin_inverse.compose(pose(j));
      Eigen::Matrix3d j1 = Eigen::Matrix3d::Identity();
      j1(0, 2) = -(xj.y_m - xi.y_m);
      j1(1, 2) = xj.x_m - xi.x_m;
      Eigen::Matrix3d j2 = Eigen::Matrix3d::Identity();
      const double c = std::cos(xi.theta_rad), s = std::sin(xi.theta_rad);
      j2(0, 0) = c;
      j2(0, 1) = -s;
      j2(1, 0) = s;
      j2(1, 1) = c;
      const Eigen::Matrix3d sj = j1 * si * j1.transpose() + j2 * ci * j2.transpose();
      const double cj = sj(0, 0) + sj(1, 1) + kLength2 * sj(2, 2);
      if (cj < field->cost[static_cast<std::size_t>(j)]) {
        field->cost[static_cast<std::size_t>(j)] = cj;
        field->cov[static_cast<std::size_t>(j)] = sj;
        field->pose[static_cast<std::size_t>(j)] = xj;
        queue.push({cj, j});
      }
    }
  }
}

void PoseGraphMapBuilder::relativeSigma(int a, int b, double* sigma_m, double* sigma_rad) const {
  *sigma_m = kInf;
  *sigma_rad = kInf;
  if (a == b) {
    *sigma_m = 0.0;
    *sigma_rad = 0.0;
    return;
  }
  propagateUncertainty(a, b, &pair_field_);
  if (!pair_field_.settled[static_cast<std::size_t>(b)]) return;
  const Eigen::Matrix3d& c = pair_field_.cov[static_cast<std::size_t>(b)];
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(c.topLeftCorner<2, 2>());
  *sigma_m = std::sqrt(std::max(0.0, eig.eigenvalues().maxCoeff()));
  *sigma_rad = std::sqrt(std::max(0.0, c(2, 2)));
}

bool PoseGraphMapBuilder::agree(const Pose2& p, const Pose2& q, double sigma_m, double sigma_rad,
                                double lever_m) const {
  const Pose2 e = p.between(q);
  const double k = options_.window_sigmas;
  const double position_sigma =
      std::sqrt(sigma_m * sigma_m + sigma_rad * sigma_rad * lever_m * lever_m);
  return std::hypot(e.x_m, e.y_m) <= options_.loop_group_tolerance_m + k * position_sigma &&
         std::abs(e.theta_rad) <= options_.loop_group_tolerance_rad + k * sigma_rad;
}

PoseGraphMapBuilder::Submap* PoseGraphMapBuilder::submap(int anchor, int query, bool final_pass) {
  const Node& q = *nodes_[static_cast<std::size_t>(query)];
  const double anchor_path = nodes_[static_cast<std::size_t>(anchor)]->path_m;
  // Members: nodes within ±submap_half_path_m of travel of the anchor, old enough for the query.
  std::vector<int> members;
  for (int dir = -1; dir <= 1; dir += 2) {
    for (int j = dir < 0 ? anchor : anchor + 1; j >= 0 && j < nodeCount(); j += dir) {
      const Node& n = *nodes_[static_cast<std::size_t>(j)];
      if (std::abs(n.path_m - anchor_path) > options_.submap_half_path_m) break;
      const double gap = q.path_m - n.path_m;
      if (final_pass ? std::abs(gap) < options_.loop_min_path_m : gap < options_.loop_min_path_m) {
        continue;
      }
      members.push_back(j);
    }
  }
  if (members.empty()) return nullptr;
  std::sort(members.begin(), members.end());
  ++submap_clock_;
  Submap* lru = nullptr;
  for (auto& s : submaps_) {
    if (s->anchor == anchor && s->version == graph_version_ && s->members == members) {
      s->last_used = submap_clock_;
      return s.get();
    }
    if (lru == nullptr || s->last_used < lru->last_used) lru = s.get();
  }
  ref_x_.clear();
  ref_y_.clear();
  const Pose2 frame = pose(anchor);
  for (int j : members) {
    const Node& n = *nodes_[static_cast<std::size_t>(j)];
    const Pose2 t = frame.between(pose(j));
    for (std::size_t i = 0; i < n.mx.size(); ++i) {
      double x, y;
      t.transformPoint(n.mx[i], n.my[i], &x, &y);
      ref_x_.push_back(x);
      ref_y_.push_back(y);
    }
  }
  lru->anchor = -1;
  if (ref_x_.empty() ||
      !lru->matcher->setReference(ref_x_.data(), ref_y_.data(), static_cast<int>(ref_x_.size()))
           .isOk()) {
    return nullptr;
  }
  lru->anchor = anchor;
  lru->version = graph_version_;
  lru->members = std::move(members);
  lru->last_used = submap_clock_;
  return lru;
}

void PoseGraphMapBuilder::queryLoops(int q, bool final_pass) {
  if (options_.loop_max_submaps_per_query == 0 || anchors_.empty()) return;
  const Node& query = *nodes_[static_cast<std::size_t>(q)];
  if (query.mx.empty()) return;
  // Old enough: every node of the submap was left loop_min_path_m of travel before the query
  // (or, in a final pass, lies that far along the path either way).
  const auto old_enough = [&](int j) {
    const double gap = query.path_m - nodes_[static_cast<std::size_t>(j)]->path_m;
    return final_pass ? std::abs(gap) >= options_.loop_min_path_m : gap >= options_.loop_min_path_m;
  };
  struct Candidate {
    double distance;
    int anchor;
    Pose2 T_anchor_query;
    double sigma_m, sigma_rad;
  };
  std::vector<Candidate> candidates;
  bool propagated = false;
  for (int a : anchors_) {
    if (!old_enough(a)) continue;
    if (!propagated) {
      propagateUncertainty(q, -1, &query_field_);
      propagated = true;
    }
    if (!query_field_.settled[static_cast<std::size_t>(a)]) continue;
    const Pose2 xa = query_field_.pose[static_cast<std::size_t>(a)];
    const Eigen::Matrix3d jinv = inverseJacobian(xa);
    const Eigen::Matrix3d cov =
        jinv * query_field_.cov[static_cast<std::size_t>(a)] * jinv.transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov.topLeftCorner<2, 2>());
    const double sigma_m = std::sqrt(std::max(0.0, eig.eigenvalues().maxCoeff()));
    const double sigma_rad = std::sqrt(std::max(0.0, cov(2, 2)));
    const Pose2 t = xa.inverse();
    const double distance = std::hypot(t.x_m, t.y_m);
    if (distance - options_.window_sigmas * sigma_m > options_.loop_max_distance_m) continue;
    // Already closed to this submap: nothing to add.
    bool closed = false;
    for (int p : query.loop_partners) {
      if (std::abs(nodes_[static_cast<std::size_t>(p)]->path_m -
                   nodes_[static_cast<std::size_t>(a)]->path_m) <= options_.submap_half_path_m) {
        closed = true;
      }
    }
    if (closed) continue;
    candidates.push_back({distance, a, t, sigma_m, sigma_rad});
  }
  if (candidates.empty()) return;
  ++diagnostics_.loop_queries;
  std::sort(candidates.begin(), candidates.end(),
            [](const Candidate& x, const Candidate& y) { return x.distance < y.distance; });
  // Query points.
  query_x_.clear();
  query_y_.clear();
  const std::size_t stride =
      (query.mx.size() + static_cast<std::size_t>(options_.query_max_points) - 1) /
      static_cast<std::size_t>(options_.query_max_points);
  for (std::size_t i = 0; i < query.mx.size(); i += std::max<std::size_t>(1, stride)) {
    query_x_.push_back(query.mx[i]);
    query_y_.push_back(query.my[i]);
  }
  std::vector<Hypothesis> found;
  std::vector<int> chosen;
  for (const Candidate& c : candidates) {
    if (static_cast<int>(chosen.size()) >= options_.loop_max_submaps_per_query) break;
    const double anchor_path = nodes_[static_cast<std::size_t>(c.anchor)]->path_m;
    bool overlaps = false;
    for (int other : chosen) {
      if (std::abs(nodes_[static_cast<std::size_t>(other)]->path_m - anchor_path) <
          options_.submap_half_path_m) {
        overlaps = true;
      }
    }
    if (overlaps) continue;
    chosen.push_back(c.anchor);
    Submap* sub = submap(c.anchor, q, final_pass);
    if (sub == nullptr) continue;
    const std::vector<int>& members = sub->members;
    const Pose2 frame = pose(c.anchor);
    SearchWindow w;
    w.center = c.T_anchor_query;
    w.half_width_m =
        std::min(options_.window_max_m, options_.window_sigmas * c.sigma_m + options_.window_min_m);
    w.half_angle_rad = std::min(options_.window_max_rad,
                                options_.window_sigmas * c.sigma_rad + options_.window_min_rad);
    ++diagnostics_.loop_searches;
    auto m = sub->matcher->match(query_x_.data(), query_y_.data(),
                                 static_cast<int>(query_x_.size()), w, options_.loop_min_score);
    if (!m.isOk()) continue;
    diagnostics_.matcher_nodes_scored += m->nodes_scored;
    LoopSearchRecord record;
    record.query = q;
    record.anchor = c.anchor;
    record.final_pass = final_pass;
    record.window_m = w.half_width_m;
    record.window_rad = w.half_angle_rad;
    record.score = m->score;
    record.runner_up_score = m->runner_up_score;
    record.significance = m->significance();
    {
      const Pose2 d = c.T_anchor_query.between(m->T_reference_query);
      record.correction_m = std::hypot(d.x_m, d.y_m);
    }
    const auto log = [&](LoopSearchRecord::Outcome outcome) {
      record.outcome = outcome;
      if (options_.keep_search_log) diagnostics_.searches.push_back(record);
    };
    if (!m->found) {
      log(LoopSearchRecord::Outcome::kNoMatch);
      continue;
    }
    ++diagnostics_.loop_proposed;
    if (m->on_border) {
      ++diagnostics_.loop_rejected_border;
      log(LoopSearchRecord::Outcome::kBorder);
      continue;
    }
    if (m->significance() < options_.loop_min_significance) {
      ++diagnostics_.loop_rejected_chance;
      log(LoopSearchRecord::Outcome::kChance);
      continue;
    }
    if (m->runner_up_score > options_.loop_max_runner_up_ratio * m->score) {
      ++diagnostics_.loop_rejected_runner_up;
      log(LoopSearchRecord::Outcome::kRunnerUp);
      continue;
    }
    // ICP against the member that saw the place most alike: nearest to the matched pose,
    // a radian of heading difference counting as 2 m.
    int nearest = members.front();
    double nearest_d = kInf;
    for (int j : members) {
      const Pose2 t = frame.between(pose(j));
      const double d =
          std::hypot(t.x_m - m->T_reference_query.x_m, t.y_m - m->T_reference_query.y_m) +
          2.0 * std::abs(normalizeAngle(t.theta_rad - m->T_reference_query.theta_rad));
      if (d < nearest_d) {
        nearest_d = d;
        nearest = j;
      }
    }
    const Pose2 guess = frame.between(pose(nearest)).inverse().compose(m->T_reference_query);
    icp_.setReference(nodes_[static_cast<std::size_t>(nearest)]->points);
    const IcpResult r = icp_.match(query.points, guess);
    const Pose2 shift = guess.between(r.T_reference_query);
    if (!r.accepted || std::hypot(shift.x_m, shift.y_m) > options_.loop_max_icp_shift_m ||
        std::abs(shift.theta_rad) > options_.loop_max_icp_shift_rad) {
      ++diagnostics_.loop_rejected_icp;
      log(LoopSearchRecord::Outcome::kIcp);
      continue;
    }
    ++diagnostics_.loop_verified;
    log(LoopSearchRecord::Outcome::kPending);
    Hypothesis h;
    h.from = nearest;
    h.to = q;
    h.z = r.T_reference_query;
    h.information = r.information;
    h.implied = pose(nearest).compose(r.T_reference_query);
    h.score = m->score;
    h.runner_up = m->runner_up_score;
    h.significance = m->significance();
    h.window_m = w.half_width_m;
    h.correction_m = record.correction_m;
    h.final_pass = final_pass;
    found.push_back(h);
  }
  // Two submaps that explain the query at places farther apart than the graph's uncertainty
  // between them allows: ambiguous, keep neither.
  for (std::size_t i = 0; i < found.size(); ++i) {
    for (std::size_t j = i + 1; j < found.size(); ++j) {
      double sigma_m, sigma_rad;
      relativeSigma(found[i].from, found[j].from, &sigma_m, &sigma_rad);
      const double lever = std::hypot(found[j].z.x_m, found[j].z.y_m);
      if (!agree(found[i].implied, found[j].implied, sigma_m, sigma_rad, lever)) {
        diagnostics_.loop_rejected_ambiguous += static_cast<int>(found.size());
        if (options_.keep_search_log) {
          // The last found.size() pending records of this query become ambiguous.
          int marked = 0;
          for (auto it = diagnostics_.searches.rbegin();
               it != diagnostics_.searches.rend() && marked < static_cast<int>(found.size());
               ++it) {
            if (it->query == q && it->outcome == LoopSearchRecord::Outcome::kPending) {
              it->outcome = LoopSearchRecord::Outcome::kAmbiguous;
              ++marked;
            }
          }
        }
        return;
      }
    }
  }
  for (const Hypothesis& h : found) considerHypothesis(h);
}

bool PoseGraphMapBuilder::consistent(const Hypothesis& h1, const Hypothesis& h2) const {
  // T(from₁ → to₂) two ways: closure 1 then the graph's to₁ → to₂, or the graph's
  // from₁ → from₂ then closure 2; they may differ by what the graph is unsure of along those
  // two legs.
  const Pose2 via_queries = h1.z.compose(pose(h1.to).between(pose(h2.to)));
  const Pose2 via_old = pose(h1.from).between(pose(h2.from)).compose(h2.z);
  double sq_m, sq_rad, so_m, so_rad;
  relativeSigma(h1.to, h2.to, &sq_m, &sq_rad);
  relativeSigma(h1.from, h2.from, &so_m, &so_rad);
  const double lever = std::max(std::hypot(h1.z.x_m, h1.z.y_m), std::hypot(h2.z.x_m, h2.z.y_m));
  return agree(via_queries, via_old, std::hypot(sq_m, so_m), std::hypot(sq_rad, so_rad), lever);
}

void PoseGraphMapBuilder::considerHypothesis(const Hypothesis& h) {
  // Join the largest group whose every member agrees with h.
  int best_group = -1;
  int best_size = 0;
  group_ids_.clear();
  for (const Hypothesis& p : pending_) {
    if (std::find(group_ids_.begin(), group_ids_.end(), p.group) == group_ids_.end()) {
      group_ids_.push_back(p.group);
    }
  }
  for (int g : group_ids_) {
    int size = 0;
    bool all = true;
    for (const Hypothesis& p : pending_) {
      if (p.group != g) continue;
      ++size;
      if (!consistent(p, h)) {
        all = false;
        break;
      }
    }
    if (all && size > best_size) {
      best_size = size;
      best_group = g;
    }
  }
  Hypothesis added = h;
  added.group = best_group >= 0 ? best_group : next_group_++;
  pending_.push_back(added);
  // Distinct queries in the group.
  std::vector<int> queries;
  for (const Hypothesis& p : pending_) {
    if (p.group == added.group &&
        std::find(queries.begin(), queries.end(), p.to) == queries.end()) {
      queries.push_back(p.to);
    }
  }
  if (static_cast<int>(queries.size()) < options_.loop_group_size) return;
  std::vector<Hypothesis> group;
  std::vector<Hypothesis> rest;
  for (const Hypothesis& p : pending_) (p.group == added.group ? group : rest).push_back(p);
  pending_.swap(rest);
  acceptGroup(std::move(group));
}

void PoseGraphMapBuilder::expireHypotheses(double path_m) {
  std::vector<Hypothesis> kept;
  for (const Hypothesis& p : pending_) {
    if (path_m - nodes_[static_cast<std::size_t>(p.to)]->path_m > options_.loop_group_path_m) {
      ++diagnostics_.loop_rejected_unconfirmed;
    } else {
      kept.push_back(p);
    }
  }
  pending_.swap(kept);
}

void PoseGraphMapBuilder::acceptGroup(std::vector<Hypothesis> group) {
  const int id = next_group_++;
  std::vector<int> added;
  for (const Hypothesis& h : group) {
    Edge e;
    e.a = h.from;
    e.b = h.to;
    e.z = h.z;
    e.kind = Edge::Kind::kLoop;
    e.group = id;
    const Eigen::Matrix3d information = options_.loop_information_scale * h.information;
    if (!sqrtInformation(information, &e.sqrt_information)) continue;
    Eigen::Matrix3d regularised = information;
    regularised.diagonal().array() += 1e-6;
    e.covariance = regularised.inverse() + driftCovariance(Pose2{});
    e.closure.from_node = h.from;
    e.closure.to_node = h.to;
    e.closure.T_from_to = h.z;
    e.closure.score = h.score;
    e.closure.runner_up_score = h.runner_up;
    e.closure.significance = h.significance;
    e.closure.window_m = h.window_m;
    e.closure.correction_m = h.correction_m;
    e.closure.final_pass = h.final_pass;
    e.closure.covariance = e.covariance;
    adjacency_[static_cast<std::size_t>(e.a)].push_back(static_cast<int>(edges_.size()));
    adjacency_[static_cast<std::size_t>(e.b)].push_back(static_cast<int>(edges_.size()));
    added.push_back(static_cast<int>(edges_.size()));
    nodes_[static_cast<std::size_t>(e.a)]->loop_partners.push_back(e.b);
    nodes_[static_cast<std::size_t>(e.b)]->loop_partners.push_back(e.a);
    edges_.push_back(e);
  }
  if (added.empty()) return;
  // Keep the estimates, in case the group is taken out again, and which closures of earlier
  // groups the graph satisfies now.
  std::vector<Pose2> before(nodes_.size());
  for (int i = 0; i < nodeCount(); ++i) before[static_cast<std::size_t>(i)] = pose(i);
  const auto satisfied = [&](const Edge& e) { return closureSatisfied(e); };
  std::vector<int> satisfied_before;
  for (int ei = 0; ei < static_cast<int>(edges_.size()); ++ei) {
    const Edge& e = edges_[static_cast<std::size_t>(ei)];
    if (e.kind == Edge::Kind::kLoop && e.active && e.group != id && satisfied(e)) {
      satisfied_before.push_back(ei);
    }
  }
  // First with the new closures plain (least squares): a robust loss bounds the pull of a
  // closure metres away from the estimate, and the loop would stay open; then robust again,
  // from the closed loop, so that closures the rest disagrees with count little.
  const bool solved = solve(id).isOk() && solve().isOk();
  int bad = 0;
  for (int ei : added) {
    if (!solved || !satisfied(edges_[static_cast<std::size_t>(ei)])) ++bad;
  }
  // A group the graph cannot satisfy, or that breaks closures it satisfied before (it
  // contradicts them: one side is wrong, and the earlier ones were confirmed first).
  int broken = 0;
  for (int ei : satisfied_before) broken += !satisfied(edges_[static_cast<std::size_t>(ei)]);
  if (2 * bad > static_cast<int>(added.size()) ||
      broken > std::max(1, static_cast<int>(added.size()) / 2)) {
    for (int ei : added) {
      Edge& e = edges_[static_cast<std::size_t>(ei)];
      e.active = false;
      auto& pa = nodes_[static_cast<std::size_t>(e.a)]->loop_partners;
      auto& pb = nodes_[static_cast<std::size_t>(e.b)]->loop_partners;
      pa.erase(std::find(pa.begin(), pa.end(), e.b));
      pb.erase(std::find(pb.begin(), pb.end(), e.a));
    }
    for (int i = 0; i < nodeCount(); ++i) setPose(i, before[static_cast<std::size_t>(i)]);
    diagnostics_.loop_rejected_residual += static_cast<int>(added.size());
    ++diagnostics_.groups_rejected;
    return;
  }
  ++diagnostics_.groups_accepted;
}

bool LoopClosure::wrongBy(const Pose2& error, double max_m, double max_rad, double max_chi2) const {
  if (std::hypot(error.x_m, error.y_m) <= max_m && std::abs(error.theta_rad) <= max_rad) {
    return false;
  }
  const Eigen::Vector3d v(error.x_m, error.y_m, error.theta_rad);
  return v.dot(covariance.ldlt().solve(v)) > max_chi2;
}

bool PoseGraphMapBuilder::closureSatisfied(const Edge& e) const {
  const Pose2 r = e.z.between(pose(e.a).between(pose(e.b)));
  if (std::hypot(r.x_m, r.y_m) <= options_.loop_max_residual_m &&
      std::abs(r.theta_rad) <= options_.loop_max_residual_rad) {
    return true;
  }
  // Beyond the limits only along what the match leaves open (along a corridor): its own
  // covariance explains the residual.
  const Eigen::Vector3d v(r.x_m, r.y_m, r.theta_rad);
  return v.dot(e.covariance.ldlt().solve(v)) <= options_.loop_max_residual_chi2;
}

Status PoseGraphMapBuilder::solve(int plain_group) {
  ceres::Problem problem;
  for (const Edge& e : edges_) {
    if (!e.active) continue;
    ceres::LossFunction* loss = nullptr;
    if (e.kind == Edge::Kind::kLoop && e.group != plain_group) {
      loss = new ceres::CauchyLoss(options_.loop_cauchy_scale);
    }
    if (e.kind == Edge::Kind::kSequential) loss = new ceres::HuberLoss(options_.huber_delta);
    problem.AddResidualBlock(createRelativePoseCostFunction(e.z, e.sqrt_information), loss,
                             nodes_[static_cast<std::size_t>(e.a)]->pose,
                             nodes_[static_cast<std::size_t>(e.b)]->pose);
  }
  problem.SetParameterBlockConstant(nodes_[0]->pose);
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  solver_options.max_num_iterations = options_.solver_max_iterations;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  ++diagnostics_.solves;
  ++graph_version_;
  for (auto& n : nodes_) n->pose[2] = normalizeAngle(n->pose[2]);
  if (!summary.IsSolutionUsable()) {
    return Status(StatusCode::kInternal, "map builder: Ceres found no usable solution");
  }
  return Status::ok();
}

Status PoseGraphMapBuilder::finish() {
  if (finished_) return Status::ok();
  if (nodeCount() < 2) {
    return Status(StatusCode::kFailedPrecondition, "map builder: fewer than 2 nodes apart");
  }
  finished_ = true;
  expireHypotheses(kInf);
  if (Status s = solve(); !s) return s;
  for (int pass = 0; pass < options_.final_passes; ++pass) {
    const int before = diagnostics_.groups_accepted;
    double last = -kInf;
    for (int q = 0; q < nodeCount(); ++q) {
      const double path = nodes_[static_cast<std::size_t>(q)]->path_m;
      if (path - last < options_.loop_query_spacing_m) continue;
      last = path;
      queryLoops(q, true);
      expireHypotheses(path);
    }
    expireHypotheses(kInf);
    if (diagnostics_.groups_accepted == before) break;
  }
  if (Status s = solve(); !s) return s;
  // Closures the optimised graph still disagrees with are taken out (the robust loss has
  // already discounted them), a few rounds until none is left.
  for (int round = 0; round < 3; ++round) {
    int removed = 0;
    for (Edge& e : edges_) {
      if (e.kind != Edge::Kind::kLoop || !e.active) continue;
      if (closureSatisfied(e)) continue;
      e.active = false;
      auto& pa = nodes_[static_cast<std::size_t>(e.a)]->loop_partners;
      auto& pb = nodes_[static_cast<std::size_t>(e.b)]->loop_partners;
      pa.erase(std::find(pa.begin(), pa.end(), e.b));
      pb.erase(std::find(pb.begin(), pb.end(), e.a));
      ++removed;
    }
    if (removed == 0) break;
    diagnostics_.loop_rejected_residual += removed;
    if (Status s = solve(); !s) return s;
  }
  diagnostics_.loop_accepted = 0;
  for (const Edge& e : edges_) {
    if (e.kind == Edge::Kind::kLoop && e.active) ++diagnostics_.loop_accepted;
  }
  return Status::ok();
}

std::vector<LoopClosure> PoseGraphMapBuilder::loopClosures() const {
  std::vector<LoopClosure> out;
  for (const Edge& e : edges_) {
    if (e.kind == Edge::Kind::kLoop && e.active) out.push_back(e.closure);
  }
  return out;
}

Result<GridGeometry> PoseGraphMapBuilder::mapGeometry(double resolution_m,
                                                      double max_endpoint_range_m,
                                                      double margin_m) const {
  if (nodes_.empty()) return Status(StatusCode::kFailedPrecondition, "map builder: no nodes");
  if (!(resolution_m > 0.0) || !(max_endpoint_range_m > 0.0) || !(margin_m >= 0.0)) {
    return invalidArgument("map builder: resolution and range > 0, margin >= 0");
  }
  double x0 = kInf, y0 = kInf, x1 = -kInf, y1 = -kInf;
  for (int k = 0; k < nodeCount(); ++k) {
    const Pose2 laser = pose(k).compose(options_.T_robot_laser);
    const Scan& scan = nodes_[static_cast<std::size_t>(k)]->scan;
    x0 = std::min(x0, laser.x_m);
    x1 = std::max(x1, laser.x_m);
    y0 = std::min(y0, laser.y_m);
    y1 = std::max(y1, laser.y_m);
    for (int b = 0; b < scan.beam_count; ++b) {
      const double r = scan.ranges_m[static_cast<std::size_t>(b)];
      if (!scan.hasReturn(b) || r > max_endpoint_range_m) continue;
      double px, py;
      laser.transformPoint(r * std::cos(scan.angle(b)), r * std::sin(scan.angle(b)), &px, &py);
      x0 = std::min(x0, px);
      x1 = std::max(x1, px);
      y0 = std::min(y0, py);
      y1 = std::max(y1, py);
    }
  }
  x0 -= margin_m;
  y0 -= margin_m;
  x1 += margin_m;
  y1 += margin_m;
  return GridGeometry::create({x0, y0, 0.0}, resolution_m,
                              static_cast<int>(std::ceil((x1 - x0) / resolution_m)),
                              static_cast<int>(std::ceil((y1 - y0) / resolution_m)));
}

Status PoseGraphMapBuilder::renderMap(const GridGeometry& geometry, ProbabilityGrid* out) const {
  if (nodes_.empty()) return Status(StatusCode::kFailedPrecondition, "map builder: no nodes");
  DeltaMapRendererOptions render_options;
  render_options.max_range_m = options_.max_match_range_m;
  render_options.insertion.max_free_range_m = 0.0;
  render_options.occupancy = OccupancyGridOptions();
  if (Status s = render_options.validate(); !s) return s;
  DeltaMapRenderer renderer(geometry, render_options);
  std::vector<Pose2> poses;
  std::vector<Scan> scans;
  poses.reserve(nodes_.size());
  scans.reserve(nodes_.size());
  for (int k = 0; k < nodeCount(); ++k) {
    poses.push_back(pose(k));
    scans.push_back(nodes_[static_cast<std::size_t>(k)]->scan);
  }
  renderer.render(poses.data(), scans.data(), nodeCount(), options_.T_robot_laser);
  renderer.deltaMap().toProbability(out);
  for (std::int64_t i = 0; i < geometry.cellCount(); ++i) {
    if (!renderer.observed(i)) out->cells[static_cast<std::size_t>(i)] = -1;
  }
  return Status::ok();
}

namespace {

// Builds the graph and fills everything of *out but the map; *builder is the finished builder.
Status buildGraph(const std::vector<Scan>& scans, const std::vector<Pose2>& odometry,
                  const Pose2& T_robot_laser, const PoseGraphMapBuilderOptions& options,
                  std::unique_ptr<PoseGraphMapBuilder>* builder, PoseGraphMap* out) {
  if (scans.size() != odometry.size()) {
    return invalidArgument("map builder: one odometry pose per scan is needed (" +
                           std::to_string(scans.size()) + " scans, " +
                           std::to_string(odometry.size()) + " poses)");
  }
  PoseGraphMapBuilderOptions o = options;
  o.T_robot_laser = T_robot_laser;
  if (Status s = o.validate(); !s) return s;
  *builder = std::make_unique<PoseGraphMapBuilder>(o);
  for (std::size_t i = 0; i < scans.size(); ++i) {
    auto added = (*builder)->addScan(odometry[i], scans[i]);
    if (!added.isOk()) {
      return Status(added.status().code(),
                    "scan " + std::to_string(i) + ": " + added.status().message());
    }
  }
  if (Status s = (*builder)->finish(); !s) return s;
  const PoseGraphMapBuilder& b = **builder;
  for (int k = 0; k < b.nodeCount(); ++k) {
    out->node_inputs.push_back(b.nodeInput(k));
    out->node_poses.push_back(b.nodePose(k));
    out->node_odometry.push_back(b.nodeOdometry(k));
  }
  out->loop_closures = b.loopClosures();
  out->diagnostics = b.diagnostics();
  return Status::ok();
}

}  // namespace

Result<PoseGraphMap> buildPoseGraphMap(const std::vector<Scan>& scans,
                                       const std::vector<Pose2>& odometry,
                                       const Pose2& T_robot_laser,
                                       const PoseGraphMapBuilderOptions& options,
                                       const GridGeometry& geometry) {
  std::unique_ptr<PoseGraphMapBuilder> builder;
  PoseGraphMap out;
  if (Status s = buildGraph(scans, odometry, T_robot_laser, options, &builder, &out); !s) return s;
  if (Status s = builder->renderMap(geometry, &out.map); !s) return s;
  return out;
}

Result<PoseGraphMap> buildPoseGraphMap(const std::vector<Scan>& scans,
                                       const std::vector<Pose2>& odometry,
                                       const Pose2& T_robot_laser,
                                       const PoseGraphMapBuilderOptions& options,
                                       double resolution_m, double max_endpoint_range_m,
                                       double margin_m) {
  std::unique_ptr<PoseGraphMapBuilder> builder;
  PoseGraphMap out;
  if (Status s = buildGraph(scans, odometry, T_robot_laser, options, &builder, &out); !s) return s;
  auto geometry = builder->mapGeometry(resolution_m, max_endpoint_range_m, margin_m);
  if (!geometry.isOk()) return geometry.status();
  if (Status s = builder->renderMap(*geometry, &out.map); !s) return s;
  return out;
}

}  // namespace deltamap::core
