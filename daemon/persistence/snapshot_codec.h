#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "core/types/grid_geometry.h"
#include "core/types/pose2.h"
#include "core/types/status.h"
#include "core/types/time.h"

namespace deltamap::daemon {

// What a snapshot says besides its cells.
struct SnapshotHeader {
  std::int32_t robot_id = 0;
  std::int64_t sequence = 0;       // per robot, increasing: the newest snapshot has the largest
  core::TimestampUs stamp_us = 0;  // robot clock when the state was captured
  core::GridGeometry geometry;
  bool pose_valid = false;  // the tracker was tracking when the state was captured
  core::Pose2 T_map_robot;  // the pose estimate then
  core::Pose2
      T_odom_robot;  // the odometry pose then (resume: T_map_odom = T_map_robot ∘ T_odom_robot⁻¹)
};

// Snapshot file layout (little-endian, version 1):
//   0  char[8] "DMSNAP01"         8  u32 version (1)     12 u32 header bytes (128)
//   16 i32 robot id                20 u32 flags (bit 0: pose valid)
//   24 i64 sequence                32 i64 stamp_us
//   40 f64 origin x, y, yaw, resolution                  72 i32 width, height
//   80 f64 T_map_robot x, y, theta                       104 f64 T_odom_robot x, y, theta
//   128 i16 log-odds × n, then f32 time-map value × n (row-major, n = width × height)
//   end-4 u32 zlib crc32 of every byte before it
constexpr std::size_t kSnapshotHeaderBytes = 128;
constexpr std::uint32_t kSnapshotVersion = 1;

// Bytes of a snapshot of n cells.
constexpr std::size_t snapshotBytes(std::int64_t cells) {
  return kSnapshotHeaderBytes + 6 * static_cast<std::size_t>(cells) + 4;
}

// Encodes a snapshot into out (which must hold snapshotBytes(n) bytes; nothing is allocated).
// log_odds and time_stamps hold the geometry's cell count; the time-map is given as TimeMap
// keeps it (core/grid/time_map.h): per-cell stamps and the accumulator G, value =
// exp(G - stamp), written clamped to [0, 1] as f32.
void encodeSnapshot(const SnapshotHeader& header, const std::int16_t* log_odds,
                    const double* time_stamps, double accumulator, std::uint8_t* out);

// Reads the header of an encoded snapshot and checks the whole file before anything is
// trusted: size, magic, version, header size, crc32, geometry (finite, positive, at most
// max_cells cells), the byte count against the cell count, poses finite. kDataLoss for a torn,
// truncated or corrupt file, kInvalidArgument for a well-formed one outside the limits.
core::Status decodeSnapshotHeader(const std::uint8_t* data, std::size_t size,
                                  std::int64_t max_cells, SnapshotHeader* header);

// Copies the cells of a snapshot whose header decoded: log-odds clamped to
// [clamp_min, clamp_max], time values into [0, 1] (NaN → 0). The arrays hold the cell count.
void decodeSnapshotCells(const std::uint8_t* data, const SnapshotHeader& header,
                         std::int16_t clamp_min, std::int16_t clamp_max, std::int16_t* log_odds,
                         double* time_values);

}  // namespace deltamap::daemon
