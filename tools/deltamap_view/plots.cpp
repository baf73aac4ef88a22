#include "tools/deltamap_view/plots.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace deltamap::tools {
namespace {

const cv::Scalar kInk(40, 40, 40);
const cv::Scalar kGrid(225, 225, 225);

void text(cv::Mat* img, const std::string& s, cv::Point at, double scale, const cv::Scalar& c) {
  cv::putText(*img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, c, 1, cv::LINE_AA);
}

// A "nice" tick step (1, 2 or 5 times a power of ten) for a span over about n ticks.
double tickStep(double span, int n) {
  const double raw = span / std::max(1, n);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10.0 * p;
}

}  // namespace

cv::Scalar robotColour(int k) {
  static const cv::Scalar colours[] = {{200, 80, 20},  {30, 140, 30},  {30, 60, 210},
                                       {160, 40, 160}, {20, 150, 190}, {110, 110, 20}};
  return colours[static_cast<std::size_t>(k) % 6];
}

cv::Mat drawLinePlot(const std::vector<PlotSeries>& series, const PlotOptions& options) {
  cv::Mat img(options.height_px, options.width_px, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 70, right = options.width_px - 150;
  const int top = 34, bottom = options.height_px - 42;
  text(&img, options.title, cv::Point(left, 22), 0.55, kInk);
  double x_min = 1e300, x_max = -1e300, y_min = 1e300, y_max = -1e300;
  for (const PlotSeries& s : series) {
    for (const cv::Point2d& p : s.points) {
      if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
      x_min = std::min(x_min, p.x);
      x_max = std::max(x_max, p.x);
      y_min = std::min(y_min, p.y);
      y_max = std::max(y_max, p.y);
    }
  }
  cv::rectangle(img, cv::Point(left, top), cv::Point(right, bottom), kInk, 1);
  if (x_min > x_max) {
    text(&img, "no samples", cv::Point((left + right) / 2 - 40, (top + bottom) / 2), 0.5, kInk);
    return img;
  }
  if (options.y_from_zero) y_min = std::min(0.0, y_min);
  if (x_max - x_min < 1e-9) x_max = x_min + 1.0;
  if (y_max - y_min < 1e-9) {
    y_max += 0.5 * std::max(1e-3, std::fabs(y_max) * 0.01);
    y_min -= options.y_from_zero ? 0.0 : 0.5 * std::max(1e-3, std::fabs(y_min) * 0.01);
  }
  const double pad = 0.05 * (y_max - y_min);
  y_max += pad;
  if (!options.y_from_zero) y_min -= pad;
  auto X = [&](double x) {
    return left + static_cast<int>(std::lround((right - left) * (x - x_min) / (x_max - x_min)));
  };
  auto Y = [&](double y) {
    return bottom - static_cast<int>(std::lround((bottom - top) * (y - y_min) / (y_max - y_min)));
  };
  char label[64];
  const double ys = tickStep(y_max - y_min, 5);
  for (double y = std::ceil(y_min / ys) * ys; y <= y_max + 1e-12; y += ys) {
    cv::line(img, cv::Point(left + 1, Y(y)), cv::Point(right - 1, Y(y)), kGrid, 1);
    std::snprintf(label, sizeof(label), "%.3g", std::fabs(y) < 1e-12 ? 0.0 : y);
    text(&img, label, cv::Point(8, Y(y) + 4), 0.4, kInk);
  }
  const double xs = tickStep(x_max - x_min, 8);
  for (double x = std::ceil(x_min / xs) * xs; x <= x_max + 1e-12; x += xs) {
    cv::line(img, cv::Point(X(x), bottom), cv::Point(X(x), bottom + 4), kInk, 1);
    std::snprintf(label, sizeof(label), "%.4g", x);
    text(&img, label, cv::Point(X(x) - 14, bottom + 18), 0.4, kInk);
  }
  text(&img, options.x_label, cv::Point(right - 40, bottom + 36), 0.45, kInk);
  text(&img, options.y_label, cv::Point(left + 6, top + 16), 0.45, kInk);
  cv::Mat clip = img(cv::Rect(left, top, right - left + 1, bottom - top + 1));
  for (std::size_t k = 0; k < series.size(); ++k) {
    const PlotSeries& s = series[k];
    std::vector<cv::Point> pts;
    for (const cv::Point2d& p : s.points) {
      if (!std::isfinite(p.x) || !std::isfinite(p.y)) {
        if (pts.size() > 1) cv::polylines(clip, pts, false, s.colour, s.thickness, cv::LINE_AA);
        pts.clear();
        continue;
      }
      pts.emplace_back(X(p.x) - left, Y(p.y) - top);
    }
    if (pts.size() > 1) cv::polylines(clip, pts, false, s.colour, s.thickness, cv::LINE_AA);
    if (pts.size() == 1) cv::circle(clip, pts[0], 2, s.colour, cv::FILLED);
    const int ly = top + 14 + 20 * static_cast<int>(k);
    cv::line(img, cv::Point(right + 12, ly - 4), cv::Point(right + 32, ly - 4), s.colour,
             s.thickness, cv::LINE_AA);
    text(&img, s.name, cv::Point(right + 38, ly), 0.45, s.colour);
  }
  return img;
}

core::Status writePng(const std::string& path, const cv::Mat& image) {
  try {
    if (cv::imwrite(path, image)) return core::Status::ok();
  } catch (const cv::Exception& e) {
    return core::Status(core::StatusCode::kIoError, "cannot write " + path + ": " + e.what());
  }
  return core::Status(core::StatusCode::kIoError, "cannot write " + path);
}

}  // namespace deltamap::tools
