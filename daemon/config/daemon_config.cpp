#include "daemon/config/daemon_config.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace deltamap::daemon {
namespace {

std::string resolve(const std::string& base_dir, const std::string& path) {
  if (path.empty() || path.front() == '/' || base_dir.empty()) return path;
  return base_dir + "/" + path;
}

std::string folderOf(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

}  // namespace

const char* motionPolicyName(MotionPolicy p) {
  return p == MotionPolicy::kCoverage ? "coverage" : "wander";
}

core::Result<MotionPolicy> parseMotionPolicy(const std::string& name) {
  if (name == "wander") return MotionPolicy::kWander;
  if (name == "coverage") return MotionPolicy::kCoverage;
  return core::invalidArgument("'" + name + "' is not a policy (expected wander or coverage)");
}

core::Status MotionConfig::validate() const {
  if (auto s = wander.validate(); !s.isOk()) return core::invalidArgument("motion: " + s.message());
  if (seed < 0) return core::invalidArgument("motion.seed must be >= 0");
  if (policy != MotionPolicy::kCoverage) return core::Status::ok();
  if (!(coverage_start_s >= 0.0) || !std::isfinite(coverage_start_s)) {
    return core::invalidArgument("motion.coverage.start_s must be >= 0");
  }
  const std::vector<int>& team = coverage.auction.team_ids;
  if (std::find(team.begin(), team.end(), coverage.auction.self_id) == team.end()) {
    return core::invalidArgument("motion.coverage.team must list this robot's id (" +
                                 std::to_string(coverage.auction.self_id) + ")");
  }
  if (auto s = coverage.validate(); !s.isOk()) {
    return core::invalidArgument("motion.coverage: " + s.message());
  }
  return core::Status::ok();
}

core::Status LoopOptions::validate() const {
  if (scan_wait_ms <= 0 || laser_fault_after_ms <= 0 || base_fault_after_ms <= 0 ||
      max_scan_age_ms <= 0 || watchdog_deadline_ms <= 0) {
    return core::invalidArgument("loop: every duration must be positive");
  }
  if (laser_fault_after_ms < scan_wait_ms) {
    return core::invalidArgument("loop.laser_fault_after_ms must be >= loop.scan_wait_ms");
  }
  if (!(pose_period_s > 0.0) || !(status_period_s > 0.0)) {
    return core::invalidArgument("loop: pose_period_s and status_period_s must be positive");
  }
  return core::Status::ok();
}

core::Status PersistenceOptions::validate() const {
  if (!(snapshot_period_s >= 0.0) || !std::isfinite(snapshot_period_s)) {
    return core::invalidArgument("persistence.snapshot_period_s must be >= 0");
  }
  if (keep_snapshots < 1) return core::invalidArgument("persistence.keep_snapshots must be >= 1");
  return core::Status::ok();
}

core::Status DaemonConfig::validate() const {
  if (robot_id < 0 || robot_id > 255) return core::invalidArgument("robot_id must be in [0, 255]");
  if (map_file.empty()) return core::invalidArgument("map_file: a prior map is required");
  if (!initial_pose.isFinite()) return core::invalidArgument("initial_pose must be finite");
  if (lcm_url.empty()) return core::invalidArgument("lcm_url is empty");
  if (max_map_cells < 1) return core::invalidArgument("max_map_cells must be positive");
  if (auto s = hal.validate(); !s.isOk()) return core::invalidArgument("hal: " + s.message());
  if (auto s = mapping.validate(); !s.isOk()) {
    return core::invalidArgument("mapping: " + s.message());
  }
  if (auto s = motion.validate(); !s.isOk()) return s;
  if (auto s = loop.validate(); !s.isOk()) return s;
  if (auto s = persistence.validate(); !s.isOk()) return s;
  if (auto s = exchange.validate(); !s.isOk()) return s;
  if (exchange.robot_id != robot_id) {
    return core::invalidArgument("exchange.robot_id must equal robot_id");
  }
  return core::Status::ok();
}

core::Status readDaemonConfig(const YAML::Node& root_in, const std::string& source,
                              const std::string& base_dir, DaemonConfig* config) {
  const YAML::Node root = root_in;  // const: lookups never insert
  std::vector<std::string> errors;
  OptionReader reader(root, "", &errors);
  bool hal_robot_id_given = false;
  if (root.IsMap()) {
    const YAML::Node hal = root["hal"];
    if (hal.IsDefined() && hal.IsMap()) {
      const YAML::Node id = hal["robot_id"];
      hal_robot_id_given = id.IsDefined() && !id.IsNull();
    }
  }
  visitDaemonConfig(reader, config, &errors);
  reader.finish();
  if (auto s = errorsToStatus(source, errors); !s.isOk()) return s;
  if (!hal_robot_id_given) config->hal.lcm.robot_id = config->robot_id;
  config->exchange.robot_id = config->robot_id;
  // The coverage motion's identity and footprint (one radius for the planner and the follower;
  // the comfort clearance at least the blocking clearance, as deltamap-sim does).
  core::CoverageMotionOptions& cov = config->motion.coverage;
  cov.auction.self_id = config->robot_id;
  cov.follower.robot_radius_m = cov.planner.robot_radius_m;
  cov.planner.comfort_clearance_m = std::max(
      cov.planner.comfort_clearance_m, cov.planner.robot_radius_m + cov.planner.safety_margin_m);
  config->map_file = resolve(base_dir, config->map_file);
  config->persistence.snapshot_dir = resolve(base_dir, config->persistence.snapshot_dir);
  config->persistence.output_dir = resolve(base_dir, config->persistence.output_dir);
  if (auto s = config->validate(); !s.isOk()) {
    return core::invalidArgument(source + ": " + s.message());
  }
  return core::Status::ok();
}

core::Status applyOverride(const std::string& assignment, YAML::Node* root) {
  const std::size_t eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    return core::invalidArgument("override '" + assignment + "': expected key.path=value");
  }
  const std::string path = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  YAML::Node value;
  try {
    value = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return core::invalidArgument("override '" + assignment + "': value is not YAML: " + e.msg);
  }
  std::vector<std::string> keys;
  std::stringstream ss(path);
  for (std::string key; std::getline(ss, key, '.');) {
    if (key.empty()) {
      return core::invalidArgument("override '" + assignment + "': empty key in '" + path + "'");
    }
    keys.push_back(key);
  }
  if (root->IsNull() || !root->IsDefined()) *root = YAML::Node(YAML::NodeType::Map);
  if (!root->IsMap()) return core::invalidArgument("override: the configuration is not a mapping");
  // yaml-cpp nodes are handles: walk with copies, assigning children in place.
  std::vector<YAML::Node> chain{*root};
  for (std::size_t i = 0; i + 1 < keys.size(); ++i) {
    YAML::Node child = chain.back()[keys[i]];
    if (!child.IsDefined() || child.IsNull()) {
      chain.back()[keys[i]] = YAML::Node(YAML::NodeType::Map);
      child = chain.back()[keys[i]];
    }
    if (!child.IsMap()) {
      return core::invalidArgument("override '" + assignment + "': " + keys[i] +
                                   " is not a section");
    }
    chain.push_back(child);
  }
  chain.back()[keys.back()] = value;
  return core::Status::ok();
}

core::Status loadDaemonConfig(const std::string& path, const std::vector<std::string>& overrides,
                              DaemonConfig* config) {
  std::ifstream in(path);
  if (!in) return core::Status(core::StatusCode::kNotFound, path + ": cannot open");
  std::stringstream text;
  text << in.rdbuf();
  YAML::Node root;
  try {
    root = YAML::Load(text.str());
  } catch (const YAML::ParserException& e) {
    return core::invalidArgument(path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  } catch (const YAML::Exception& e) {
    return core::invalidArgument(path + ": " + e.msg);
  }
  if (root.IsDefined() && !root.IsNull() && !root.IsMap()) {
    return core::invalidArgument(path + ": expected a mapping of keys at the top level");
  }
  for (const std::string& o : overrides) {
    if (auto s = applyOverride(o, &root); !s.isOk()) return s;
  }
  return readDaemonConfig(root, path, folderOf(path), config);
}

std::string printDaemonConfig(const DaemonConfig& config) {
  YAML::Emitter out;
  out.SetDoublePrecision(15);  // 0.1, not 0.10000000000000001; reads back within 1e-15
  out << YAML::BeginMap;
  OptionPrinter printer(&out);
  DaemonConfig copy = config;
  std::vector<std::string> errors;
  visitDaemonConfig(printer, &copy, &errors);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace deltamap::daemon
