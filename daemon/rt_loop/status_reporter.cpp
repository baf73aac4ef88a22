#include "daemon/rt_loop/status_reporter.h"

#include <algorithm>
#include <cmath>

namespace deltamap::daemon {

StatusReporter::StatusReporter(int robot_id) {
  using T = deltamap::robot_status_t;
  message_.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
  message_.header.sender_id = robot_id;
  message_.active_goal_id = -1;
  message_.counter_name.reserve(static_cast<std::size_t>(T::MAX_COUNTERS));
  message_.counter_value.reserve(static_cast<std::size_t>(T::MAX_COUNTERS));
}

core::Result<int> StatusReporter::add(const std::string& name) {
  using T = deltamap::robot_status_t;
  if (name.empty() || name.size() > static_cast<std::size_t>(T::MAX_NAME_LENGTH)) {
    return core::invalidArgument("status counter '" + name + "': length not in 1..48");
  }
  for (char c : name) {
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '.')) {
      return core::invalidArgument("status counter '" + name + "': character outside [a-z0-9_.]");
    }
  }
  if (std::find(message_.counter_name.begin(), message_.counter_name.end(), name) !=
      message_.counter_name.end()) {
    return core::invalidArgument("status counter '" + name + "' registered twice");
  }
  if (message_.counter_count >= T::MAX_COUNTERS) {
    return core::outOfRange("status: more than 64 counters ('" + name + "')");
  }
  message_.counter_name.push_back(name);
  message_.counter_value.push_back(0);
  ++message_.counter_count;
  return static_cast<int>(message_.counter_count) - 1;
}

void StatusReporter::set(int slot, std::int64_t value) {
  message_.counter_value[static_cast<std::size_t>(slot)] = std::max<std::int64_t>(value, 0);
}

int StatusReporter::encode(std::int8_t mode, float change_score, std::int32_t scans_stored,
                           std::int64_t uptime_us, std::int64_t stamp_us, std::uint8_t* out,
                           std::size_t capacity) {
  message_.header.seq = seq_;
  message_.header.stamp_us = std::max<std::int64_t>(stamp_us, 0);
  message_.mode = mode;
  message_.change_score = std::isfinite(change_score) ? std::clamp(change_score, 0.0f, 1.0f) : 0.0f;
  message_.scans_stored = std::max<std::int32_t>(scans_stored, 0);
  message_.goal_queue_length = 0;
  message_.uptime_us = std::max<std::int64_t>(uptime_us, 0);
  const int size = message_.encode(out, 0, static_cast<int>(capacity));
  if (size >= 0) ++seq_;
  return size;
}

int encodePose(int robot_id, std::int64_t seq, std::int64_t stamp_us, double x_m, double y_m,
               double theta_rad, float match_quality, std::int8_t tracking_state, std::uint8_t* out,
               std::size_t capacity) {
  deltamap::pose_t m{};
  m.header.schema_version = deltamap::header_t::SCHEMA_VERSION;
  m.header.sender_id = robot_id;
  m.header.seq = seq;
  m.header.stamp_us = std::max<std::int64_t>(stamp_us, 0);
  m.x_m = x_m;
  m.y_m = y_m;
  m.theta_rad = theta_rad;
  m.match_quality = match_quality;
  m.tracking_state = tracking_state;
  return m.encode(out, 0, static_cast<int>(capacity));
}

}  // namespace deltamap::daemon
