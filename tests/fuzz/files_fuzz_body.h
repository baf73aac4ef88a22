#pragma once

// Fuzz iterations over the map file parsers of hal/files, shared by the libFuzzer targets
// (tests/fuzz/files_*_fuzz.cpp) and the deterministic replay (tests/fuzz_replay): the ROS map
// YAML metadata parser, the PGM decoder and the PNG decoder. Every input is either rejected
// with a one-line message or decodes to a well-formed value that re-encodes and decodes to
// itself. Aborts (DELTAMAP_CHECK) on any broken invariant.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/common/check.h"
#include "hal/files/pgm_codec.h"
#include "hal/files/png_codec.h"
#include "hal/files/ros_map.h"

namespace deltamap::hal {

// Pixel limit the fuzzed decoders run with (keeps memory bounded).
constexpr std::int64_t kFuzzMaxPixels = 1 << 20;

// Checks a rejection: a non-empty message on one line.
inline void checkRejection(const core::Status& status) {
  DELTAMAP_CHECK(!status.isOk());
  DELTAMAP_CHECK(!status.message().empty());
  DELTAMAP_CHECK(status.message().find('\n') == std::string::npos);
}

// Checks a decoded image: positive size within the limit, pixel count matching.
inline void checkImage(const RasterImage& image) {
  DELTAMAP_CHECK(image.width > 0 && image.height > 0);
  DELTAMAP_CHECK(image.channels >= 1 && image.channels <= 4);
  const std::int64_t n = static_cast<std::int64_t>(image.width) * image.height;
  DELTAMAP_CHECK(n <= kFuzzMaxPixels);
  DELTAMAP_CHECK(static_cast<std::int64_t>(image.pixels.size()) == n * image.channels);
}

inline void fuzzRosMapYaml(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const core::Result<RosMapMetadata> meta = parseRosMapMetadata(text, "fuzz/map.yaml");
  if (!meta) {
    checkRejection(meta.status());
    DELTAMAP_CHECK(meta.status().message().rfind("fuzz/map.yaml", 0) == 0);
    return;
  }
  DELTAMAP_CHECK(!meta->image.empty());
  DELTAMAP_CHECK(std::isfinite(meta->resolution) && meta->resolution > 0.0);
  DELTAMAP_CHECK(meta->origin.isFinite());
  DELTAMAP_CHECK(meta->free_thresh >= 0.0 && meta->free_thresh < meta->occupied_thresh &&
                 meta->occupied_thresh <= 1.0);
  const core::Result<RosMapMode> mode = parseRosMapMode(rosMapModeName(meta->mode));
  DELTAMAP_CHECK(mode && *mode == meta->mode);
}

inline void fuzzPgm(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const core::Result<RasterImage> image = decodePgm(bytes, kFuzzMaxPixels);
  if (!image) {
    checkRejection(image.status());
    return;
  }
  checkImage(*image);
  DELTAMAP_CHECK(image->channels == 1);
  const core::Result<PgmHeader> header = parsePgmHeader(bytes);
  DELTAMAP_CHECK(header && header->width == image->width && header->height == image->height);
  DELTAMAP_CHECK(header->data_offset <= size);
  const core::Result<std::string> encoded = encodePgm(*image);
  DELTAMAP_CHECK(encoded.isOk());
  const core::Result<RasterImage> back = decodePgm(*encoded, kFuzzMaxPixels);
  DELTAMAP_CHECK(back && back->width == image->width && back->height == image->height &&
                 back->pixels == image->pixels);
}

// CRC-32 (PNG / zlib polynomial) of a byte range.
inline std::uint32_t fuzzCrc32(const std::uint8_t* p, std::size_t n) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) c = table[(c ^ p[i]) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

// Rewrites the CRC of every complete chunk after the PNG signature, so mutations reach the
// decoder instead of failing its CRC check.
inline void fixPngCrcs(std::string* png) {
  auto* p = reinterpret_cast<std::uint8_t*>(png->data());
  std::size_t at = 8;
  while (at + 12 <= png->size()) {
    const std::uint64_t length =
        static_cast<std::uint64_t>(p[at]) << 24 | p[at + 1] << 16 | p[at + 2] << 8 | p[at + 3];
    if (length > png->size() - at - 12) return;
    const std::uint32_t crc = fuzzCrc32(p + at + 4, 4 + length);
    const std::size_t crc_at = at + 8 + length;
    p[crc_at] = static_cast<std::uint8_t>(crc >> 24);
    p[crc_at + 1] = static_cast<std::uint8_t>(crc >> 16);
    p[crc_at + 2] = static_cast<std::uint8_t>(crc >> 8);
    p[crc_at + 3] = static_cast<std::uint8_t>(crc);
    at = crc_at + 4;
  }
}

// The first byte picks the mode: even = the rest as is; odd = the rest with the PNG signature
// put in front when missing and every chunk CRC corrected.
inline void fuzzPng(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return;
  std::string bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  if (data[0] & 1) {
    if (!looksLikePng(bytes)) bytes.insert(0, "\x89PNG\r\n\x1a\n", 8);
    fixPngCrcs(&bytes);
  }
  const core::Result<RasterImage> image = decodePng(bytes, kFuzzMaxPixels);
  if (!image) {
    checkRejection(image.status());
    return;
  }
  checkImage(*image);
  DELTAMAP_CHECK(image->channels != 2);
  const core::Result<std::string> encoded = encodePng(*image);
  DELTAMAP_CHECK(encoded.isOk());
  const core::Result<RasterImage> back = decodePng(*encoded, kFuzzMaxPixels);
  DELTAMAP_CHECK(back && back->width == image->width && back->height == image->height &&
                 back->channels == image->channels && back->pixels == image->pixels);
}

}  // namespace deltamap::hal
