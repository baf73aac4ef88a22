#pragma once

#include <vector>

#include "core/alignment/point_to_line_icp.h"
#include "core/types/pose2.h"
#include "core/types/status.h"

namespace deltamap::core {

// Size and resolution of the correlative matcher's reference grid and its search window.
struct CorrelativeMatcherOptions {
  double resolution_m = 0.10;    // reference grid cells and translation step
  double grid_size_m = 40.0;     // square reference grid centred on the reference frame's origin
  double kernel_sigma_m = 0.10;  // score of a cell: max over points of exp(-d² / 2σ²)
  double window_m = 1.5;         // search ±window_m in x and y around the guess
  double window_rad = 0.30;      // and ±window_rad in heading
  double angle_step_rad = 0.01;
  Status validate() const;
};

// Outcome of a correlative search.
struct CorrelativeResult {
  Pose2 T_reference_query;
  double score = 0.0;  // mean kernel value of the query points at the best pose, in [0, 1]
  // The best pose lies on the window's border: the true optimum may lie outside, or the
  // match is degenerate (e.g. along a corridor) and the score kept rising to the border.
  bool on_border = false;
};

// Brute-force correlative scan matcher (Olson 2009, single resolution): the reference points are
// rasterised into a grid of kernel scores, and every pose of a window around the guess (heading
// steps × translation steps of one cell) is scored by the mean score under the query points. It
// finds the basin of the right alignment from metres and tenths of a radian away, where ICP
// would converge to the nearest local minimum. Grids are reserved at construction;
// setReference() and match() never allocate.
class CorrelativeMatcher {
 public:
  // options must validate (DELTAMAP_CHECK).
  explicit CorrelativeMatcher(const CorrelativeMatcherOptions& options);

  // Rasterises points given in their own frames, each moved into the reference frame by
  // T_reference_points[i] (count sets; points outside the grid are ignored).
  void setReference(const OrientedPoints* const* points, const Pose2* T_reference_points,
                    int count);
  // Best pose of the query (its robot frame in the reference frame) in the window around the
  // guess, using every `stride`-th query point.
  CorrelativeResult match(const OrientedPoints& query, const Pose2& guess, int stride) const;

  const CorrelativeMatcherOptions& options() const { return options_; }

 private:
  CorrelativeMatcherOptions options_;
  int cells_;         // grid is cells_ × cells_
  int kernel_cells_;  // kernel radius in cells
  std::vector<float> score_;
  std::vector<float> kernel_;
};

}  // namespace deltamap::core
