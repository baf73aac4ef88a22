#pragma once

#include <string>

#include <yaml-cpp/yaml.h>

#include "core/types/status.h"
#include "hal/backends/backends.h"

namespace deltamap::daemon {

// Reads the "hal:" section of a robot's configuration over the defaults, e.g.
//   hal: {laser: serial, laser_port: /dev/ttyUSB0, laser_baud: 500000, laser_resolution_deg: 0.5,
//         base: lcm, robot_id: 1, channel_prefix: SIM}
// Errors name the file and key; the result is validated.
core::Status readHalConfig(const YAML::Node& node, const std::string& source,
                           hal::HalConfig* config);

}  // namespace deltamap::daemon
