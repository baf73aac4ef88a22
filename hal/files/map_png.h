#pragma once

#include <string>

#include "core/grid/occupancy_grid.h"
#include "core/grid/time_map.h"
#include "core/types/status.h"
#include "hal/files/raster_image.h"

namespace deltamap::hal {

// PNG pictures of maps for people. All are oriented like a ROS map image: image row 0 at the
// top is the grid's highest row (max y), so they overlay the map_server image of the same map.

// Grey picture of a probability grid: occupied 100 → black, free 0 → near white (254),
// in between linear, unknown → 205 grey (map_server's colours).
core::Status saveMapPng(const std::string& png_path, const core::ProbabilityGrid& map);

// Grey picture of a tri-state grid: occupied black, free 254, unknown 205.
core::Status saveTriStatePng(const std::string& png_path, const core::TriStateGrid& grid);

// Picture of a time-map like the paper's Fig. 3: black = reliability 1 (just seen), white =
// reliability 0 (stale), grey = 255 * (1 - value).
core::Status saveTimeMapPng(const std::string& png_path, const core::TimeMap& time_map);

// The images behind the three functions above (one channel, row 0 = top), for callers that
// encode or display them themselves.
core::Result<RasterImage> renderProbabilityGrid(const core::ProbabilityGrid& map);
core::Result<RasterImage> renderTriStateGrid(const core::TriStateGrid& grid);
RasterImage renderTimeMap(const core::TimeMap& time_map);

}  // namespace deltamap::hal
