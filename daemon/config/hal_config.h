#pragma once

#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "core/types/status.h"
#include "daemon/config/option_reader.h"
#include "hal/backends/backends.h"

namespace deltamap::daemon {

// The "hal:" section as a visitor (OptionReader or OptionPrinter), so reading and
// --print-config share one list of keys. Enumerations travel as names; names that do not parse
// are appended to *errors (readers only; printers never produce them).
template <typename V>
void visitHalConfig(V& v, hal::HalConfig* c, std::vector<std::string>* errors) {
  std::string laser = hal::backendKindName(c->laser);
  std::string base = hal::backendKindName(c->base);
  double resolution_deg = c->lms200.resolution_cdeg / 100.0;
  std::string units = c->lms200.unit == hal::lms200::Unit::kMm ? "mm" : "cm";
  v.value("laser", &laser);
  v.value("base", &base);
  v.value("laser_port", &c->laser_port);
  v.value("base_port", &c->base_port);
  v.value("laser_baud", &c->lms200.baud, 9600, 500000);
  v.value("laser_angle_deg", &c->lms200.angle_deg, 100, 180);
  v.value("laser_resolution_deg", &resolution_deg, 0.25, 1.0);
  v.value("laser_units", &units);
  v.value("laser_sweep_hz", &c->lms200.sweep_hz, 1.0, 1000.0);
  v.value("laser_startup_timeout_us", &c->lms200.startup_timeout_us, 1000, 600e6);
  v.value("base_baud", &c->base_baud, 9600, 115200);
  v.value("base_use_vel2", &c->p2os.use_vel2);
  v.value("base_max_v_mps", &c->p2os.max_v_mps, 0.01, 10.0);
  v.value("base_max_w_radps", &c->p2os.max_w_radps, 0.01, 20.0);
  v.value("robot_id", &c->lcm.robot_id, 0, 255);
  v.value("channel_prefix", &c->lcm.channel_prefix);
  v.value("command_timeout_ms", &c->lcm.command_timeout_ms, 1, 60000);
  v.value("clock_stall_us", &c->lcm.clock_stall_us, 1000, 600e6);
  if (auto k = hal::parseBackendKind(laser); k.isOk()) {
    c->laser = *k;
  } else {
    errors->push_back("hal.laser: " + k.status().message());
  }
  if (auto k = hal::parseBackendKind(base); k.isOk()) {
    c->base = *k;
  } else {
    errors->push_back("hal.base: " + k.status().message());
  }
  c->lms200.resolution_cdeg = static_cast<int>(std::lround(resolution_deg * 100.0));
  if (units == "mm") {
    c->lms200.unit = hal::lms200::Unit::kMm;
  } else if (units == "cm") {
    c->lms200.unit = hal::lms200::Unit::kCm;
  } else {
    errors->push_back("hal.laser_units: expected mm or cm");
  }
}

// Reads the "hal:" section of a robot's configuration over the defaults, e.g.
//   hal: {laser: serial, laser_port: /dev/ttyUSB0, laser_baud: 500000, laser_resolution_deg: 0.5,
//         base: lcm, robot_id: 1, channel_prefix: SIM}
// Errors name the file and key; the result is validated.
core::Status readHalConfig(const YAML::Node& node, const std::string& source,
                           hal::HalConfig* config);

}  // namespace deltamap::daemon
