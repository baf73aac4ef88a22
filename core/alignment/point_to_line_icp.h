#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"

namespace deltamap::core {

// The endpoints of one scan in the robot frame with per-point normals (from the neighbouring
// endpoints in beam order), fixed capacity.
struct OrientedPoints {
  std::array<double, kMaxBeams> x_m{};
  std::array<double, kMaxBeams> y_m{};
  std::array<double, kMaxBeams> nx{};
  std::array<double, kMaxBeams> ny{};
  std::array<std::uint8_t, kMaxBeams> has_normal{};
  int count = 0;

  // Fills from the beams with a return (every `stride`-th one), moved to the robot frame by
  // T_robot_laser. A point gets a normal when at least 4 of the 11 endpoints around it (in
  // beam order) lie within max(neighbour_distance_m, 4 beam spacings at its range) of it and are
  // spread along a line (PCA).
  void fromScan(const Scan& scan, const Pose2& T_robot_laser, int stride,
                double neighbour_distance_m);
};

// Correspondence gates, robust weighting and the match-quality gate of pairwise ICP.
struct IcpOptions {
  int max_iterations = 20;
  // Correspondence gate, halving every iteration from the first to the last value
  // (metres); iterations stop when the step is below 0.1 mm / 0.1 mrad at the final gate.
  double initial_correspondence_distance_m = 0.30;
  double final_correspondence_distance_m = 0.10;
  int point_stride = 2;  // stored points (reference and query): every n-th beam with a return
  int query_stride = 1;  // of those, every n-th is a query point
  double normal_neighbour_distance_m = 0.25;
  // Match-quality gate: fraction of query points with a correspondence at the end, and the
  // RMS point-to-line residual of those.
  double min_overlap = 0.5;
  double max_rms_m = 0.04;
  int min_correspondences = 30;
  // Scale of the Cauchy weight 1 / (1 + (e / scale)²) on the point-to-line residuals e.
  double robust_scale_m = 0.05;
  // Floor of the residual σ used to turn the point-to-line Hessian into an information matrix.
  double residual_sigma_m = 0.03;
  // The Hessian treats residuals as independent; neighbouring beams are not, so the
  // information is scaled down by this factor.
  double information_scale = 0.1;
  Status validate() const;
};

// Outcome of one pairwise match.
struct IcpResult {
  Pose2 T_reference_query;  // relative pose: the query's robot frame in the reference's
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();  // of (x, y, θ), m⁻² / rad⁻²
  double overlap = 0.0;  // fraction of query points with a correspondence
  double rms_m = 0.0;    // RMS point-to-line residual of the correspondences
  int correspondences = 0;
  int iterations = 0;
  bool accepted = false;  // passed the match-quality gate
};

// Point-to-line ICP between two scans (Censi's PLICP family, Gauss–Newton on the linearised
// point-to-line distances) with a spatial hash over the reference points. Reserves its hash at
// construction; setReference() and match() never allocate.
class PointToLineIcp {
 public:
  // options must validate (DELTAMAP_CHECK).
  explicit PointToLineIcp(const IcpOptions& options);

  // Indexes the reference points (only those with normals take part).
  void setReference(const OrientedPoints& reference);
  // Aligns query (its own robot frame) to the reference starting from the guess.
  IcpResult match(const OrientedPoints& query, const Pose2& guess_T_reference_query);

  const IcpOptions& options() const { return options_; }

 private:
  static constexpr int kBuckets = 4096;  // power of two
  int bucketOf(int cx, int cy) const {
    const std::uint32_t h =
        static_cast<std::uint32_t>(cx) * 73856093u ^ static_cast<std::uint32_t>(cy) * 19349663u;
    return static_cast<int>(h & (kBuckets - 1));
  }
  // Nearest reference point (with a normal) within max_distance of (x, y), or -1.
  int nearest(double x, double y, double max_distance_m) const;

  IcpOptions options_;
  double cell_m_;
  const OrientedPoints* reference_ = nullptr;
  std::vector<int> bucket_head_;
  std::vector<std::uint32_t> bucket_stamp_;
  std::vector<int> next_;
  std::uint32_t stamp_ = 0;
};

}  // namespace deltamap::core
