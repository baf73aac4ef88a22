#include "hal/lcm/conversions.h"

#include <algorithm>

namespace deltamap::hal {

void scanToMessage(const core::Scan& scan, deltamap::laser_scan_t* msg) {
  const int n = std::clamp(scan.beam_count, 0, core::kMaxBeams);
  msg->header.stamp_us = scan.stamp_us;
  msg->angle_min_rad = scan.angle_min_rad;
  msg->angle_increment_rad = scan.angle_increment_rad;
  msg->range_min_m = static_cast<float>(scan.range_min_m);
  msg->range_max_m = static_cast<float>(scan.range_max_m);
  msg->beam_count = static_cast<std::int16_t>(n);
  msg->ranges_m.assign(scan.ranges_m.begin(), scan.ranges_m.begin() + n);
  msg->flags.assign(scan.flags.begin(), scan.flags.begin() + n);
}

void messageToScan(const deltamap::laser_scan_t& msg, core::Scan* scan) {
  const int n = std::clamp<int>(msg.beam_count, 0, core::kMaxBeams);
  scan->stamp_us = msg.header.stamp_us;
  scan->angle_min_rad = msg.angle_min_rad;
  scan->angle_increment_rad = msg.angle_increment_rad;
  scan->range_min_m = msg.range_min_m;
  scan->range_max_m = msg.range_max_m;
  scan->beam_count = n;
  std::copy(msg.ranges_m.begin(), msg.ranges_m.begin() + n, scan->ranges_m.begin());
  std::copy(msg.flags.begin(), msg.flags.begin() + n, scan->flags.begin());
  std::fill(scan->ranges_m.begin() + n, scan->ranges_m.end(), 0.0f);
  std::fill(scan->flags.begin() + n, scan->flags.end(), std::uint8_t{0});
}

void odometryToMessage(const core::Odometry& odometry, const BaseStatus& status,
                       deltamap::odometry_t* msg) {
  msg->header.stamp_us = odometry.stamp_us;
  msg->x_m = odometry.pose.x_m;
  msg->y_m = odometry.pose.y_m;
  msg->theta_rad = odometry.pose.theta_rad;
  msg->v_mps = odometry.v_mps;
  msg->w_radps = odometry.w_radps;
  msg->motors_enabled = status.motors_enabled;
  msg->left_stall = status.left_stall;
  msg->right_stall = status.right_stall;
  msg->bumpers = static_cast<std::int16_t>(status.bumpers);
  msg->battery_v = static_cast<float>(status.battery_v);
}

void messageToOdometry(const deltamap::odometry_t& msg, core::Odometry* odometry,
                       BaseStatus* status) {
  odometry->stamp_us = msg.header.stamp_us;
  odometry->pose = {msg.x_m, msg.y_m, msg.theta_rad};
  odometry->v_mps = msg.v_mps;
  odometry->w_radps = msg.w_radps;
  status->motors_enabled = msg.motors_enabled;
  status->left_stall = msg.left_stall;
  status->right_stall = msg.right_stall;
  status->bumpers = static_cast<std::uint16_t>(msg.bumpers);
  status->battery_v = msg.battery_v;
  status->connected = true;
}

}  // namespace deltamap::hal
