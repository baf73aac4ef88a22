#include "daemon/persistence/snapshot_codec.h"

#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>

namespace deltamap::daemon {
namespace {

constexpr char kMagic[8] = {'D', 'M', 'S', 'N', 'A', 'P', '0', '1'};
constexpr std::uint32_t kFlagPoseValid = 1u;

void putU32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
void putU64(std::uint8_t* p, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
void putF64(std::uint8_t* p, double v) {
  std::uint64_t u;
  std::memcpy(&u, &v, 8);
  putU64(p, u);
}
std::uint32_t getU32(const std::uint8_t* p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}
std::uint64_t getU64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}
double getF64(const std::uint8_t* p) {
  const std::uint64_t u = getU64(p);
  double v;
  std::memcpy(&v, &u, 8);
  return v;
}
void putPose(std::uint8_t* p, const core::Pose2& pose) {
  putF64(p, pose.x_m);
  putF64(p + 8, pose.y_m);
  putF64(p + 16, pose.theta_rad);
}
core::Pose2 getPose(const std::uint8_t* p) { return {getF64(p), getF64(p + 8), getF64(p + 16)}; }

std::uint32_t crcOf(const std::uint8_t* data, std::size_t size) {
  uLong crc = crc32(0L, Z_NULL, 0);
  // zlib takes uInt lengths: feed large buffers in pieces.
  while (size > 0) {
    const uInt piece = static_cast<uInt>(std::min<std::size_t>(size, 1u << 30));
    crc = crc32(crc, data, piece);
    data += piece;
    size -= piece;
  }
  return static_cast<std::uint32_t>(crc);
}

}  // namespace

void encodeSnapshot(const SnapshotHeader& h, const std::int16_t* log_odds,
                    const double* time_stamps, double accumulator, std::uint8_t* out) {
  const std::int64_t n = h.geometry.cellCount();
  std::memset(out, 0, kSnapshotHeaderBytes);
  std::memcpy(out, kMagic, 8);
  putU32(out + 8, kSnapshotVersion);
  putU32(out + 12, static_cast<std::uint32_t>(kSnapshotHeaderBytes));
  putU32(out + 16, static_cast<std::uint32_t>(h.robot_id));
  putU32(out + 20, h.pose_valid ? kFlagPoseValid : 0u);
  putU64(out + 24, static_cast<std::uint64_t>(h.sequence));
  putU64(out + 32, static_cast<std::uint64_t>(h.stamp_us));
  putPose(out + 40, h.geometry.origin());
  putF64(out + 64, h.geometry.resolution());
  putU32(out + 72, static_cast<std::uint32_t>(h.geometry.width()));
  putU32(out + 76, static_cast<std::uint32_t>(h.geometry.height()));
  putPose(out + 80, h.T_map_robot);
  putPose(out + 104, h.T_odom_robot);
  std::uint8_t* cells = out + kSnapshotHeaderBytes;
  for (std::int64_t i = 0; i < n; ++i) {
    const auto v = static_cast<std::uint16_t>(log_odds[i]);
    cells[2 * i] = static_cast<std::uint8_t>(v);
    cells[2 * i + 1] = static_cast<std::uint8_t>(v >> 8);
  }
  std::uint8_t* times = cells + 2 * n;
  for (std::int64_t i = 0; i < n; ++i) {
    const double value = std::exp(accumulator - time_stamps[i]);
    const float t = value > 0.0 ? (value < 1.0 ? static_cast<float>(value) : 1.0f) : 0.0f;
    std::uint32_t u;
    std::memcpy(&u, &t, 4);
    putU32(times + 4 * i, u);
  }
  const std::size_t body = snapshotBytes(n) - 4;
  putU32(out + body, crcOf(out, body));
}

core::Status decodeSnapshotHeader(const std::uint8_t* data, std::size_t size,
                                  std::int64_t max_cells, SnapshotHeader* header) {
  if (data == nullptr || size < kSnapshotHeaderBytes + 4) {
    return core::dataLoss("snapshot: truncated (" + std::to_string(size) + " bytes)");
  }
  if (std::memcmp(data, kMagic, 8) != 0) return core::dataLoss("snapshot: bad magic");
  if (getU32(data + 8) != kSnapshotVersion) {
    return core::invalidArgument("snapshot: version " + std::to_string(getU32(data + 8)) +
                                 " (expected " + std::to_string(kSnapshotVersion) + ")");
  }
  if (getU32(data + 12) != kSnapshotHeaderBytes) return core::dataLoss("snapshot: bad header size");
  const auto width = static_cast<std::int32_t>(getU32(data + 72));
  const auto height = static_cast<std::int32_t>(getU32(data + 76));
  if (width <= 0 || height <= 0 ||
      static_cast<std::int64_t>(width) * static_cast<std::int64_t>(height) > max_cells) {
    return core::dataLoss("snapshot: bad size " + std::to_string(width) + "x" +
                          std::to_string(height));
  }
  const std::int64_t n = static_cast<std::int64_t>(width) * height;
  if (size != snapshotBytes(n)) {
    return core::dataLoss("snapshot: " + std::to_string(size) + " bytes, expected " +
                          std::to_string(snapshotBytes(n)) + " (torn or truncated)");
  }
  if (crcOf(data, size - 4) != getU32(data + size - 4)) {
    return core::dataLoss("snapshot: crc32 mismatch (corrupt)");
  }
  auto geometry =
      core::GridGeometry::create(getPose(data + 40), getF64(data + 64), width, height, max_cells);
  if (!geometry.isOk()) {
    return core::invalidArgument("snapshot: geometry: " + geometry.status().message());
  }
  SnapshotHeader h;
  h.robot_id = static_cast<std::int32_t>(getU32(data + 16));
  h.pose_valid = (getU32(data + 20) & kFlagPoseValid) != 0;
  h.sequence = static_cast<std::int64_t>(getU64(data + 24));
  h.stamp_us = static_cast<core::TimestampUs>(getU64(data + 32));
  h.geometry = *geometry;
  h.T_map_robot = getPose(data + 80);
  h.T_odom_robot = getPose(data + 104);
  if (!h.T_map_robot.isFinite() || !h.T_odom_robot.isFinite()) {
    return core::invalidArgument("snapshot: non-finite pose");
  }
  if (h.sequence < 0) return core::invalidArgument("snapshot: negative sequence");
  *header = h;
  return core::Status::ok();
}

void decodeSnapshotCells(const std::uint8_t* data, const SnapshotHeader& header,
                         std::int16_t clamp_min, std::int16_t clamp_max, std::int16_t* log_odds,
                         double* time_values) {
  const std::int64_t n = header.geometry.cellCount();
  const std::uint8_t* cells = data + kSnapshotHeaderBytes;
  for (std::int64_t i = 0; i < n; ++i) {
    const auto v = static_cast<std::int16_t>(static_cast<std::uint16_t>(cells[2 * i]) |
                                             (static_cast<std::uint16_t>(cells[2 * i + 1]) << 8));
    log_odds[i] = std::clamp(v, clamp_min, clamp_max);
  }
  const std::uint8_t* times = cells + 2 * n;
  for (std::int64_t i = 0; i < n; ++i) {
    const std::uint32_t u = getU32(times + 4 * i);
    float t;
    std::memcpy(&t, &u, 4);
    time_values[i] = t > 0.0f ? (t < 1.0f ? t : 1.0) : 0.0;
  }
}

}  // namespace deltamap::daemon
