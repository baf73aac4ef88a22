#include "hal/lcm/channels.h"

namespace deltamap::hal {

std::string robotChannel(int robot_id, const char* suffix) {
  return "DELTAMAP_R" + std::to_string(robot_id) + "_" + suffix;
}

std::string simRobotChannel(const std::string& prefix, int robot_id, const char* suffix) {
  return prefix + "_R" + std::to_string(robot_id) + "_" + suffix;
}

std::string simClockChannel(const std::string& prefix) { return prefix + "_" + kSimClock; }

}  // namespace deltamap::hal
