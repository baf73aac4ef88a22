#include "daemon/config/hal_config.h"

#include <cmath>

#include "daemon/config/option_reader.h"

namespace deltamap::daemon {

core::Status readHalConfig(const YAML::Node& node, const std::string& source,
                           hal::HalConfig* config) {
  std::vector<std::string> errors;
  OptionReader r(node, "hal", &errors);
  std::string laser = hal::backendKindName(config->laser);
  std::string base = hal::backendKindName(config->base);
  double resolution_deg = config->lms200.resolution_cdeg / 100.0;
  std::string units = config->lms200.unit == hal::lms200::Unit::kMm ? "mm" : "cm";
  r.read("laser", &laser);
  r.read("base", &base);
  r.read("laser_port", &config->laser_port);
  r.read("base_port", &config->base_port);
  r.read("laser_baud", &config->lms200.baud, 9600, 500000);
  r.read("laser_angle_deg", &config->lms200.angle_deg, 100, 180);
  r.read("laser_resolution_deg", &resolution_deg, 0.25, 1.0);
  r.read("laser_units", &units);
  r.read("base_baud", &config->base_baud, 9600, 115200);
  r.read("base_use_vel2", &config->p2os.use_vel2);
  r.read("robot_id", &config->lcm.robot_id, 0, 255);
  r.read("channel_prefix", &config->lcm.channel_prefix);
  r.finish();
  if (auto k = hal::parseBackendKind(laser); k.isOk()) {
    config->laser = *k;
  } else {
    errors.push_back("hal.laser: " + k.status().message());
  }
  if (auto k = hal::parseBackendKind(base); k.isOk()) {
    config->base = *k;
  } else {
    errors.push_back("hal.base: " + k.status().message());
  }
  config->lms200.resolution_cdeg = static_cast<int>(std::lround(resolution_deg * 100.0));
  if (units == "mm") {
    config->lms200.unit = hal::lms200::Unit::kMm;
  } else if (units == "cm") {
    config->lms200.unit = hal::lms200::Unit::kCm;
  } else {
    errors.push_back("hal.laser_units: expected mm or cm");
  }
  if (auto s = errorsToStatus(source, errors); !s.isOk()) return s;
  if (auto s = config->validate(); !s.isOk()) {
    return core::invalidArgument(source + ": hal: " + s.message());
  }
  return core::Status::ok();
}

}  // namespace deltamap::daemon
