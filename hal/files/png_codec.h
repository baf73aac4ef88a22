#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "core/types/status.h"
#include "hal/files/raster_image.h"

namespace deltamap::hal {

// True when the bytes start with the 8-byte PNG signature.
bool looksLikePng(std::string_view bytes);

// Decodes an 8-bit (or lower bit depth) PNG into a 1, 3 or 4 channel image (grey, RGB, RGBA;
// grey + alpha comes back as RGBA). The size in the IHDR chunk is checked against max_pixels
// before anything is decoded; 16-bit PNGs are refused.
core::Result<RasterImage> decodePng(std::string_view bytes, std::int64_t max_pixels);

// Encodes a 1, 2, 3 or 4 channel image as an 8-bit PNG (2 channels are written as RGBA).
core::Result<std::string> encodePng(const RasterImage& image);

}  // namespace deltamap::hal
