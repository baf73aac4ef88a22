#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/alignment/delta_map_renderer.h"
#include "core/alignment/point_to_line_icp.h"
#include "core/grid/occupancy_grid.h"
#include "core/slam/branch_and_bound_matcher.h"
#include "core/types/grid_geometry.h"
#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"

namespace deltamap::core {

// Every choice of the pose-graph map builder, with where its default comes from. Defaults
// were chosen on the tuning set (Intel with corruption seeds 1-5 and the synthetic worlds of
// tests/core/slam); ACES and Intel seeds 100-109 are the evaluation set (docs/results.md).
struct PoseGraphMapBuilderOptions {
  Pose2 T_robot_laser;  // laser mounting pose
  int max_nodes = 20000;
  // A scan becomes a node after this much odometry motion since the last node.
  double min_travel_m = 0.20;
  double min_rotation_rad = 0.17;
  // Endpoints farther than this are not used for matching (far points are sparse and carry
  // the most angular error); the map renders every return.
  double max_match_range_m = 30.0;

  // Odometry edge noise (σ per step): translation σ = min + fraction · distance, rotation
  // σ = min + per_m · distance + fraction · |turn|. Defaults cover the corruption of issue
  // #11 (5 % scale, 1 % lateral, 2 % of the turn) with a margin, and 0.03 rad/m for heading
  // drift on straight runs that real wheel odometry has.
  double odometry_translation_fraction = 0.06;
  double odometry_translation_min_m = 0.01;
  double odometry_rotation_fraction = 0.04;
  double odometry_rotation_per_m = 0.03;
  double odometry_rotation_min_rad = 0.005;

  // Sequential matching: each new node is matched (point-to-line ICP) to its
  // `sequential_neighbours` predecessors, starting from the odometry prediction. A match is
  // kept when it differs from the prediction by at most `sequential_gate_sigmas` σ under the
  // odometry covariance plus the match's own (so an ICP that slides along a corridor, where the
  // scan says little, is kept with little weight there). When the match with the predecessor
  // fails, a correlative search against the last `local_map_nodes` nodes finds the start.
  IcpOptions icp = defaultIcpOptions();
  int sequential_neighbours = 3;
  double sequential_gate_sigmas = 3.0;
  int local_map_nodes = 10;
  // Edge weights: the ICP information (a Hessian, overconfident for correlated beams) times
  // these factors. Sequential matches of real logs disagree with the logs' corrected poses by
  // about as much as odometry does, so they are weak; verified loop closures are strong.
  double sequential_information_scale = 0.2;
  double loop_information_scale = 1.0;
  double huber_delta = 1.0;        // robust loss of sequential edges (whitened units)
  double loop_cauchy_scale = 1.0;  // robust loss of loop closures (whitened units)

  // How uncertain a chain of sequential matches is, per step (added to the ICP covariance of
  // each sequential edge in the uncertainty that sizes loop-closure search windows; the
  // optimisation weighs edges by their information alone). translation σ = min + fraction ·
  // distance, rotation σ = min + fraction · |turn| + per_m · distance.
  double drift_translation_fraction = 0.03;
  double drift_translation_min_m = 0.01;
  double drift_rotation_fraction = 0.02;
  double drift_rotation_per_m = 0.01;
  double drift_rotation_min_rad = 0.003;

  // Loop closure candidates: submaps (the nodes within ±submap_half_path_m of travel of an
  // anchor, one anchor every submap_spacing_m of travel) that were left at least
  // loop_min_path_m of travel ago and whose estimated distance to the query, less
  // `window_sigmas` times the relative position σ (from the graph: the most certain path of
  // edges between them, covariances propagated), is within loop_max_distance_m. The search
  // window is ± window_sigmas σ (plus the minimums), capped by the maximums. At most
  // loop_max_submaps_per_query nearest candidates; a query every loop_query_spacing_m of travel.
  double submap_spacing_m = 2.0;
  double submap_half_path_m = 3.0;
  double loop_min_path_m = 10.0;
  double loop_max_distance_m = 4.0;
  double window_sigmas = 3.0;
  double window_min_m = 0.3;
  double window_min_rad = 0.1;
  double window_max_m = 15.0;
  double window_max_rad = 1.2;
  int loop_max_submaps_per_query = 4;
  double loop_query_spacing_m = 0.5;
  int query_max_points = 200;  // a query scan's matching points are thinned to at most this
  // The loop-closure search (coarse: ICP refines) and the sequential fallback search.
  BranchAndBoundMatcherOptions loop_matcher = defaultLoopMatcherOptions();
  BranchAndBoundMatcherOptions local_matcher = defaultLocalMatcherOptions();
  // Keep a record of every loop-closure search (diagnostics().searches), for plots.
  bool keep_search_log = false;

  // Verification of a proposed closure (best correlative pose):
  // - it scores at least loop_min_score (a floor that only prunes the search),
  // - chance does not explain it: (score − chance mean) / chance σ >= loop_min_significance,
  // - nothing else in the window comes close: runner-up <= loop_max_runner_up_ratio × best,
  // - ICP from it converges and stays within loop_max_icp_shift_m / _rad of it,
  // - it is confirmed: at least loop_group_size closures of queries within loop_group_path_m of
  //   travel agree with each other (the cycle they form through the graph closes within
  //   loop_group_tolerance_m / _rad plus window_sigmas × the graph's σ along the cycle's two
  //   legs); unconfirmed proposals expire,
  // - once optimised, most closures of the group have a residual within
  //   loop_max_residual_m / _rad (or beyond them only along directions the match leaves open:
  //   within loop_max_residual_chi2 under its covariance), and the group breaks (pushes beyond
  //   those limits) no more than half its size of the closures accepted before it, else it is taken
  //   out again; after the last node, single closures beyond the limits are taken out too.
  // Different submaps that each explain a query at poses farther apart than that tolerance
  // (with the graph's σ between the two submaps) make the query ambiguous: none is kept.
  double loop_min_score = 0.35;
  double loop_min_significance = 4.0;
  double loop_max_runner_up_ratio = 0.9;
  double loop_max_icp_shift_m = 0.25;
  double loop_max_icp_shift_rad = 0.06;
  int loop_group_size = 3;
  double loop_group_path_m = 8.0;
  double loop_group_tolerance_m = 0.3;
  double loop_group_tolerance_rad = 0.05;
  double loop_max_residual_m = 0.3;
  double loop_max_residual_rad = 0.06;
  double loop_max_residual_chi2 = 16.3;  // χ²(3 dof, 99.9 %) under the closure's covariance
  // After the last node: passes in which every node (every loop_query_spacing_m) looks for
  // closures again from the optimised graph; stops early when a pass accepts nothing.
  int final_passes = 1;

  int solver_max_iterations = 100;
  Status validate() const;

  static IcpOptions defaultIcpOptions() {
    IcpOptions o;
    o.max_iterations = 30;
    o.initial_correspondence_distance_m = 0.5;
    o.final_correspondence_distance_m = 0.1;
    o.min_overlap = 0.3;
    o.point_stride = 1;
    return o;
  }
  static BranchAndBoundMatcherOptions defaultLoopMatcherOptions() {
    BranchAndBoundMatcherOptions o;
    o.resolution_m = 0.10;
    o.kernel_sigma_m = 0.10;
    o.levels = 6;
    o.min_angle_step_rad = 0.005;
    return o;
  }
  static BranchAndBoundMatcherOptions defaultLocalMatcherOptions() {
    BranchAndBoundMatcherOptions o;
    o.resolution_m = 0.05;
    o.kernel_sigma_m = 0.07;
    o.levels = 4;
    o.chance_samples = 0;
    o.min_angle_step_rad = 0.0025;
    return o;
  }
};

// One loop-closure search and what became of it.
struct LoopSearchRecord {
  enum class Outcome {
    kNoMatch,    // nothing above the score floor
    kBorder,     // best pose on the window's border
    kChance,     // not significant against chance
    kRunnerUp,   // another pose in the window scores almost as well
    kIcp,        // ICP did not confirm it
    kAmbiguous,  // another submap explains the query elsewhere
    kPending,    // verified; then confirmed by a group or expired (see the counters)
  };
  int query = 0;
  int anchor = 0;
  bool final_pass = false;
  double window_m = 0.0;
  double window_rad = 0.0;
  double score = 0.0;
  double runner_up_score = 0.0;
  double significance = 0.0;
  double correction_m = 0.0;  // distance between the found pose and the graph's estimate
  Outcome outcome = Outcome::kNoMatch;
};

// What the builder did, for the report.
struct PoseGraphMapBuilderDiagnostics {
  int scans_offered = 0;
  int nodes = 0;
  int odometry_edges = 0;
  int sequential_edges = 0;  // accepted sequential ICP matches
  int sequential_attempts = 0;
  int sequential_unmatched = 0;  // nodes with no accepted match to their predecessor
  int correlative_starts = 0;    // nodes whose ICP start came from the local-map search
  int loop_queries = 0;          // nodes that looked for closures
  int loop_searches = 0;         // correlative searches against candidate submaps
  int loop_proposed = 0;         // searches that found a pose above the score floor
  int loop_rejected_chance = 0;
  int loop_rejected_runner_up = 0;
  int loop_rejected_border = 0;
  int loop_rejected_icp = 0;
  int loop_verified = 0;              // passed the per-match checks (chance, runner-up, ICP)
  int loop_rejected_ambiguous = 0;    // verified, but another submap explains the query elsewhere
  int loop_rejected_unconfirmed = 0;  // verified, but no group confirmed it before it expired
  int loop_rejected_residual = 0;     // entered the graph, taken out after the optimisation
  int loop_accepted = 0;              // in the graph at the end
  int groups_accepted = 0;
  int groups_rejected = 0;
  int solves = 0;
  std::int64_t matcher_nodes_scored = 0;
  std::vector<LoopSearchRecord> searches;  // with options.keep_search_log
};

// One verified loop closure in the graph at the end (for plots and tests).
struct LoopClosure {
  int from_node = 0;  // the submap's node (the older one, except for final-pass closures)
  int to_node = 0;    // the query
  Pose2 T_from_to;
  double score = 0.0;
  double runner_up_score = 0.0;
  double significance = 0.0;
  double window_m = 0.0;      // half width of the search that found it
  double correction_m = 0.0;  // how far it moved the query from the graph's estimate then
  bool final_pass = false;    // found after the last node, from the optimised graph
  // Covariance of T_from_to in the graph (of x, y, θ in the older node's frame): along a
  // corridor, large along it.
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  // Whether an error of T_from_to (from the truth, in the older node's frame) makes it wrong:
  // beyond max_m or max_rad, and not explained by the covariance (χ² above max_chi2).
  bool wrongBy(const Pose2& error, double max_m, double max_rad, double max_chi2) const;
};

// M0 by SLAM, as the paper assumes (and issue #11 asks of it): a pose graph over a whole
// sequence of scans with odometry. Nodes are scans after enough motion; edges are odometry,
// point-to-line ICP matches to the previous nodes, and loop closures. Closure candidates come
// from a search whose window grows with the accumulated uncertainty between the query and the
// old submap (covariances propagated along the most certain path of the graph), found by a
// branch-and-bound correlative search, and verified before they enter the graph: against
// chance, against the runner-up, by ICP, by agreement of several queries, and by their
// residuals once optimised. The graph is optimised with Ceres after each accepted group, and
// queried again from the optimised estimates after the last node. Not a real-time component
// (allocates as it grows).
class PoseGraphMapBuilder {
 public:
  // options must validate (DELTAMAP_CHECK).
  explicit PoseGraphMapBuilder(const PoseGraphMapBuilderOptions& options);
  ~PoseGraphMapBuilder();
  PoseGraphMapBuilder(const PoseGraphMapBuilder&) = delete;
  PoseGraphMapBuilder& operator=(const PoseGraphMapBuilder&) = delete;

  // Offers the next scan with the odometry pose at its time. It becomes a node (true) after
  // enough motion, and is matched and searched for loop closures at once. kInvalidArgument for
  // a non-finite pose or an empty scan, kOutOfRange beyond max_nodes, kFailedPrecondition
  // after finish().
  Result<bool> addScan(const Pose2& T_odom_robot, const Scan& scan);
  // Final closure passes and optimisation. kFailedPrecondition with fewer than 2 nodes,
  // kInternal when Ceres finds no usable solution.
  Status finish();

  int nodeCount() const { return static_cast<int>(nodes_.size()); }
  // Index (in the offered sequence) of the scan behind node i.
  int nodeInput(int i) const;
  // Optimised T_map_robot of node i (the first node stays at its odometry pose).
  Pose2 nodePose(int i) const;
  const Pose2& nodeOdometry(int i) const;
  const Scan& nodeScan(int i) const;
  const PoseGraphMapBuilderDiagnostics& diagnostics() const { return diagnostics_; }
  std::vector<LoopClosure> loopClosures() const;

  // A geometry at `resolution_m` covering every node and every return within
  // max_endpoint_range_m, plus a margin.
  Result<GridGeometry> mapGeometry(double resolution_m, double max_endpoint_range_m,
                                   double margin_m) const;
  // Renders every node's scan at its optimised pose into `geometry` (which may be any
  // geometry, e.g. a simulated world's): a map_server-style grid, -1 where no ray passed.
  // Beams without a return are not traced (in real logs they are glass, doors and sky).
  Status renderMap(const GridGeometry& geometry, ProbabilityGrid* out) const;

 private:
  struct Node;
  struct Edge;
  struct Hypothesis;
  struct Submap;

  void addOdometryEdge(int b);
  void matchSequential(int k);
  void queryLoops(int q, bool final_pass);
  // Pose and covariance of nodes in the frame of `source`, propagated along the most certain
  // path of edges (Dijkstra; the covariance of a path adds up edge by edge). Stops once `stop`
  // is settled (-1: every node).
  struct UncertaintyField {
    std::vector<Pose2> pose;
    std::vector<Eigen::Matrix3d> cov;
    std::vector<double> cost;
    std::vector<char> settled;
  };
  void propagateUncertainty(int source, int stop, UncertaintyField* field) const;
  // Position σ (largest axis) and heading σ of node b relative to node a; infinite when no path.
  void relativeSigma(int a, int b, double* sigma_m, double* sigma_rad) const;
  // Whether poses that should agree, P and Q, do, given position / heading σ of their
  // difference and the lever arm (m) over which a heading error moves a position.
  bool agree(const Pose2& p, const Pose2& q, double sigma_m, double sigma_rad,
             double lever_m) const;
  // The submap of an anchor for a query (its members must be old enough for the query):
  // cached, or built into the least recently used slot. nullptr when it has no points.
  Submap* submap(int anchor, int query, bool final_pass);
  void considerHypothesis(const Hypothesis& h);
  void expireHypotheses(double path_m);
  bool consistent(const Hypothesis& a, const Hypothesis& b) const;
  void acceptGroup(std::vector<Hypothesis> group);
  // Optimises the graph; closures of group `plain_group` without their robust loss.
  Status solve(int plain_group = -1);
  // Whether the graph agrees with a closure (see loop_max_residual_*).
  bool closureSatisfied(const Edge& e) const;
  Eigen::Matrix3d odometryCovariance(const Pose2& step) const;
  Eigen::Matrix3d driftCovariance(const Pose2& step) const;
  Pose2 pose(int i) const;
  void setPose(int i, const Pose2& p);

  PoseGraphMapBuilderOptions options_;
  PointToLineIcp icp_;
  BranchAndBoundMatcher local_matcher_;
  // Recently used loop-closure submaps (grids are costly to build; consecutive queries meet the
  // same ones), valid until the next optimisation.
  std::vector<std::unique_ptr<Submap>> submaps_;
  int graph_version_ = 0;
  int submap_clock_ = 0;
  std::vector<std::unique_ptr<Node>> nodes_;
  std::vector<Edge> edges_;
  std::vector<Hypothesis> pending_;
  std::vector<std::vector<int>> adjacency_;  // edge indices per node
  std::vector<int> anchors_;                 // submap anchor nodes
  // Dijkstra scratch: per node, pose and covariance in the query's frame.
  UncertaintyField query_field_;
  mutable UncertaintyField pair_field_;
  std::vector<double> ref_x_, ref_y_, query_x_, query_y_;
  std::vector<int> group_ids_;
  int offered_ = 0;
  int next_group_ = 0;
  double last_query_path_m_ = -1e9;
  double last_anchor_path_m_ = -1e9;
  bool finished_ = false;
  bool failed_solve_ = false;
  PoseGraphMapBuilderDiagnostics diagnostics_;
};

// The whole build in one call, for a caller that holds a finished sequence (the simulator's
// `prior_map: slam`, deltamap-replay): scans[i] was taken at odometry pose odometry[i]; the
// laser sits at T_robot_laser on the robot (it replaces options.T_robot_laser). Node 0 stays at
// its odometry pose, so odometry given in a world's frame gives poses and map in that frame.
struct PoseGraphMap {
  std::vector<int> node_inputs;      // index into scans of each node's scan
  std::vector<Pose2> node_poses;     // optimised T_map_robot of each node
  std::vector<Pose2> node_odometry;  // the odometry pose of each node
  std::vector<LoopClosure> loop_closures;
  PoseGraphMapBuilderDiagnostics diagnostics;
  ProbabilityGrid map;  // map_server-style, -1 where no ray passed
};
// Renders into `geometry` (e.g. a simulated world's). kInvalidArgument when the sizes differ or
// the options do not validate; else as addScan() / finish() / renderMap().
Result<PoseGraphMap> buildPoseGraphMap(const std::vector<Scan>& scans,
                                       const std::vector<Pose2>& odometry,
                                       const Pose2& T_robot_laser,
                                       const PoseGraphMapBuilderOptions& options,
                                       const GridGeometry& geometry);
// The same, rendered into a geometry of its own (see mapGeometry()).
Result<PoseGraphMap> buildPoseGraphMap(const std::vector<Scan>& scans,
                                       const std::vector<Pose2>& odometry,
                                       const Pose2& T_robot_laser,
                                       const PoseGraphMapBuilderOptions& options,
                                       double resolution_m, double max_endpoint_range_m,
                                       double margin_m);

}  // namespace deltamap::core
