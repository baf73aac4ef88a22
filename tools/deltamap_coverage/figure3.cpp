#include "tools/deltamap_coverage/figure3.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

namespace deltamap::tools {

core::Result<Figure3> renderFigure3(const Figure3Inputs& in) {
  const core::GridGeometry& g = in.map.geometry;
  if (!in.time_map.geometry.sameAs(g)) {
    return core::invalidArgument("figure3: the time-map's geometry differs from the map's");
  }
  if (in.robots < 1 || !(in.scale > 0.0) || in.scale > 16.0) {
    return core::invalidArgument("figure3: robots >= 1 and scale in (0, 16] needed");
  }
  core::Status s = in.goals.validate();
  if (!s) return s;
  s = in.planner.validate();
  if (!s) return s;
  core::OccupancyGrid map(g, core::OccupancyGridOptions{});
  s = map.fromProbability(in.map);
  if (!s) return s;
  core::TimeMap time_map(g, core::TimeMapOptions{});
  for (std::int64_t i = 0; i < g.cellCount(); ++i) {
    const int v = in.time_map.cells[static_cast<std::size_t>(i)];
    time_map.setValue(i, v < 0 ? 0.0 : std::min(100, v) / 100.0);
  }
  core::WavefrontPlanner planner(g, in.planner);
  s = planner.setMap(map);
  if (!s) return s;
  std::vector<std::uint8_t> free_cells;
  core::CoverageGoals::freeCells(map, &free_cells);
  core::CoverageGoals goals(g, in.goals);
  Figure3 out;
  auto n = goals.compute(time_map, free_cells.data(), planner.traversableMask(),
                         in.robots * in.goals.goals_per_robot, nullptr, 0, &out.goals);
  if (!n) return n.status();
  out.low_cells = cv::countNonZero(goals.lowReliabilityMask());
  out.skeleton_cells = cv::countNonZero(goals.skeleton());
  out.threshold = goals.lastThreshold();

  // Background, one pixel per cell, image row 0 = the grid's top row.
  const int w = g.width(), h = g.height();
  cv::Mat cells(h, w, CV_8UC3);
  for (int cy = 0; cy < h; ++cy) {
    for (int cx = 0; cx < w; ++cx) {
      const std::int64_t i = g.linear({cx, cy});
      cv::Vec3b c;
      const core::CellState st = map.state(i);
      if (st == core::CellState::kOccupied) {
        c = cv::Vec3b(150, 70, 30);  // obstacles: blue
      } else if (st == core::CellState::kUnknown) {
        c = cv::Vec3b(200, 200, 200);
      } else {
        const auto grey = static_cast<std::uint8_t>(
            std::lround(255.0 * (1.0 - std::clamp(time_map.value(i), 0.0, 1.0))));
        c = cv::Vec3b(grey, grey, grey);
      }
      cells.at<cv::Vec3b>(h - 1 - cy, cx) = c;
    }
  }
  cv::Mat a = cells.clone();
  const cv::Mat& skeleton = goals.skeleton();
  for (int cy = 0; cy < h; ++cy) {
    for (int cx = 0; cx < w; ++cx) {
      if (skeleton.at<std::uint8_t>(cy, cx)) a.at<cv::Vec3b>(h - 1 - cy, cx) = cv::Vec3b(0, 0, 230);
    }
  }
  const int pw = std::max(1, static_cast<int>(std::lround(w * in.scale)));
  const int ph = std::max(1, static_cast<int>(std::lround(h * in.scale)));
  cv::Mat pa, pb;
  cv::resize(a, pa, cv::Size(pw, ph), 0, 0, cv::INTER_NEAREST);
  cv::resize(cells, pb, cv::Size(pw, ph), 0, 0, cv::INTER_NEAREST);
  // Skeleton pixels thickened a little after scaling down, so they stay visible.
  if (in.scale < 1.0) {
    for (int cy = 0; cy < h; ++cy) {
      for (int cx = 0; cx < w; ++cx) {
        if (!skeleton.at<std::uint8_t>(cy, cx)) continue;
        cv::circle(
            pa,
            cv::Point(static_cast<int>(cx * in.scale), static_cast<int>((h - 1 - cy) * in.scale)),
            0, cv::Scalar(0, 0, 230), cv::FILLED);
      }
    }
  }
  const double px_per_m = in.scale / g.resolution();
  const cv::Scalar colours[] = {{30, 30, 220},  {40, 160, 40},  {200, 120, 20},
                                {160, 40, 160}, {20, 160, 200}, {90, 90, 20}};
  const int dot = std::max(4, static_cast<int>(std::lround(0.45 * px_per_m)));
  for (std::size_t k = 0; k < out.goals.size(); ++k) {
    const core::CoverageGoal& goal = out.goals[k];
    const cv::Point p(static_cast<int>(std::lround((goal.cell.cx + 0.5) * in.scale)),
                      static_cast<int>(std::lround((h - goal.cell.cy - 0.5) * in.scale)));
    const cv::Scalar c = colours[k % 6];
    cv::circle(pb, p, static_cast<int>(std::lround(in.goals.min_goal_separation_m * px_per_m)), c,
               1, cv::LINE_AA);
    cv::circle(pb, p, dot, c, cv::FILLED, cv::LINE_AA);
    char label[24];
    std::snprintf(label, sizeof(label), "%zu", k + 1);
    cv::putText(pb, label, p + cv::Point(dot + 2, -dot - 2), cv::FONT_HERSHEY_SIMPLEX, 0.6, c, 2,
                cv::LINE_AA);
  }
  // Two panels with captions, as in the paper.
  const int caption = 40, gap = 20;
  out.image = cv::Mat(ph + caption, 2 * pw + gap, CV_8UC3, cv::Scalar(255, 255, 255));
  pa.copyTo(out.image(cv::Rect(0, caption, pw, ph)));
  pb.copyTo(out.image(cv::Rect(pw + gap, caption, pw, ph)));
  char text[160];
  std::snprintf(text, sizeof(text), "(a) time-map, skeleton of T < %.2f (%lld cells)",
                out.threshold, static_cast<long long>(out.low_cells));
  cv::putText(out.image, text, cv::Point(5, 26), cv::FONT_HERSHEY_SIMPLEX, 0.55,
              cv::Scalar(20, 20, 20), 1, cv::LINE_AA);
  std::snprintf(text, sizeof(text), "(b) %zu goal points for %d robots, d_min %.1f m",
                out.goals.size(), in.robots, in.goals.min_goal_separation_m);
  cv::putText(out.image, text, cv::Point(pw + gap + 5, 26), cv::FONT_HERSHEY_SIMPLEX, 0.55,
              cv::Scalar(20, 20, 20), 1, cv::LINE_AA);
  return out;
}

}  // namespace deltamap::tools
