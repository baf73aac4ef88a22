#include "hal/files/map_png.h"

#include <cmath>

#include "hal/files/file_io.h"
#include "hal/files/png_codec.h"
#include "hal/files/ros_map.h"

namespace deltamap::hal {
namespace {

constexpr std::uint8_t kUnknownGrey = 205;
constexpr std::uint8_t kFreeGrey = 254;
constexpr std::uint8_t kOccupiedGrey = 0;

RasterImage blankImage(const core::GridGeometry& g) {
  RasterImage image;
  image.width = g.width();
  image.height = g.height();
  image.channels = 1;
  image.pixels.resize(static_cast<std::size_t>(g.cellCount()));
  return image;
}

core::Status writePng(const std::string& png_path, const core::Result<RasterImage>& image) {
  if (!image)
    return core::Status(image.status().code(), png_path + ": " + image.status().message());
  core::Result<std::string> bytes = encodePng(*image);
  if (!bytes)
    return core::Status(bytes.status().code(), png_path + ": " + bytes.status().message());
  return writeFileAtomic(png_path, *bytes);
}

}  // namespace

core::Result<RasterImage> renderProbabilityGrid(const core::ProbabilityGrid& map) {
  core::Status valid = validateProbabilityGrid(map);
  if (!valid) return valid;
  RasterImage image = blankImage(map.geometry);
  const int w = image.width, h = image.height;
  for (int row = 0; row < h; ++row) {
    const std::int8_t* src = map.cells.data() + static_cast<std::size_t>(h - 1 - row) * w;
    std::uint8_t* dst = image.pixels.data() + static_cast<std::size_t>(row) * w;
    for (int col = 0; col < w; ++col) {
      const int v = src[col];
      dst[col] =
          v < 0 ? kUnknownGrey : static_cast<std::uint8_t>((kFreeGrey * (100 - v) + 50) / 100);
    }
  }
  return image;
}

core::Result<RasterImage> renderTriStateGrid(const core::TriStateGrid& grid) {
  const core::GridGeometry& g = grid.geometry;
  if (g.cellCount() <= 0 || static_cast<std::int64_t>(grid.cells.size()) != g.cellCount()) {
    return core::invalidArgument("tri-state grid has " + std::to_string(grid.cells.size()) +
                                 " cells but its geometry has " + std::to_string(g.cellCount()));
  }
  RasterImage image = blankImage(g);
  const int w = image.width, h = image.height;
  for (int row = 0; row < h; ++row) {
    const std::uint8_t* src = grid.cells.data() + static_cast<std::size_t>(h - 1 - row) * w;
    std::uint8_t* dst = image.pixels.data() + static_cast<std::size_t>(row) * w;
    for (int col = 0; col < w; ++col) {
      switch (static_cast<core::CellState>(src[col])) {
        case core::CellState::kFree:
          dst[col] = kFreeGrey;
          break;
        case core::CellState::kOccupied:
          dst[col] = kOccupiedGrey;
          break;
        case core::CellState::kUnknown:
          dst[col] = kUnknownGrey;
          break;
        default:
          return core::invalidArgument(
              "tri-state grid cell " +
              std::to_string(static_cast<std::size_t>(h - 1 - row) * w + col) + " has value " +
              std::to_string(src[col]));
      }
    }
  }
  return image;
}

RasterImage renderTimeMap(const core::TimeMap& time_map) {
  const core::GridGeometry& g = time_map.geometry();
  RasterImage image = blankImage(g);
  const int w = image.width, h = image.height;
  for (int row = 0; row < h; ++row) {
    std::uint8_t* dst = image.pixels.data() + static_cast<std::size_t>(row) * w;
    const std::int64_t base = static_cast<std::int64_t>(h - 1 - row) * w;
    for (int col = 0; col < w; ++col) {
      double v = time_map.value(base + col);
      if (!(v >= 0.0)) v = 0.0;
      if (v > 1.0) v = 1.0;
      dst[col] = static_cast<std::uint8_t>(std::lround(255.0 * (1.0 - v)));
    }
  }
  return image;
}

core::Status saveMapPng(const std::string& png_path, const core::ProbabilityGrid& map) {
  return writePng(png_path, renderProbabilityGrid(map));
}

core::Status saveTriStatePng(const std::string& png_path, const core::TriStateGrid& grid) {
  return writePng(png_path, renderTriStateGrid(grid));
}

core::Status saveTimeMapPng(const std::string& png_path, const core::TimeMap& time_map) {
  if (time_map.geometry().cellCount() <= 0) {
    return core::invalidArgument(png_path + ": time-map has no cells");
  }
  return writePng(png_path, renderTimeMap(time_map));
}

}  // namespace deltamap::hal
