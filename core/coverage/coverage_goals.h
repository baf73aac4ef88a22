#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "core/coverage/thinning.h"
#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "core/types/grid_geometry.h"
#include "core/types/status.h"

namespace deltamap::core {

struct CoverageGoalsOptions {
  // Free cells whose time-map value is below this need a visit (paper §4). With C_t = 600 s a
  // cell falls below 0.3 about 12 minutes after it was last seen.
  double reliability_threshold = 0.3;
  // Calibrated to the data: when fewer than this share of the free cells lie below
  // reliability_threshold, the threshold rises to the value below which this share lies (the
  // least reliable fifth of the free space is always worth a visit), but never above
  // max_threshold (cells seen within the last minute or so are not goals). 0: the fixed
  // threshold alone (the paper's rule).
  double threshold_quantile = 0.2;
  double max_threshold = 0.9;
  // A skeleton point where no robot can stand (a vacated slot narrower than the robot, the
  // far side of an obstacle) is moved to the nearest allowed cell within this distance, from
  // where the laser sees into the place.
  double goal_snap_m = 2.0;
  // The low-reliability mask is opened with a (2r + 1)-cell square first, so single stale cells
  // and one-cell seams between fresh areas do not sprout skeleton branches (0: no opening).
  int opening_radius_cells = 1;
  // Goals are at least this far apart (d_min), and this far from the points passed as
  // exclusions (goals other robots already hold).
  double min_goal_separation_m = 5.0;
  // Goals per robot when the caller asks for robot_count * goals_per_robot.
  int goals_per_robot = 1;
  // Among equally unreliable skeleton points (cells last seen by the same scan share a value),
  // the one with the most stale area (sum of 1 - T over low-reliability cells) in a square of
  // this half-size comes first.
  double stale_window_m = 4.0;
  Status validate() const;
};

// One coverage goal: a skeleton point of the low-reliability area.
struct CoverageGoal {
  double x_m = 0.0;  // map frame, the cell's centre
  double y_m = 0.0;
  CellIndex cell;
  float reliability = 0.0f;  // time-map value at the goal
  float stale_mass = 0.0f;   // tie-break score (cells)
};

// The paper's coverage goals (§4, Fig. 3): threshold the time-map over the free space of the
// map, open the mask, skeletonise it (Zhang–Suen, the paper's [12]; see ZhangSuenThinning),
// and greedily pick skeleton points at least d_min apart, least reliable first. Only skeleton
// points a robot can stand on (the planner's traversable cells) become goals. Buffers are sized
// from the geometry at construction; compute() allocates only inside OpenCV's morphology.
class CoverageGoals {
 public:
  CoverageGoals(const GridGeometry& geometry, const CoverageGoalsOptions& options);

  const CoverageGoalsOptions& options() const { return options_; }

  // Extracts up to max_goals goals into *goals (cleared first). free_cells: row-major
  // cellCount() bytes, non-zero where the map is free; traversable: where a robot may stand
  // (WavefrontPlanner::traversableMask). exclude: points (x0, y0, x1, y1, ...) no goal may come
  // within d_min of. Returns the number of goals; errors: geometry mismatch.
  Result<int> compute(const TimeMap& time_map, const std::uint8_t* free_cells,
                      const std::uint8_t* traversable, int max_goals, const double* exclude,
                      int exclude_count, std::vector<CoverageGoal>* goals);
  // The free map cells of an occupancy grid as compute() wants them.
  static void freeCells(const OccupancyGrid& map, std::vector<std::uint8_t>* out);

  // Intermediate images of the last compute() (rows = cy, CV_8UC1 0/255), for Fig. 3.
  const cv::Mat& lowReliabilityMask() const { return low_; }
  const cv::Mat& skeleton() const { return skeleton_; }
  // Skeleton cells that were candidates (traversable) in the last compute().
  std::int64_t candidateCount() const { return static_cast<std::int64_t>(candidates_.size()); }
  // The threshold the last compute() used (reliability_threshold or the calibrated one).
  double lastThreshold() const { return last_threshold_; }

 private:
  GridGeometry geometry_;
  CoverageGoalsOptions options_;
  ZhangSuenThinning thinning_;
  cv::Mat low_;
  cv::Mat opened_;
  cv::Mat skeleton_;
  cv::Mat kernel_;
  cv::Mat stale_;     // CV_32F: 1 - T on low-reliability cells
  cv::Mat integral_;  // CV_64F, (rows + 1) x (cols + 1)
  cv::Mat blocked_;   // CV_8U: 0 where a robot may stand (for the nearest-allowed-cell labels)
  cv::Mat snap_dist_;
  cv::Mat snap_labels_;
  std::vector<std::int32_t> label_cell_;  // allowed cell of each distance-transform label
  std::vector<float> values_;             // free cells' values, for the quantile
  double last_threshold_ = 0.0;
  struct Candidate {
    float reliability;
    float stale_mass;
    std::int32_t index;
  };
  std::vector<Candidate> candidates_;
};

}  // namespace deltamap::core
