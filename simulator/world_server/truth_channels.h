#pragma once

#include <string>

#include "hal/lcm/channels.h"

// Simulator-only LCM channels of the world server that a monitor (deltamap-view, the team
// tests) uses to score the team against the ground truth. No robot software subscribes to them:
// a daemon that did would be cheating.
namespace deltamap::sim {

// "<prefix>_R<id>_TRUTH" (pose_t, sender = robot id): robot <id>'s ground-truth pose, one per
// scan, stamped with that scan's stamp (the robot's simulated clock), so it pairs exactly with
// the daemon's DELTAMAP_R<id>_POSE of the same scan.
inline constexpr const char kSimTruthPose[] = "TRUTH";
// "<prefix>_TRUTH_TILES" (map_tiles_t, sender WORLD_SERVER_ID): the ground-truth map as tiles
// (every cell free or occupied, time-map 255): the changed tiles on every forklift change and the
// whole map every truth refresh period, so a monitor that starts late has it within one period.
inline constexpr const char kSimTruthTiles[] = "TRUTH_TILES";

inline std::string simTruthPoseChannel(const std::string& prefix, int robot_id) {
  return hal::simRobotChannel(prefix, robot_id, kSimTruthPose);
}
inline std::string simTruthTilesChannel(const std::string& prefix) {
  return prefix + "_" + kSimTruthTiles;
}

}  // namespace deltamap::sim
