#pragma once

// One fuzz iteration over the CARMEN line parser, shared by the libFuzzer target
// (tests/fuzz/carmen_line_fuzz.cpp) and the deterministic replay (tests/fuzz_replay): any line
// is either rejected with a message or parses to finite poses and a well-formed scan, and a
// parsed FLASER / ODOM record formats back to a line that parses to the same record shape.
// Aborts (DELTAMAP_CHECK) on any broken invariant.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/common/check.h"
#include "hal/carmen/carmen_log.h"

namespace deltamap::hal {

// Checks what a successful parse must give.
inline void checkCarmenRecord(const CarmenRecord& record) {
  DELTAMAP_CHECK(record.laser_pose.isFinite() && record.robot_pose.isFinite());
  DELTAMAP_CHECK(std::isfinite(record.timestamp_s));
  if (record.kind == CarmenRecord::Kind::kOdometry) {
    DELTAMAP_CHECK(std::isfinite(record.tv_mps) && std::isfinite(record.rv_radps));
    return;
  }
  const core::Scan& scan = record.scan;
  DELTAMAP_CHECK(scan.beam_count >= 1 && scan.beam_count <= core::kMaxBeams);
  DELTAMAP_CHECK(std::isfinite(scan.angle_min_rad) && std::isfinite(scan.angle_increment_rad));
  for (int i = 0; i < scan.beam_count; ++i) {
    DELTAMAP_CHECK(std::isfinite(scan.ranges_m[static_cast<std::size_t>(i)]));
    const std::uint8_t flag = scan.flags[static_cast<std::size_t>(i)];
    DELTAMAP_CHECK(flag == core::kBeamOk || flag == core::kBeamOverflow ||
                   flag == core::kBeamInvalid);
  }
}

inline void fuzzCarmenLine(const std::uint8_t* data, std::size_t size) {
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  const CarmenOptions options;
  CarmenRecord record;
  const core::Status status = parseCarmenLine(line, options, &record);
  if (!status.isOk()) {
    DELTAMAP_CHECK(status.code() == core::StatusCode::kNotFound ||
                   status.code() == core::StatusCode::kInvalidArgument);
    DELTAMAP_CHECK(!status.message().empty());
    return;
  }
  checkCarmenRecord(record);
  const std::string_view head = line.substr(std::min(line.find_first_not_of(" \t\r"), size), 7);
  const bool flaser = head == "FLASER " || head == "FLASER\t" || head == "FLASER\r";
  std::string again;
  if (record.kind == CarmenRecord::Kind::kOdometry) {
    again =
        formatCarmenOdomLine(record.robot_pose, record.tv_mps, record.rv_radps, record.timestamp_s);
  } else if (flaser) {
    again = formatFlaserLine(record.scan, record.laser_pose, record.robot_pose, record.timestamp_s);
  } else {
    return;  // ROBOTLASER1 has no writer (its field of view is not FLASER's 180°)
  }
  CarmenRecord back;
  DELTAMAP_CHECK(parseCarmenLine(again, options, &back).isOk());
  checkCarmenRecord(back);
  DELTAMAP_CHECK(back.kind == record.kind);
  DELTAMAP_CHECK(back.scan.beam_count == record.scan.beam_count);
}

}  // namespace deltamap::hal
