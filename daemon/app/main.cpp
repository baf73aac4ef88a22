// deltamapd: the robot map-updating daemon (DESIGN.md). One binary for every robot; its YAML
// configuration says which robot it is, where its devices are (serial LMS200 + P2OS, or the
// simulator's world server over LCM), which prior map it starts from and how it maps.

#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>

#include <atomic>
#include <cstdio>
#include <string>
#include <vector>

#include "daemon/app/daemon_app.h"
#include "daemon/config/daemon_config.h"

namespace {

std::atomic<bool> g_stop{false};

void onSignal(int) { g_stop.store(true); }

constexpr const char* kDescription =
    "deltamapd: keeps this robot's occupancy-grid map up to date while goods move (paper:\n"
    "Multi-Robot Map Updating in Dynamic Environments). It tracks the robot on its map from the\n"
    "laser and odometry, refreshes the time-map, detects changes, re-maps them on a worker\n"
    "thread, exchanges changed map tiles with the team over LCM and drives the base (wander with\n"
    "obstacle avoidance). Publishes DELTAMAP_R<id>_POSE (10 Hz) and DELTAMAP_R<id>_STATUS\n"
    "(1 Hz). SIGINT / SIGTERM: stops the base, writes a final snapshot and the map exports, exits\n"
    "0. On start it resumes from the newest valid snapshot in persistence.snapshot_dir.\n"
    "Overrides apply in this order: the file, the options below, then each --set.\n"
    "Exit codes: 0 ok, 1 runtime failure (devices, LCM, a shutdown write), 2 configuration error.";

}  // namespace

int main(int argc, char** argv) {
  using namespace deltamap;
  CLI::App app{kDescription, "deltamapd"};
  std::string config_path;
  std::vector<std::string> sets;
  int robot_id = -1;
  std::string map_file, lcm_url, snapshot_dir, output_dir;
  std::vector<double> initial_pose;
  bool check_config = false, print_config = false, no_motion = false;
  app.add_option("config", config_path, "YAML configuration (see config/deltamapd/*.yaml)")
      ->required();
  app.add_option("--robot-id", robot_id, "robot id 0..255 (robot_id)");
  app.add_option("--map", map_file, "prior map, ROS map_server YAML (map_file)");
  app.add_option("--initial-pose", initial_pose, "start pose in the map: X_M Y_M THETA_RAD")
      ->expected(3);
  app.add_option("--lcm-url", lcm_url, "LCM provider URL (lcm_url)");
  app.add_option("--snapshot-dir", snapshot_dir, "snapshot folder (persistence.snapshot_dir)");
  app.add_option("--output-dir", output_dir,
                 "folder for the map / time-map exports on shutdown (persistence.output_dir)");
  app.add_flag("--no-motion", no_motion, "never command the base (motion.enabled: false)");
  app.add_option("--set", sets,
                 "override any key: --set mapping.tracker.beam_stride=3 (repeatable; the value "
                 "is YAML)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  app.add_flag("--check-config", check_config,
               "check the configuration and the map without opening devices, then exit");
  app.add_flag("--print-config", print_config,
               "print the effective configuration (every key) as YAML, then exit");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "deltamapd: %s (see --help)\n", e.what());
    return daemon::kExitConfig;
  }

  std::vector<std::string> overrides;
  // Paths given on the command line are relative to the working directory (those in the file
  // are relative to the file's folder).
  auto absolute = [](const std::string& path) {
    if (path.empty() || path.front() == '/') return path;
    char cwd[4096];
    if (::getcwd(cwd, sizeof(cwd)) == nullptr) return path;
    return std::string(cwd) + "/" + path;
  };
  map_file = absolute(map_file);
  snapshot_dir = absolute(snapshot_dir);
  output_dir = absolute(output_dir);
  auto quoted = [](const std::string& s) {
    std::string q = "\"";
    for (char c : s) {
      if (c == '"' || c == '\\') q += '\\';
      q += c;
    }
    return q + "\"";
  };
  if (robot_id >= 0 || app.count("--robot-id") > 0) {
    overrides.push_back("robot_id=" + std::to_string(robot_id));
  }
  if (!map_file.empty()) overrides.push_back("map_file=" + quoted(map_file));
  if (!initial_pose.empty()) {
    char pose[128];
    std::snprintf(pose, sizeof(pose), "initial_pose=[%.17g, %.17g, %.17g]", initial_pose[0],
                  initial_pose[1], initial_pose[2]);
    overrides.emplace_back(pose);
  }
  if (!lcm_url.empty()) overrides.push_back("lcm_url=" + quoted(lcm_url));
  if (!snapshot_dir.empty())
    overrides.push_back("persistence.snapshot_dir=" + quoted(snapshot_dir));
  if (!output_dir.empty()) overrides.push_back("persistence.output_dir=" + quoted(output_dir));
  if (no_motion) overrides.emplace_back("motion.enabled=false");
  overrides.insert(overrides.end(), sets.begin(), sets.end());

  daemon::DaemonConfig config;
  if (auto s = daemon::loadDaemonConfig(config_path, overrides, &config); !s.isOk()) {
    std::fprintf(stderr, "deltamapd: %s\n", s.message().c_str());
    return daemon::kExitConfig;
  }
  if (print_config) {
    std::fputs(daemon::printDaemonConfig(config).c_str(), stdout);
    return daemon::kExitOk;
  }
  if (check_config) {
    if (auto s = daemon::checkConfig(config); !s.isOk()) {
      std::fprintf(stderr, "deltamapd: %s: %s\n", config_path.c_str(), s.message().c_str());
      return daemon::kExitConfig;
    }
    std::printf("deltamapd: %s: configuration OK (robot %d, map %s)\n", config_path.c_str(),
                config.robot_id, config.map_file.c_str());
    return daemon::kExitOk;
  }

  struct sigaction action {};
  action.sa_handler = onSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  signal(SIGPIPE, SIG_IGN);

  int exit_code = daemon::kExitRuntime;
  auto d = daemon::Daemon::start(config, &exit_code);
  if (!d.isOk()) {
    std::fprintf(stderr, "deltamapd[r%d]: %s\n", config.robot_id, d.status().message().c_str());
    return exit_code;
  }
  return (*d)->run(&g_stop);
}
