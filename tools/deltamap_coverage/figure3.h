#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/coverage/coverage_goals.h"
#include "core/coverage/wavefront_planner.h"
#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "core/types/status.h"

namespace deltamap::tools {

// What the paper's Figure 3 shows, computed from a map and its time-map.
struct Figure3Inputs {
  core::ProbabilityGrid map;       // ROS map (occupancy percent, -1 unknown)
  core::ProbabilityGrid time_map;  // time-map as deltamap-sim saves it: value * 100
  int robots = 3;
  core::CoverageGoalsOptions goals;
  core::WavefrontPlannerOptions planner;
  double scale = 1.0;  // pixels per cell
};

struct Figure3 {
  cv::Mat image;  // BGR: (a) time-map + skeleton of the low-reliability area, (b) goal points
  std::vector<core::CoverageGoal> goals;
  std::int64_t low_cells = 0;       // free cells below the threshold
  std::int64_t skeleton_cells = 0;  // skeleton cells (after the opening)
  double threshold = 0.0;           // the threshold used (fixed, or raised to the quantile)
};

// Builds Fig. 3: the time-map in grey (black = reliability 1, white = 0, as in the paper),
// obstacles of the map in blue, (a) the skeleton of the free area below the threshold in red,
// (b) the goal points for `robots` robots (numbered in the order picked, least reliable first,
// with their d_min circles). Errors: geometries that differ, bad options.
core::Result<Figure3> renderFigure3(const Figure3Inputs& inputs);

}  // namespace deltamap::tools
