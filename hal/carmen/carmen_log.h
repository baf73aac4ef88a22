#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "core/types/pose2.h"
#include "core/types/scan.h"
#include "core/types/status.h"

namespace deltamap::hal {

// How CARMEN laser lines are turned into scans.
struct CarmenOptions {
  // Readings at or beyond this are "no return" (SICK logs use ~81.9 m, Radish logs 50 m).
  double range_max_m = 50.0;
  double range_min_m = 0.0;
  // Timestamps that step backwards are clamped to the previous time and counted (real logs have
  // them: intel.gfs.log steps back by up to 0.9 s and has ODOM lines stamped 0). Steps back by
  // more than this are counted separately as discontinuities.
  double max_backwards_step_s = 5.0;
  core::Status validate() const;
};

// One record of a CARMEN log.
struct CarmenRecord {
  enum class Kind { kLaser, kOdometry };
  Kind kind = Kind::kOdometry;
  double timestamp_s = 0.0;  // the record's own timestamp (not the logger's)
  core::Pose2 laser_pose;    // FLASER x y theta / ROBOTLASER1 laser pose (world frame)
  core::Pose2 robot_pose;    // FLASER odom_x.. / ROBOTLASER1 robot pose / ODOM x y theta
  double tv_mps = 0.0;       // ODOM tv
  double rv_radps = 0.0;     // ODOM rv
  core::Scan scan;           // laser records only; stamp_us = timestamp_s * 1e6
};

// Parses one line. Returns kNotFound for lines that carry no record we use (comments, PARAM,
// NEFF, SYNC, ...), kInvalidArgument with a reason for malformed FLASER / ROBOTLASER1 / ODOM
// lines (wrong field count, non-numbers, NaN, more than kMaxBeams readings). Pure.
core::Status parseCarmenLine(std::string_view line, const CarmenOptions& options,
                             CarmenRecord* record);

// Formats an old-style FLASER line: beams without a return are written as range_max_m (as
// CARMEN does), invalid or dazzled beams as 0 (parsed back as invalid). The scan must span 180°
// as FLASER assumes.
std::string formatFlaserLine(const core::Scan& scan, const core::Pose2& laser_pose,
                             const core::Pose2& robot_pose, double timestamp_s);
// Formats an ODOM line.
std::string formatCarmenOdomLine(const core::Pose2& pose, double tv_mps, double rv_radps,
                                 double timestamp_s);

// Reads a CARMEN log (plain or gzip-compressed) record by record. Errors name file and line.
class CarmenLogReader {
 public:
  static core::Result<std::unique_ptr<CarmenLogReader>> open(const std::string& path,
                                                             const CarmenOptions& options);
  ~CarmenLogReader();

  // Next record; kNotFound at the end of the file; malformed lines are errors (the caller may
  // continue: the reader has moved past the line).
  core::Status next(CarmenRecord* record);

  std::int64_t lineNumber() const { return line_number_; }
  std::int64_t clampedTimestamps() const { return clamped_timestamps_; }
  std::int64_t discontinuities() const { return large_backwards_steps_; }

 private:
  CarmenLogReader() = default;
  bool readLine(std::string* line);

  std::string path_;
  CarmenOptions options_;
  void* gz_ = nullptr;  // gzFile (zlib reads plain files transparently)
  std::int64_t line_number_ = 0;
  double last_timestamp_s_ = -1e300;
  std::int64_t clamped_timestamps_ = 0;
  std::int64_t large_backwards_steps_ = 0;
};

}  // namespace deltamap::hal
