#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/types/status.h"
#include "hal/files/raster_image.h"

namespace deltamap::hal {

// The two PGM flavours map_server reads: P5 (binary) and P2 (ASCII).
enum class PgmFormat { kBinary, kAscii };

// What a PGM header says: format, size, maximum grey value and where the pixel data starts.
struct PgmHeader {
  PgmFormat format = PgmFormat::kBinary;
  int width = 0;
  int height = 0;
  int max_value = 255;          // 1..255 (16-bit PGMs are refused)
  std::size_t data_offset = 0;  // first byte of pixel data
};

// Parses the header at the start of a PGM file ("P5"/"P2", width, height, maxval, with '#'
// comments between fields). Needs only the header bytes; errors are one line, no file name.
core::Result<PgmHeader> parsePgmHeader(std::string_view bytes);

// Decodes a whole PGM file into a one-channel image (row 0 = top). Grey values are rescaled
// to 0..255 when maxval < 255. Refuses images of more than max_pixels pixels before
// allocating, P5 data whose length differs from width*height, values above maxval, and P2
// data with too few or too many values.
core::Result<RasterImage> decodePgm(std::string_view bytes, std::int64_t max_pixels);

// Encodes a one-channel image as a binary P5 PGM with maxval 255.
core::Result<std::string> encodePgm(const RasterImage& image);

}  // namespace deltamap::hal
