#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "core/types/status.h"
#include "deltamap/pose_t.hpp"
#include "deltamap/robot_status_t.hpp"

namespace deltamap::daemon {

// Builds a robot's robot_status_t (DELTAMAP_R<id>_STATUS) without allocating after start-up:
// counter names are registered once (add()), the message's vectors keep them, and each report
// only overwrites values and encodes into the caller's buffer. Counters are named
// [a-z0-9_.], at most 48 characters, at most 64 of them (robot_status_t's limits). Values that
// are levels rather than totals (CPU, RSS, the last job's verdict) carry the prefix "gauge."
// or "last_job.", since the message defines counters as growing.
class StatusReporter {
 public:
  explicit StatusReporter(int robot_id);

  // Start-up: registers a counter and returns its slot; kInvalidArgument for a bad or
  // duplicate name, kOutOfRange when the message is full.
  core::Result<int> add(const std::string& name);
  // Sets a slot's value (negative values are written as 0).
  void set(int slot, std::int64_t value);
  int count() const { return static_cast<int>(message_.counter_count); }
  const std::string& name(int slot) const { return message_.counter_name[slot]; }
  std::int64_t value(int slot) const { return message_.counter_value[slot]; }

  // Encodes a status message into out (capacity bytes); returns the size, or -1 when it does
  // not fit. seq is the next sequence number of the channel.
  int encode(std::int8_t mode, float change_score, std::int32_t scans_stored,
             std::int64_t uptime_us, std::int64_t stamp_us, std::uint8_t* out,
             std::size_t capacity);
  const deltamap::robot_status_t& message() const { return message_; }

 private:
  deltamap::robot_status_t message_{};
  std::int64_t seq_ = 0;
};

// Encodes a pose_t (DELTAMAP_R<id>_POSE) into out; returns the size or -1.
int encodePose(int robot_id, std::int64_t seq, std::int64_t stamp_us, double x_m, double y_m,
               double theta_rad, float match_quality, std::int8_t tracking_state, std::uint8_t* out,
               std::size_t capacity);

}  // namespace deltamap::daemon
