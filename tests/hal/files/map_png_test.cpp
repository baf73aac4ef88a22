#include "hal/files/map_png.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <string>

#include "core/grid/time_map.h"
#include "tests/hal/files/temp_dir.h"

namespace deltamap::hal {
namespace {

core::GridGeometry geometry(int w, int h) {
  return *core::GridGeometry::create({0.0, 0.0, 0.0}, 0.1, w, h);
}

TEST(MapPngTest, ProbabilityGridIsOrientedLikeTheRosImage) {
  TempDir dir;
  core::ProbabilityGrid map;
  map.geometry = geometry(3, 2);
  // Grid row 0 (the origin, bottom of the picture): occupied, free, unknown; row 1: 50, -1, 0.
  map.cells = {100, 0, -1, 50, -1, 0};
  ASSERT_TRUE(saveMapPng(dir.file("m.png"), map).isOk());
  const cv::Mat image = cv::imread(dir.file("m.png"), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(image.empty());
  ASSERT_EQ(image.type(), CV_8UC1);
  ASSERT_EQ(image.cols, 3);
  ASSERT_EQ(image.rows, 2);
  // Image row 0 is the top, i.e. grid row 1.
  EXPECT_EQ(image.at<std::uint8_t>(0, 0), 127);  // 254 * 50 / 100
  EXPECT_EQ(image.at<std::uint8_t>(0, 1), 205);
  EXPECT_EQ(image.at<std::uint8_t>(0, 2), 254);
  EXPECT_EQ(image.at<std::uint8_t>(1, 0), 0);
  EXPECT_EQ(image.at<std::uint8_t>(1, 1), 254);
  EXPECT_EQ(image.at<std::uint8_t>(1, 2), 205);
}

TEST(MapPngTest, TriStateGridColours) {
  TempDir dir;
  core::TriStateGrid grid;
  grid.geometry = geometry(2, 2);
  grid.cells = {static_cast<std::uint8_t>(core::CellState::kOccupied),
                static_cast<std::uint8_t>(core::CellState::kFree),
                static_cast<std::uint8_t>(core::CellState::kUnknown),
                static_cast<std::uint8_t>(core::CellState::kFree)};
  ASSERT_TRUE(saveTriStatePng(dir.file("t.png"), grid).isOk());
  const cv::Mat image = cv::imread(dir.file("t.png"), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(image.type(), CV_8UC1);
  EXPECT_EQ(image.at<std::uint8_t>(0, 0), 205);
  EXPECT_EQ(image.at<std::uint8_t>(0, 1), 254);
  EXPECT_EQ(image.at<std::uint8_t>(1, 0), 0);
  EXPECT_EQ(image.at<std::uint8_t>(1, 1), 254);
}

TEST(MapPngTest, RefusesMalformedGridsWithoutWriting) {
  TempDir dir;
  core::TriStateGrid grid;
  grid.geometry = geometry(2, 2);
  grid.cells = {0, 1, 7, 2};
  core::Status s = saveTriStatePng(dir.file("t.png"), grid);
  EXPECT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("t.png"), std::string::npos);
  grid.cells.resize(3);
  EXPECT_FALSE(saveTriStatePng(dir.file("t.png"), grid).isOk());
  core::ProbabilityGrid map;
  map.geometry = geometry(2, 1);
  map.cells = {0, -2};
  EXPECT_FALSE(saveMapPng(dir.file("m.png"), map).isOk());
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(MapPngTest, TimeMapDarkIsReliableLightIsStale) {
  TempDir dir;
  core::TimeMapOptions options;
  options.forgetting_time_s = 100.0;
  options.initial_value = 0.0;
  core::TimeMap time_map(geometry(4, 3), options);
  time_map.touch(0);  // grid (0, 0): the bottom-left pixel
  time_map.step(10.0);
  time_map.touch(11);  // grid (3, 2): the top-right pixel, fresher
  ASSERT_TRUE(saveTimeMapPng(dir.file("tm.png"), time_map).isOk());
  const cv::Mat image = cv::imread(dir.file("tm.png"), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(image.type(), CV_8UC1);
  ASSERT_EQ(image.cols, 4);
  ASSERT_EQ(image.rows, 3);
  EXPECT_EQ(image.at<std::uint8_t>(0, 3), 0);  // value 1
  // value 1 - 10/100 = 0.9 → 255 * 0.1 = 25.5 → 26 (or 25 by rounding of the decay).
  EXPECT_NEAR(image.at<std::uint8_t>(2, 0), 25.5, 0.6);
  EXPECT_EQ(image.at<std::uint8_t>(1, 1), 255);  // never seen
}

}  // namespace
}  // namespace deltamap::hal
