#pragma once

#include <string>

namespace deltamap::hal {

// LCM channel names of the deltamap team (see lcmtypes/README.md for the table).
// Team channels, shared by all robots (messages carry header.sender_id).
inline constexpr const char kChannelTiles[] = "DELTAMAP_TILES";               // map_tiles_t
inline constexpr const char kChannelDigest[] = "DELTAMAP_DIGEST";             // tile_digest_t
inline constexpr const char kChannelTileRequest[] = "DELTAMAP_TILE_REQUEST";  // tile_request_t
inline constexpr const char kChannelAuction[] = "DELTAMAP_AUCTION";           // auction_call_t
inline constexpr const char kChannelBid[] = "DELTAMAP_BID";                   // bid_t
inline constexpr const char kChannelAward[] = "DELTAMAP_AWARD";               // award_t
inline constexpr const char kChannelAwardAck[] = "DELTAMAP_AWARD_ACK";        // award_ack_t

// Suffixes of per-robot channels "DELTAMAP_R<id>_<suffix>" (things a person watches).
inline constexpr const char kRobotPose[] = "POSE";       // pose_t
inline constexpr const char kRobotScan[] = "SCAN";       // laser_scan_t
inline constexpr const char kRobotStatus[] = "STATUS";   // robot_status_t
inline constexpr const char kRobotGoal[] = "GOAL";       // goal_t
inline constexpr const char kRobotCmdVel[] = "CMD_VEL";  // velocity_command_t

// Suffixes of the world-server channels "<prefix>_R<id>_<suffix>" serving one robot's HAL, and
// the clock channel "<prefix>_CLOCK"; the default prefix is kDefaultSimPrefix.
inline constexpr const char kDefaultSimPrefix[] = "SIM";
inline constexpr const char kSimScan[] = "SCAN";       // laser_scan_t, world server -> robot
inline constexpr const char kSimOdom[] = "ODOM";       // odometry_t, world server -> robot
inline constexpr const char kSimCmdVel[] = "CMD_VEL";  // velocity_command_t, robot -> world server
inline constexpr const char kSimClock[] = "CLOCK";     // sim_clock_t, world server -> all

// "DELTAMAP_R<robot_id>_<suffix>".
std::string robotChannel(int robot_id, const char* suffix);
// "<prefix>_R<robot_id>_<suffix>".
std::string simRobotChannel(const std::string& prefix, int robot_id, const char* suffix);
// "<prefix>_CLOCK".
std::string simClockChannel(const std::string& prefix);

}  // namespace deltamap::hal
