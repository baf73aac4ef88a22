#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <ceres/cost_function.h>
#include <Eigen/Core>

#include "core/alignment/correlative_matcher.h"
#include "core/alignment/point_to_line_icp.h"
#include "core/scan/scan_store.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"

namespace deltamap::core {

// Residual of a relative-pose edge between poses a and b (each (x, y, θ) in the map frame)
// with measurement z = T_a⁻¹ T_b: sqrt_information · (R_aᵀ(t_b − t_a) − t_z, wrap(θ_b − θ_a −
// θ_z)), the Lu–Milios edge error (specs/algorithms.md) with the angle wrapped to [−π, π).
class RelativePoseCostFunctor {
 public:
  RelativePoseCostFunctor(const Pose2& measurement, const Eigen::Matrix3d& sqrt_information)
      : measurement_(measurement), sqrt_information_(sqrt_information) {}

  template <typename T>
  bool operator()(const T* a, const T* b, T* residual) const {
    using std::cos;
    using std::floor;
    using std::sin;
    constexpr double kPi = 3.14159265358979323846;
    const T c = cos(a[2]), s = sin(a[2]);
    const T dx = b[0] - a[0], dy = b[1] - a[1];
    T e[3];
    e[0] = c * dx + s * dy - measurement_.x_m;
    e[1] = -s * dx + c * dy - measurement_.y_m;
    const T dth = b[2] - a[2] - measurement_.theta_rad;
    e[2] = dth - 2.0 * kPi * floor((dth + kPi) / (2.0 * kPi));
    for (int r = 0; r < 3; ++r) {
      residual[r] = sqrt_information_(r, 0) * e[0] + sqrt_information_(r, 1) * e[1] +
                    sqrt_information_(r, 2) * e[2];
    }
    return true;
  }

 private:
  Pose2 measurement_;
  Eigen::Matrix3d sqrt_information_;
};

// Auto-differentiated Ceres cost (3 residuals; two 3-parameter pose blocks) of one edge.
ceres::CostFunction* createRelativePoseCostFunction(const Pose2& measurement,
                                                    const Eigen::Matrix3d& sqrt_information);

// Capacity, edge selection, edge noise, robust loss and gauge of the scan graph.
struct ScanGraphAlignerOptions {
  int capacity = 200;   // nodes reserved at construction
  Pose2 T_robot_laser;  // laser mounting pose
  IcpOptions icp;
  // Scan-match pairs: every node with the next `sequential_neighbours` nodes, plus (after a
  // first optimisation) non-sequential pairs whose estimated poses are within
  // max_pair_distance_m and max_pair_angle_rad, at most max_extra_pairs_per_node each.
  int sequential_neighbours = 2;
  double max_pair_distance_m = 3.0;
  double max_pair_angle_rad = 1.0;
  int max_extra_pairs_per_node = 2;
  int extra_pair_spacing = 3;  // candidates b = a + sequential_neighbours + 1 + k · spacing
  // Odometry edge noise (σ per step): translation σ = max(min, fraction · distance), rotation
  // σ = max(min, per_m · distance + fraction · |turn|).
  double odometry_translation_fraction = 0.05;
  double odometry_translation_min_m = 0.01;
  double odometry_rotation_per_m = 0.03;
  double odometry_rotation_fraction = 0.05;
  double odometry_rotation_min_rad = 0.005;
  // Robust loss on scan-match edges (Huber, in units of whitened residual).
  double huber_delta = 1.0;
  // Gauge: the first node is held at its localisation estimate (fixed), or, when false, every
  // node is softly anchored to its localisation estimate with these σ.
  bool fix_first_node = true;
  double anchor_sigma_m = 0.5;
  double anchor_sigma_rad = 0.1;
  int solver_max_iterations = 50;
  // Incremental mode (map building from a whole log): nodes enter the graph one by one, each
  // scan-matched to its predecessors (the chained matches give its first estimate); every
  // `chunk_nodes` nodes, each new node looks for loop closures among the nodes at least
  // loop_min_index_gap older whose current estimates lie within loop_search_radius_m: up to
  // loop_candidates_per_node of them (nearest first, loop_candidate_spacing indices apart),
  // each found by a correlative search against a submap of the candidate and its
  // loop_submap_half_width neighbours on either side, then refined by ICP; a closure is kept
  // when the correlative score reaches loop_min_score at a pose inside (not on the border of)
  // the search window, ICP passes its gate and stays within
  // loop_max_icp_shift_m / _rad of the correlative pose. Closures get a Cauchy loss of scale
  // loop_cauchy_scale. The graph is optimised after every chunk that closed a loop, and at the end.
  bool incremental = false;
  int chunk_nodes = 10;
  int loop_min_index_gap = 30;
  double loop_search_radius_m = 5.0;
  int loop_candidates_per_node = 2;
  int loop_candidate_spacing = 15;
  int loop_submap_half_width = 3;
  double loop_min_score = 0.5;
  double loop_max_icp_shift_m = 0.3;
  double loop_max_icp_shift_rad = 0.05;
  double loop_cauchy_scale = 1.0;
  // Loop-closure information = this factor × the ICP information (sequential edges: × 1).
  double loop_information_factor = 1.0;
  int loop_query_stride = 1;  // of the stored query points, every n-th is scored
  // After the last node: passes in which every node searches closures again from the optimised
  // estimates (each followed by an optimisation; stops early when a pass adds nothing).
  int loop_final_passes = 1;
  CorrelativeMatcherOptions correlative;
  Status validate() const;
};

// Lu–Milios scan alignment (specs/algorithms.md): nodes are the stored poses, edges the
// odometry between consecutive stored scans and point-to-line ICP matches between overlapping
// scans (gated by overlap and residual), optimised as a pose graph with Ceres (one 3-parameter
// block per node, Huber loss on scan-match edges, sparse normal Cholesky). Node storage is
// reserved at construction; align() builds a ceres::Problem (allocates; not a per-scan path).
class ScanGraphAligner {
 public:
  // options must validate (DELTAMAP_CHECK).
  explicit ScanGraphAligner(const ScanGraphAlignerOptions& options);

  // Drops every node.
  void clear();
  // Adds a node: the localisation estimate and wheel odometry at the scan's time, and the scan.
  // kOutOfRange when the capacity is reached, kInvalidArgument for a non-finite pose.
  Status addScan(const Pose2& T_map_robot, const Pose2& T_odom_robot, const Scan& scan);
  // Replaces the nodes by the entries of a scan store (oldest first). kOutOfRange when the
  // store holds more scans than the capacity (nothing is kept then).
  Status load(const ScanStore& store);
  // Builds the graph and optimises it. kFailedPrecondition with fewer than 2 nodes, kInternal
  // when Ceres reports no usable solution (the poses then stay at their initial values).
  // Batch or incremental (options.incremental), see the options.
  Status align();

  int size() const { return size_; }
  int capacity() const { return options_.capacity; }
  // Optimised pose of node i after align() (before it: the odometry-chained initial pose).
  Pose2 alignedPose(int i) const;
  // The pose chained from the first localisation estimate by odometry (the initial guess).
  Pose2 odometryPose(int i) const { return nodes_[static_cast<std::size_t>(i)].initial; }
  const Pose2& localisationPose(int i) const {
    return nodes_[static_cast<std::size_t>(i)].T_map_robot;
  }
  const Scan& scan(int i) const { return nodes_[static_cast<std::size_t>(i)].scan; }
  const ScanGraphAlignerOptions& options() const { return options_; }

  // Statistics of the last align().
  struct Stats {
    int odometry_edges = 0;
    int icp_attempts = 0;
    int icp_accepted = 0;
    int loop_candidates = 0;  // incremental mode: correlative searches
    int loop_closures = 0;    // of those, edges kept
    int solves = 0;
    int solver_iterations = 0;
    double initial_cost = 0.0;
    double final_cost = 0.0;
  };
  const Stats& stats() const { return stats_; }

 private:
  struct Node {
    Pose2 T_map_robot;
    Pose2 T_odom_robot;
    Pose2 initial;
    Scan scan;
    OrientedPoints points;
    double pose[3] = {0.0, 0.0, 0.0};
  };
  struct Edge {
    int a = 0, b = 0;
    Pose2 measurement;
    Eigen::Matrix3d sqrt_information = Eigen::Matrix3d::Identity();
    bool robust = false;
    bool loop = false;  // a loop closure (Cauchy loss) rather than a sequential match (Huber)
  };

  void addOdometryEdge(int i);
  // Matches node b against the reference set in icp_ (node a); true when an edge was added.
  bool addIcpEdge(int a, int b);
  Status alignBatch();
  Status alignIncremental();
  // Loop closures of node q against older nodes; returns the number of edges added.
  int closeLoops(int q);
  Status solve();

  ScanGraphAlignerOptions options_;
  PointToLineIcp icp_;
  std::vector<Node> nodes_;
  std::vector<Edge> edges_;
  std::unique_ptr<CorrelativeMatcher> correlative_;  // incremental mode only
  std::vector<const OrientedPoints*> submap_points_;
  std::vector<Pose2> submap_poses_;
  std::vector<std::pair<double, int>> candidates_;
  int size_ = 0;
  Stats stats_;
};

}  // namespace deltamap::core
