#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "core/coverage/coverage_motion.h"
#include "core/delta_mapper/delta_mapper.h"
#include "core/motion/wander_policy.h"
#include "core/types/pose2.h"
#include "core/types/status.h"
#include "daemon/config/delta_mapper_config.h"
#include "daemon/config/hal_config.h"
#include "daemon/config/option_reader.h"
#include "daemon/exchange/exchange_config.h"
#include "daemon/exchange/map_exchange.h"
#include "hal/backends/backends.h"

namespace deltamap::daemon {

// How the robot moves: the wander with obstacle avoidance, or the paper's coverage (time-map
// skeleton goals shared out by the distributed auction, wavefront paths, the path follower)
// with the wander as its fall-back (no goal, no path, not localised).
enum class MotionPolicy : std::uint8_t { kWander, kCoverage };
const char* motionPolicyName(MotionPolicy p);
core::Result<MotionPolicy> parseMotionPolicy(const std::string& name);

struct MotionConfig {
  bool enabled = true;  // false: the base is never commanded (a robot pushed by hand, a bench)
  std::int64_t seed = 1;
  MotionPolicy policy = MotionPolicy::kWander;
  core::WanderOptions wander;
  // policy coverage: seconds of robot clock after the first scan before coverage starts (the
  // paper's rovers wander first, then cover); the auction's rotation is coverage.auction.team_ids
  // (deltamapd has no roster: every robot of the team lists the same ids), self_id the robot id.
  double coverage_start_s = 5.0;
  core::CoverageMotionOptions coverage;
  core::Status validate() const;
};

// Timing of the real-time loop. Durations in ms of the robot's clock (simulated time against
// the world server), except scan_wait_ms and laser_fault_after_ms, which count real waiting.
struct LoopOptions {
  int scan_wait_ms = 100;          // one laser.next() wait; bounds how late the loop notices
  int laser_fault_after_ms = 500;  // no verified scan for this long of waiting: MODE_FAULT
  int base_fault_after_ms = 2000;  // base disconnected for this long: MODE_FAULT
  int max_scan_age_ms = 300;       // a scan older than this when its command is ready: stop
  int watchdog_deadline_ms = 500;  // no loop cycle for this long: the supervisor stops the base
  double pose_period_s = 0.1;      // DELTAMAP_R<id>_POSE (10 Hz)
  double status_period_s = 1.0;    // DELTAMAP_R<id>_STATUS (1 Hz)
  core::Status validate() const;
};

// Snapshots (map + time-map + pose, checksummed, written atomically) and the exports written
// on shutdown. Relative paths are resolved against the configuration file's folder.
struct PersistenceOptions {
  std::string snapshot_dir;         // empty: no snapshots, no resume
  double snapshot_period_s = 60.0;  // robot clock; 0: only on shutdown
  int keep_snapshots = 3;           // newest kept, older deleted
  bool resume = true;               // start from the newest valid snapshot in snapshot_dir
  std::string output_dir;           // ROS map + PNG of map and time-map on shutdown (empty: none)
  core::Status validate() const;
};

// Everything deltamapd is configured with (YAML file + command-line overrides).
struct DaemonConfig {
  int robot_id = 0;          // 0..255; also the LCM HAL's robot id
  std::string map_file;      // ROS map_server YAML (the prior map M0)
  core::Pose2 initial_pose;  // T_map_robot at start (no snapshot)
  std::string lcm_url = "udpm://239.255.76.67:7667?ttl=0";
  std::int64_t max_map_cells = 16LL * 1024 * 1024;  // memory bound: larger maps are refused
  hal::HalConfig hal;
  core::DeltaMapperOptions mapping;
  MotionConfig motion;
  LoopOptions loop;
  PersistenceOptions persistence;
  MapExchangeOptions exchange;  // exchange.robot_id is set from robot_id
  // Validates every section (one-line error naming the key).
  core::Status validate() const;
};

// The motion.coverage keys (always read and printed; used with motion.policy coverage).
template <typename V>
void visitCoverageConfig(V& s, MotionConfig* m) {
  core::CoverageMotionOptions& c = m->coverage;
  s.value("start_s", &m->coverage_start_s, 0.0, 1e6);
  s.value("team", &c.auction.team_ids, 0, 255);
  s.value("robot_radius_m", &c.planner.robot_radius_m, 0.01, 5.0);
  s.value("safety_margin_m", &c.planner.safety_margin_m, 0.0, 5.0);
  s.value("comfort_clearance_m", &c.planner.comfort_clearance_m, 0.0, 20.0);
  s.value("reliability_threshold", &c.goals.reliability_threshold, 0.0, 1.0);
  s.value("threshold_quantile", &c.goals.threshold_quantile, 0.0, 1.0);
  s.value("max_threshold", &c.goals.max_threshold, 0.0, 1.0);
  s.value("goal_snap_m", &c.goals.goal_snap_m, 0.0, 100.0);
  s.value("min_goal_separation_m", &c.goals.min_goal_separation_m, 0.0, 1000.0);
  s.value("goals_per_robot", &c.goals.goals_per_robot, 1, 32);
  s.value("opening_radius_cells", &c.goals.opening_radius_cells, 0, 20);
  s.value("max_v_mps", &c.follower.max_v_mps, 0.01, 5.0);
  s.value("max_w_radps", &c.follower.max_w_radps, 0.01, 10.0);
  s.value("max_accel_mps2", &c.follower.max_accel_mps2, 0.01, 10.0);
  s.value("max_decel_mps2", &c.follower.max_decel_mps2, 0.01, 10.0);
  s.value("avoid_margin_m", &c.follower.avoid_margin_m, 0.0, 5.0);
  s.value("epoch_interval_s", &c.auction.epoch_interval_s, 0.1, 3600.0);
  s.value("bid_timeout_ms", &c.auction.bid_timeout_ms, 1, 60000);
  s.value("ack_timeout_ms", &c.auction.ack_timeout_ms, 1, 60000);
  s.value("max_queue", &c.auction.max_queue, 1, core::kMaxQueue);
  s.value("lease_s", &c.auction.lease_s, 0.1, 3600.0);
  s.value("recently_reached_s", &c.auction.recently_reached_s, 0.0, 1e5);
  s.value("no_taker_cooldown_s", &c.auction.no_taker_cooldown_s, 0.0, 1e5);
  s.value("covered_value", &c.covered_value, 0.0, 1.0);
  s.value("covered_reach_m", &c.covered_reach_m, 0.0, 100.0);
  s.value("covered_radius_m", &c.covered_radius_m, 0.0, 100.0);
  s.value("covered_fraction", &c.covered_fraction, 0.0, 1.0);
  s.value("max_replans", &c.max_replans, 0, 100);
  s.value("map_refresh_s", &c.map_refresh_s, 0.1, 3600.0);
}

// One list of the top-level keys and sections for reading and printing (see
// visitDeltaMapperOptions). `errors` collects enumeration errors of the hal section.
template <typename V>
void visitDaemonConfig(V& v, DaemonConfig* c, std::vector<std::string>* errors) {
  v.value("robot_id", &c->robot_id, 0, 255);
  v.value("map_file", &c->map_file);
  v.value("initial_pose", &c->initial_pose);
  v.value("lcm_url", &c->lcm_url);
  v.value("max_map_cells", &c->max_map_cells, 1, 1LL << 28);
  v.section("hal", [&](auto& s) { visitHalConfig(s, &c->hal, errors); });
  v.section("mapping", [&](auto& s) { visitDeltaMapperOptions(s, &c->mapping); });
  v.section("motion", [&](auto& s) {
    core::WanderOptions& w = c->motion.wander;
    s.value("enabled", &c->motion.enabled);
    s.value("seed", &c->motion.seed, 0, 9.2e18);
    s.value("cruise_v_mps", &w.cruise_v_mps, 0.01, 2.0);
    s.value("turn_w_radps", &w.turn_w_radps, 0.01, 5.0);
    s.value("avoid_distance_m", &w.avoid_distance_m, 0.05, 20.0);
    s.value("stop_distance_m", &w.stop_distance_m, 0.05, 20.0);
    s.value("front_half_angle_deg", &w.front_half_angle_deg, 1.0, 90.0);
    s.value("wander_change_s", &w.wander_change_s, 0.01, 3600.0);
    s.value("scan_period_s", &w.scan_period_s, 0.001, 1.0);
    std::string policy = motionPolicyName(c->motion.policy);
    s.value("policy", &policy);
    if (auto p = parseMotionPolicy(policy); p.isOk()) {
      c->motion.policy = *p;
    } else {
      errors->push_back("motion.policy: " + p.status().message());
    }
    s.section("coverage", [&](auto& cs) { visitCoverageConfig(cs, &c->motion); });
  });
  v.section("loop", [&](auto& s) {
    LoopOptions& l = c->loop;
    s.value("scan_wait_ms", &l.scan_wait_ms, 1, 10000);
    s.value("laser_fault_after_ms", &l.laser_fault_after_ms, 1, 600000);
    s.value("base_fault_after_ms", &l.base_fault_after_ms, 1, 600000);
    s.value("max_scan_age_ms", &l.max_scan_age_ms, 1, 60000);
    s.value("watchdog_deadline_ms", &l.watchdog_deadline_ms, 10, 600000);
    s.value("pose_period_s", &l.pose_period_s, 0.001, 3600.0);
    s.value("status_period_s", &l.status_period_s, 0.01, 3600.0);
  });
  v.section("exchange", [&](auto& s) { visitMapExchangeOptions(s, &c->exchange); });
  v.section("persistence", [&](auto& s) {
    PersistenceOptions& p = c->persistence;
    s.value("snapshot_dir", &p.snapshot_dir);
    s.value("snapshot_period_s", &p.snapshot_period_s, 0.0, 1e7);
    s.value("keep_snapshots", &p.keep_snapshots, 1, 1000);
    s.value("resume", &p.resume);
    s.value("output_dir", &p.output_dir);
  });
}

// Reads a whole configuration over the defaults. source names the file in errors; relative
// paths (map_file, snapshot_dir, output_dir) are resolved against base_dir. The robot id is
// also the LCM HAL's unless hal.robot_id is given. Every error is one line naming the key:
// unknown keys, wrong types, values out of range, inconsistent options.
core::Status readDaemonConfig(const YAML::Node& root, const std::string& source,
                              const std::string& base_dir, DaemonConfig* config);

// Applies "key.path=value" to a YAML tree (creating sections as needed); the value is parsed
// as YAML ("3", "true", "[1, 2, 0]", "text"). kInvalidArgument for a malformed override.
core::Status applyOverride(const std::string& assignment, YAML::Node* root);

// Loads a configuration file, applies the overrides in order, reads and validates it. A
// missing or unparsable file, a bad override or a bad value: one line naming file and key.
core::Status loadDaemonConfig(const std::string& path, const std::vector<std::string>& overrides,
                              DaemonConfig* config);

// The effective configuration as YAML (every key, defaults included), for --print-config.
// Numbers have 15 significant digits: reading it back gives the same configuration to that
// precision, and printing that again gives the same text.
std::string printDaemonConfig(const DaemonConfig& config);

}  // namespace deltamap::daemon
