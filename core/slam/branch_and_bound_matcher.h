#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "core/types/pose2.h"
#include "core/types/status.h"

namespace deltamap::core {

// Resolution, kernel and depth of the multi-resolution correlative search, and how its
// answer is judged against alternatives (runner-up) and against chance.
struct BranchAndBoundMatcherOptions {
  double resolution_m = 0.05;    // finest grid cell and translation step
  double kernel_sigma_m = 0.07;  // a cell scores max over reference points of exp(-d² / 2σ²)
  int levels = 7;                // precomputed max-pooled levels; the coarsest spans 2^(levels-1)
  // The reference grid covers the reference points' bounding box plus the kernel; a reference
  // wider than this (either side) is refused.
  double max_grid_size_m = 160.0;
  // Heading step: the angle at which the farthest query point moves by one cell, but at least
  // this (query points beyond 1/ this of the step are not worth the extra angles).
  double min_angle_step_rad = 0.0025;
  // Runner-up: the best pose at least exclusion_m or exclusion_rad away from the best one,
  // searched only above runner_up_floor × best score (a lower runner-up is reported as 0).
  double exclusion_m = 0.6;
  double exclusion_rad = 0.15;
  double runner_up_floor = 0.5;
  // Chance: the score's mean and standard deviation over this many poses drawn uniformly in
  // the search window, widened to at least ± chance_min_m and ± chance_min_rad (a small window
  // holds only poses that overlap the answer; chance is what an unrelated pose scores).
  // Deterministic sequence.
  int chance_samples = 200;
  double chance_min_m = 2.0;
  double chance_min_rad = M_PI;
  Status validate() const;
};

// Where to search: the query's pose in the reference frame, ± half widths.
struct SearchWindow {
  Pose2 center;
  double half_width_m = 1.0;
  double half_angle_rad = 0.3;
};

// Outcome of one search.
struct BranchAndBoundResult {
  bool found = false;  // some pose scored above the caller's minimum
  Pose2 T_reference_query;
  double score = 0.0;  // mean kernel score of the query points at the best pose, [0, 1]
  Pose2 runner_up_pose;
  double runner_up_score = 0.0;  // best outside the exclusion zone (0 when below the floor)
  double chance_mean = 0.0;      // score of random poses in the window
  double chance_sigma = 0.0;
  bool on_border = false;  // best pose on the window's border: the optimum may lie outside
  std::int64_t nodes_scored = 0;
  // (score - chance_mean) / chance_sigma; large for a match that chance does not explain.
  double significance() const {
    return chance_sigma > 1e-9 ? (score - chance_mean) / chance_sigma : 0.0;
  }
};

// Multi-resolution correlative scan matcher with branch and bound (Olson 2009; Hess et al.
// 2016, Cartographer's FastCorrelativeScanMatcher): the reference points are rasterised into a
// grid of kernel scores, and max-pooled copies of it (level h: the max over 2^h × 2^h cells)
// bound the score of a whole block of translations, so a depth-first search over a window of
// metres and radians scores only the few blocks that could beat the best found so far. The
// answer is exact on the lattice of resolution steps and heading steps. Beside the best pose
// it reports the runner-up outside an exclusion zone and the score of chance, so a caller can
// judge a match by how it stands against alternatives rather than by a tuned threshold.
// Grids grow to the largest reference seen (reused afterwards); not a real-time component.
class BranchAndBoundMatcher {
 public:
  // options must validate (DELTAMAP_CHECK).
  explicit BranchAndBoundMatcher(const BranchAndBoundMatcherOptions& options);

  // Rasterises reference points (already in the reference frame). kInvalidArgument when there
  // are none or they span more than max_grid_size_m.
  Status setReference(const double* x_m, const double* y_m, int count);
  // Best pose of the query points (their own frame) in the window, scoring above min_score.
  // kFailedPrecondition before a reference is set.
  Result<BranchAndBoundResult> match(const double* x_m, const double* y_m, int count,
                                     const SearchWindow& window, double min_score) const;
  // Mean kernel score of the query points at one pose.
  double score(const double* x_m, const double* y_m, int count, const Pose2& pose) const;

  const BranchAndBoundMatcherOptions& options() const { return options_; }

 private:
  struct Candidate {
    int angle = 0;       // index into the rotated point sets
    int tx = 0, ty = 0;  // translation offset in cells from the window centre
    double bound = 0.0;  // sum of level scores
  };
  struct Rotated {
    double theta_rad = 0.0;
    int first = 0;  // into cells_x_ / cells_y_
  };
  // Value of level h at padded cell (x, y), 0 outside.
  float at(int level, int x, int y) const {
    if (x < 0 || y < 0 || x >= padded_w_ || y >= padded_h_) return 0.0f;
    return levels_[static_cast<std::size_t>(level)]
                  [static_cast<std::size_t>(y) * static_cast<std::size_t>(padded_w_) +
                   static_cast<std::size_t>(x)];
  }
  double boundOf(const Candidate& c, int level) const;
  // Depth-first branch and bound from `c` at `level`; updates *best (score of the best leaf,
  // as a sum) and *best_leaf. Leaves inside the exclusion zone around `excluded` are skipped
  // when `exclude` is set.
  void search(const Candidate& c, int level, int wt, double* best, Candidate* best_leaf,
              bool exclude, const Candidate& excluded, std::int64_t* scored) const;
  bool excludedLeaf(const Candidate& c, const Candidate& excluded) const;

  BranchAndBoundMatcherOptions options_;
  bool has_reference_ = false;
  double origin_x_ = 0.0, origin_y_ = 0.0;  // world position of padded cell (0, 0)'s corner
  int padded_w_ = 0, padded_h_ = 0;
  std::vector<std::vector<float>> levels_;
  std::vector<float> kernel_table_;  // exp(-d² / 2σ²) over d² in cells²
  // Scratch of match() (mutable: match is logically const).
  mutable std::vector<int> cells_x_, cells_y_;
  mutable std::vector<Rotated> rotated_;
  mutable std::vector<Candidate> top_;
  double angle_step_used_ = 0.0;
  mutable double exclusion_cells_ = 0.0;
  mutable double exclusion_steps_ = 0.0;
};

}  // namespace deltamap::core
