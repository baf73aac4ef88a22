#pragma once

#include <cstdint>
#include <string>

#include "deltamap/auction_call_t.hpp"
#include "deltamap/award_ack_t.hpp"
#include "deltamap/award_t.hpp"
#include "deltamap/bid_t.hpp"
#include "deltamap/goal_t.hpp"
#include "deltamap/header_t.hpp"
#include "deltamap/laser_scan_t.hpp"
#include "deltamap/map_geometry_t.hpp"
#include "deltamap/map_tiles_t.hpp"
#include "deltamap/odometry_t.hpp"
#include "deltamap/pose_t.hpp"
#include "deltamap/robot_status_t.hpp"
#include "deltamap/sim_clock_t.hpp"
#include "deltamap/tile_digest_t.hpp"
#include "deltamap/tile_request_t.hpp"
#include "deltamap/velocity_command_t.hpp"

// Deterministic, valid, maximum-content sample of every deltamap message (every array at its
// declared maximum), shared by the lcmtypes and hal/lcm tests and the sample writer.
namespace deltamap::testing {

inline deltamap::header_t sampleHeader(std::int32_t sender_id, std::int64_t seq) {
  deltamap::header_t h{};
  h.schema_version = deltamap::header_t::SCHEMA_VERSION;
  h.sender_id = sender_id;
  h.seq = seq;
  h.stamp_us = 1234567890123LL + seq;
  return h;
}

inline deltamap::map_geometry_t sampleGeometry() {
  deltamap::map_geometry_t g{};
  g.origin_x_m = -12.5;
  g.origin_y_m = 3.25;
  g.origin_yaw_rad = 0.125;
  g.resolution_m = 0.05;
  g.width_cells = 400;  // 13 x 10 tiles; the last column and row are partial (16 cells)
  g.height_cells = 304;
  return g;
}

// One full 32x32 raw tile: the largest tile message.
inline deltamap::map_tiles_t sampleMapTiles() {
  using T = deltamap::map_tiles_t;
  T m{};
  m.header = sampleHeader(3, 41);
  m.geometry = sampleGeometry();
  m.tracking_state = T::TRACKING_OK;
  m.match_quality = 0.75f;
  m.tile_count = 1;
  m.tile_x = {2};
  m.tile_y = {5};
  m.width_cells = {32};
  m.height_cells = {32};
  m.version = {17};
  m.raw_crc32 = {static_cast<std::int32_t>(0x89abcdefu)};
  m.encoding = {T::ENCODING_RAW};
  const int cells = 32 * 32;
  m.payload_size = {static_cast<std::int16_t>(cells / 4 + cells)};
  m.payload_bytes = m.payload_size[0];
  m.payload.assign(m.payload_bytes, 0);
  for (int k = 0; k < cells; ++k) {
    const int code = (k * 7 + k / 32) % 3;  // unknown, free, occupied
    m.payload[k / 4] = static_cast<std::uint8_t>(m.payload[k / 4] | code << (2 * (k % 4)));
    m.payload[cells / 4 + k] = static_cast<std::uint8_t>((k * 37) & 0xff);
  }
  return m;
}

inline deltamap::tile_digest_t sampleTileDigest() {
  using T = deltamap::tile_digest_t;
  T m{};
  m.header = sampleHeader(3, 7);
  m.geometry = sampleGeometry();
  m.geometry.width_cells = 1024;  // 32 x 32 = 1024 tiles
  m.geometry.height_cells = 1024;
  m.total_tiles = 1024;
  m.first_tile = 640;
  m.entry_count = T::MAX_ENTRIES;
  for (int i = 0; i < m.entry_count; ++i) m.versions.push_back(i % 5 == 0 ? 0 : i * 3);
  return m;
}

inline deltamap::tile_request_t sampleTileRequest() {
  using T = deltamap::tile_request_t;
  T m{};
  m.header = sampleHeader(4, 2);
  m.target_id = 3;
  m.tile_count = T::MAX_TILES;
  for (int i = 0; i < m.tile_count; ++i) m.tile_index.push_back(640 + 2 * i);
  return m;
}

inline deltamap::pose_t samplePose() {
  deltamap::pose_t m{};
  m.header = sampleHeader(3, 100);
  m.x_m = 10.5;
  m.y_m = -4.25;
  m.theta_rad = -3.0;
  m.match_quality = 0.875f;
  m.tracking_state = deltamap::pose_t::TRACKING_OK;
  return m;
}

inline deltamap::laser_scan_t sampleLaserScan(std::int32_t sender_id = 3, std::int64_t seq = 55) {
  using T = deltamap::laser_scan_t;
  T m{};
  m.header = sampleHeader(sender_id, seq);
  m.angle_min_rad = -1.5707963267948966 + 0.6981317007977318;  // -50 deg
  m.angle_increment_rad = 0.004363323129985824;                // 0.25 deg
  m.range_min_m = 0.0f;
  m.range_max_m = 8.0f;
  m.beam_count = T::MAX_BEAMS;
  for (int i = 0; i < m.beam_count; ++i) {
    const bool overflow = i % 50 == 7;
    m.ranges_m.push_back(overflow ? 8.0f : 0.5f + 0.01f * static_cast<float>(i));
    m.flags.push_back(overflow ? T::FLAG_OVERFLOW : (i % 97 == 3 ? T::FLAG_DAZZLE : T::FLAG_OK));
  }
  return m;
}

inline deltamap::odometry_t sampleOdometry(std::int32_t sender_id = 3, std::int64_t seq = 9) {
  deltamap::odometry_t m{};
  m.header = sampleHeader(sender_id, seq);
  m.x_m = 1.25;
  m.y_m = 2.5;
  m.theta_rad = 0.75;
  m.v_mps = 0.4;
  m.w_radps = -0.2;
  m.motors_enabled = true;
  m.left_stall = false;
  m.right_stall = true;
  m.bumpers = 0x0102;
  m.battery_v = 12.5f;
  return m;
}

inline deltamap::velocity_command_t sampleVelocityCommand() {
  deltamap::velocity_command_t m{};
  m.header = sampleHeader(3, 12);
  m.target_id = 3;
  m.v_mps = 0.3;
  m.w_radps = 0.1;
  m.timeout_ms = 500;
  m.enable_motors = true;
  return m;
}

inline deltamap::sim_clock_t sampleSimClock(std::int64_t sim_time_us = 5000000,
                                            std::int64_t seq = 50) {
  deltamap::sim_clock_t m{};
  m.header = sampleHeader(deltamap::header_t::WORLD_SERVER_ID, seq);
  m.header.stamp_us = sim_time_us;
  m.sim_time_us = sim_time_us;
  m.real_time_factor = 4.0f;
  m.paused = false;
  return m;
}

inline deltamap::robot_status_t sampleRobotStatus() {
  using T = deltamap::robot_status_t;
  T m{};
  m.header = sampleHeader(3, 60);
  m.mode = T::MODE_STORING;
  m.change_score = 0.375f;
  m.scans_stored = 42;
  m.active_goal_id = 7;
  m.goal_queue_length = 2;
  m.uptime_us = 60000000;
  m.counter_count = T::MAX_COUNTERS;
  for (int i = 0; i < m.counter_count; ++i) {
    std::string name = "transport.decode_failures_" + std::to_string(i);
    name.resize(T::MAX_NAME_LENGTH, 'x');
    m.counter_name.push_back(name);
    m.counter_value.push_back(1000LL * i);
  }
  return m;
}

inline deltamap::auction_call_t sampleAuctionCall() {
  deltamap::auction_call_t m{};
  m.header = sampleHeader(1, 20);
  m.auction_id = 300;
  m.goal_id = 12;
  m.goal_x_m = 8.5;
  m.goal_y_m = -2.0;
  m.bid_timeout_ms = 400;
  m.round = 1;
  return m;
}

inline deltamap::bid_t sampleBid() {
  deltamap::bid_t m{};
  m.header = sampleHeader(2, 21);
  m.auctioneer_id = 1;
  m.auction_id = 300;
  m.goal_id = 12;
  m.cost_m = 14.75;
  return m;
}

inline deltamap::award_t sampleAward() {
  deltamap::award_t m{};
  m.header = sampleHeader(1, 22);
  m.auction_id = 300;
  m.goal_id = 12;
  m.goal_x_m = 8.5;
  m.goal_y_m = -2.0;
  m.winner_id = 2;
  m.winning_cost_m = 14.75;
  m.ack_timeout_ms = 800;
  return m;
}

inline deltamap::award_ack_t sampleAwardAck() {
  deltamap::award_ack_t m{};
  m.header = sampleHeader(2, 23);
  m.auctioneer_id = 1;
  m.auction_id = 300;
  m.goal_id = 12;
  m.accepted = true;
  return m;
}

inline deltamap::goal_t sampleGoal() {
  deltamap::goal_t m{};
  m.header = sampleHeader(deltamap::header_t::OPERATOR_ID, 4);
  m.robot_id = 2;
  m.owner_id = deltamap::header_t::OPERATOR_ID;
  m.goal_id = 5;
  m.x_m = 3.0;
  m.y_m = 4.0;
  m.source = deltamap::goal_t::SOURCE_OPERATOR;
  m.state = deltamap::goal_t::STATE_ASSIGNED;
  return m;
}

// Calls f(name, message) for one sample of every top-level type.
template <typename F>
void forEachSample(F&& f) {
  f("map_tiles_t", sampleMapTiles());
  f("tile_digest_t", sampleTileDigest());
  f("tile_request_t", sampleTileRequest());
  f("pose_t", samplePose());
  f("laser_scan_t", sampleLaserScan());
  f("odometry_t", sampleOdometry());
  f("velocity_command_t", sampleVelocityCommand());
  f("sim_clock_t", sampleSimClock());
  f("robot_status_t", sampleRobotStatus());
  f("auction_call_t", sampleAuctionCall());
  f("bid_t", sampleBid());
  f("award_t", sampleAward());
  f("award_ack_t", sampleAwardAck());
  f("goal_t", sampleGoal());
}

}  // namespace deltamap::testing
