#pragma once

#include <cstdint>
#include <vector>

namespace deltamap::hal {

// An 8-bit picture as image files hold it: row 0 is the TOP row, channels interleaved
// (1 grey, 2 grey + alpha, 3 RGB, 4 RGB + alpha).
struct RasterImage {
  int width = 0;
  int height = 0;
  int channels = 1;
  std::vector<std::uint8_t> pixels;  // width * height * channels bytes
};

}  // namespace deltamap::hal
