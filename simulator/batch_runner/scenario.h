#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "core/grid/time_map.h"
#include "core/types/pose2.h"
#include "core/types/status.h"
#include "simulator/dynamics/diff_drive.h"
#include "simulator/sensors/encoder_model.h"
#include "simulator/sensors/laser_model.h"
#include "simulator/sim_hal/sim_network.h"
#include "simulator/world/forklift.h"
#include "simulator/world/layout.h"

namespace deltamap::sim {

// What a robot does in the team (paper §5.3, test 3).
struct RobotRole {
  bool delta_mapping = true;  // runs Δ-mapping on its own scans
  bool send_maps = true;      // dispatches its map updates to the team
  bool receive_maps = true;   // merges the updates it receives
};

// One robot of a scenario.
struct RobotSpec {
  std::string name;   // used in file names ("r1")
  core::Pose2 start;  // ground-truth start pose in the world
  // `start: auto`: the layout's start pose of the robot's index (Layout::start_poses).
  bool start_auto = false;
  std::string brain = "wander";
  RobotRole role;
  double clock_offset_s = 0.0;  // offset of this robot's local clock (no common time base)
  YAML::Node brain_options;     // passed to the brain as they are
};

// A complete simulation experiment, from a scenario YAML file.
struct Scenario {
  std::string name = "scenario";
  std::string source_path;  // the file it came from (for the summary)
  std::uint64_t seed = 1;
  int runs = 1;  // seeds seed, seed + 1, ...
  double duration_s = 600.0;
  std::string output_dir = "out/sim";  // relative to the working directory
  Layout layout;
  double physics_dt_s = 0.01;      // dynamics / encoder / firmware cycle
  double odometry_period_s = 0.1;  // SIP cycle: odometry samples to the robots
  double record_period_s = 1.0;    // pose/error CSV rows
  double acceptance_period_s = 60.0;
  double snapshot_period_s = 0.0;  // maps every K s (0: only at the end)
  double trace_png_scale = 2.0;    // pixels per cell of the traces picture
  ForkliftOptions forklift;
  SimNetworkOptions network;
  DiffDriveOptions dynamics;
  EncoderOptions encoders;
  FirmwareOdometryOptions odometry;
  LaserOptions laser;
  core::TimeMapOptions time_map;
  std::vector<RobotSpec> robots;

  // Checks every field and cross-field rule (robots start in free space is checked later by
  // the runner against the world).
  core::Status validate() const;
};

// Parses a scenario (a mapping with a `scenario:` key, or the mapping itself). Relative paths
// (layout file, static map) are resolved against base_dir.
core::Result<Scenario> parseScenario(const YAML::Node& root, const std::string& base_dir);
// Replaces the scenario's layout by a layout file (deltamap-sim --layout) and gives the robots
// with `start: auto` the new layout's start poses.
core::Status replaceLayout(const std::string& layout_path, Scenario* scenario);
// Loads and parses a scenario file; errors name the file.
core::Result<Scenario> loadScenarioFile(const std::string& path);

}  // namespace deltamap::sim
