// tools/deltamap_coverage: the paper's Fig. 3 rendered from a map and a time-map.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "tools/deltamap_coverage/figure3.h"

namespace deltamap::tools {
namespace {

// A 20 x 20 m room (0.05 m cells) with a 6 x 6 m block in the middle; the time-map (value x
// 100, as deltamap-sim saves it) is fresh except the strip y > 15 m.
Figure3Inputs makeInputs() {
  Figure3Inputs in;
  const core::GridGeometry g = core::GridGeometry::create({}, 0.05, 400, 400).value();
  in.map.geometry = g;
  in.time_map.geometry = g;
  in.map.cells.assign(400 * 400, 0);
  in.time_map.cells.assign(400 * 400, 100);
  for (int cy = 0; cy < 400; ++cy) {
    for (int cx = 0; cx < 400; ++cx) {
      const std::size_t i = static_cast<std::size_t>(cy) * 400 + cx;
      const bool wall = cx < 2 || cy < 2 || cx >= 398 || cy >= 398;
      const bool block = cx >= 140 && cx < 260 && cy >= 140 && cy < 260;
      if (wall || block) in.map.cells[i] = 100;
      if (cy * 0.05 > 15.0) in.time_map.cells[i] = 5;
    }
  }
  return in;
}

TEST(Figure3Test, GoalsLieInTheStaleStripAndThePanelsAreDrawn) {
  const Figure3Inputs in = makeInputs();
  auto fig = renderFigure3(in);
  ASSERT_TRUE(fig.isOk()) << fig.status().toString();
  ASSERT_EQ(fig->goals.size(), 3u);
  for (const core::CoverageGoal& g : fig->goals) {
    EXPECT_GT(g.y_m, 15.0);
    EXPECT_NEAR(g.reliability, 0.05, 1e-6);
  }
  EXPECT_GT(fig->low_cells, 300 * 90);
  EXPECT_GT(fig->skeleton_cells, 200);
  EXPECT_EQ(fig->image.cols, 2 * 400 + 20);
  EXPECT_EQ(fig->image.rows, 400 + 40);
  // Panel (a) shows skeleton pixels in red (BGR 0, 0, 230) somewhere in the top strip.
  int red = 0;
  for (int y = 40; y < 40 + 100; ++y) {
    for (int x = 0; x < 400; ++x) {
      const cv::Vec3b p = fig->image.at<cv::Vec3b>(y, x);
      if (p[0] == 0 && p[1] == 0 && p[2] == 230) ++red;
    }
  }
  EXPECT_GT(red, 100);
}

TEST(Figure3Test, RefusesMismatchedGridsAndBadOptions) {
  Figure3Inputs in = makeInputs();
  in.time_map.geometry = core::GridGeometry::create({}, 0.05, 10, 10).value();
  EXPECT_FALSE(renderFigure3(in).isOk());
  in = makeInputs();
  in.robots = 0;
  EXPECT_FALSE(renderFigure3(in).isOk());
  in = makeInputs();
  in.goals.reliability_threshold = 2.0;
  EXPECT_FALSE(renderFigure3(in).isOk());
}

}  // namespace
}  // namespace deltamap::tools
