#pragma once

// One fuzz iteration over the snapshot decoder (daemon/persistence/snapshot_codec.h), shared
// by the libFuzzer target (tests/fuzz/persistence_snapshot_fuzz.cpp) and the deterministic
// replay (tests/fuzz_replay). Any bytes are either refused (kDataLoss / kInvalidArgument) or
// give a header whose geometry, size and poses are within the limits and cells that decode
// into the clamp range and [0, 1]; a refusal never touches the cells. Aborts (DELTAMAP_CHECK)
// on a broken invariant.

#include <zlib.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/common/check.h"
#include "daemon/persistence/snapshot_codec.h"

namespace deltamap::daemon {

inline void fuzzSnapshotDecodeOnce(const std::uint8_t* data, std::size_t size) {
  constexpr std::int64_t kMaxCells = 1 << 16;
  SnapshotHeader header;
  const core::Status status = decodeSnapshotHeader(data, size, kMaxCells, &header);
  if (!status.isOk()) {
    DELTAMAP_CHECK(status.code() == core::StatusCode::kDataLoss ||
                   status.code() == core::StatusCode::kInvalidArgument);
    return;
  }
  const std::int64_t n = header.geometry.cellCount();
  DELTAMAP_CHECK(n > 0 && n <= kMaxCells);
  DELTAMAP_CHECK(size == snapshotBytes(n));
  DELTAMAP_CHECK(header.T_map_robot.isFinite() && header.T_odom_robot.isFinite());
  DELTAMAP_CHECK(header.sequence >= 0);
  std::vector<std::int16_t> log_odds(static_cast<std::size_t>(n));
  std::vector<double> times(static_cast<std::size_t>(n));
  decodeSnapshotCells(data, header, -500, 500, log_odds.data(), times.data());
  for (std::int64_t i = 0; i < n; ++i) {
    DELTAMAP_CHECK(log_odds[static_cast<std::size_t>(i)] >= -500 &&
                   log_odds[static_cast<std::size_t>(i)] <= 500);
    const double t = times[static_cast<std::size_t>(i)];
    DELTAMAP_CHECK(t >= 0.0 && t <= 1.0);
  }
}

// The bytes as they are, then with their last four bytes replaced by the crc32 of the rest, so
// mutations get past the checksum to the checks behind it.
inline void fuzzSnapshotDecode(const std::uint8_t* data, std::size_t size) {
  fuzzSnapshotDecodeOnce(data, size);
  if (size < 4) return;
  std::vector<std::uint8_t> fixed(data, data + size);
  const auto crc = static_cast<std::uint32_t>(
      crc32(crc32(0L, Z_NULL, 0), fixed.data(), static_cast<uInt>(size - 4)));
  for (int i = 0; i < 4; ++i) fixed[size - 4 + i] = static_cast<std::uint8_t>(crc >> (8 * i));
  fuzzSnapshotDecodeOnce(fixed.data(), fixed.size());
}

}  // namespace deltamap::daemon
