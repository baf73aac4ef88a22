#pragma once

#include <cstdint>
#include <vector>

#include "core/types/pose2.h"
#include "core/types/status.h"

namespace deltamap::core {

// Per-step corruption of a (corrected) trajectory into wheel-odometry-like drift, the model of
// issue #11: each step between consecutive poses (its translation t of length d and rotation
// Δθ, in the frame of the earlier pose) becomes
//   t' = (1 + scale_sigma·n₁) t + lateral_sigma·d·n₂ t⊥/d
//   Δθ' = Δθ + rotation_sigma·|Δθ|·n₃ + rotation_per_m_sigma·d·n₄ + rotation_bias_per_m·d
// with n₁..n₄ independent standard normals (seeded), and the corrupted steps are chained from
// the first pose. Defaults are the issue's "about 5 % scale, 1 % lateral and 2 % rotation noise
// per step" with the rotation noise a fraction of the turn (the weakest reading of "2 %");
// rotation_per_m_sigma adds heading noise while driving straight.
struct OdometryCorruptionOptions {
  double scale_sigma = 0.05;          // σ of the per-step scale error (fraction)
  double lateral_sigma = 0.01;        // σ of the sideways error, fraction of the step length
  double rotation_sigma = 0.02;       // σ of the rotation error, fraction of the step's turn
  double rotation_per_m_sigma = 0.0;  // σ of the rotation error, rad per metre of the step
  double rotation_bias_per_m = 0.0;   // systematic heading drift, rad per metre
  Status validate() const;
};

// The corrupted odometry of `reference` (one pose per step; the first pose is kept).
std::vector<Pose2> corruptOdometry(const std::vector<Pose2>& reference,
                                   const OdometryCorruptionOptions& options, std::uint64_t seed);

// Position error of an estimate against a reference trajectory (index-aligned): RMS, mean and
// max of the point distances as they are (both trajectories share the first pose, so the gauge
// is fixed), the RMS after the best rigid 2-D alignment of the estimate onto the reference
// (absolute trajectory error, gauge-free), and the relative error between consecutive poses.
struct TrajectoryError {
  int count = 0;
  double rms_position_m = 0.0;
  double mean_position_m = 0.0;
  double max_position_m = 0.0;
  double aligned_rms_position_m = 0.0;
  double mean_relative_translation_m = 0.0;  // consecutive poses
  double mean_relative_rotation_rad = 0.0;
};
TrajectoryError trajectoryError(const std::vector<Pose2>& estimate,
                                const std::vector<Pose2>& reference);

// A benchmark relation (Kümmerle et al. 2009): the reference relative pose from the pose with
// index `from` to the pose with index `to`.
struct PoseRelation {
  int from = 0;
  int to = 0;
  Pose2 relative;  // T_from_to
};

// Errors over relations: mean (and max, and RMS) of ‖trans(δ_est ⊖ δ)‖ and |rot(δ_est ⊖ δ)|.
struct RelationError {
  int count = 0;
  double mean_translation_m = 0.0;
  double rms_translation_m = 0.0;
  double max_translation_m = 0.0;
  double mean_rotation_rad = 0.0;
};
RelationError relationError(const std::vector<Pose2>& estimate,
                            const std::vector<PoseRelation>& relations);

// Relations taken from a reference trajectory the way Kümmerle et al. chose theirs: every pair
// of poses whose reference positions are within max_distance_m and headings within
// max_angle_rad, at least min_index_gap indices apart (so loop-closing pairs are included,
// not only consecutive ones), at most one pair per `stride` indices of the earlier pose.
std::vector<PoseRelation> relationsFromReference(const std::vector<Pose2>& reference,
                                                 double max_distance_m, double max_angle_rad,
                                                 int min_index_gap, int stride);

}  // namespace deltamap::core
