#pragma once

// Valid encoded deltamap LCM messages, each prefixed with the fuzz selector byte of
// tests/fuzz/lcm_checked_decode_fuzz_body.h (type index, hash not prepended), as seeds.

#include <cstdint>
#include <type_traits>
#include <vector>

#include "hal/lcm/checked_decode.h"

namespace deltamap::fuzz_replay {

template <typename T>
void fillHeaderAndGeometry(T* msg) {
  msg->header.schema_version = deltamap::header_t::SCHEMA_VERSION;
  msg->header.sender_id = 3;
  msg->header.seq = 7;
  msg->header.stamp_us = 123456;
  if constexpr (std::is_same_v<T, deltamap::map_tiles_t> ||
                std::is_same_v<T, deltamap::tile_digest_t>) {
    msg->geometry.resolution_m = 0.05;
    msg->geometry.width_cells = 100;
    msg->geometry.height_cells = 70;
  }
}

template <typename T>
std::vector<std::uint8_t> encodeSeed(int type, T msg) {
  fillHeaderAndGeometry(&msg);
  std::vector<std::uint8_t> out(1 + static_cast<std::size_t>(msg.getEncodedSize()));
  out[0] = static_cast<std::uint8_t>(type);
  msg.encode(out.data() + 1, 0, msg.getEncodedSize());
  return out;
}

// One seed per message type, in the selector's order.
inline std::vector<std::vector<std::uint8_t>> lcmSeeds() {
  std::vector<std::vector<std::uint8_t>> seeds;
  seeds.push_back(encodeSeed(0, deltamap::map_tiles_t()));
  deltamap::tile_digest_t digest{};
  digest.total_tiles = 12;
  digest.first_tile = 2;
  digest.entry_count = 3;
  digest.versions = {1, 0, 5};
  seeds.push_back(encodeSeed(1, digest));
  seeds.push_back(encodeSeed(2, deltamap::tile_request_t()));
  deltamap::pose_t pose{};
  pose.x_m = 1.5;
  pose.theta_rad = -0.5;
  pose.match_quality = 0.8f;
  pose.tracking_state = deltamap::pose_t::TRACKING_OK;
  seeds.push_back(encodeSeed(3, pose));
  deltamap::laser_scan_t scan{};
  scan.angle_min_rad = -1.5;
  scan.angle_increment_rad = 0.01;
  scan.range_min_m = 0.1f;
  scan.range_max_m = 50.0f;
  scan.beam_count = 4;
  scan.ranges_m = {1.0f, 2.0f, 49.0f, 0.0f};
  scan.flags = {0, 0, 0, 1};
  seeds.push_back(encodeSeed(4, scan));
  seeds.push_back(encodeSeed(5, deltamap::odometry_t()));
  seeds.push_back(encodeSeed(6, deltamap::velocity_command_t()));
  seeds.push_back(encodeSeed(7, deltamap::sim_clock_t()));
  deltamap::robot_status_t status{};
  status.active_goal_id = -1;
  status.counter_count = 2;
  status.counter_name = {"scans", "tiles.sent"};
  status.counter_value = {10, 2};
  seeds.push_back(encodeSeed(8, status));
  seeds.push_back(encodeSeed(9, deltamap::auction_call_t()));
  seeds.push_back(encodeSeed(10, deltamap::bid_t()));
  seeds.push_back(encodeSeed(11, deltamap::award_t()));
  seeds.push_back(encodeSeed(12, deltamap::award_ack_t()));
  seeds.push_back(encodeSeed(13, deltamap::goal_t()));
  return seeds;
}

}  // namespace deltamap::fuzz_replay
