#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "core/types/status.h"

// Line plots as PNG for deltamap-view's figures (OpenCV drawing; no plotting library needed).
namespace deltamap::tools {

struct PlotSeries {
  std::string name;
  cv::Scalar colour;                // BGR
  std::vector<cv::Point2d> points;  // (x, y), x increasing
  int thickness = 2;
};

struct PlotOptions {
  std::string title;
  std::string x_label = "t [s]";
  std::string y_label;
  int width_px = 900;
  int height_px = 360;
  bool y_from_zero = false;  // the y axis starts at 0 (errors), else it fits the data
};

// Draws the series on one panel with axes, ticks and a legend. An empty plot (no points) is a
// panel saying so.
cv::Mat drawLinePlot(const std::vector<PlotSeries>& series, const PlotOptions& options);
// Writes an image as PNG; errors name the path.
core::Status writePng(const std::string& path, const cv::Mat& image);
// The colour of robot number k (0-based) in every picture and plot.
cv::Scalar robotColour(int k);

}  // namespace deltamap::tools
